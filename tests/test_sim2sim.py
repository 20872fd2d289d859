"""Sim-to-sim in plain MuJoCo (xp_engine.sim2sim): a standing robot, a scripted trot, the observation builder
against ParkourEnv's observations for the same state, the heightfield against the map, and bad input."""

import json
import math

import mujoco
import numpy as np
import pytest
import torch
from torch import nn

from xp_engine.sim.robot import DEFAULT_JOINT_POS_RAD
from xp_engine.sim2sim import main
from xp_engine.sim2sim.model import MujocoA1
from xp_engine.sim2sim.policy import load_exported_policy
from xp_engine.sim2sim.rollout import sim2sim_course
from xp_engine.sim2sim.task import RobotState, Sim2SimTask
from xp_engine.task import observations as O
from xp_engine.task.config import TaskCfg
from xp_engine.terrain.config import small_terrain_cfg


class ZeroPolicy(nn.Module):
    def forward(self, policy: torch.Tensor, scandots: torch.Tensor) -> torch.Tensor:
        return torch.zeros(policy.shape[0], 12)


class TrotPolicy(nn.Module):
    """A scripted 2 Hz trot read off an internal step counter: the diagonal pairs FR + RL and FL + RR swing in
    antiphase (thigh forward and calf folded in swing, thigh back in stance)."""

    def __init__(self):
        super().__init__()
        self.register_buffer("k", torch.zeros(1))
        self.register_buffer("sign", torch.tensor([1.0, -1.0, -1.0, 1.0]))

    def forward(self, policy: torch.Tensor, scandots: torch.Tensor) -> torch.Tensor:
        self.k += 1.0
        s = torch.sin(2.0 * math.pi * 2.0 * 0.02 * self.k)
        a = torch.zeros(policy.shape[0], 12)
        for leg in range(4):
            a[:, 3 * leg + 1] = -0.6 * self.sign[leg] * s
            a[:, 3 * leg + 2] = -1.6 * torch.clamp(self.sign[leg] * s, min=0.0)
        return a


class WrongWidth(nn.Module):
    def __init__(self):
        super().__init__()
        self.lin = nn.Linear(600, 12)

    def forward(self, policy: torch.Tensor, scandots: torch.Tensor) -> torch.Tensor:
        return self.lin(policy)


IO = {"task": "parkour_teacher", "input_sizes": [583, 132], "num_actions": 12, "action_scale_rad": 0.25,
      "action_clip": 4.8, "default_joint_pos_rad": list(DEFAULT_JOINT_POS_RAD), "policy_dt_s": 0.02,
      "input_groups": ["policy", "scandots"]}


def export(tmp_path, module: nn.Module, name: str, io: dict | None = IO):
    d = tmp_path / name / "exported"
    d.mkdir(parents=True)
    torch.jit.script(module).save(str(d / "policy.pt"))
    if io is not None:
        (d / "policy_io.json").write_text(json.dumps(io))
    return d / "policy.pt"


def nominal_standing_height() -> float:
    """Base height with the default pose and the lowest toe sphere touching z = 0 (rigid contact)."""
    robot = MujocoA1(None)
    robot.reset([0.0, 0.0, 1.0], DEFAULT_JOINT_POS_RAD)
    return 1.0 - float(robot.data.xpos[robot.feet][:, 2].min()) + 0.02


def run_cli(tmp_path, policy, *args) -> tuple[int, dict]:
    out = tmp_path / "out"
    rc = main(["--policy", str(policy), "--out", str(out), *args])
    return rc, (json.loads((out / "sim2sim.json").read_text()) if rc == 0 else {})


def terrain_stats(report: dict) -> dict:
    entry = next(iter(report["policies"].values()))
    return next(iter(entry["terrains"].values()))


# ---------------------------------------------------------------------------------------------------- rollouts
def test_zero_policy_keeps_the_a1_standing_on_flat_ground(tmp_path, capsys):
    policy = export(tmp_path, ZeroPolicy(), "zero")
    rc, report = run_cli(tmp_path, policy, "--terrain", "flat", "--seconds", "2", "--default-pose")
    assert rc == 0
    line = capsys.readouterr().out.strip().splitlines()
    assert len(line) == 1 and line[0].startswith("[xp_engine.sim2sim] flat") and "MXD" in line[0]
    tr, t = report["trial"], terrain_stats(report)
    assert tr["steps"] == 100 and t["fell"]["mean"] == 0.0 and t["time_to_fall_s"]["mean"] is None
    z_end = tr["end_xyz_m"][2]
    assert abs(z_end - nominal_standing_height()) < 0.05, z_end  # PD sag under gravity: a few cm at Kp 40
    assert tr["base_height_m"]["min"] > 0.2
    start, end = np.array(tr["start_xyz_m"]), np.array(tr["end_xyz_m"])
    assert np.linalg.norm(end[:2] - start[:2]) < 0.1  # it stands where it landed
    assert t["mxd"]["mean"] < 0.02 and t["mev"]["mean"] == 0.0  # level ground has no edge cells


def test_scripted_trot_moves_without_falling(tmp_path):
    policy = export(tmp_path, TrotPolicy(), "trot")
    rc, report = run_cli(tmp_path, policy, "--terrain", "flat", "--seconds", "4", "--v-cmd", "0.5")
    assert rc == 0
    tr, t = report["trial"], terrain_stats(report)
    assert tr["steps"] == 200 and t["fell"]["mean"] == 0.0
    assert tr["end_xyz_m"][0] - tr["start_xyz_m"][0] > 0.3  # it walks forward
    assert tr["base_height_m"]["min"] > 0.15
    for key in ("mxd", "mxd_goals", "mev"):
        v = t[key]["mean"]
        assert math.isfinite(v) and v >= 0.0
    assert 0.0 < t["mxd"]["mean"] <= 1.0 and t["mxd_goals"]["mean"] <= 1.0
    assert report["protocol"]["simulator"].startswith("mujoco")


def test_rough_course_metrics_in_range(tmp_path):
    policy = export(tmp_path, TrotPolicy(), "trot_hurdle")
    rc, report = run_cli(tmp_path, policy, "--terrain", "hurdle", "--difficulty", "0.25", "--seconds", "3")
    assert rc == 0 and report["protocol"]["terrain"] == "walls"  # the reference mesh's walls by default
    rc_ramps, ramps = run_cli(tmp_path / "ramps", policy, "--terrain", "hurdle", "--difficulty", "0.25", "--seconds",
                              "0.2", "--ramps")
    assert rc_ramps == 0 and ramps["protocol"]["terrain"] == "ramps"
    t = terrain_stats(report)
    assert 0.0 <= t["mxd"]["mean"] <= 1.0 and 0.0 <= t["mxd_goals"]["mean"] <= 1.0
    assert 0.0 <= t["mev"]["mean"] <= 4.0 and t["fell"]["mean"] in (0.0, 1.0)
    if t["fell"]["mean"]:
        assert 0.0 < t["time_to_fall_s"]["mean"] <= 3.0


@pytest.mark.parametrize("walls", [False, True])
def test_heightfield_matches_the_terrain_map(walls):
    """The terrain's top at every sample point is the map's height; with the walls (boxes over a floor heightfield)
    also, except on the wall boxes' squares, whose flat tops stand for the mesh's faces there within 2 cm."""
    from xp_engine.sim2sim.model import MujocoCfg
    from xp_engine.terrain.walls import wall_squares

    course = sim2sim_course("step", small_terrain_cfg(), difficulty=0.75, seed=2)
    tm = course.terrain
    robot = MujocoA1(tm, MujocoCfg(terrain_walls=walls))
    robot.reset([0.0, 0.0, 5.0], DEFAULT_JOINT_POS_RAD)
    h = tm.heights_m
    mask = wall_squares(h, tm.cell_m, tm.vertical_step_m).mask & walls
    on_box = np.zeros(h.shape, bool)
    for di in (0, 1):
        for dj in (0, 1):
            on_box[di:di + mask.shape[0], dj:dj + mask.shape[1]] |= mask
    rng = np.random.default_rng(0)
    nx, ny = h.shape
    geom = np.zeros(1, dtype=np.int32)

    def top(u, v) -> float:
        x, y = tm.origin_xy_m[0] + u * tm.cell_m, tm.origin_xy_m[1] + v * tm.cell_m
        return 3.0 - mujoco.mj_ray(robot.model, robot.data, np.array([x, y, 3.0]), np.array([0.0, 0.0, -1.0]), None, 1,
                                   -1, geom)

    checked = 0
    while checked < 100:
        i, j = int(rng.integers(0, nx)), int(rng.integers(0, ny))
        if not on_box[i, j]:  # on a box's edge a vertical ray is ill-posed (the wall stands on the vertex)
            assert abs(top(i, j) - h[i, j]) < 1e-5, (i, j)
            checked += 1
    for i, j in rng.permutation(np.argwhere(mask))[:100]:  # square centres: the mesh's diagonal's midpoint
        assert abs(top(i + 0.5, j + 0.5) - 0.5 * (h[i, j] + h[i + 1, j + 1])) < 0.02, (i, j)
    assert mask.any() == walls


# ----------------------------------------------------------------------------------------------- observations
def test_observation_layout_units_and_zeroed_history_columns():
    tm = sim2sim_course("flat", small_terrain_cfg()).terrain
    robot = MujocoA1(tm)
    robot.reset(tm.spawn_xyz_m[0, 0] + [0.0, 0.0, 0.42], DEFAULT_JOINT_POS_RAD)
    tc = TaskCfg()
    task = Sim2SimTask(tc, tm, torch.as_tensor(tm.goals_xyz_m[0, :1]), torch.tensor([True]), DEFAULT_JOINT_POS_RAD,
                       max_episode_steps=100, v_cmd_mps=0.5)
    task.start(robot.state())
    for _ in range(32):  # lands, and the last step is not a 10 Hz refresh (32 % 5 != 0)
        robot.step(task.pre_step(torch.full((1, 12), 0.1)).double().numpy()[0])
        task.post_step(robot.state())
    policy, scan = task.observations()
    assert policy.shape == (1, O.PROPRIO_DIM * 11) and scan.shape == (1, O.SCANDOT_DIM)
    proprio, hist = policy[0, :53], policy[0, 53:].view(10, 53)
    assert torch.all(hist[:, O.HEADING] == 0) and torch.any(proprio[O.HEADING] != 0)
    assert proprio[O.ZERO_YAW].abs().sum() == 0 and proprio[O.ZERO_CMD].abs().sum() == 0
    assert proprio[O.V_CMD] == pytest.approx(0.5) and proprio[O.PARKOUR_FLAG] == 0 and proprio[O.FLAT_FLAG] == 1
    assert torch.allclose(proprio[O.LAST_ACTION], torch.full((12,), 0.1))
    assert set(proprio[O.CONTACT].tolist()) <= {-0.5, 0.5} and (proprio[O.CONTACT] == 0.5).all()  # standing
    st = robot.state()
    q = st.joint_pos[0] - torch.tensor(DEFAULT_JOINT_POS_RAD)
    assert torch.allclose(proprio[O.DOF_POS], q, atol=1e-6)
    assert torch.allclose(proprio[O.DOF_VEL], st.joint_vel[0] * O.DOF_VEL_SCALE, atol=1e-6)
    # level ground: every scandot reads clip(base_z - 0.3 - 0, -1, 1) for the current base height (heights held
    # from the last refresh, the base height of this step)
    assert torch.allclose(scan, torch.full_like(scan, float(st.root_pos_w[0, 2]) - 0.3), atol=1e-6)
    # the history's newest entry is the previous step's proprio (headings zeroed)
    assert torch.equal(hist[-1, O.LAST_ACTION], torch.full((12,), 0.1))


def _copy_env_task_state(task: Sim2SimTask, env) -> None:
    import warp as wp

    core, env_core = task.core, env.task
    for name in ("goals_w", "cur_goal_idx", "reach_goal_timer", "episode_length", "v_cmd", "delta_yaw",
                 "delta_next_yaw", "last_contact"):
        getattr(core, name).copy_(getattr(env_core, name))
    core.delay.buf.copy_(env_core.delay.buf)
    core.delay.head.copy_(env_core.delay.head)
    core.history.buf.copy_(env_core.history.buf)
    task.common_step_counter = env.common_step_counter
    task.scandot_sensor.heights = wp.to_torch(env._scan_heights).double().numpy().copy()
    task.action_delay_steps = env.delay_schedule.delay_at(env.common_step_counter)


def _sim_state(env) -> RobotState:
    s = env.sim
    return RobotState(s.joint_q_all.clone(), s.joint_qd_all.clone(), s.foot_pos_w.clone(), s.foot_force_w.clone())


@pytest.fixture(scope="module")
def smoke_env():
    from xp_engine.task.env import ParkourEnv
    from xp_engine.task.env_cfg import smoke

    torch.manual_seed(0)
    return ParkourEnv(smoke(num_envs=4, device="cpu"))


def test_observation_builder_matches_parkour_env(smoke_env):
    """Same task state and same physics state in, the env's ``policy`` and ``scandots`` observations out: at the
    first observation and over 12 steps (two 10 Hz refreshes of headings and scandot heights). Both run the one
    task core (``ParkourTask``) on their own base state and scandots (kernels vs their numpy references)."""
    from xp_engine.terrain.map import TerrainType

    env = smoke_env
    tc = env.task_cfg
    is_flat = env.type_table[env.terrain_levels, env.terrain_cols] == int(TerrainType.FLAT)
    task = Sim2SimTask(tc, env.terrain, env.goals_w[:, :-2].clone(), is_flat, env.sim.cfg.default_joint_pos_rad,
                       max_episode_steps=tc.max_episode_steps)
    # the first observation (reset + forced refresh); v_cmd is drawn by each side's own stream: skip its columns
    task.start(_sim_state(env))
    obs = env.get_observations()
    pol, scan = task.observations()
    keep = torch.arange(pol.shape[1]) % O.PROPRIO_DIM != O.V_CMD
    assert torch.allclose(pol[:, keep], obs["policy"][:, keep], atol=1e-5)
    assert torch.allclose(scan, obs["scandots"], atol=1e-5)
    gen = torch.Generator().manual_seed(0)
    compared = 0
    for _ in range(12):
        _copy_env_task_state(task, env)
        actions = torch.randn(env.num_envs, 12, generator=gen)
        obs, _, reset, _ = env.step(actions)
        task.pre_step(actions)
        res = task.post_step(_sim_state(env))
        pol, scan = task.observations()
        ok = ~reset
        assert torch.equal(res.done[ok], reset[ok])
        assert torch.allclose(pol[ok], obs["policy"][ok], atol=1e-5)
        assert torch.allclose(scan[ok], obs["scandots"][ok], atol=1e-5)
        assert torch.equal(task.contact_filt[ok], env.contact_filt[ok])
        assert torch.equal(task.cur_goal_idx[ok], env.cur_goal_idx[ok])
        compared += int(ok.sum())
    assert compared >= 24


def test_real_deployable_export_runs(smoke_env, tmp_path):
    """An (untrained) teacher exported as xp_engine.train exports it: policy.pt + policy_io.json of the env."""
    from xp_engine.learning.export import export_deployable
    from xp_engine.learning.policy_io import build_actor, policy_io_spec
    from xp_engine.learning.ppo import PPOCfg

    cfg = PPOCfg(actor_hidden_dims=(32, 32), critic_hidden_dims=(32, 32))
    torch.manual_seed(1)
    actor = build_actor(smoke_env, cfg).eval()
    actor.hist_encoding = True
    written = export_deployable(actor, str(tmp_path / "run" / "exported"), policy_io_spec(smoke_env, cfg, "smoke"))
    rc, report = run_cli(tmp_path, written["torchscript"], "--terrain", "gap", "--seconds", "3", "--seed", "1")
    assert rc == 0
    t = terrain_stats(report)
    assert report["policies"]["run"]["task"] == "smoke" and 0 < report["trial"]["steps"] <= 150
    assert all(t[k]["mean"] is not None and math.isfinite(t[k]["mean"]) for k in ("mxd", "mxd_goals", "mev", "fell"))


# ------------------------------------------------------------------------------------------------- bad input
def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    return err[0]


def test_missing_policy_io_is_an_error(tmp_path, capsys):
    policy = export(tmp_path, ZeroPolicy(), "no_io", io=None)
    assert main(["--policy", str(policy)]) == 2
    assert "policy_io.json" in _one_line_error(capsys)


@pytest.mark.parametrize("sizes", [[500, 132], [583, 100], [583]])
def test_wrong_declared_input_sizes_are_an_error(tmp_path, capsys, sizes):
    policy = export(tmp_path, ZeroPolicy(), "sizes", io={**IO, "input_sizes": sizes})
    assert main(["--policy", str(policy)]) == 2
    assert "input" in _one_line_error(capsys)


def test_network_that_does_not_take_its_declared_inputs_is_an_error(tmp_path, capsys):
    policy = export(tmp_path, WrongWidth(), "wrong")
    assert main(["--policy", str(policy)]) == 2
    assert "does not run on its declared inputs" in _one_line_error(capsys)


def test_other_bad_input(tmp_path, capsys):
    policy = export(tmp_path, ZeroPolicy(), "ok")
    assert main(["--policy", str(tmp_path / "nope.pt")]) == 2
    assert "does not exist" in _one_line_error(capsys)
    assert main(["--policy", str(policy), "--terrain", "lava"]) == 2
    assert "unknown terrain" in _one_line_error(capsys)
    assert main(["--policy", str(policy), "--difficulty", "2"]) == 2
    _one_line_error(capsys)
    assert main(["--policy", str(policy), "--seconds", "0"]) == 2
    _one_line_error(capsys)
    not_jit = tmp_path / "plain" / "policy.pt"
    not_jit.parent.mkdir()
    torch.save({"x": 1}, not_jit)
    (not_jit.parent / "policy_io.json").write_text(json.dumps(IO))
    assert main(["--policy", str(not_jit)]) == 2
    assert "TorchScript" in _one_line_error(capsys)
    assert load_exported_policy(policy).input_sizes == (583, 132)


def test_a_student_export_is_named_not_sent_to_re_export(tmp_path, capsys):
    io = {"task": "parkour_student", "kind": "depth_student", "input_groups": ["depth", "policy", "hidden", "fresh"],
          "num_actions": 12, "policy_dt_s": 0.02}
    policy = export(tmp_path, ZeroPolicy(), "student", io=io)
    assert main(["--policy", str(policy)]) == 2
    line = _one_line_error(capsys)
    assert "depth student's export" in line and "not supported" in line and "export (" not in line


def test_unwritable_out_is_refused_before_the_trial(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("xp_engine.sim2sim.rollout.exported_trial", lambda *a, **k: pytest.fail("trial ran"))
    policy = export(tmp_path, ZeroPolicy(), "ok")
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert main(["--policy", str(policy), "--out", str(blocker / "out")]) == 2
    assert "--out" in (line := _one_line_error(capsys)) and "is a file, not a folder" in line
    assert blocker.read_text() == "not a folder"


def test_a_named_out_is_checked_before_a_shipped_policy_is_resolved(tmp_path, capsys, monkeypatch):
    """A shipped policy's export is rebuilt on first use (an env build): an --out that cannot be written stops the
    run before that, and before any policy file is loaded."""
    monkeypatch.setattr("xp_engine.pretrained.resolve", lambda *a, **k: pytest.fail("policy resolved"))
    monkeypatch.setattr("xp_engine.sim2sim.policy.load_exported_policy", lambda *a, **k: pytest.fail("policy loaded"))
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert main(["--policy", "pretrained:teacher", "--out", str(blocker / "out")]) == 2
    line = _one_line_error(capsys)
    assert line.startswith(f"error: --out '{blocker / 'out'}'") and "is a file, not a folder" in line
    assert blocker.read_text() == "not a folder"
