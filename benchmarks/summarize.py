"""Markdown tables of benchmark JSON files: ``{"header": ..., "records": [...]}`` (physics, env_step, cold_start,
falls_by_terrain), ``{..., "results": [...]}`` (kernels, depth) and JSON-lines files (one record per line).

    python benchmarks/summarize.py out_folder/*.json out_folder/*.jsonl

One table per ``bench`` kind, one row per record, with the columns that say what was measured; the header's
device, date and versions go above each table. Only prints what the files hold.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

COLUMNS = {
    "physics": ["num_envs", "terrain", "contact_path", "colliders", "pd_mode", "collision_args", "sim_args", "steps",
                "reset_fallen", "policy_steps_per_s", "physics_steps_per_s", "ms_per_policy_step", "standing_fraction",
                "resets_per_env_per_s", "overflow_substeps_per_env", "contacts_per_env", "triangle_pairs_per_env"],
    "env_step": ["num_envs", "task", "step_graph", "graph_replays", "env_steps_per_s", "raw_physics_steps_per_s",
                 "env_over_raw", "env_ms_per_step", "raw_ms_per_step", "finite"],
    "cold_start": None,
    "kernels": None,
    "scandots": ["num_envs", "num_points", "interp", "warp_us", "torch_us", "ratio", "warp_launch_us"],
    "scandots_noisy": ["num_envs", "num_points", "warp_us"],
    "edge_mask": ["mode", "cells", "warp_us", "torch_us", "ratio"],
    "depth": ["envs", "variant", "ms", "frames_per_s", "rays_per_s"],
    "falls_by_terrain": ["contact_path", "colliders", "num_envs", "seconds_simulated", "fell_total", "by_terrain"],
}


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:,.0f}" if abs(v) >= 1000 else f"{v:.4g}"
    if isinstance(v, (list, dict)):
        return json.dumps(v)[:80]
    return str(v)


def table(records: list[dict], columns: list[str] | None) -> str:
    """A markdown table of ``records`` (``columns`` None: every scalar key in first-seen order)."""
    if columns is None:
        columns = []
        for r in records:
            columns += [k for k, v in r.items() if k != "bench" and k not in columns and not isinstance(v, (list, dict))]
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(_fmt(r.get(c, "")) for c in columns) + " |" for r in records]
    return "\n".join(lines)


def _load(path: Path) -> dict | None:
    """{"header", "records"} from any of the three layouts, or None when the file holds no records."""
    if path.suffix == ".jsonl":
        records = [json.loads(line) for line in path.read_text().splitlines() if line.strip().startswith("{")]
        return {"header": {"device": records[0].get("device", "?")} if records else {}, "records": records} or None
    data = json.loads(path.read_text())
    if not isinstance(data, dict):
        return None
    if "records" in data:
        return data
    if "results" in data:  # kernels.py / depth.py: the header fields sit beside the results
        bench = data.get("benchmark")
        records = [{"bench": r.get("bench", bench or r.get("metric", "?")), **r} for r in data["results"]]
        header = {k: v for k, v in data.items() if k != "results"}
        header.setdefault("gpu", data.get("device_name", data.get("device")))
        header.update({k: v for k, v in data.get("versions", {}).items() if k not in header})
        return {"header": header, "records": records}
    return None


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("files", nargs="+", type=Path)
    args = p.parse_args(argv)
    for f in args.files:
        try:
            data = _load(f)
        except (OSError, json.JSONDecodeError) as exc:
            print(f"<!-- {f}: not readable as JSON ({exc}) -->")
            continue
        if data is None:
            print(f"<!-- {f}: no records -->")
            continue
        h = data.get("header", {})
        print(f"\n### {f.name}: {h.get('gpu', h.get('device', '?'))}, {h.get('date_utc', '?')}, "
              f"warp {h.get('warp', '?')}, torch {h.get('torch', '?')}\n")
        by_bench: dict[str, list[dict]] = {}
        for r in data["records"]:
            by_bench.setdefault(r.get("bench", "?"), []).append(r)
        for bench, recs in by_bench.items():
            print(f"{bench}:\n")
            print(table(recs, COLUMNS.get(bench)))
            print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
