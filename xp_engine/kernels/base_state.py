"""Base state in the body frame for N robots, in one launch (Warp kernel + numpy reference).

Reads the free-joint coordinates of each env (``joint_q`` [N, C]: pos xyz, quat xyzw, joints...; ``joint_qd``
[N, D]: lin vel xyz (world), ang vel xyz (world), joints...) and writes one row of ``BASE_STATE_DIM`` floats:

    =====  ===============================================  =======
    col    value                                            unit
    =====  ===============================================  =======
    0      roll  (R = Rz(yaw) Ry(pitch) Rx(roll))           rad
    1      pitch, in [-pi/2, pi/2]                          rad
    2      yaw, in [-pi, pi]                                rad
    3:6    base linear velocity, base frame (R^T v_w)       m/s
    6:9    base angular velocity, base frame (R^T w_w)      rad/s
    9:12   gravity direction (0, 0, -1) in the base frame   unit
    =====  ===============================================  =======

It replaces some fifty small torch kernels of the same math (``xp_engine.task.math``) per call; the env reads
the columns as torch views. NaN coordinates give NaN rows (the env resets such envs).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from xp_engine.kernels.common import check_array

BASE_STATE_DIM = 12
ROLL, PITCH, YAW = 0, 1, 2
LIN_VEL_B = slice(3, 6)
ANG_VEL_B = slice(6, 9)
GRAVITY_B = slice(9, 12)


@wp.kernel
def _base_state_kernel(joint_q: wp.array2d[float], joint_qd: wp.array2d[float], out: wp.array2d[float]):
    e = wp.tid()
    x = joint_q[e, 3]
    y = joint_q[e, 4]
    z = joint_q[e, 5]
    w = joint_q[e, 6]
    out[e, 0] = wp.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    out[e, 1] = wp.asin(wp.clamp(2.0 * (w * y - z * x), -1.0, 1.0))
    out[e, 2] = wp.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    q = wp.quat(x, y, z, w)
    v = wp.quat_rotate_inv(q, wp.vec3(joint_qd[e, 0], joint_qd[e, 1], joint_qd[e, 2]))
    om = wp.quat_rotate_inv(q, wp.vec3(joint_qd[e, 3], joint_qd[e, 4], joint_qd[e, 5]))
    g = wp.quat_rotate_inv(q, wp.vec3(0.0, 0.0, -1.0))
    for k in range(3):
        out[e, 3 + k] = v[k]
        out[e, 6 + k] = om[k]
        out[e, 9 + k] = g[k]


def base_state(joint_q: wp.array, joint_qd: wp.array, out: wp.array) -> None:
    """Write the base state of every env into ``out``.

    Args:
        joint_q: Joint coordinates [N, C] float32, C >= 7 (free joint first: pos xyz [m], quat xyzw).
        joint_qd: Joint velocities [N, D] float32, D >= 6 (lin vel xyz [m/s], ang vel xyz [rad/s], world frame).
        out: Caller-owned [N, 12] float32 (layout in the module docstring).
    """
    n = joint_q.shape[0]
    if joint_q.ndim != 2 or joint_q.shape[1] < 7:
        raise ValueError(f"joint_q must be [N, C>=7] (free-joint pose first), got shape {joint_q.shape}")
    if joint_qd.ndim != 2 or joint_qd.shape[0] != n or joint_qd.shape[1] < 6:
        raise ValueError(f"joint_qd must be [{n}, D>=6] (free-joint velocity first), got shape {joint_qd.shape}")
    check_array(out, "out", wp.float32, (n, BASE_STATE_DIM), joint_q.device)
    wp.launch(_base_state_kernel, dim=n, inputs=[joint_q, joint_qd], outputs=[out], device=joint_q.device)


def _rotate_inv(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(q)^T v for one unit quaternion (x, y, z, w), from the rotation matrix."""
    x, y, z, w = q
    r = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])
    return r.T @ v


def base_state_reference(joint_q: np.ndarray, joint_qd: np.ndarray) -> np.ndarray:
    """Numpy reference of ``base_state`` (a loop over envs, float64): [N, 12]."""
    joint_q, joint_qd = np.asarray(joint_q, np.float64), np.asarray(joint_qd, np.float64)
    out = np.zeros((joint_q.shape[0], BASE_STATE_DIM))
    for e in range(joint_q.shape[0]):
        q = joint_q[e, 3:7]
        x, y, z, w = q
        out[e, ROLL] = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        out[e, PITCH] = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
        out[e, YAW] = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        out[e, LIN_VEL_B] = _rotate_inv(q, joint_qd[e, 0:3])
        out[e, ANG_VEL_B] = _rotate_inv(q, joint_qd[e, 3:6])
        out[e, GRAVITY_B] = _rotate_inv(q, np.array([0.0, 0.0, -1.0]))
    return out
