"""Quaternion helpers (xyzw) against hand values and against each other."""

import math

import pytest
import torch

from xp_engine.task.math import (
    euler_xyz_from_quat,
    forward_axis_w,
    projected_gravity_b,
    quat_rotate,
    quat_rotate_inv,
    wrap_to_pi,
    yaw_from_quat,
)

S = math.sqrt(0.5)
YAW90 = torch.tensor([[0.0, 0.0, S, S]])  # +90 deg about z, xyzw
PITCH90 = torch.tensor([[0.0, S, 0.0, S]])  # +90 deg about y: nose down (x -> -z)
ROLL90 = torch.tensor([[S, 0.0, 0.0, S]])  # +90 deg about x: y -> z


@pytest.mark.parametrize(
    "name, q, v, expected",
    [
        ("identity", torch.tensor([[0.0, 0.0, 0.0, 1.0]]), [1.0, 2.0, 3.0], [1.0, 2.0, 3.0]),
        ("yaw90 x->y", YAW90, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ("yaw90 y->-x", YAW90, [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]),
        ("pitch90 x->-z", PITCH90, [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]),
        ("roll90 y->z", ROLL90, [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
    ],
)
def test_quat_rotate_hand_values(name, q, v, expected):
    out = quat_rotate(q, torch.tensor([v]))
    torch.testing.assert_close(out, torch.tensor([expected]), atol=1e-6, rtol=0)
    # The inverse rotation takes it back.
    torch.testing.assert_close(quat_rotate_inv(q, out), torch.tensor([v]), atol=1e-6, rtol=0)


def test_yaw90_world_x_is_body_minus_y():
    # A body yawed +90 deg sees the world +x axis along its own -y.
    torch.testing.assert_close(
        quat_rotate_inv(YAW90, torch.tensor([[1.0, 0.0, 0.0]])), torch.tensor([[0.0, -1.0, 0.0]])
    )


def test_euler_hand_values():
    for q, expected in ((YAW90, (0.0, 0.0, math.pi / 2)), (ROLL90, (math.pi / 2, 0.0, 0.0))):
        r, p, y = euler_xyz_from_quat(q)
        torch.testing.assert_close(torch.stack([r, p, y], -1), torch.tensor([expected]), atol=1e-6, rtol=0)
    # 30 deg pitch (pitch90 clamps asin at the pole, so use a regular angle).
    h = math.radians(30) / 2
    r, p, y = euler_xyz_from_quat(torch.tensor([[0.0, math.sin(h), 0.0, math.cos(h)]]))
    torch.testing.assert_close(p, torch.tensor([math.radians(30)]))
    torch.testing.assert_close(yaw_from_quat(YAW90), torch.tensor([math.pi / 2]))


def test_closed_forms_match_rotations():
    g = torch.Generator().manual_seed(0)
    q = torch.randn(64, 4, generator=g)
    q = q / q.norm(dim=-1, keepdim=True)
    ez = torch.tensor([0.0, 0.0, -1.0]).expand(64, 3)
    ex = torch.tensor([1.0, 0.0, 0.0]).expand(64, 3)
    torch.testing.assert_close(projected_gravity_b(q), quat_rotate_inv(q, ez), atol=1e-6, rtol=0)
    torch.testing.assert_close(forward_axis_w(q), quat_rotate(q, ex), atol=1e-6, rtol=0)
    # Euler angles rebuild the same yaw as yaw_from_quat.
    torch.testing.assert_close(euler_xyz_from_quat(q)[2], yaw_from_quat(q))


def test_projected_gravity_level_and_rolled():
    torch.testing.assert_close(
        projected_gravity_b(torch.tensor([[0.0, 0.0, 0.0, 1.0]])), torch.tensor([[0.0, 0.0, -1.0]])
    )
    # Rolled +90 deg (left side up... y -> z): gravity appears along body -y.
    torch.testing.assert_close(projected_gravity_b(ROLL90), torch.tensor([[0.0, -1.0, 0.0]]), atol=1e-6, rtol=0)


def test_wrap_to_pi():
    a = torch.tensor([0.0, 3 * math.pi / 2, -3 * math.pi / 2, 7.0, -7.0, 2 * math.pi])
    expected = torch.tensor([0.0, -math.pi / 2, math.pi / 2, 7.0 - 2 * math.pi, -7.0 + 2 * math.pi, 0.0])
    out = wrap_to_pi(a)
    torch.testing.assert_close(out, expected, atol=1e-5, rtol=0)
    assert bool(((out >= -math.pi) & (out < math.pi)).all())
