"""No lost worlds: solver capacity from the worst case, the per-world probe cap, off-grid probes, joint-limit
stiffness, per-step counters and spawn heights (docs/design.md "No lost worlds")."""

import math

import newton
import numpy as np
import pytest
import torch
import warp as wp

from xp_engine.kernels.height_grid import make_height_grid
from xp_engine.kernels.hfield_contacts import cap_per_world_numpy, hfield_probe_contacts, hfield_probe_contacts_numpy
from xp_engine.sim import SimCfg
from xp_engine.sim import kernels as K
from xp_engine.sim.config import LEGACY_CAPACITY
from xp_engine.sim.physics import PhysicsCore
from xp_engine.sim.spawn import A1_MAX_REACH_M, footprint_max_height, spawn_lift_m
from xp_engine.terrain.map import TerrainMap, flat_map


def _with_heights(tm: TerrainMap, h: np.ndarray, spawn=None) -> TerrainMap:
    if spawn is None:
        spawn = tm.spawn_xyz_m
    rows, cols = spawn.shape[:2]
    return TerrainMap(heights_m=h.astype(np.float32), cell_m=tm.cell_m, origin_xy_m=tm.origin_xy_m, border_m=0.0,
                      sub_size_m=tm.sub_size_m, spawn_xyz_m=spawn,
                      goals_xyz_m=np.broadcast_to(tm.goals_xyz_m[:1, :1], (rows, cols) + tm.goals_xyz_m.shape[2:]).copy(),
                      type_ids=np.full((rows, cols), tm.type_ids[0, 0], np.int32),
                      difficulty=np.zeros((rows, cols), np.float32))


def _rough_map(seed=0) -> TerrainMap:
    """6 x 6 m, 5 cm cells, rough +-6 cm in 5 mm steps (the reference's roughness at its largest)."""
    tm = flat_map(size_m=6.0, cell_m=0.05)
    rng = np.random.default_rng(seed)
    return _with_heights(tm, np.round(rng.uniform(-0.06, 0.06, tm.heights_m.shape) / 0.005) * 0.005)


def _quat(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    return [*(a * math.sin(angle / 2)), math.cos(angle / 2)]


# ------------------------------------------------------------------------------------------------- kernels
def test_count_overflow_kernel_matches_reference(device):
    rng = np.random.default_rng(0)
    n = 64
    bits = rng.choice([0, 1, 1 << 9, 1 << 10, (1 << 9) | 1, 1 << 16, 1 << 17, 1 << 5], size=n).astype(np.int32)
    probe = rng.integers(0, 2, n).astype(np.int32)
    start = [rng.integers(0, 5, n).astype(np.int32) for _ in range(4)]
    cap_bits, unc_bits = 0xFFFF & ~K.UNCONVERGED_BITS | (3 << 16), K.UNCONVERGED_BITS
    out = [wp.array(a, dtype=wp.int32, device=device) for a in start]
    wp.launch(K.count_overflow_kernel, dim=n, device=device,
              inputs=[wp.array(bits, dtype=wp.int32, device=device), wp.array(probe, dtype=wp.int32, device=device),
                      cap_bits, unc_bits], outputs=out)
    ref = K.count_overflow_reference(bits, probe, cap_bits, unc_bits, *start)
    for got, want in zip(out, ref):
        np.testing.assert_array_equal(got.numpy(), want)
    # the iteration-limit bits alone are not capacity overflows; a [1] zero probe array means "no probe path"
    only_iter = np.full(4, 1 << 10, np.int32)
    out = [wp.zeros(4, dtype=wp.int32, device=device) for _ in range(4)]
    wp.launch(K.count_overflow_kernel, dim=4, device=device,
              inputs=[wp.array(only_iter, dtype=wp.int32, device=device), wp.zeros(1, dtype=wp.int32, device=device),
                      cap_bits, unc_bits], outputs=out)
    assert [int(a.numpy().sum()) for a in out] == [0, 0, 4, 4]


def _probe_run(device, pts, radius, heights, origin, cell, body, bodies_per_world, max_per_world, worlds):
    n = len(pts)
    probes = {"shape": wp.array(np.arange(n, dtype=np.int32), device=device),
              "body": wp.array(np.asarray(body, np.int32), device=device),
              "local": wp.zeros(n, dtype=wp.vec3, device=device),
              "radius": wp.array(np.asarray(radius, np.float32), device=device)}
    nb = int(max(body)) + 1
    pose = np.zeros((nb, 7), np.float32)
    pose[:, 6] = 1.0
    pose[np.asarray(body), :3] = pts  # one probe per body at the body origin
    contacts = newton.Contacts(4 * n, 0, device=device)
    probe_of = wp.full(4 * n, -1, dtype=wp.int32, device=device)
    wc, wo = wp.zeros(worlds, dtype=wp.int32, device=device), wp.zeros(worlds, dtype=wp.int32, device=device)
    hfield_probe_contacts(wp.array(pose, dtype=wp.transform, device=device), probes,
                          make_height_grid(heights, origin, cell, device=device), 0.01, 99, 0.0, wp.zeros(n, dtype=wp.float32, device=device), contacts, probe_of,
                          wp.zeros(1, dtype=wp.int32, device=device), device, world_count=wc, world_overflow=wo,
                          bodies_per_world=bodies_per_world, max_per_world=max_per_world)
    k = int(contacts.rigid_contact_count.numpy()[0])
    return probe_of.numpy()[:k], wc.numpy(), wo.numpy()


def test_probe_contacts_are_capped_per_world(device):
    """World 0 has 6 toes in the ground, world 1 has 2: with a cap of 4, world 0 keeps 4 (flagged), world 1 both;
    counts and flags match the numpy reference; the kept contacts are among the reference's."""
    h = np.zeros((21, 21), np.float32)
    origin, cell = (-0.5, -0.5), 0.05
    pts = np.array([[-0.3 + 0.1 * k, 0.0, 0.015] for k in range(6)] + [[0.0, 0.3, 0.015], [0.1, 0.3, 0.015]]
                   + [[0.0, -0.3, 0.5]])  # the last one (world 1) is far above the ground
    body = list(range(9))
    world = np.array([0] * 6 + [1] * 3)
    body = [b if w == 0 else 10 + b for b, w in zip(body, world)]  # 10 bodies per world
    radius = np.full(9, 0.02)
    kept, wc, wo = _probe_run(device, pts, radius, h, origin, cell, body, 10, 4, 2)
    ref = hfield_probe_contacts_numpy(pts, radius, h, origin, cell, 0.01)
    count, over = cap_per_world_numpy(ref, world, 4)
    np.testing.assert_array_equal(wc, count)
    np.testing.assert_array_equal(wo, over)
    assert count.tolist() == [6, 2] and over.tolist() == [1, 0]
    kept_world = world[kept]
    assert (kept_world == 0).sum() == 4 and (kept_world == 1).sum() == 2
    assert all(ref[k] is not None for k in kept)
    _, wc, wo = _probe_run(device, pts, radius, h, origin, cell, body, 10, 96, 2)  # uncapped at 96
    assert wo.tolist() == [0, 0] and wc.tolist() == [6, 2]


def test_probe_off_the_grid_gets_no_contact(device):
    """A toe past the grid's edge (where the clamped edge cells used to extend the surface) gets no contact, in the
    kernel and in the reference: there the toe 0.2 m below the edge height read as 0.2 m deep."""
    h = np.zeros((21, 21), np.float32)
    origin, cell = (-0.5, -0.5), 0.05
    pts = np.array([[0.6, 0.0, -0.2], [0.0, -0.8, -0.05], [0.45, 0.0, 0.01]])  # off in x, off in y, on the grid
    radius = np.full(3, 0.02)
    kept, _, _ = _probe_run(device, pts, radius, h, origin, cell, [0, 1, 2], 1 << 30, 1 << 30, 1)
    ref = hfield_probe_contacts_numpy(pts, radius, h, origin, cell, 0.01)
    assert ref[0] is None and ref[1] is None and ref[2] is not None
    assert kept.tolist() == [2]


# ---------------------------------------------------------------------------------------------- capacity
def _obstacle_map() -> TerrainMap:
    """8 x 8 m, 5 cm cells: rough +-6 cm everywhere, a 0.4 m hurdle (x 1.0 .. 1.4), stones in a 0.5 m pit."""
    tm = flat_map(size_m=8.0, cell_m=0.05)
    rng = np.random.default_rng(0)
    h = np.round(rng.uniform(-0.06, 0.06, tm.heights_m.shape) / 0.005) * 0.005
    x = tm.origin_xy_m[0] + np.arange(h.shape[0]) * 0.05
    y = tm.origin_xy_m[1] + np.arange(h.shape[1]) * 0.05
    h[(x >= 1.0) & (x < 1.4), :] = 0.4
    h[(x >= -3.5) & (x < -1.5), :] = -0.5
    for xc in (-3.2, -2.6, -2.0):
        for yc in (-3.0, -1.0, 1.0, 3.0):
            h[np.ix_(np.abs(x - xc) < 0.25, np.abs(y - yc) < 0.5)] = 0.0
    return _with_heights(tm, h)


def _tumbling_robots(cfg_extra, n=16, steps=100, seed=2):
    """``n`` A1s dropped 0.45-1.2 m above the terrain under their footprint (never inside it) at random
    orientations, 3 m/s and 6 rad/s (std), joints at default + U(0, 0.9) rad, random targets; respawned every
    0.5 s. Returns the core and the most constraint rows one world asked for (nefc, rows past njmax included)."""
    tm = _obstacle_map()
    core = PhysicsCore(SimCfg(num_envs=n, device="cpu", **cfg_extra), terrain=tm, spawn_xyz_m=np.zeros((n, 3)))
    rng = np.random.default_rng(seed)
    gen = torch.Generator().manual_seed(seed)
    lo = torch.tensor(core.model.joint_limit_lower.numpy()[6:18])
    hi = torch.tensor(core.model.joint_limit_upper.numpy()[6:18])
    default = torch.tensor(core.cfg.default_joint_pos_rad)
    rows = 0
    for k in range(steps):
        if k % 25 == 0:
            xy = rng.uniform(-3.5, 3.5, (n, 2))
            ax = rng.normal(size=(n, 3))
            ax /= np.linalg.norm(ax, axis=1, keepdims=True)
            ang = rng.uniform(0, math.pi, n)
            core.reset_root_pose[:, :2] = torch.tensor(xy, dtype=torch.float32)
            core.reset_root_pose[:, 2] = torch.tensor(rng.uniform(0.45, 1.2, n) + footprint_max_height(
                tm, xy, (-0.5, 0.5), (-0.5, 0.5)), dtype=torch.float32)
            core.reset_root_pose[:, 3:] = torch.tensor(np.concatenate([ax * np.sin(ang / 2)[:, None],
                                                                       np.cos(ang / 2)[:, None]], 1), dtype=torch.float32)
            vel = rng.normal(size=(n, 6)) * 3.0
            vel[:, 3:] *= 2.0
            core.reset_root_vel[:] = torch.tensor(vel, dtype=torch.float32)
            core.reset_joint_pos[:] = torch.clamp(default + 0.9 * torch.rand(n, 12, generator=gen), lo, hi)
            core.reset_mask[:] = True
            core.reset()
            core.reset_mask[:] = False
        core.joint_pos_target[:] = default + 0.3 * (2 * torch.rand(n, 12, generator=gen) - 1)
        core.step()
        rows = max(rows, int(core.solver.mjw_data.nefc.numpy().max()))
    return core, rows


def test_tumbling_robots_overflow_the_legacy_capacity_and_fit_the_new():
    """Robots landing at speed on rough ground, hurdles and stones need more constraint rows than the old njmax=160
    (the solver drops rows: capacity overflows counted); the worst-case sizing (nconmax 96 contacts x 4 pyramid
    rows + 12 limit rows = 396) with the per-world probe cap holds them all, and no world diverges."""
    legacy, rows = _tumbling_robots(dict(LEGACY_CAPACITY, joint_limit_solref=None))
    assert legacy.njmax == 160
    assert rows > 160, rows
    assert int(legacy.overflow_count.sum()) > 0
    new, rows = _tumbling_robots({})
    assert new.njmax == 96 * 4 + 12 == 396 and new.limited_dofs_per_env == 12
    assert rows <= new.njmax, rows
    assert int(new.overflow_count.sum()) == 0
    assert torch.isfinite(new.joint_qd_all).all() and float(new.joint_qd_all.abs().max()) < 1e3


def test_njmax_is_sized_from_the_worst_case():
    assert SimCfg().resolved_njmax(12) == 96 * 4 + 12
    assert SimCfg(cone="elliptic").resolved_njmax(12) == 96 * 3 + 12
    assert SimCfg(njmax=200).resolved_njmax(12) == 200
    with pytest.raises(ValueError, match="njmax"):
        SimCfg(njmax=0)
    with pytest.raises(ValueError, match="nconmax"):
        SimCfg(nconmax=0)
    with pytest.raises(ValueError, match="joint_limit_solref"):
        SimCfg(joint_limit_solref=(0.01,))


# ------------------------------------------------------------------------------------------- joint limits
def _calf_past_limit(solref, violations_rad=(0.1, 0.5)):
    """Robots in free flight, FR calf this far past its upper limit, PD pulling to the default pose: max |qd| over
    40 ms (8 substeps) per robot."""
    n = len(violations_rad)
    core = PhysicsCore(SimCfg(num_envs=n, device="cpu", decimation=1, joint_limit_solref=solref), terrain=None,
                       spawn_xyz_m=np.array([[3.0 * e, 0.0, 5.0] for e in range(n)]))
    upper = float(core.model.joint_limit_upper.numpy()[8])
    core.reset_joint_pos[:, 2] = torch.tensor([upper + v for v in violations_rad])
    core.reset_mask[:] = True
    core.reset()
    core.reset_mask[:] = False
    core.joint_pos_target[:] = torch.tensor(core.cfg.default_joint_pos_rad)
    peak = torch.zeros(n)
    for _ in range(8):
        core.step()
        peak = torch.maximum(peak, torch.nan_to_num(core.joint_qd_all.abs().max(dim=1).values, nan=float("inf")))
    return core, peak


def test_joint_limits_are_critically_damped_and_do_not_diverge():
    """Newton's conversion of the force-space limit gains (ke 1e4, kd 10) makes the calf limit an underdamped spring:
    a calf 0.5 rad past it is thrown across its range and diverges (|qd| > 1e3 rad/s) within 40 ms. The default
    (0.01 s, 1.0) returns it to the default pose."""
    old, peak_old = _calf_past_limit(None)
    solref = old.solver.mjw_model.jnt_solref.numpy()[0]
    assert solref[3, 1] < 0.3  # calf: damping ratio 0.24
    assert float(peak_old[1]) > 1e3, peak_old
    new, peak_new = _calf_past_limit((0.01, 1.0))
    np.testing.assert_allclose(new.solver.mjw_model.jnt_solref.numpy()[0, 1:], [[0.01, 1.0]] * 12, rtol=1e-6)
    assert float(peak_new.max()) < 100.0, peak_new
    assert torch.isfinite(new.joint_q_all).all()


# ---------------------------------------------------------------------------------------------- counters
def test_per_step_counters_restart_each_step_and_totals_accumulate():
    core, _ = _tumbling_robots(dict(LEGACY_CAPACITY), steps=40)
    seen = 0
    for _ in range(20):
        before = core.overflow_count.clone()
        core.step()
        assert torch.equal(core.overflow_count - before, core.overflow_step)
        assert int(core.overflow_step.max()) <= core.cfg.decimation
        seen += int(core.overflow_step.sum())
    assert seen > 0


# ------------------------------------------------------------------------------------------------- spawn
def test_spawn_lift_keeps_the_reset_pose_above_the_terrain():
    """A 0.1 m stone under the footprint of one spawn: the spawn is lifted so the lowest point the reset pose can
    reach clears it; the spawn on rough ground whose bumps stay below that point is not lifted; with the lift, the
    lowest collider of every sampled reset pose (default + U(0, 0.9) rad, clipped) is above the terrain under it."""
    tm = flat_map(size_m=6.0, cell_m=0.05)
    h = tm.heights_m.copy()
    x = tm.origin_xy_m[0] + np.arange(h.shape[0]) * 0.05
    y = tm.origin_xy_m[1] + np.arange(h.shape[1]) * 0.05
    h[np.ix_((x > 1.05) & (x < 1.25), np.abs(y) < 0.2)] = 0.1  # under the front legs of the spawn at (1, 0)
    h[np.ix_(x < -1.0, np.abs(y) < 2.0)] = 0.03  # a low platform for the spawn at (-2, 0)
    spawn = np.array([[[1.0, 0.0, 0.0], [-2.0, 0.0, 0.0]]], np.float32)
    tm = _with_heights(tm, h, spawn=spawn)
    lift = spawn_lift_m(tm, 0.42)
    lowest = 0.42 - A1_MAX_REACH_M
    assert abs(lowest - 0.041) < 1e-3
    np.testing.assert_allclose(lift, [[0.1 - lowest, 0.0]], atol=1e-6)
    assert float(footprint_max_height(tm, spawn[0, 1, :2])) == pytest.approx(0.03)
    n = 32
    core = PhysicsCore(SimCfg(num_envs=n, device="cpu"), terrain=tm, spawn_xyz_m=np.zeros((n, 3)))
    lo = torch.tensor(core.model.joint_limit_lower.numpy()[6:18])
    hi = torch.tensor(core.model.joint_limit_upper.numpy()[6:18])
    gen = torch.Generator().manual_seed(0)
    q0 = torch.clamp(torch.tensor(core.cfg.default_joint_pos_rad) + 0.9 * torch.rand(n, 12, generator=gen), lo, hi)
    q0[0] = torch.clamp(torch.tensor(core.cfg.default_joint_pos_rad) + torch.tensor([0.0, -1.0, 0.9] * 4), lo, hi)
    for old in (True, False):
        root = torch.tensor([1.0, 0.0, 0.42 + (0.0 if old else float(lift[0, 0]))])
        core.reset_root_pose[:, :3] = root
        core.reset_root_pose[:, 3:] = torch.tensor([0.0, 0.0, 0.0, 1.0])
        core.reset_joint_pos[:] = q0
        core.reset_mask[:] = True
        core.reset()
        core.reset_mask[:] = False
        pc = core.probe_contacts
        bq = core.state_0.body_q.numpy()
        body, local, radius = pc.probes["body"].numpy(), pc.probes["local"].numpy(), pc.probes["radius"].numpy()
        from xp_engine.kernels.hfield_contacts import _quat_rotate_np

        world = bq[body, :3] + _quat_rotate_np(bq[body, 3:], local.astype(np.float64))
        clearance = world[:, 2] - radius - tm.height_at(world[:, :2])
        if old:
            assert clearance.min() < 0.0  # the reference's 0.42 m puts a toe inside the stone
        else:
            assert clearance.min() > 0.0, clearance.min()
