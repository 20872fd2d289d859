"""Markdown tables of benchmark JSON files (the ``{"header": ..., "records": [...]}`` files the benchmarks write).

    python benchmarks/summarize.py out_folder/*.json

One table per ``bench`` kind, one row per record, with the columns that say what was measured; the header's
device, date and versions go above each table. Only prints what the files hold.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

COLUMNS = {
    "physics": ["num_envs", "terrain", "contact_path", "colliders", "pd_mode", "steps", "policy_steps_per_s",
                "physics_steps_per_s", "ms_per_policy_step", "standing_fraction", "overflow_substeps_per_env"],
    "env_step": ["num_envs", "task", "step_graph", "graph_replays", "env_steps_per_s", "raw_physics_steps_per_s",
                 "env_over_raw", "env_ms_per_step", "raw_ms_per_step", "finite"],
    "cold_start": None,
    "kernels": None,
    "depth": None,
}


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:,.0f}" if abs(v) >= 1000 else f"{v:.4g}"
    if isinstance(v, (list, dict)):
        return json.dumps(v)[:40]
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


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("files", nargs="+", type=Path)
    args = p.parse_args(argv)
    for f in args.files:
        try:
            data = json.loads(f.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            print(f"<!-- {f}: not readable as JSON ({exc}) -->")
            continue
        if not isinstance(data, dict) or "records" not in data:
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
