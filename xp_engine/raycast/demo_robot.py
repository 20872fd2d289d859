"""A stand-in A1 for the preview and the benchmark: collision shapes from the URDF table and numpy forward kinematics.

The simulator fills ``RobotShapes`` and ``body_q`` from the Newton model; this module only lets the depth camera be
exercised without a simulator. Bodies per env (B = 13): trunk, then for FR, FL, RR, RL: hip, thigh, calf. Each
calf carries its toe sphere (the URDF's fixed toe joint merged), giving S = 17 shapes (shoulder spacers omitted).
"""

from __future__ import annotations

import math

import numpy as np

from xp_engine.raycast.config import RobotShapes, ShapeKind

A1_BODIES_PER_ENV = 13
LEGS = ("FR", "FL", "RR", "RL")
STAND_JOINTS_RAD = {"FR": (-0.1, 0.8, -1.5), "FL": (0.1, 0.8, -1.5), "RR": (-0.1, 1.0, -1.5), "RL": (0.1, 1.0, -1.5)}
"""Default standing pose (hip, thigh, calf) [rad] per leg."""
STAND_HEIGHT_M = 0.30
"""Trunk height above flat ground when standing [m]."""


def _leg_signs(leg: str) -> tuple[float, float]:
    return (1.0 if leg[0] == "F" else -1.0, 1.0 if leg[1] == "L" else -1.0)


def _quat_axis(axis: int, angle_rad: float) -> np.ndarray:
    q = np.zeros(4)
    q[axis] = math.sin(0.5 * angle_rad)
    q[3] = math.cos(0.5 * angle_rad)
    return q


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def _quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    u, w = q[:3], q[3]
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def a1_demo_shapes() -> RobotShapes:
    """The A1 collision primitives of the URDF table (trunk box, hip cylinders, thigh/calf boxes, toe spheres)."""
    rot_x90 = _quat_axis(0, 0.5 * math.pi)
    rot_y90 = _quat_axis(1, 0.5 * math.pi)
    rows = [(0, ShapeKind.BOX, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), (0.1335, 0.097, 0.057))]
    for k in range(4):
        hip, thigh, calf = 1 + 3 * k, 2 + 3 * k, 3 + 3 * k
        rows += [
            (hip, ShapeKind.CYLINDER, (0.0, 0.0, 0.0), rot_x90, (0.046, 0.02, 0.0)),
            (thigh, ShapeKind.BOX, (0.0, 0.0, -0.1), rot_y90, (0.1, 0.01225, 0.017)),
            (calf, ShapeKind.BOX, (0.0, 0.0, -0.1), rot_y90, (0.1, 0.008, 0.008)),
            (calf, ShapeKind.SPHERE, (0.0, 0.0, -0.2), (0.0, 0.0, 0.0, 1.0), (0.02, 0.0, 0.0)),
        ]
    return RobotShapes(
        body_index=np.array([r[0] for r in rows], np.int32),
        kind=np.array([int(r[1]) for r in rows], np.int32),
        pos_b=np.array([r[2] for r in rows], np.float32),
        quat_b=np.array([r[3] for r in rows], np.float32),
        size=np.array([r[4] for r in rows], np.float32),
    )


def a1_body_q(trunk_pos_w: np.ndarray, trunk_yaw_rad: np.ndarray, joints_rad: np.ndarray | None = None) -> np.ndarray:
    """Body poses of N A1s by forward kinematics.

    Args:
        trunk_pos_w: Trunk positions [m], shape [N, 3].
        trunk_yaw_rad: Trunk headings [rad], shape [N] (no roll or pitch).
        joints_rad: (hip, thigh, calf) angles per leg in FR, FL, RR, RL order [rad], shape [N, 4, 3]; default stand.

    Returns:
        body_q [N * 13, 7] float32 (p xyz, q xyzw), env-major, ready for ``wp.array(..., dtype=wp.transform)``.
    """
    trunk_pos_w = np.asarray(trunk_pos_w, np.float64).reshape(-1, 3)
    n = trunk_pos_w.shape[0]
    yaw = np.broadcast_to(np.asarray(trunk_yaw_rad, np.float64), (n,))
    if joints_rad is None:
        joints_rad = np.broadcast_to(np.array([STAND_JOINTS_RAD[leg] for leg in LEGS]), (n, 4, 3))
    out = np.zeros((n, A1_BODIES_PER_ENV, 7), np.float64)
    for e in range(n):
        q_trunk = _quat_axis(2, yaw[e])
        out[e, 0, :3], out[e, 0, 3:] = trunk_pos_w[e], q_trunk
        for k, leg in enumerate(LEGS):
            sx, sy = _leg_signs(leg)
            q_hip_j, q_thigh_j, q_calf_j = joints_rad[e, k]
            p_hip = trunk_pos_w[e] + _quat_rotate(q_trunk, np.array([0.183 * sx, 0.047 * sy, 0.0]))
            q_hip = _quat_mul(q_trunk, _quat_axis(0, q_hip_j))
            p_thigh = p_hip + _quat_rotate(q_hip, np.array([0.0, 0.08505 * sy, 0.0]))
            q_thigh = _quat_mul(q_hip, _quat_axis(1, q_thigh_j))
            p_calf = p_thigh + _quat_rotate(q_thigh, np.array([0.0, 0.0, -0.2]))
            q_calf = _quat_mul(q_thigh, _quat_axis(1, q_calf_j))
            for b, (p, q) in enumerate(((p_hip, q_hip), (p_thigh, q_thigh), (p_calf, q_calf))):
                out[e, 1 + 3 * k + b, :3], out[e, 1 + 3 * k + b, 3:] = p, q
    return out.reshape(n * A1_BODIES_PER_ENV, 7).astype(np.float32)


def raised_front_leg_joints(n: int) -> np.ndarray:
    """Stand pose with the front-right leg swung forward and up, into the camera's view (as when climbing)."""
    joints = np.array([STAND_JOINTS_RAD[leg] for leg in LEGS], np.float64)
    joints[0] = (-0.1, -1.0, -0.8)
    return np.broadcast_to(joints, (n, 4, 3)).copy()
