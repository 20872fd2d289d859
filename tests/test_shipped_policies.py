"""The policies shipped in the package (``xp_engine/pretrained/``) load with today's code and act: weights only, the
meta today's code expects, a distillation iteration from the shipped teacher, and forward progress on an evaluation
course on the CPU where a policy that stands still makes none."""

import json

import pytest
import torch

from xp_engine import evaluate, pretrained, train
from xp_engine.learning.ppo import PPOCfg
from xp_engine.learning.runner import check_checkpoint, checkpoint_meta
from xp_engine.pretrained import ROOT
from xp_engine.task.env_cfg import ENV_PRESETS

TEACHER = ROOT / "teacher" / "model.pt"
pytestmark = pytest.mark.skipif(not TEACHER.is_file(), reason="this installation ships no teacher")


def _course_metrics(tmp_path, name: str, make_policy=None) -> dict:
    out = tmp_path / name
    argv = ["--checkpoint", "pretrained:teacher@deploy", "--num-envs", "4", "--seconds", "4", "--terrains", "hurdle",
            "--difficulties", "0.25", "--device", "cpu", "--out", str(out), "--quiet"]
    assert evaluate.main(argv, make_policy=make_policy) == 0
    (pol,) = json.loads((out / "eval.json").read_text())["policies"].values()
    return pol["terrains"]["hurdle"]


def test_shipped_teacher_is_weights_only_with_todays_meta():
    ckpt = torch.load(TEACHER, weights_only=True)
    assert set(ckpt) == {"meta", "actor_state_dict", "iter"}
    env_cfg = ENV_PRESETS["parkour_teacher"](num_envs=2, device="cpu")
    expected = checkpoint_meta(train.expected_obs_layout(env_cfg), PPOCfg(), "parkour_teacher")
    check_checkpoint(ckpt, expected, str(TEACHER))  # raises with the usual message once the code moves on
    assert ckpt["meta"] == expected
    rec = json.loads((TEACHER.parent / "record.json").read_text())
    assert rec["gpu"].startswith("NVIDIA") and rec["command"].startswith("python -m xp_engine.train")
    assert rec["evaluation"]["policies"], "the record carries the teacher's evaluation"
    assert pretrained.resolve("pretrained") == str(TEACHER)


def test_shipped_teacher_distills(tmp_path):
    assert train.main(["--student", "--teacher", "pretrained", "--task", "parkour_student", "--num-envs", "2",
                       "--device", "cpu", "--max-iterations", "1", "--num-steps-per-env", "10",
                       "--log-dir", str(tmp_path), "--run-name", "s", "--no-export"]) == 0
    assert (tmp_path / "s" / "model_0.pt").is_file()


def test_shipped_teacher_makes_progress_where_standing_makes_none(tmp_path):
    moved = _course_metrics(tmp_path, "teacher")
    still = _course_metrics(tmp_path, "still", make_policy=lambda path, env, run:
                            (lambda obs: torch.zeros(env.num_envs, env.num_actions)))
    assert still["mxd"]["mean"] == 0.0 and still["mxd_goals"]["mean"] == 0.0
    assert moved["mxd"]["mean"] > 0.1, moved["mxd"]  # 4 s of a 30 s course
    assert moved["mxd_goals"]["mean"] >= 1.0 / 7.0, moved["mxd_goals"]  # past the first waypoint on average
    assert moved["fell"]["mean"] == 0.0


def test_shipped_teacher_plays_an_evaluation_course(capsys):
    """play --course puts the robots on one lane of an evaluation course; a bad course or difficulty is refused."""
    from xp_engine import play

    assert play.main(["--checkpoint", "pretrained:teacher", "--course", "hurdle", "--difficulty", "0.25",
                      "--num-envs", "2", "--seconds", "2", "--device", "cpu"]) == 0
    out = capsys.readouterr().out
    assert "falls: 0" in out and "mean_terrain_level: 0.000" in out
    assert play.main(["--checkpoint", "pretrained:teacher", "--course", "moon", "--device", "cpu"]) == 2
    assert "--course must be one of stones, hurdle, step, gap, demo, got 'moon'" in capsys.readouterr().err
    assert play.main(["--checkpoint", "pretrained:teacher", "--course", "gap", "--difficulty", "2",
                      "--device", "cpu"]) == 2
    assert "--difficulty must be in [0, 1], got 2.0" in capsys.readouterr().err


def test_shipped_teacher_runs_in_plain_mujoco(tmp_path, monkeypatch):
    """sim2sim --policy pretrained:teacher: its export is rebuilt into the cache once, and it walks on flat ground."""
    from xp_engine import sim2sim

    monkeypatch.setenv("XP_ENGINE_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "s2s"
    assert sim2sim.main(["--policy", "pretrained:teacher", "--terrain", "flat", "--seconds", "3", "--out",
                         str(out)]) == 0
    built = list((tmp_path / "cache" / "pretrained").glob("teacher-*/exported/policy.pt"))
    assert len(built) == 1
    (pol,) = json.loads((out / "sim2sim.json").read_text())["policies"].values()
    flat = next(iter(pol["terrains"].values()))
    assert flat["fell"]["mean"] == 0.0 and flat["mxd"]["mean"] > 0.05, flat["mxd"]


STUDENT = ROOT / "student" / "weights.pt"
needs_student = pytest.mark.skipif(not STUDENT.is_file(), reason="this installation ships no student")


@needs_student
def test_shipped_student_is_weights_only_and_fits_todays_student():
    from xp_engine.pretrained.student_files import FORMAT, student_from_weights

    data = torch.load(STUDENT, weights_only=True)
    assert data["format"] == FORMAT and all(v.dtype == torch.float16 for v in data["state_dict"].values()
                                            if v.is_floating_point())
    student_from_weights(STUDENT)  # raises naming the keys once today's student no longer fits them
    rec = json.loads((STUDENT.parent / "record.json").read_text())
    assert rec["gpu"].startswith("NVIDIA")
    assert rec["command"].startswith("python -m xp_engine.train --student --teacher pretrained")
    assert rec["evaluation"]["policies"], "the record carries the student's evaluation"
    assert json.loads((STUDENT.parent / "policy_io.json").read_text())["kind"] == "depth_student"


@needs_student
def test_shipped_student_acts_finitely_and_makes_progress_from_depth(tmp_path, monkeypatch, capsys):
    """pretrained:student rebuilds its export, which gives finite actions on a camera frame; on an evaluation
    course it moves forward (a policy that stands still makes no progress: the teacher test above) and plays."""
    from xp_engine import play

    monkeypatch.setenv("XP_ENGINE_CACHE", str(tmp_path / "cache"))
    path = pretrained.resolve("pretrained:student")
    net = torch.jit.load(path)
    gen = torch.Generator().manual_seed(0)
    depth = torch.rand(3, 1, 58, 87, generator=gen) - 0.5
    policy = 0.1 * torch.randn(3, 583, generator=gen)
    actions, hidden, heading = net(depth, policy, torch.zeros(3, 546), torch.ones(3, 1))
    assert actions.shape == (3, 12) and heading.shape == (3, 2)
    assert all(torch.isfinite(t).all() for t in (actions, hidden, heading))
    assert hidden.abs().sum() > 0  # the GRU stepped on the fresh frame

    out = tmp_path / "student"
    argv = ["--checkpoint", "pretrained:student", "--num-envs", "4", "--seconds", "4", "--terrains", "hurdle",
            "--difficulties", "0.25", "--device", "cpu", "--out", str(out), "--quiet"]
    assert evaluate.main(argv) == 0
    (pol,) = json.loads((out / "eval.json").read_text())["policies"].values()
    hurdle = pol["terrains"]["hurdle"]
    assert hurdle["mxd"]["mean"] > 0.05, hurdle["mxd"]
    assert play.main(["--checkpoint", "pretrained:student", "--course", "hurdle", "--difficulty", "0.25",
                      "--num-envs", "2", "--seconds", "1", "--device", "cpu"]) == 0
    out = capsys.readouterr().out
    assert "falls: 0" in out and "goals_reached_frac: - (no episode ended)" in out
