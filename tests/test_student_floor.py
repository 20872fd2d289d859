"""benchmarks/student_floor.py: a student export driving the student task, measured against the teacher's labels
and the blind-latent floor."""

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import student_floor  # noqa: E402

from xp_engine import train  # noqa: E402


def test_floor_of_a_fresh_student(smoke_teacher_ckpt, tmp_path):
    """A one-iteration student (the teacher's actor, an untrained depth encoder) drives the smoke task: every
    figure is finite; the teacher's labels recomputed with its own inputs sit at 0 against themselves, so the
    floors are positive; a zero scan latent is off the labels; with the estimator's velocity the teacher stays
    nearer its labels than the untrained student."""
    assert train.main(["--student", "--teacher", smoke_teacher_ckpt, "--task", "smoke_student", "--num-envs", "2",
                       "--device", "cpu", "--max-iterations", "1", "--num-steps-per-env", "5",
                       "--log-dir", str(tmp_path), "--run-name", "s"]) == 0
    out = tmp_path / "floor.json"
    export = str(tmp_path / "s" / "exported" / "policy.pt")
    assert student_floor.main(["--student", export, "--teacher", smoke_teacher_ckpt, "--task", "smoke_student",
                               "--num-envs", "2", "--steps", "12", "--skip", "2", "--heading", "oracle",
                               "--out", str(out)]) == 0
    got = json.loads(out.read_text())
    m = got["mean"]
    assert got["check"]["finite"] and set(m) == set(student_floor.KEYS)
    assert m["zero_latent"] > 0.0 and m["blind_mean_latent"] > 0.0 and m["student"] > 0.0
    assert m["scan_latent_norm"] > 0.0 and m["depth_latent_norm"] > 0.0
    assert m["estimated_velocity"] < m["student"]
