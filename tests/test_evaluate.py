"""Evaluation (xp_engine.evaluate): the metric functions on synthetic trajectories, the courses, the report
(table and JSON agree), bad input, and one small end-to-end CLI run on the CPU."""

import json
import math

import numpy as np
import pytest
import torch

from xp_engine.evaluation.courses import EVAL_TERRAINS, build_course
from xp_engine.evaluation.metrics import TrialRecorder, feet_on_edge_count, goals_fraction, mean_std, x_progress
from xp_engine.evaluation.report import (
    DETAIL_METRICS,
    MAIN_METRICS,
    METRICS,
    build_report,
    format_stat,
    markdown_table,
    policy_entry,
    write_report,
)
from xp_engine.terrain.config import small_terrain_cfg

DT = 0.02


@pytest.fixture(scope="module")
def course():
    return build_course("hurdle", small_terrain_cfg(), difficulties=[0.5], lanes_per_difficulty=1, seed=3)


def walk(recorder, x0, y, speed, steps, fall_at=None):
    """Feed a straight walk along +x at ``speed`` [m/s] (one row per robot) into ``recorder``."""
    n = x0.shape[0]
    zero = torch.zeros(n)
    for k in range(1, steps + 1):
        x = x0 + speed * k * DT
        done = torch.zeros(n, dtype=torch.bool)
        if fall_at is not None:
            done = torch.tensor([k == f for f in fall_at])
            x = torch.where(done, x0, x)  # the env has already reset the fallen robot to its spawn
        recorder.record(torch.stack([x, y], dim=1), zero, done, done, zero)


def test_courses_one_type_fixed_difficulties():
    cfg = small_terrain_cfg()
    for name in EVAL_TERRAINS:
        c = build_course(name, cfg, difficulties=[0.2, 0.8], lanes_per_difficulty=2, seed=1)
        tm = c.terrain
        assert tm.num_rows == 1 and tm.num_cols == 4 and len(set(tm.type_ids.ravel().tolist())) == 1
        assert np.allclose(tm.difficulty[0], [0.2, 0.2, 0.8, 0.8])
        assert np.all(c.x_end_m > c.x_start_m) and c.x_edge_mask.shape == tm.heights_m.shape
        again = build_course(name, cfg, difficulties=[0.2, 0.8], lanes_per_difficulty=2, seed=1)
        assert np.array_equal(again.terrain.heights_m, tm.heights_m)  # deterministic for a seed
    assert c.x_edge_mask.any()


def test_constant_speed_walk_gets_its_geometric_mxd_and_still_robot_zero(course):
    x_start = torch.tensor(course.x_start_m[[0, 0, 0]], dtype=torch.float32)
    x_end = torch.tensor(course.x_end_m[[0, 0, 0]], dtype=torch.float32)
    y = torch.full((3,), 2.0)
    speed = torch.tensor([0.0, 0.4, 5.0])  # held still, a slow walk, one that runs past the end
    steps = 250  # 5 s
    rec = TrialRecorder(torch.stack([x_start, y], 1), x_start, x_end, DT, num_goals=8)
    walk(rec, x_start, y, speed, steps)
    r = rec.result(torch.zeros(3))
    length = float(x_end[0] - x_start[0])
    assert r["mxd"][0] == 0.0
    assert r["mxd"][1] == pytest.approx(0.4 * steps * DT / length, rel=1e-5)
    assert r["mxd"][2] == 1.0
    assert torch.all(r["fell"] == 0) and torch.all(torch.isnan(r["time_to_fall_s"]))
    assert torch.all(r["steps"] == steps)


def test_fall_ends_the_trial(course):
    x_start = torch.tensor(course.x_start_m[[0, 0]], dtype=torch.float32)
    x_end = torch.tensor(course.x_end_m[[0, 0]], dtype=torch.float32)
    y = torch.full((2,), 2.0)
    rec = TrialRecorder(torch.stack([x_start, y], 1), x_start, x_end, DT, num_goals=8)
    walk(rec, x_start, y, torch.tensor([1.0, 1.0]), 100, fall_at=[40, -1])
    r = rec.result(torch.tensor([3, 7]))
    length = float(x_end[0] - x_start[0])
    assert r["fell"].tolist() == [1.0, 0.0]
    assert r["time_to_fall_s"][0] == pytest.approx(40 * DT)
    assert r["mxd"][0] == pytest.approx(min(1.0, 39 * DT / length), rel=1e-5)  # the last counted step is 39
    assert r["steps"].tolist() == [39.0, 100.0]
    assert r["mxd_goals"][1] == pytest.approx(1.0)  # 7 of the 7 waypoints after the start


def test_goals_fraction_and_mean_std():
    assert goals_fraction(torch.tensor([0, 7, 8, 3]), 8).tolist() == pytest.approx([0.0, 1.0, 1.0, 3 / 7])
    finished = x_progress(torch.tensor([2.0]), torch.tensor([1.0]), torch.tensor([11.0]), torch.tensor([True]))
    assert finished.tolist() == [1.0]
    s = mean_std(torch.tensor([1.0, 3.0, math.nan]))
    assert s == {"mean": 2.0, "std": 1.0, "n": 2}
    assert mean_std(torch.tensor([math.nan]))["n"] == 0


def test_mev_counts_a_pinned_foot_once_per_step(course):
    from xp_engine.kernels.edges import feet_on_edge_reference

    tm, mask = course.terrain, torch.as_tensor(course.x_edge_mask)
    ei, ej = np.argwhere(course.x_edge_mask)[0]
    fi, fj = np.argwhere(~course.x_edge_mask)[0]
    ox, oy = tm.origin_xy_m
    on = (ox + ei * tm.cell_m, oy + ej * tm.cell_m, 0.0)
    off = (ox + fi * tm.cell_m, oy + fj * tm.cell_m, 0.0)
    feet = torch.tensor([[on, off, off, off], [on, off, off, off]], dtype=torch.float32)
    contact = torch.tensor([[True] * 4, [False, True, True, True]])
    count = feet_on_edge_count(feet, contact, mask, tm.origin_xy_m, tm.cell_m)
    assert count.tolist() == [1, 0]
    ref = feet_on_edge_reference(course.x_edge_mask, tm.origin_xy_m, tm.cell_m, feet.numpy())
    assert torch.equal(count, (torch.as_tensor(ref) & contact).sum(-1))
    x = torch.zeros(2)
    rec = TrialRecorder(torch.stack([x, x], 1), x, x + 10.0, DT, num_goals=8)
    for _ in range(10):
        c = feet_on_edge_count(feet, contact, mask, tm.origin_xy_m, tm.cell_m)
        rec.record(torch.stack([x, x], 1), c, torch.zeros(2, dtype=torch.bool), torch.zeros(2, dtype=torch.bool), x)
    r = rec.result(torch.zeros(2))
    assert rec.edge_sum.tolist() == [10, 0] and r["mev"].tolist() == [1.0, 0.0]


def fake_results(seed):
    g = torch.Generator().manual_seed(seed)
    out = {}
    for name in ("hurdle", "gap"):
        n = 6
        out[name] = {"mxd": torch.rand(n, generator=g).double(), "mxd_goals": torch.rand(n, generator=g).double(),
                     "mev": torch.rand(n, generator=g).double(), "fell": (torch.rand(n, generator=g) < 0.5).double(),
                     "time_to_fall_s": torch.tensor([1.0, math.nan, 2.5, math.nan, 3.0, math.nan]).double(),
                     "steps": torch.full((n,), 10.0).double(),
                     "difficulty": torch.tensor([0.5, 0.5, 0.5, 1.0, 1.0, 1.0]).double()}
    return out


def parse_table(text):
    lines = [ln for ln in text.splitlines() if ln.startswith("|")]
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    rows = {}
    for ln in lines[2:]:
        cells = [c.strip() for c in ln.strip("|").split("|")]
        rows[cells[0]] = dict(zip(head[1:], cells[1:]))
    return head, rows


def test_table_rows_columns_and_json_agree(tmp_path):
    policies = {"ours": policy_entry(fake_results(0), checkpoint="a.pt", task="parkour_teacher"),
                "noclear": policy_entry(fake_results(1), checkpoint="b.pt", task="no_clear")}
    report = build_report({"num_envs": 6, "seconds": 1.0, "seed": 0}, policies)
    paths = write_report(report, tmp_path)
    assert paths["png"].stat().st_size > 1000
    loaded = json.loads(paths["json"].read_text())
    assert loaded == report
    md = paths["markdown"].read_text()
    for metrics in (MAIN_METRICS, DETAIL_METRICS):
        head, rows = parse_table(markdown_table(loaded, metrics))
        assert markdown_table(loaded, metrics) in md
        assert head == ["Terrain"] + [f"{p} {METRICS[m]}" for p in ("ours", "noclear") for m in metrics]
        assert list(rows) == ["Hurdle", "Gap", "**Total**"]
        for p in ("ours", "noclear"):
            for title, key in (("Hurdle", "hurdle"), ("Gap", "gap"), ("**Total**", None)):
                summ = loaded["policies"][p]["total"] if key is None else loaded["policies"][p]["terrains"][key]
                for m in metrics:
                    want = (format_stat(summ[m], 2, with_n=True) if m == "time_to_fall_s" else format_stat(summ[m]))
                    assert rows[title][f"{p} {METRICS[m]}"] == want
    # the total pools all robots: its MXD is the mean of the 12 values
    pooled = torch.cat([fake_results(0)[t]["mxd"] for t in ("hurdle", "gap")])
    assert loaded["policies"]["ours"]["total"]["mxd"]["mean"] == pytest.approx(float(pooled.mean()))
    assert loaded["policies"]["ours"]["total"]["time_to_fall_s"]["n"] == 6


def run_folder(tmp_path, task="smoke"):
    run = tmp_path / "run_a"
    run.mkdir()
    (run / "config.json").write_text(json.dumps({"task": task}))
    ckpt = run / "model_1.pt"
    ckpt.write_bytes(b"not a checkpoint")
    return ckpt


def one_line_error(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    return err[0]


def test_bad_input_is_one_line_exit_2(tmp_path, capsys):
    from xp_engine.evaluate import main

    ckpt = str(run_folder(tmp_path))
    assert main(["--checkpoint", ckpt, "--terrains", "lava", "--device", "cpu"]) == 2
    assert "unknown terrain 'lava'" in one_line_error(capsys)
    assert main(["--checkpoint", ckpt, "--num-envs", "0", "--device", "cpu"]) == 2
    assert "--num-envs" in one_line_error(capsys)
    assert main(["--checkpoint", str(tmp_path / "missing.pt"), "--device", "cpu"]) == 2
    assert "does not exist" in one_line_error(capsys)
    other = tmp_path / "other"
    other.mkdir()
    (other / "config.json").write_text(json.dumps({"task": "no_such_task"}))
    (other / "model_1.pt").write_bytes(b"x")
    assert main(["--checkpoint", str(other / "model_1.pt"), "--device", "cpu"]) == 2
    assert "task 'no_such_task' is not known" in one_line_error(capsys)


TINY = ["--num-envs", "2", "--seconds", "0.2", "--terrains", "hurdle", "--difficulties", "0.5", "--lanes", "1",
        "--device", "cpu", "--seed", "5", "--quiet"]


def test_end_to_end_cli_on_cpu(tmp_path, capsys):
    """A standing robot (zero actions) on a tiny hurdle course: exit 0, files written, MXD about 0; the same
    seed gives the same JSON; a checkpoint that cannot be loaded for the task is a one-line error."""
    from xp_engine.evaluate import main

    ckpt = str(run_folder(tmp_path))
    calls = []

    def still(path, env, run):
        calls.append((path, run["task"]))
        return lambda obs: torch.zeros(obs.batch_size[0], 12, device=env.device)

    outs = [tmp_path / "a", tmp_path / "b"]
    for out in outs:
        assert main(["--checkpoint", ckpt, *TINY, "--out", str(out)], make_policy=still) == 0
    assert calls == [(ckpt, "smoke")] * 2
    report = json.loads((outs[0] / "eval.json").read_text())
    assert (outs[0] / "eval.png").is_file() and (outs[0] / "eval.md").is_file()
    ours = report["policies"]["run_a"]
    assert ours["task"] == "smoke" and list(ours["terrains"]) == ["hurdle"]
    assert report["protocol"]["terrain"] == "walls" and ours["terrain_walls"] is True
    h = ours["terrains"]["hurdle"]
    assert h["robots"] == 2 and h["mxd"]["mean"] < 0.02 and h["mxd_goals"]["mean"] == 0.0
    health = ours["sim_counters"]["hurdle"]  # the rollout's physics health: 10 steps x 4 substeps x 2 robots
    assert health["substeps"] == 10 * 4 * 2 and health["overflow_substeps"] == 0 and health["diverged_resets"] == 0
    assert 0 <= health["unconverged_substeps"] <= health["substeps"] and health["nconmax"] >= 1
    a = json.loads((outs[0] / "eval.json").read_text())
    b = json.loads((outs[1] / "eval.json").read_text())
    for key in ("hardware", "date_utc", "commit"):
        assert isinstance(a["protocol"][key], str) and a["protocol"][key], key
    assert a["protocol"]["date_utc"].endswith("Z") and a["protocol"]["wall_s"] >= 0
    for rep in (a, b):
        for key in ("command", "date_utc", "wall_s"):
            rep["protocol"].pop(key)
    assert a == b
    assert "per_robot" not in a["policies"]["run_a"]["terrains"]["hurdle"]
    assert main(["--checkpoint", ckpt, *TINY, "--out", str(tmp_path / "d"), "--per-robot"], make_policy=still) == 0
    rows = json.loads((tmp_path / "d" / "eval.json").read_text())["policies"]["run_a"]["terrains"]["hurdle"]
    assert {"mxd", "mxd_goals", "fell", "difficulty"} <= set(rows["per_robot"])
    assert all(len(v) == 2 for v in rows["per_robot"].values())
    assert sum(rows["per_robot"]["mxd"]) / 2 == pytest.approx(rows["mxd"]["mean"])
    capsys.readouterr()
    assert main(["--checkpoint", ckpt, *TINY, "--out", str(tmp_path / "c")]) == 2  # the real loader
    assert "cannot be read" in one_line_error(capsys)
    assert not (tmp_path / "c").exists()


def test_a_finisher_scores_one_in_the_batched_rollout():
    """A robot that passes its course's last waypoint ends its trial as a finisher: MXD 1 and all waypoints, the
    same as sim2sim counts it (the env records the waypoint count, not the clamped fraction); the other robot,
    standing at its spawn, scores about 0."""
    from types import SimpleNamespace

    from xp_engine.evaluate import env_cfg_for
    from xp_engine.evaluation.rollout import run_course
    from xp_engine.task.env import ParkourEnv

    args = SimpleNamespace(num_envs=2, device="cpu", contact_path=None, seed=1)
    cfg = env_cfg_for("smoke", {}, args, seconds=0.2)
    c = build_course("hurdle", cfg.terrain, difficulties=[0.5], lanes_per_difficulty=1, seed=3)
    env = ParkourEnv(cfg, terrain=c.terrain)
    steps = [0]

    def finisher(obs):
        steps[0] += 1
        if steps[0] == 3:  # robot 0 has just passed its last waypoint
            env.cur_goal_idx[0] = env.terrain.num_goals
        return torch.zeros(2, 12)

    out = run_course(env, finisher, c, 8)
    assert out["mxd"][0] == 1.0 and out["mxd_goals"][0] == 1.0 and out["fell"][0] == 0.0
    assert out["steps"][0] < 8  # its trial ended with the course
    assert out["mxd"][1] < 0.05 and out["mxd_goals"][1] == 0.0


def test_total_pools_the_papers_four_terrains_not_the_demo():
    res = fake_results(0)
    demo = {k: v.clone() for k, v in res["gap"].items()}
    demo["mxd"] = torch.zeros_like(demo["mxd"])
    entry = policy_entry({**res, "demo": demo}, checkpoint="a.pt")
    assert entry["total_terrains"] == ["hurdle", "gap"] and entry["total"]["robots"] == 12
    pooled = torch.cat([res[t]["mxd"] for t in ("hurdle", "gap")])
    assert entry["total"]["mxd"]["mean"] == pytest.approx(float(pooled.mean()))
    only_demo = policy_entry({"demo": demo}, checkpoint="a.pt")
    assert only_demo["total_terrains"] == ["demo"] and only_demo["total"]["mxd"]["mean"] == 0.0


def test_evaluation_randomization_is_the_reference_evaluations():
    """Mass and COM randomization off, pushes every 6 s, no command resampling within the horizon, the camera's
    evaluation pitch; the training preset itself is untouched."""
    from types import SimpleNamespace

    from xp_engine.evaluate import env_cfg_for
    from xp_engine.task.env_cfg import ENV_PRESETS

    args = SimpleNamespace(num_envs=2, device="cpu", contact_path=None, seed=4)
    for task in ("parkour_teacher", "parkour_student"):
        cfg = env_cfg_for(task, {}, args, seconds=30.0)
        t = cfg.task
        assert not t.randomize_base_mass and not t.randomize_base_com and t.push_robots and t.push_interval_s == 6.0
        assert t.command_resample_s >= 60.0 and t.episode_length_s > 30.0 and cfg.seed == 4
        train_cfg = ENV_PRESETS[task](num_envs=2, device="cpu")
        assert train_cfg.task.randomize_base_mass and train_cfg.task.command_resample_s < 30.0
        if task == "parkour_student":
            assert cfg.depth.pitch_range_deg == (0.0, 1.0) and train_cfg.depth.pitch_range_deg == (-5.0, 5.0)
        else:
            assert cfg.depth is None


def test_the_runs_saved_env_config_is_evaluated_not_todays_preset(tmp_path):
    import dataclasses
    from types import SimpleNamespace

    from xp_engine.evaluate import env_cfg_for, read_policy_run
    from xp_engine.task.cfg_io import env_cfg_from_dict, env_cfg_to_dict
    from xp_engine.task.env_cfg import ENV_PRESETS, smoke

    for name, preset in ENV_PRESETS.items():  # every preset survives its JSON form
        cfg = preset(num_envs=8, device="cpu")
        assert env_cfg_from_dict(json.loads(json.dumps(env_cfg_to_dict(cfg)))) == cfg, name
    trained = smoke(num_envs=64, device="cpu")
    trained = dataclasses.replace(trained, task=dataclasses.replace(trained.task, action_scale=0.3))
    ckpt = run_folder(tmp_path)
    (ckpt.parent / "config.json").write_text(json.dumps({"task": "smoke", "env": env_cfg_to_dict(trained)}))
    args = SimpleNamespace(num_envs=2, device="cpu", contact_path=None, seed=1)
    run = read_policy_run(str(ckpt))
    cfg = env_cfg_for("smoke", run, args, seconds=1.0)
    assert cfg.task.action_scale == 0.3 and cfg.sim.num_envs == 2 and run["env_note"] == "the run's saved env config"
    # a run of an older layout (an unknown field) falls back to the preset and says so
    old = env_cfg_to_dict(trained)
    old["task"]["retired_knob"] = 1
    (ckpt.parent / "config.json").write_text(json.dumps({"task": "smoke", "env": old}))
    run = read_policy_run(str(ckpt))
    cfg = env_cfg_for("smoke", run, args, seconds=1.0)
    assert cfg.task.action_scale == smoke().task.action_scale
    assert "retired_knob" in run["env_note"] and run["env_note"].startswith("preset")


@pytest.fixture
def no_env_build(monkeypatch):
    monkeypatch.setattr("xp_engine.task.env.ParkourEnv.__init__", lambda *a, **k: pytest.fail("env built"))


def test_unwritable_out_is_refused_before_the_work(tmp_path, capsys, no_env_build):
    from xp_engine.evaluate import main

    ckpt = str(run_folder(tmp_path))
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    calls = []

    def never(path, env, run):
        calls.append(path)

    assert main(["--checkpoint", ckpt, *TINY, "--out", str(blocker / "eval")], make_policy=never) == 2
    assert "--out" in (line := one_line_error(capsys)) and "is a file, not a folder" in line
    assert main(["--checkpoint", ckpt, *TINY, "--out", str(blocker)], make_policy=never) == 2
    assert "--out" in one_line_error(capsys)
    assert calls == [] and blocker.read_text() == "not a folder"


def test_unreadable_and_student_checkpoints_are_named_before_the_env_build(tmp_path, capsys, no_env_build):
    from xp_engine.evaluate import main

    ckpt = run_folder(tmp_path)
    ckpt.write_text("hello")
    assert main(["--checkpoint", str(ckpt), *TINY, "--out", str(tmp_path / "out")]) == 2
    line = one_line_error(capsys)
    assert "cannot be read" in line and str(ckpt) in line and "KeyError" not in line and "does not match" not in line
    torch.save({"meta": {"kind": "depth_student"}, "student_state_dict": {}}, ckpt)
    assert main(["--checkpoint", str(ckpt), *TINY, "--out", str(tmp_path / "out")]) == 2
    assert "is a depth-student checkpoint" in (line := one_line_error(capsys)) and "exported" in line
    (ckpt.parent / "config.json").unlink()  # --task given: a checkpoint still needs its run's network settings
    torch.save({"x": torch.zeros(1)}, ckpt)
    assert main(["--checkpoint", str(ckpt), *TINY, "--task", "smoke", "--out", str(tmp_path / "out")]) == 2
    assert "pass --task" not in one_line_error(capsys)
    assert not (tmp_path / "out").exists()


def test_a_file_outside_any_run_folder_is_named_for_what_it_is(tmp_path, capsys, no_env_build):
    """Text, or a student's checkpoint, with no run config beside it: the error says what the file is, not that
    --task is missing (--task would not make it loadable)."""
    from xp_engine.evaluate import main

    lone = tmp_path / "lone.pt"
    lone.write_text("hello")
    for extra in ([], ["--task", "smoke"]):
        assert main(["--checkpoint", str(lone), *TINY, *extra, "--out", str(tmp_path / "out")]) == 2
        line = one_line_error(capsys)
        assert "cannot be read" in line and str(lone) in line and "--task" not in line and "config.json" not in line
    torch.save({"meta": {"kind": "depth_student"}, "student_state_dict": {}}, lone)
    assert main(["--checkpoint", str(lone), *TINY, "--out", str(tmp_path / "out")]) == 2
    assert "is a depth-student checkpoint" in (line := one_line_error(capsys)) and "--task" not in line
    assert not (tmp_path / "out").exists()


def test_ramps_option_turns_the_walls_off_in_every_contact_path():
    from types import SimpleNamespace

    from xp_engine.evaluate import env_cfg_for, parse_args

    for path in ("probes", "newton", "mujoco"):
        args = SimpleNamespace(num_envs=2, device="cpu", contact_path=path, seed=0, ramps=False)
        assert env_cfg_for("smoke", {}, args, 1.0).sim.terrain_walls is True
        args.ramps = True
        cfg = env_cfg_for("smoke", {}, args, 1.0)
        assert cfg.sim.terrain_walls is False and cfg.sim.contact_path == path
    assert parse_args(["--checkpoint", "x.pt", "--ramps"]).ramps and not parse_args(["--checkpoint", "x.pt"]).ramps


def test_sim_args_override_the_evaluated_sim_and_bad_ones_stop_before_the_work(tmp_path, capsys, no_env_build):
    """--sim-arg KEY=VALUE replaces one SimCfg field of the evaluated env; an unknown field, one with its own flag or
    a value SimCfg rejects is a one-line error, exit 2, before any env is built."""
    from xp_engine.evaluate import env_cfg_for, main, parse_args

    args = parse_args(["--checkpoint", "x.pt", "--num-envs", "2", "--device", "cpu", "--sim-arg", "contact_gap_m=0.02",
                       "--sim-arg", "cone=elliptic", "--sim-arg", "joint_limit_solref=[0.02, 1.0]"])
    cfg = env_cfg_for("smoke", {}, args, 1.0)
    assert (cfg.sim.contact_gap_m, cfg.sim.cone, cfg.sim.joint_limit_solref) == (0.02, "elliptic", (0.02, 1.0))
    assert env_cfg_for("smoke", {}, parse_args(["--checkpoint", "x.pt", "--device", "cpu"]), 1.0).sim.cone == "pyramidal"
    ckpt = str(run_folder(tmp_path))
    for bad, needle in (("bogus=1", "--sim-arg bogus: not a SimCfg field"), ("num_envs=3", "use --num-envs"),
                        ("contact_path=mujoco", "use --contact-path"), ("cone=round", "SimCfg.cone must be")):
        assert main(["--checkpoint", ckpt, *TINY, "--sim-arg", bad, "--out", str(tmp_path / "out")]) == 2
        assert needle in one_line_error(capsys), bad
    assert not (tmp_path / "out").exists()
