"""benchmarks/summarize.py reads the three JSON layouts the benchmarks write and prints their measured values."""

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import summarize  # noqa: E402


def test_reads_records_results_and_jsonl(tmp_path, capsys):
    (tmp_path / "a.json").write_text(json.dumps({"header": {"gpu": "G", "date_utc": "D"}, "records": [
        {"bench": "physics", "num_envs": 4096, "terrain": "flat", "policy_steps_per_s": 1609544.9}]}))
    (tmp_path / "b.json").write_text(json.dumps({"benchmark": "depth", "device_name": "G", "versions": {"warp": "1.19"},
                                                 "results": [{"envs": 4096, "variant": "v", "frames_per_s": 1113129.1}]}))
    (tmp_path / "c.jsonl").write_text(json.dumps({"bench": "physics", "num_envs": 8, "policy_steps_per_s": 719e3}) + "\n")
    (tmp_path / "d.json").write_text(json.dumps([1, 2]))
    assert summarize.main([str(tmp_path / n) for n in ("a.json", "b.json", "c.jsonl", "d.json")]) == 0
    out = capsys.readouterr().out
    assert "1,609,545" in out and "1,113,129" in out and "719,000" in out
    assert "warp 1.19" in out and "d.json: no records" in out
