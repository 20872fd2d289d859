"""The shipped policies (issue 33): names resolve, ``pack`` keeps only what acting needs, a packed teacher loads
where a run's checkpoint does (distillation, evaluation, play) and a stale one is refused (CPU)."""

import json
import os

import pytest
import torch

from xp_engine import pretrained, train
from xp_engine.pretrained import pack


@pytest.fixture()
def shipped(smoke_teacher_ckpt, tmp_path, monkeypatch):
    """The smoke teacher packed into a temporary pretrained/ folder that the resolver then reads."""
    root = tmp_path / "pretrained"
    assert pack.main(["--teacher", smoke_teacher_ckpt, "--out", str(root), "--record", "gpu=none", "command=test"]) == 0
    monkeypatch.setattr(pretrained, "ROOT", root)
    return root


def test_names_resolve_and_other_paths_pass_through(shipped):
    teacher = str(shipped / "teacher" / "model.pt")
    assert pretrained.resolve("pretrained") == teacher
    assert pretrained.resolve("pretrained:teacher") == teacher
    assert pretrained.resolve("pretrained:teacher@privileged") == teacher + "@privileged"
    assert pretrained.resolve("logs/run/model_5.pt") == "logs/run/model_5.pt"
    with pytest.raises(ValueError, match="no shipped policy 'critic'; shipped: pretrained:teacher, pretrained:student"):
        pretrained.resolve("pretrained:critic")
    with pytest.raises(ValueError, match="no shipped student .*pretrained.pack"):  # packed without a student
        pretrained.resolve("pretrained:student")


def test_packed_teacher_is_weights_only_and_keeps_the_actor(shipped, smoke_teacher_ckpt):
    full = torch.load(smoke_teacher_ckpt, weights_only=True)
    small = torch.load(shipped / "teacher" / "model.pt", weights_only=True)
    assert set(small) == {"meta", "actor_state_dict", "iter"}
    assert small["meta"] == full["meta"]
    assert small["actor_state_dict"].keys() == full["actor_state_dict"].keys()
    for k, v in full["actor_state_dict"].items():
        assert torch.equal(small["actor_state_dict"][k], v), k
    assert any("estimator" in k for k in small["actor_state_dict"])
    assert any("obs_normalizer" in k for k in small["actor_state_dict"])
    rec = json.loads((shipped / "teacher" / "record.json").read_text())
    assert rec["gpu"] == "none" and rec["command"] == "test" and rec["iteration"] == 0
    assert rec["source_sha256"] == pack.sha256(smoke_teacher_ckpt)
    assert json.loads((shipped / "teacher" / "config.json").read_text())["task"] == "smoke"
    assert os.path.getsize(shipped / "teacher" / "model.pt") < os.path.getsize(smoke_teacher_ckpt) / 2


def test_packed_teacher_distills_and_plays(shipped, tmp_path):
    assert train.main(["--student", "--teacher", "pretrained", "--task", "smoke_student", "--num-envs", "2",
                       "--device", "cpu", "--max-iterations", "1", "--num-steps-per-env", "10",
                       "--log-dir", str(tmp_path), "--run-name", "s", "--no-export"]) == 0
    assert os.path.isfile(tmp_path / "s" / "model_0.pt")
    from xp_engine import play

    assert play.main(["--checkpoint", "pretrained:teacher", "--num-envs", "2", "--seconds", "0.2",
                      "--device", "cpu"]) == 0


def test_stale_teacher_is_refused_with_the_usual_message(shipped, tmp_path, capsys):
    path = shipped / "teacher" / "model.pt"
    small = torch.load(path, weights_only=True)
    small["meta"]["actor_hidden_dims"] = [7, 7]
    torch.save(small, path)
    code = train.main(["--student", "--teacher", "pretrained", "--task", "smoke_student", "--num-envs", "2",
                       "--device", "cpu", "--max-iterations", "1", "--log-dir", str(tmp_path), "--no-export"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "does not match this run: actor_hidden_dims: checkpoint [7, 7]" in err[0], err


def test_pack_refuses_what_is_not_a_student_export(smoke_teacher_ckpt, tmp_path, capsys):
    assert pack.main(["--student", os.path.dirname(smoke_teacher_ckpt), "--out", str(tmp_path)]) == 2
    assert "the export lacks" in capsys.readouterr().err
    assert pack.main(["--record", "x=1", "--out", str(tmp_path)]) == 2
    assert pack.main(["--teacher", smoke_teacher_ckpt, "--record", "novalue", "--out", str(tmp_path)]) == 2


def test_packed_student_is_compact_and_rebuilds_its_export(smoke_teacher_ckpt, tmp_path, monkeypatch):
    """A student's export packs as float16 weights (about half the TorchScript file, no export kept); the name
    pretrained:student rebuilds the export into the cache once, and it evaluates and plays."""
    from xp_engine import evaluate, play
    from xp_engine.learning.policy_io import is_torchscript

    assert train.main(["--student", "--teacher", smoke_teacher_ckpt, "--task", "smoke_student", "--num-envs", "2",
                       "--device", "cpu", "--max-iterations", "1", "--num-steps-per-env", "5",
                       "--log-dir", str(tmp_path), "--run-name", "s"]) == 0
    exported = tmp_path / "s" / "exported"
    root = tmp_path / "pretrained"
    assert pack.main(["--student", str(exported), "--out", str(root), "--record", "command=test"]) == 0
    files = {p.name for p in (root / "student").iterdir()}
    assert files == {"weights.pt", "policy_io.json", "config.json", "record.json"}, files
    assert os.path.getsize(root / "student" / "weights.pt") < 0.6 * os.path.getsize(exported / "policy.pt")
    rec = json.loads((root / "student" / "record.json").read_text())
    assert 0.0 <= rec["max_abs_action_diff_float16"] < 1e-2, rec["max_abs_action_diff_float16"]
    monkeypatch.setattr(pretrained, "ROOT", root)
    monkeypatch.setenv("XP_ENGINE_CACHE", str(tmp_path / "cache"))
    path = pretrained.resolve("pretrained:student")
    assert path.startswith(str(tmp_path / "cache")) and is_torchscript(path)
    stamp = os.path.getmtime(path)
    assert pretrained.resolve("pretrained:student") == path and os.path.getmtime(path) == stamp  # built once
    assert evaluate.main(["--checkpoint", "pretrained:student", "--num-envs", "2", "--seconds", "0.4", "--terrains",
                          "hurdle", "--device", "cpu", "--out", str(tmp_path / "ev"), "--quiet"]) == 0
    assert play.main(["--checkpoint", "pretrained:student", "--num-envs", "2", "--seconds", "0.2",
                      "--device", "cpu"]) == 0
    torch.save({"format": "something else"}, root / "student" / "weights.pt")
    with pytest.raises(ValueError, match="is not a compact student"):
        pretrained.resolve("pretrained:student")


def test_a_teacher_of_another_task_is_refused_naming_the_task_given(smoke_teacher_ckpt, tmp_path, capsys):
    """--student --task parkour_teacher maps to the student task parkour_student; the refusal names both."""
    code = train.main(["--student", "--teacher", smoke_teacher_ckpt, "--task", "parkour_teacher", "--num-envs", "2",
                       "--device", "cpu", "--log-dir", str(tmp_path / "logs")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert ("is a teacher of task 'smoke'; --task 'parkour_teacher' (student task 'parkour_student') distills a "
            "teacher of task 'parkour_teacher'") in err[0], err
    assert not (tmp_path / "logs").exists()
