"""Reward terms with worked values (Brax style), the registry, and the weighted, clipped total."""

import dataclasses
import math

import pytest
import torch

from xp_engine.task import rewards as R
from xp_engine.task.config import RewardScales, parkour_teacher

S = math.sqrt(0.5)


def test_tracking_goal_vel_toward_and_away():
    # Goal 5 m ahead along +x, v_cmd 0.8 m/s.
    rel = torch.tensor([[5.0, 0.0]] * 4)
    v_cmd = torch.full((4,), 0.8)
    # Rows: 0.5 m/s toward, 0.5 m/s away, 1.2 m/s toward (capped at v_cmd), 0.5 m/s sideways.
    vel = torch.tensor([[0.5, 0.0, 0.0], [-0.5, 0.0, 0.0], [1.2, 0.0, 0.3], [0.0, 0.5, 0.0]])
    r = R.tracking_goal_vel(rel, vel, v_cmd)
    # min(0.5, 0.8)/0.8 = 0.625; min(-0.5, 0.8)/0.8 = -0.625; min(1.2, 0.8)/0.8 = 1; <d, v> = 0 -> 0.
    torch.testing.assert_close(r, torch.tensor([0.625, -0.625, 1.0, 0.0]), atol=1e-4, rtol=0)
    assert r[0] > 0 > r[1]


def test_tracking_goal_vel_uses_world_direction_to_goal():
    # Goal along +y (1 m), robot moves along +y at 0.4 m/s with v_cmd 0.5: 0.4 / 0.5 = 0.8.
    r = R.tracking_goal_vel(torch.tensor([[0.0, 1.0]]), torch.tensor([[0.0, 0.4, 0.0]]), torch.tensor([0.5]))
    torch.testing.assert_close(r, torch.tensor([0.8]), atol=1e-4, rtol=0)


def test_tracking_base_vel():
    # NoInner: body-frame x velocity 0.3 with v_cmd 0.6 -> 0.5; -0.3 -> -0.5.
    r = R.tracking_base_vel(torch.tensor([[0.3, 9.0, 9.0], [-0.3, 0.0, 0.0]]), torch.tensor([0.6, 0.6]))
    torch.testing.assert_close(r, torch.tensor([0.5, -0.5]), atol=1e-4, rtol=0)


def test_tracking_yaw_wrap():
    # Error 0.2 rad -> exp(-0.2). Across the +-pi seam the raw error is 2 pi - 0.2; wrapped it is 0.2.
    target = torch.tensor([0.3, math.pi - 0.1])
    yaw = torch.tensor([0.1, -math.pi + 0.1])
    torch.testing.assert_close(R.tracking_yaw(target, yaw, wrap=True), torch.full((2,), math.exp(-0.2)))
    raw = R.tracking_yaw(target, yaw, wrap=False)
    torch.testing.assert_close(raw, torch.tensor([math.exp(-0.2), math.exp(-(2 * math.pi - 0.2))]))


def test_regularizer_hand_values():
    flat = torch.tensor([True, False])
    # v_z = 2 m/s: 4 on flat, 4 * 0.5 = 2 on obstacles.
    torch.testing.assert_close(R.lin_vel_z(torch.tensor([[0.0, 0.0, 2.0]] * 2), flat), torch.tensor([4.0, 2.0]))
    # omega = (1, 2, 3): 1 + 4 = 5 (yaw rate ignored).
    torch.testing.assert_close(R.ang_vel_xy(torch.tensor([[1.0, 2.0, 3.0]])), torch.tensor([5.0]))
    # g_b = (0.6, 0, -0.8): 0.36 on flat, 0 elsewhere.
    torch.testing.assert_close(R.orientation(torch.tensor([[0.6, 0.0, -0.8]] * 2), flat), torch.tensor([0.36, 0.0]))
    # One joint's velocity changes by 0.02 rad/s in 0.02 s: acceleration 1 rad/s^2 -> 1.
    qd = torch.zeros(1, 12)
    qd_last = qd.clone()
    qd_last[0, 5] = 0.02
    torch.testing.assert_close(R.dof_acc(qd, qd_last, 0.02), torch.tensor([1.0]))
    # Action change (3, 4, 0, ...): L2 norm 5, not 25.
    a_last = torch.zeros(1, 12)
    a = torch.zeros(1, 12)
    a[0, :2] = torch.tensor([3.0, 4.0])
    torch.testing.assert_close(R.action_rate(a, a_last), torch.tensor([5.0]))
    torch.testing.assert_close(R.delta_torques(a, a_last), torch.tensor([25.0]))
    torch.testing.assert_close(R.torques(a), torch.tensor([25.0]))


def test_hip_pos_and_dof_error():
    default = torch.linspace(-1.0, 1.0, 12)
    q = default.clone().unsqueeze(0)
    q[0, [0, 3, 6, 9]] += 0.1  # every hip (FR, FL, RR, RL) off by 0.1 rad
    q[0, 1] += 1.0  # FR thigh off by 1 rad
    # hips: 4 * 0.01 = 0.04; all joints: 0.04 + 1 = 1.04.
    torch.testing.assert_close(R.hip_pos(q, default), torch.tensor([0.04]))
    torch.testing.assert_close(R.dof_error(q, default), torch.tensor([1.04]))


def test_collision_counts_penalized_bodies_over_threshold():
    # 5 bodies, force norms 0.2, 5, 0.05, 0.1 (not > 0.1), 3; penalized: 0, 2, 3 -> only body 0 counts.
    f = torch.zeros(1, 5, 3)
    f[0, :, 2] = torch.tensor([0.2, 5.0, 0.05, 0.1, 3.0])
    mask = torch.tensor([True, False, True, True, False])
    torch.testing.assert_close(R.collision(f, mask), torch.tensor([1.0]))
    torch.testing.assert_close(R.collision(f, torch.ones(5, dtype=torch.bool)), torch.tensor([3.0]))


def test_feet_stumble():
    # |F_xy| = 5 > 4 * |F_z| = 4 -> 1; |F_xy| = 4 is not > 4 -> 0.
    f = torch.zeros(2, 4, 3)
    f[:, :, 2] = 1.0
    f[0, 2, 0] = 5.0
    f[1, :, 0] = 4.0
    torch.testing.assert_close(R.feet_stumble(f), torch.tensor([1.0, 0.0]))


def test_feet_edge_costs_contacting_feet_on_edges_above_gate():
    contact = torch.tensor([[True, True, False, True]] * 4)
    edge = torch.tensor([[True, False, True, True]] * 4)
    # FR (contact, edge) and RL (contact, edge) count: 2 at level 4 > 3; 0 at level 3 (gate is strict).
    levels = torch.tensor([4, 3, 9, 0])
    torch.testing.assert_close(R.feet_edge(contact, edge, levels, 3), torch.tensor([2.0, 0.0, 2.0, 0.0]))
    # Off the edge, or not in contact: 0.
    none = torch.zeros(4, 4, dtype=torch.bool)
    torch.testing.assert_close(R.feet_edge(contact, none, levels, 3), torch.zeros(4))
    torch.testing.assert_close(R.feet_edge(none, edge, levels, 3), torch.zeros(4))
    # The gate is configurable: with min_level 0, level 3 counts too.
    torch.testing.assert_close(R.feet_edge(contact, edge, levels, 0), torch.tensor([2.0, 2.0, 2.0, 0.0]))


def test_handstand_reward():
    c = torch.tensor([0.0, 0.0, -1.0])
    level = [0.0, 0.0, 0.0, 1.0]
    nose_down = [0.0, S, 0.0, S]  # +90 deg pitch: forward axis = -z
    nose_up = [0.0, -S, 0.0, S]
    q = torch.tensor([nose_down, nose_down, level, nose_up])
    w = torch.tensor([1.0, 0.0, 1.0, 1.0])
    # <v_fwd, c> = 1 -> (0.5 + 0.5)^2 = 1; W = 0 -> 0; level: <., c> = 0 -> 0.25; nose up: -1 -> 0.
    torch.testing.assert_close(R.handstand(q, w, c), torch.tensor([1.0, 0.0, 0.25, 0.0]), atol=1e-6, rtol=0)


def _inputs(n: int) -> R.RewardInputs:
    z3 = torch.zeros(n, 3)
    z12 = torch.zeros(n, 12)
    grav = torch.tensor([[0.0, 0.0, -1.0]]).repeat(n, 1)
    return R.RewardInputs(
        target_pos_rel_w=torch.tensor([[5.0, 0.0]]).repeat(n, 1),
        target_yaw=torch.zeros(n),
        yaw=torch.zeros(n),
        v_cmd=torch.full((n,), 0.5),
        base_lin_vel_w=torch.tensor([[0.5, 0.0, 0.0]]).repeat(n, 1),
        base_lin_vel_b=torch.tensor([[0.5, 0.0, 0.0]]).repeat(n, 1),
        base_ang_vel_b=z3.clone(),
        projected_gravity_b=grav,
        is_flat=torch.zeros(n, dtype=torch.bool),
        dof_pos=z12.clone(),
        default_dof_pos=torch.zeros(12),
        dof_vel=z12.clone(),
        last_dof_vel=z12.clone(),
        actions=z12.clone(),
        last_actions=z12.clone(),
        torques=z12.clone(),
        last_torques=z12.clone(),
        body_contact_forces_w=torch.zeros(n, 13, 3),
        penalized_bodies=torch.ones(13, dtype=torch.bool),
        feet_contact_forces_w=torch.zeros(n, 4, 3),
        contact_filt=torch.zeros(n, 4, dtype=torch.bool),
        feet_on_edge=torch.zeros(n, 4, dtype=torch.bool),
        terrain_level=torch.zeros(n, dtype=torch.int64),
    )


def test_registry_matches_scales():
    assert R.REWARD_TERM_NAMES == tuple(f.name for f in dataclasses.fields(RewardScales))
    assert R.NUM_REWARD_TERMS == 16


def test_compute_rewards_total_terms_and_clip():
    cfg = parkour_teacher()
    dt = 0.02
    inp = _inputs(2)
    # Env 1 has its trunk in contact (collision 1): -10 * 0.02 = -0.2 outweighs the tracking reward.
    inp.body_contact_forces_w[1, 0, 2] = 50.0
    out_terms = torch.full((2, R.NUM_REWARD_TERMS), float("nan"))
    total = R.compute_rewards(inp, cfg.effective_rewards, dt, only_positive=False, out_terms=out_terms)
    # Env 0: tracking_goal_vel 1.5 * 0.02 * (0.5 / 0.50001) + tracking_yaw 0.5 * 0.02 * exp(0) = 0.03 + 0.01.
    expected0 = 1.5 * dt * 0.5 / 0.50001 + 0.5 * dt
    torch.testing.assert_close(total, torch.tensor([expected0, expected0 - 0.2]), atol=1e-6, rtol=0)
    k = R.REWARD_TERM_NAMES.index
    torch.testing.assert_close(out_terms[:, k("collision")], torch.tensor([0.0, -0.2]))
    # Skipped terms (scale 0: tracking_base_vel, handstand) are written as 0, and the columns sum to the total.
    assert out_terms[:, k("handstand")].eq(0).all() and out_terms[:, k("tracking_base_vel")].eq(0).all()
    torch.testing.assert_close(out_terms.sum(dim=1), total)
    # only_positive: env 1 is clipped to 0, env 0 unchanged; out_terms keep the unclipped values.
    out = torch.empty(2)
    clipped = R.compute_rewards(inp, cfg.effective_rewards, dt, only_positive=True, out_terms=out_terms, out=out)
    assert clipped is out
    torch.testing.assert_close(clipped, torch.tensor([expected0, 0.0]), atol=1e-6, rtol=0)
    assert out_terms[1].sum() < 0


def test_compute_rewards_handstand_preset():
    from xp_engine.task.config import handstand

    cfg = handstand()
    inp = _inputs(1)
    inp.base_quat_w = torch.tensor([[0.0, S, 0.0, S]])
    inp.stylized_weight = torch.ones(1)
    inp.handstand_dir_w = torch.tensor(cfg.handstand_dir_w)
    out_terms = torch.zeros(1, R.NUM_REWARD_TERMS)
    R.compute_rewards(inp, cfg.effective_rewards, 0.02, True, out_terms)
    # Trunk pointing straight down: 1.0 * 0.02 * 1.
    torch.testing.assert_close(out_terms[0, R.REWARD_TERM_NAMES.index("handstand")], torch.tensor(0.02))


@pytest.mark.parametrize("n", [1, 7])
def test_compute_rewards_shape(n):
    total = R.compute_rewards(_inputs(n), parkour_teacher().effective_rewards, 0.02, True)
    assert total.shape == (n,) and torch.isfinite(total).all()
