"""Benchmark helpers that change what is measured: the fallen-robot reset and the KEY=VALUE argument parser."""

import argparse
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from _common import FallReset  # noqa: E402
from physics import _key_value  # noqa: E402

from xp_engine.sim import SimCfg  # noqa: E402
from xp_engine.sim.physics import PhysicsCore  # noqa: E402
from xp_engine.terrain.map import flat_map  # noqa: E402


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
    assert _key_value("reduce_contacts=false") == ("reduce_contacts", False)
    assert _key_value("max_triangle_pairs=2000000") == ("max_triangle_pairs", 2_000_000)
    assert _key_value("broad_phase=sap") == ("broad_phase", "sap")
    with pytest.raises(argparse.ArgumentTypeError, match="KEY=VALUE"):
        _key_value("reduce_contacts")
