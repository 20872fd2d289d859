"""Base-state kernel vs its numpy reference, hand values, and the torch math it replaces."""

import math

import numpy as np
import pytest
import torch
import warp as wp

from xp_engine.kernels.base_state import BASE_STATE_DIM, base_state, base_state_reference
from xp_engine.task.math import euler_xyz_from_quat, projected_gravity_b, quat_rotate_inv

S = math.sqrt(0.5)


def _run(q: np.ndarray, qd: np.ndarray, device: str) -> np.ndarray:
    out = wp.zeros((q.shape[0], BASE_STATE_DIM), dtype=wp.float32, device=device)
    base_state(wp.array(q, dtype=wp.float32, device=device), wp.array(qd, dtype=wp.float32, device=device), out)
    return out.numpy()


def _random_state(n: int, seed: int, coords: int = 19, dofs: int = 18) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, coords)).astype(np.float32)
    quat = rng.normal(size=(n, 4))
    q[:, 3:7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    qd = rng.normal(scale=2.0, size=(n, dofs)).astype(np.float32)
    return q, qd


@pytest.mark.parametrize("seed", [0, 3])
def test_matches_numpy_reference(device, seed):
    q, qd = _random_state(257, seed)
    np.testing.assert_allclose(_run(q, qd, device), base_state_reference(q, qd), atol=2e-5, rtol=0)


def test_hand_values(device):
    # yaw +90 deg, moving along world +x at 1 m/s, spinning about world z at 2 rad/s
    q = np.zeros((2, 19), np.float32)
    qd = np.zeros((2, 18), np.float32)
    q[0, 3:7] = (0.0, 0.0, S, S)
    qd[0, 0], qd[0, 5] = 1.0, 2.0
    q[1, 3:7] = (S, 0.0, 0.0, S)  # roll +90 deg: gravity along -y of the body
    out = _run(q, qd, device)
    np.testing.assert_allclose(out[0], [0, 0, math.pi / 2, 0, -1, 0, 0, 0, 2, 0, 0, -1], atol=1e-6)
    np.testing.assert_allclose(out[1], [math.pi / 2, 0, 0, 0, 0, 0, 0, 0, 0, 0, -1, 0], atol=1e-6)


def test_matches_torch_math():
    q, qd = _random_state(64, 11)
    out = torch.from_numpy(_run(q, qd, "cpu"))
    tq, tqd = torch.from_numpy(q[:, 3:7]), torch.from_numpy(qd)
    roll, pitch, yaw = euler_xyz_from_quat(tq)
    expected = torch.cat([torch.stack([roll, pitch, yaw], 1), quat_rotate_inv(tq, tqd[:, :3]),
                          quat_rotate_inv(tq, tqd[:, 3:6]), projected_gravity_b(tq)], 1)
    torch.testing.assert_close(out, expected, atol=2e-5, rtol=0)


def test_nan_row_stays_in_its_env(device):
    q, qd = _random_state(3, 5)
    q[1, 3] = np.nan
    out = _run(q, qd, device)
    assert np.isnan(out[1]).any()
    assert np.isfinite(out[[0, 2]]).all()


def test_bad_shapes_name_the_field():
    q, qd = _random_state(4, 0)
    out = wp.zeros((4, BASE_STATE_DIM), dtype=wp.float32)
    with pytest.raises(ValueError, match="joint_q"):
        base_state(wp.array(q[:, :5]), wp.array(qd), out)
    with pytest.raises(ValueError, match="joint_qd"):
        base_state(wp.array(q), wp.array(qd[:3]), out)
    with pytest.raises(ValueError, match="out"):
        base_state(wp.array(q), wp.array(qd), wp.zeros((4, 9), dtype=wp.float32))
