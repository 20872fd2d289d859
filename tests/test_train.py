"""Training CLI end to end on the CPU (one tiny PPO iteration), resume, export, and playing the result."""

import contextlib
import importlib.util
import io
import json
import os
import shutil

import pytest
import torch

from xp_engine import play as play_cli
from xp_engine import train as train_cli
from xp_engine.learning.policy_io import load_policy, ppo_cfg_from_dict, read_run_config
from xp_engine.learning.ppo import PPOCfg, atomic_torch_save
from xp_engine.task.env import ParkourEnv
from xp_engine.task.env_cfg import ENV_PRESETS

ARGS = ["--task", "smoke", "--num-envs", "4", "--device", "cpu", "--seed", "3"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    log_dir = tmp_path_factory.mktemp("logs")
    console = io.StringIO()
    with contextlib.redirect_stdout(console):
        rc = train_cli.main([*ARGS, "--max-iterations", "1", "--log-dir", str(log_dir), "--run-name", "r"])
    assert rc == 0
    (log_dir / "console.txt").write_text(console.getvalue())  # what the user saw (test_console_output_is_short)
    return log_dir / "r"


def _one_line_error(capsys, rc, needle):
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("error:") and needle in err[0], err
    return err[0]


@pytest.fixture
def no_env_build(monkeypatch):
    """Any env build fails the test: the refusal must come before it."""
    def boom(*args, **kwargs):
        raise AssertionError("the env was built before the bad input was refused")

    monkeypatch.setattr("xp_engine.task.env.ParkourEnv.__init__", boom)


def test_train_writes_checkpoint_config_tensorboard_and_exports(run_dir):
    assert (run_dir / "model_0.pt").is_file()
    assert any(f.startswith("events.out.tfevents") for f in os.listdir(run_dir))
    config = json.loads((run_dir / "config.json").read_text())
    assert config["task"] == "smoke" and config["env"]["sim"]["num_envs"] == 4
    exported = run_dir / "exported"
    assert (exported / "policy.pt").is_file()
    spec = json.loads((exported / "policy_io.json").read_text())
    assert spec["input_groups"] == ["policy", "scandots"]  # nothing privileged: what a robot has
    assert spec["input_sizes"] == [583, 132] and spec["num_actions"] == 12
    assert [i["name"] for i in spec["inputs"]] == ["policy", "scandots"]
    assert not [f for f in os.listdir(run_dir) if f.startswith(".export-") or f.startswith(".tmp_")]
    assert not [f for f in os.listdir(exported) if f.startswith(".export-")]
    assert (run_dir / "curve.png").is_file() and json.loads((run_dir / "curve.json").read_text())[0]["iteration"] == 0
    if importlib.util.find_spec("onnx") is not None:
        import onnx

        onnx.checker.check_model(onnx.load(str(exported / "policy.onnx")))  # weights inline: loads on its own


def test_exported_policy_matches_the_checkpoint(run_dir):
    env = ParkourEnv(ENV_PRESETS["smoke"](num_envs=4, device="cpu"))
    run = read_run_config(run_dir / "model_0.pt")
    from_ckpt = load_policy(run_dir / "model_0.pt", env, ppo_cfg_from_dict(run["ppo"]))
    spec = read_run_config(run_dir / "exported" / "policy.pt")
    from_jit = load_policy(run_dir / "exported" / "policy.pt", env, input_groups=spec["input_groups"])
    obs = env.get_observations()
    obs["privileged"].normal_()  # the deployable policy reads nothing privileged
    a, b = from_ckpt(obs), from_jit(obs)
    assert a.shape == (4, 12) and torch.isfinite(a).all()
    torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-5)


def test_resume_continues_the_iteration_count(run_dir, tmp_path):
    """Resume continues after the checkpoint's iteration; the physics can change under it (--contact-path)."""
    rc = train_cli.main([*ARGS, "--max-iterations", "1", "--log-dir", str(tmp_path), "--run-name", "again",
                         "--resume", str(run_dir / "model_0.pt"), "--no-export", "--contact-path", "probes"])
    assert rc == 0
    assert read_run_config(tmp_path / "again" / "model_1.pt")["env"]["sim"]["contact_path"] == "probes"
    ckpt = torch.load(tmp_path / "again" / "model_1.pt", weights_only=True)
    assert ckpt["iter"] == 1 and [c["iteration"] for c in ckpt["curve"]] == [0, 1]


def test_console_output_is_short_and_the_rest_is_in_train_log(run_dir):
    """The console gets xp_engine's lines and one line per iteration; rsl-rl's networks, its table of each
    iteration (with ANSI escapes) and its code-state messages go to train.log; no empty git/ folder."""
    console = (run_dir.parent / "console.txt").read_text()
    lines = console.strip().splitlines()
    assert len(lines) <= 8, console
    assert all(ln.startswith("[xp_engine.train]") for ln in lines), console
    assert "\x1b[" not in console and "Actor Model" not in console and "Learning iteration" not in console
    assert any("iteration 0 (1/1): reward" in ln and "terrain level" in ln for ln in lines), console
    log = (run_dir / "train.log").read_text()
    assert "Actor Model" in log and "Learning iteration 0/1" in log and "Mean reward" in log
    assert "\x1b[" not in log
    assert not (run_dir / "git").exists() or os.listdir(run_dir / "git")


def test_the_no_cuda_driver_notice_of_warp_is_kept_off_the_console(monkeypatch, capfd):
    from xp_engine import devices

    def noisy_init():
        os.write(2, b"Warp CUDA warning: Could not find or load the NVIDIA CUDA driver. GPU execution will not be "
                    b"available.\nsomething else\n")

    monkeypatch.setattr(devices.wp, "init", noisy_init)
    monkeypatch.setattr(devices, "WARP_INIT_NOTES", [])
    devices.init_warp()
    err = capfd.readouterr().err
    assert "NVIDIA CUDA driver" not in err and "something else" in err
    assert len(devices.WARP_INIT_NOTES) == 1 and "NVIDIA CUDA driver" in devices.WARP_INIT_NOTES[0]


def test_resume_of_an_earlier_checkpoint_keeps_the_later_ones(run_dir, tmp_path, capsys):
    """Resuming model_0.pt of a folder that holds model_5.pt goes on in <run>_resume0: the later checkpoint and
    curve.json stay byte for byte; a second such resume is refused (its folder exists), with nothing lost."""
    src = tmp_path / "piece"
    shutil.copytree(run_dir, src)
    shutil.copy(src / "model_0.pt", src / "model_5.pt")  # a later checkpoint of the same run
    before = {name: (src / name).read_bytes() for name in ("model_0.pt", "model_5.pt", "curve.json", "config.json")}
    args = [*ARGS, "--max-iterations", "1", "--log-dir", str(tmp_path / "unused"), "--resume", str(src / "model_0.pt"),
            "--no-export"]
    assert train_cli.main(args) == 0
    out = capsys.readouterr().out
    branch = tmp_path / "piece_resume0"
    assert f"continuing in {branch}" in out and "model_5.pt is" in out
    assert {name: (src / name).read_bytes() for name in before} == before
    assert not (src / "model_1.pt").exists()
    assert (branch / "model_1.pt").is_file() and json.loads((branch / "curve.json").read_text())[-1]["iteration"] == 1
    assert not (tmp_path / "unused").exists()
    _one_line_error(capsys, train_cli.main(args), "exists already")
    assert {name: (src / name).read_bytes() for name in before} == before


def test_resume_without_run_name_goes_on_in_the_same_folder(run_dir, tmp_path):
    src = tmp_path / "piece"
    shutil.copytree(run_dir, src)
    rc = train_cli.main([*ARGS, "--max-iterations", "1", "--log-dir", str(tmp_path), "--resume",
                         str(src / "model_0.pt"), "--no-export", "--max-minutes", "5"])
    assert rc == 0 and (src / "model_1.pt").is_file()


@pytest.mark.parametrize("bad,msg", [
    (["--num-envs", "0"], "--num-envs"), (["--max-iterations", "0"], "--max-iterations"),
    (["--resume", "/no/such.pt"], "does not exist"), (["--device", "tpu"], "--device"),
    (["--save-interval", "0"], "--save-interval"), (["--save-interval", "-3"], "--save-interval"),
    (["--max-minutes", "0"], "--max-minutes"), (["--num-steps-per-env", "0"], "--num-steps-per-env")])
def test_train_bad_arguments_exit_2(bad, msg, tmp_path, capsys):
    assert train_cli.main([*ARGS, "--log-dir", str(tmp_path / "logs"), *bad]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and msg in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "logs").exists()  # a refused run makes no folder, not even an empty --log-dir


@pytest.mark.parametrize("content", [b"hello", b"\x80", b"\x80\x02K", bytes(range(7, 71)), b"PK\x03\x04junk"])
def test_garbage_resume_files_are_one_line_errors(content, tmp_path, capsys, no_env_build):
    """Short text or random bytes (which the unpickler answers with IndexError, KeyError, struct.error) are one
    line naming the flag and the file, exit code 2, no folder."""
    path = tmp_path / "garbage.pt"
    path.write_bytes(content)
    line = _one_line_error(capsys, train_cli.main([*ARGS, "--log-dir", str(tmp_path / "logs"), "--resume",
                                                   str(path)]), "cannot be read")
    assert line.startswith("error: --resume") and str(path) in line and "KeyError" not in line
    assert not (tmp_path / "logs").exists()


def test_a_student_checkpoint_as_teacher_resume_is_named(tmp_path, capsys, no_env_build):
    student = tmp_path / "student.pt"
    torch.save({"meta": {"kind": "depth_student"}, "student_state_dict": {}, "iter": 3}, student)
    line = _one_line_error(capsys, train_cli.main([*ARGS, "--log-dir", str(tmp_path / "logs"), "--resume",
                                                   str(student)]), "depth-student checkpoint")
    assert "--student --resume" in line and "'ppo'" not in line


def _edited(run_dir, tmp_path, name, edit):
    ckpt = torch.load(run_dir / "model_0.pt", weights_only=True)
    edit(ckpt)
    torch.save(ckpt, tmp_path / name)
    return tmp_path / name


def test_checkpoint_with_matching_meta_but_wrong_tensors_fails_before_the_env_build(run_dir, tmp_path, capsys,
                                                                                      no_env_build):
    def wider_layer(ck):
        ck["actor_state_dict"]["mlp.0.weight"] = torch.zeros(512, 115)

    def missing_key(ck):
        del ck["critic_state_dict"]["mlp.0.bias"]

    def optimizer_state(ck):
        state = ck["optimizer_state_dict"]["state"]
        key = next(k for k, v in state.items() if v["exp_avg"].ndim == 2)
        state[key]["exp_avg"] = torch.zeros(3, 3)

    def levels(ck):
        ck["env_state"]["terrain_levels"] = torch.full((4,), 99)

    logs = tmp_path / "logs"
    for name, edit, needle in (("wide.pt", wider_layer, "size mismatch for mlp.0.weight"),
                               ("missing.pt", missing_key, "mlp.0.bias"),
                               ("optim.pt", optimizer_state, "optimizer state 'exp_avg'"),
                               ("levels.pt", levels, "terrain_levels")):
        path = _edited(run_dir, tmp_path, name, edit)
        line = _one_line_error(capsys, train_cli.main([*ARGS, "--log-dir", str(logs), "--run-name", "x", "--resume",
                                                       str(path)]), needle)
        assert line.startswith(f"error: --resume: {path}")
    assert not logs.exists()  # no folder with only config.json


def test_a_start_that_fails_after_the_folder_was_made_removes_it(tmp_path):
    started = tmp_path / "started"
    started.mkdir()
    (started / "config.json").write_text("{}")
    (started / "train.log").write_text("")
    (started / "events.out.tfevents.1.host").write_bytes(b"")
    train_cli.remove_unstarted_run(str(started))
    assert not started.exists()
    kept = tmp_path / "kept"
    kept.mkdir()
    (kept / "config.json").write_text("{}")
    (kept / "model_3.pt").write_bytes(b"x")
    train_cli.remove_unstarted_run(str(kept))
    assert sorted(os.listdir(kept)) == ["config.json", "model_3.pt"]


def test_bad_resume_files_are_refused_before_the_env_is_built(run_dir, tmp_path, capsys):
    trunc = tmp_path / "trunc.pt"
    trunc.write_bytes((run_dir / "model_0.pt").read_bytes()[:300])
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    other = tmp_path / "other.pt"
    ckpt = torch.load(run_dir / "model_0.pt", weights_only=True)
    ckpt["meta"]["obs_layout"]["policy"] = 53 * 21
    torch.save(ckpt, other)
    logs = tmp_path / "logs"
    for path, msg in ((trunc, "cannot be read"), (foreign, "not an xp_engine teacher checkpoint"),
                      (other, "obs_layout")):
        assert train_cli.main([*ARGS, "--log-dir", str(logs), "--resume", str(path), "--run-name", "x"]) == 2
        err = capsys.readouterr().err
        assert "--resume" in err and msg in err, err
    assert not (logs / "x").exists()


def test_existing_run_name_and_unwritable_log_dir_are_refused(run_dir, tmp_path, capsys):
    before = sorted(os.listdir(run_dir))
    assert train_cli.main([*ARGS, "--log-dir", str(run_dir.parent), "--run-name", run_dir.name]) == 2
    assert "exists already" in capsys.readouterr().err
    assert sorted(os.listdir(run_dir)) == before
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    _one_line_error(capsys, train_cli.main([*ARGS, "--log-dir", str(blocker / "logs")]), "--log-dir")
    _one_line_error(capsys, train_cli.main([*ARGS, "--log-dir", str(blocker)]), "is a file, not a folder")
    assert train_cli.main([*ARGS, "--log-dir", str(tmp_path / "new"), "--run-name", "a/b"]) == 2
    assert "--run-name" in capsys.readouterr().err and not (tmp_path / "new").exists()


def test_num_steps_per_env_sets_the_rollout_length(tmp_path):
    rc, runner = train_cli.run_training(train_cli.parse_args(
        [*ARGS, "--max-iterations", "1", "--log-dir", str(tmp_path), "--run-name", "short", "--num-steps-per-env", "3",
         "--no-export"]))
    assert rc == 0 and runner.alg.storage.num_transitions_per_env == 3  # the rollout PPO stored
    cfg = json.loads((tmp_path / "short" / "config.json").read_text())
    assert cfg["ppo"]["num_steps_per_env"] == 3


def test_a_crashed_runs_temp_files_are_removed_at_the_next_start(tmp_path):
    logs = tmp_path / "logs"
    (logs / "crashed" / ".export-abc").mkdir(parents=True)
    (logs / "crashed" / ".tmp_xyz.pt").write_bytes(b"partial")
    assert train_cli.main([*ARGS, "--log-dir", str(logs), "--run-name", "next", "--max-iterations", "1",
                           "--no-export"]) == 0
    assert os.listdir(logs / "crashed") == []


def test_play_checkpoint_prints_stats_and_writes_usd(run_dir, tmp_path, capsys):
    args = ["--checkpoint", str(run_dir / "model_0.pt"), "--num-envs", "2", "--seconds", "0.2", "--device", "cpu"]
    usd = importlib.util.find_spec("pxr") is not None
    if usd:
        args += ["--usd", str(tmp_path / "play.usda")]
    assert play_cli.main(args) == 0
    out = capsys.readouterr().out
    assert "task=smoke" in out and "mean_reward_per_step" in out and "steps: 10" in out
    if usd:
        text = (tmp_path / "play.usda").read_text()
        assert "/World/Robots" in text or "def Xform \"Robots\"" in text or "Robots" in text
        assert "endTimeCode = 10" in text


def test_play_rejects_bad_input(run_dir, tmp_path, capsys, monkeypatch):
    line = _one_line_error(capsys, play_cli.main(["--checkpoint", str(tmp_path / "none.pt"), "--device", "cpu"]),
                           "does not exist")
    assert "config.json" not in line
    # a checkpoint without its run folder's config.json, --task given: not told to pass --task
    lone = tmp_path / "lone" / "model_0.pt"
    lone.parent.mkdir()
    shutil.copy(run_dir / "model_0.pt", lone)
    line = _one_line_error(capsys, play_cli.main(["--checkpoint", str(lone), "--task", "smoke", "--device", "cpu"]),
                           "no config.json next to checkpoint")
    assert "pass --task" not in line
    # a garbage file in a run folder, a depth student's checkpoint: said so, before the env is built
    monkeypatch.setattr("xp_engine.task.env.ParkourEnv.__init__", lambda *a, **k: pytest.fail("env built"))
    shutil.copy(run_dir / "config.json", lone.parent / "config.json")
    lone.write_text("hello")
    line = _one_line_error(capsys, play_cli.main(["--checkpoint", str(lone), "--device", "cpu"]), "cannot be read")
    assert "KeyError" not in line
    torch.save({"meta": {"kind": "depth_student"}, "student_state_dict": {}}, lone)
    line = _one_line_error(capsys, play_cli.main(["--checkpoint", str(lone), "--device", "cpu"]),
                           "depth-student checkpoint")
    assert "exported" in line and "'ppo'" not in line
    monkeypatch.undo()
    assert play_cli.main(["--checkpoint", str(run_dir / "model_0.pt"), "--seconds", "0", "--device", "cpu"]) == 2
    assert "--seconds" in capsys.readouterr().err
    assert play_cli.main(["--checkpoint", str(run_dir / "model_0.pt"), "--num-envs", "0", "--device", "cpu"]) == 2
    assert "--num-envs" in capsys.readouterr().err


def test_play_counts_episodes_and_falls():
    env = ParkourEnv(ENV_PRESETS["smoke"](num_envs=2, device="cpu"))
    env.sim.root_quat_w[0] = torch.tensor([1.0, 0.0, 0.0, 0.0])  # env 0 upside down: it falls on the first step

    def stand(obs):
        return torch.zeros(2, 12)

    stats, poses = play_cli.play(env, stand, 3, record_poses=True)
    assert stats.episodes >= 1 and stats.falls >= 1 and stats.time_outs == stats.episodes - stats.falls
    assert poses.shape == (4, 2, env.sim.bodies_per_env, 7)


def test_ppo_cfg_round_trip_and_errors():
    import dataclasses

    cfg = PPOCfg(actor_hidden_dims=(64, 32))
    assert ppo_cfg_from_dict(json.loads(json.dumps(dataclasses.asdict(cfg)))) == cfg
    with pytest.raises(ValueError, match="unknown fields"):
        ppo_cfg_from_dict({"num_layers": 3})
    with pytest.raises(ValueError, match="num_steps_per_env"):
        PPOCfg(num_steps_per_env=0)
    with pytest.raises(ValueError, match="schedule"):
        PPOCfg(schedule="cosine")


def test_atomic_save_keeps_the_old_file_on_failure(tmp_path):
    path = tmp_path / "model.pt"
    atomic_torch_save({"a": 1}, str(path))

    class Unpicklable:
        def __reduce__(self):
            raise RuntimeError("cannot pickle")

    with pytest.raises(RuntimeError):
        atomic_torch_save({"b": Unpicklable()}, str(path))
    assert torch.load(path, weights_only=True) == {"a": 1}
    assert os.listdir(tmp_path) == ["model.pt"]


def test_curriculum_mode_is_recorded_and_a_resume_keeps_it(run_dir, tmp_path):
    """--curriculum uniform reaches the env config (config.json); a resume without the flag keeps its run's mode."""
    assert json.loads((run_dir / "config.json").read_text())["env"]["task"]["curriculum"] == "adaptive"
    rc = train_cli.main([*ARGS, "--max-iterations", "1", "--log-dir", str(tmp_path), "--run-name", "u",
                         "--curriculum", "uniform", "--no-export"])
    assert rc == 0 and read_run_config(tmp_path / "u" / "model_0.pt")["env"]["task"]["curriculum"] == "uniform"
    rc = train_cli.main([*ARGS, "--max-iterations", "1", "--log-dir", str(tmp_path), "--run-name", "u2",
                         "--resume", str(tmp_path / "u" / "model_0.pt"), "--no-export"])
    assert rc == 0 and read_run_config(tmp_path / "u2" / "model_1.pt")["env"]["task"]["curriculum"] == "uniform"
