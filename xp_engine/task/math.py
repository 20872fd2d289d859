"""Quaternion and angle helpers for ``(x, y, z, w)`` quaternions (Warp / Newton order).

All functions broadcast over leading dimensions: ``q`` is ``[..., 4]``, vectors are ``[..., 3]``. Quaternions
are assumed unit length. Angles are in radians.
"""

from __future__ import annotations

import math

import torch

__all__ = [
    "euler_xyz_from_quat",
    "forward_axis_w",
    "projected_gravity_b",
    "quat_rotate",
    "quat_rotate_inv",
    "wrap_to_pi",
    "yaw_from_quat",
]


def quat_rotate(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate ``v`` by ``q`` (body -> world when ``q`` is the body orientation).

    Args:
        q: Unit quaternion ``(x, y, z, w)``, shape [..., 4].
        v: Vector, shape [..., 3].

    Returns:
        ``R(q) v``, shape [..., 3].
    """
    qv = q[..., :3]
    w = q[..., 3:4]
    # v' = v + 2w (qv x v) + 2 qv x (qv x v), written with t = 2 (qv x v).
    t = 2.0 * torch.linalg.cross(qv, v, dim=-1)
    return v + w * t + torch.linalg.cross(qv, t, dim=-1)


def quat_rotate_inv(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate ``v`` by the inverse of ``q`` (world -> body when ``q`` is the body orientation).

    Args:
        q: Unit quaternion ``(x, y, z, w)``, shape [..., 4].
        v: Vector, shape [..., 3].

    Returns:
        ``R(q)^T v``, shape [..., 3].
    """
    qv = -q[..., :3]
    w = q[..., 3:4]
    t = 2.0 * torch.linalg.cross(qv, v, dim=-1)
    return v + w * t + torch.linalg.cross(qv, t, dim=-1)


def euler_xyz_from_quat(q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Roll, pitch, yaw of ``q`` (``R = Rz(yaw) Ry(pitch) Rx(roll)``), as the reference's ``euler_from_quaternion``.

    Args:
        q: Unit quaternion ``(x, y, z, w)``, shape [..., 4].

    Returns:
        ``(roll, pitch, yaw)`` [rad], each shape [...]; roll, yaw in [-pi, pi], pitch in [-pi/2, pi/2].
    """
    x, y, z, w = q.unbind(-1)
    roll = torch.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = torch.asin(torch.clamp(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = torch.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def yaw_from_quat(q: torch.Tensor) -> torch.Tensor:
    """Yaw [rad] in [-pi, pi] of ``q`` (the heading of the body x axis projected on the world xy plane), shape [...]."""
    x, y, z, w = q.unbind(-1)
    return torch.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def projected_gravity_b(q: torch.Tensor) -> torch.Tensor:
    """Unit gravity direction ``(0, 0, -1)`` expressed in the body frame, shape [..., 3].

    Equals ``quat_rotate_inv(q, (0, 0, -1))``: minus the third row of ``R(q)``, in closed form.
    """
    x, y, z, w = q.unbind(-1)
    return torch.stack(
        (
            -2.0 * (x * z - w * y),
            -2.0 * (y * z + w * x),
            -(1.0 - 2.0 * (x * x + y * y)),
        ),
        dim=-1,
    )


def forward_axis_w(q: torch.Tensor) -> torch.Tensor:
    """The body +x (forward) axis expressed in the world frame, shape [..., 3].

    Equals ``quat_rotate(q, (1, 0, 0))``: the first column of ``R(q)``, in closed form.
    """
    x, y, z, w = q.unbind(-1)
    return torch.stack(
        (
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y + w * z),
            2.0 * (x * z - w * y),
        ),
        dim=-1,
    )


def wrap_to_pi(a: torch.Tensor) -> torch.Tensor:
    """Wrap angles [rad] to [-pi, pi) (same shape as ``a``)."""
    return torch.remainder(a + math.pi, 2.0 * math.pi) - math.pi
