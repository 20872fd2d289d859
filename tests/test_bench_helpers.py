"""Benchmark helpers that change what is measured: the fallen-robot reset, the spawn points on the map and the
KEY=VALUE argument parser."""

import argparse
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from _common import FallReset, key_value_arg  # noqa: E402

from xp_engine.sim import SimCfg  # noqa: E402
from xp_engine.sim.physics import PhysicsCore  # noqa: E402
from xp_engine.terrain.map import TerrainMap, TerrainType, flat_map  # noqa: E402


def test_fall_reset_puts_back_only_the_fallen_robots():
    """Env 1 tipped on its side and env 2 sunk to 0.1 m over a 0.2 m-high floor are reset to their spawn pose and
    counted; envs 0 and 3 (standing) keep their state."""
    terrain = flat_map(size_m=8.0, cell_m=0.1, height_m=0.2)
    spawn = np.array([[-2.0, -2.0, 0.2], [-2.0, 2.0, 0.2], [2.0, -2.0, 0.2], [2.0, 2.0, 0.2]])
    core = PhysicsCore(SimCfg(num_envs=4, device="cpu"), terrain=terrain, spawn_xyz_m=spawn)
    for _ in range(5):
        core.step()
    s = 2 ** -0.5
    core.root_quat_w[1] = torch.tensor([s, 0.0, 0.0, s])  # 90 degrees of roll
    core.root_pos_w[2, 2] = 0.3  # trunk 0.1 m above the 0.2 m floor
    before = core.joint_q_all.clone()
    fall = FallReset(core, terrain)
    fall()
    assert int(fall.count) == 2
    for e in (0, 3):
        assert torch.equal(core.joint_q_all[e], before[e])
    for e in (1, 2):
        torch.testing.assert_close(core.root_pos_w[e], core.reset_root_pose[e, :3])
        torch.testing.assert_close(core.root_quat_w[e], core.reset_root_pose[e, 3:])
    fall()  # nobody is down now
    assert int(fall.count) == 2


def test_fall_reset_catches_non_finite_state():
    core = PhysicsCore(SimCfg(num_envs=2, device="cpu"))
    core.root_pos_w[0, 0] = float("nan")
    fall = FallReset(core)
    fall()
    assert int(fall.count) == 1 and torch.isfinite(core.root_pos_w).all()


def test_key_value_arguments():
    assert key_value_arg("reduce_contacts=false") == ("reduce_contacts", False)
    assert key_value_arg("max_triangle_pairs=2000000") == ("max_triangle_pairs", 2_000_000)
    assert key_value_arg("broad_phase=sap") == ("broad_phase", "sap")
    with pytest.raises(argparse.ArgumentTypeError, match="KEY=VALUE"):
        key_value_arg("reduce_contacts")


def _course_map(period_m: float = 3.0, pits: bool = True, first_m: float = 1.0) -> TerrainMap:
    """One 17 x 4 m sub-terrain, spawn at the origin, 5 cm cells: every ``period_m`` along x from ``first_m`` a 0.8
    m-deep, 0.5 m-wide gap pit (``pits``), and 1.5 m after its start a 0.3 m-high, 0.1 m-thick hurdle across it."""
    cell = 0.05
    x = -1.0 + cell * np.arange(341) + 1e-6
    y = -2.0 + cell * np.arange(81)
    h = np.zeros((x.size, y.size), np.float32)
    for p in np.arange(first_m, 15.0, period_m):
        if pits:
            h[(x >= p) & (x < p + 0.5)] = -0.8
        h[(x >= p + 1.5) & (x < p + 1.6)] = 0.3
    return TerrainMap(heights_m=h, cell_m=cell, origin_xy_m=(-1.0, -2.0), border_m=0.0, sub_size_m=(17.0, 4.0),
                      spawn_xyz_m=np.zeros((1, 1, 3), np.float32), goals_xyz_m=np.zeros((1, 1, 8, 3), np.float32),
                      type_ids=np.full((1, 1), int(TerrainType.GAP), np.int32), difficulty=np.zeros((1, 1), np.float32))


def _footprint_span_and_lowest(tm, spawn: np.ndarray, init_height_m: float = 0.42):
    from types import SimpleNamespace

    from xp_engine.sim.spawn import A1_MAX_REACH_M, footprint_max_height

    top = footprint_max_height(tm, spawn[:, :2])
    below = SimpleNamespace(heights_m=-tm.heights_m, cell_m=tm.cell_m, origin_xy_m=tm.origin_xy_m)
    return top + footprint_max_height(below, spawn[:, :2]), spawn[:, 2] + init_height_m - A1_MAX_REACH_M - top


def test_spawn_on_map_clear_of_obstacles():
    """``clear=False`` is the bare cell height at any course point (its old draws: a third of them over a pit edge or
    hurdle, reset poses starting inside the terrain); ``clear`` keeps every footprint off the obstacles (span <= 0.12
    m), lifts the pose clear of the terrain under it and still spreads the robots along the course."""
    from physics import CLEAR_FOOTPRINT_RANGE_M, spawn_on_map

    tm = _course_map()
    n = 200
    anywhere = spawn_on_map(tm, n, np.random.default_rng(0), clear=False)
    rng = np.random.default_rng(0)
    rng.integers(0, 1, n), rng.integers(0, 1, n)
    xy = np.stack([rng.uniform(0.0, 14.0, n), rng.uniform(-0.3, 0.3, n)], axis=1)
    np.testing.assert_array_equal(anywhere[:, :2], xy)
    np.testing.assert_array_equal(anywhere[:, 2], tm.height_at(xy))
    span, clearance = _footprint_span_and_lowest(tm, anywhere)
    assert (span > CLEAR_FOOTPRINT_RANGE_M).mean() > 0.3 and (clearance < -0.1).sum() > 10

    clear = spawn_on_map(tm, n, np.random.default_rng(0))
    span, clearance = _footprint_span_and_lowest(tm, clear)
    assert span.max() <= CLEAR_FOOTPRINT_RANGE_M and clearance.min() >= -1e-6
    assert np.all((clear[:, 0] >= 0.0) & (clear[:, 0] <= 14.0)) and np.ptp(clear[:, 0]) > 10.0
    kept = np.all(clear[:, :2] == anywhere[:, :2], axis=1)
    assert 0.1 < kept.mean() < 0.8  # the clear first draws stay, the others are drawn again
    assert not np.any(np.all(clear[:, :2] == 0.0, axis=1))  # none needed the fallback


def test_spawn_on_map_falls_back_to_the_sub_terrain_spawn():
    """With a hurdle every 0.5 m from x = 0.3 m (the footprint is 0.95 m long) no point of the course is clear: every
    robot gets the sub-terrain's spawn point, lifted over the hurdle under its footprint as the env lifts it."""
    from physics import spawn_on_map

    from xp_engine.sim.spawn import A1_MAX_REACH_M

    spawn = spawn_on_map(_course_map(period_m=0.5, pits=False, first_m=-1.2), 16, np.random.default_rng(1), tries=8)
    np.testing.assert_array_equal(spawn[:, :2], np.zeros((16, 2)))
    np.testing.assert_allclose(spawn[:, 2], 0.3 - (0.42 - A1_MAX_REACH_M), atol=1e-6)


def test_clear_spawns_do_not_overflow_where_pit_spawns_do():
    """On the pit-and-hurdle course, trotting with FallReset at the old benchmark capacities (48 contacts, 160 rows per
    world), robots spawned at the bare cell height (trunks in the pits, legs in the walls) overflow; the clear spawns
    never do."""
    from physics import spawn_on_map

    from xp_engine.sim.gaits import trot_targets

    tm = _course_map()
    n = 8
    counts = {}
    for clear in (False, True):
        spawn = spawn_on_map(tm, n, np.random.default_rng(1), clear=clear)
        core = PhysicsCore(SimCfg(num_envs=n, device="cpu", contact_path="probes", nconmax=48, njmax=160),
                           terrain=tm, spawn_xyz_m=spawn)
        fall, default = FallReset(core, tm), core.reset_joint_pos.clone()
        for k in range(5):
            trot_targets(k * core.cfg.policy_dt_s, default, out=core.joint_pos_target)
            core.step()
            fall()
        counts[clear] = core.overflow_count.clone()
    assert int(counts[True].sum()) == 0
    assert int((counts[False] > 0).sum()) >= 2
