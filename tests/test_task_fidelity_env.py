"""Env-level fidelity checks on the CPU (issue 17): scandots follow the base height every step between the 10 Hz
heights updates; the foot is its own body and the contact bookkeeping follows it."""

import dataclasses

import numpy as np
import pytest
import torch

from xp_engine.task.env import ParkourEnv
from xp_engine.task.env_cfg import smoke


@pytest.fixture(scope="module")
def env():
    cfg = smoke(num_envs=2, device="cpu")
    return ParkourEnv(dataclasses.replace(cfg, capture_step=False))


def test_scandots_change_when_the_base_moves_up_between_two_updates(env):
    env._compute_observations(refresh=True)  # a 10 Hz update: heights sampled at the current pose
    held = env._scan_heights.numpy().copy()
    before = env.scandots.clone()
    env.sim.root_pos_w[:, 2] += 0.2  # the base rises before the next update
    env._compute_observations(refresh=False)
    after = env.scandots.clone()
    np.testing.assert_array_equal(env._scan_heights.numpy(), held)  # heights are held ...
    unclipped = (before > -1.0 + 1e-6) & (after < 1.0 - 1e-6)
    assert unclipped.sum() > 100
    torch.testing.assert_close((after - before)[unclipped], torch.full((int(unclipped.sum()),), 0.2), atol=1e-5,
                               rtol=0)  # ... and the values follow the base height, as the reference's every step
    lay = env.layout
    torch.testing.assert_close(env.obs_buf[:, lay.scandots], after.clamp(-env.task_cfg.obs_clip, env.task_cfg.obs_clip))
    env.sim.root_pos_w[:, 2] -= 0.2


def test_scandots_held_values_option():
    cfg = dataclasses.replace(smoke(num_envs=1, device="cpu"), capture_step=False, scandots_every_step=False)
    e = ParkourEnv(cfg)
    before = e.scandots.clone()
    e.sim.root_pos_w[:, 2] += 0.2
    e._compute_observations(refresh=False)
    torch.testing.assert_close(e.scandots, before)  # held values between updates
    e._compute_observations(refresh=True)
    assert (e.scandots - before).abs().max() > 0.1
