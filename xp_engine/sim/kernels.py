"""Warp kernels of the physics core, each with a numpy reference beside it.

Layouts (per env ``e``, ``C`` = coords per env, ``D`` = DOFs per env, ``J`` actuated joints, floating base first):
``joint_q[e*C : e*C+7]`` = root position [m] + quaternion (xyzw), ``joint_q[e*C+7 : (e+1)*C]`` = joint angles [rad];
``joint_qd[e*D : e*D+6]`` = root linear [m/s] + angular [rad/s] velocity (world), then joint rates [rad/s].
"""

from __future__ import annotations

import numpy as np
import warp as wp


@wp.kernel
def pd_torque_kernel(
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
    q_target: wp.array2d[float],
    kp_scale: wp.array2d[float],
    kd_scale: wp.array2d[float],
    kp: wp.array[float],
    kd: wp.array[float],
    effort_limit: wp.array[float],
    coords_per_env: int,
    dofs_per_env: int,
    base_coords: int,
    base_dofs: int,
    joint_f: wp.array[float],
    torque: wp.array2d[float],
):
    """tau = kp_scale*kp*(q_target - q) - kd_scale*kd*qd, clipped to +-effort_limit. Launch dim (N, J)."""
    e, j = wp.tid()
    q = joint_q[e * coords_per_env + base_coords + j]
    qd = joint_qd[e * dofs_per_env + base_dofs + j]
    tau = kp_scale[e, j] * kp[j] * (q_target[e, j] - q) - kd_scale[e, j] * kd[j] * qd
    lim = effort_limit[j]
    tau = wp.clamp(tau, -lim, lim)
    joint_f[e * dofs_per_env + base_dofs + j] = tau
    torque[e, j] = tau


def pd_torque_reference(q, qd, q_target, kp_scale, kd_scale, kp, kd, effort_limit):
    """numpy reference of ``pd_torque_kernel`` on (N, J) joint arrays; returns tau (N, J)."""
    n, jn = q.shape
    tau = np.zeros((n, jn))
    for e in range(n):
        for j in range(jn):
            t = kp_scale[e, j] * kp[j] * (q_target[e, j] - q[e, j]) - kd_scale[e, j] * kd[j] * qd[e, j]
            tau[e, j] = min(max(t, -effort_limit[j]), effort_limit[j])
    return tau


@wp.kernel
def masked_reset_kernel(
    env_mask: wp.array[wp.bool],
    root_pose: wp.array2d[float],
    root_vel: wp.array2d[float],
    joint_pos: wp.array2d[float],
    joint_vel: wp.array2d[float],
    coords_per_env: int,
    dofs_per_env: int,
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
    world_mask: wp.array[wp.bool],
):
    """Copy the reset state of every masked env into joint_q/joint_qd; mirror the mask into the world mask.

    root_pose (N, 7) = position [m] + quaternion xyzw, root_vel (N, 6) = linear [m/s] + angular [rad/s] (world),
    joint_pos/joint_vel (N, J). Launch dim N.
    """
    e = wp.tid()
    on = env_mask[e]
    world_mask[e] = on
    if not on:
        return
    for k in range(7):
        joint_q[e * coords_per_env + k] = root_pose[e, k]
    for k in range(6):
        joint_qd[e * dofs_per_env + k] = root_vel[e, k]
    nj = joint_pos.shape[1]
    for j in range(nj):
        joint_q[e * coords_per_env + 7 + j] = joint_pos[e, j]
        joint_qd[e * dofs_per_env + 6 + j] = joint_vel[e, j]


def masked_reset_reference(env_mask, root_pose, root_vel, joint_pos, joint_vel, joint_q, joint_qd):
    """numpy reference of ``masked_reset_kernel`` on (N, C) / (N, D) views; returns new copies."""
    q, qd = joint_q.copy(), joint_qd.copy()
    for e in range(len(env_mask)):
        if env_mask[e]:
            q[e, :7] = root_pose[e]
            qd[e, :6] = root_vel[e]
            q[e, 7:] = joint_pos[e]
            qd[e, 6:] = joint_vel[e]
    return q, qd


@wp.kernel
def foot_positions_kernel(
    body_q: wp.array[wp.transform],
    calf_bodies: wp.array[int],
    bodies_per_env: int,
    foot_offset: wp.vec3,
    foot_pos: wp.array2d[wp.vec3],
):
    """World foot centre [m] = calf pose applied to the toe offset. Launch dim (N, 4)."""
    e, f = wp.tid()
    x = body_q[e * bodies_per_env + calf_bodies[f]]
    foot_pos[e, f] = wp.transform_point(x, foot_offset)


def foot_positions_reference(body_q, calf_bodies, bodies_per_env, foot_offset):
    """numpy reference of ``foot_positions_kernel``; body_q (N*B, 7) xyzw -> (N, 4, 3)."""
    n = body_q.shape[0] // bodies_per_env
    out = np.zeros((n, len(calf_bodies), 3))
    for e in range(n):
        for f, b in enumerate(calf_bodies):
            p = body_q[e * bodies_per_env + b, :3]
            qx, qy, qz, qw = body_q[e * bodies_per_env + b, 3:]
            u = np.array([qx, qy, qz])
            v = np.asarray(foot_offset, dtype=np.float64)
            out[e, f] = p + 2.0 * np.dot(u, v) * u + (qw * qw - np.dot(u, u)) * v + 2.0 * qw * np.cross(u, v)
    return out


UNCONVERGED_BITS = (1 << 9) | (1 << 10)
"""mujoco_warp ``OverflowType.ITERATIONS | LS_ITERATIONS``: the solver or its line search stopped at the iteration
limit. Not a capacity overflow (nothing is dropped); ``PhysicsCore`` checks these values against mujoco_warp."""


@wp.kernel
def count_overflow_kernel(overflow: wp.array[wp.int32], probe_overflow: wp.array[wp.int32], capacity_bits: int,
                          unconverged_bits: int, counts: wp.array[wp.int32], step_counts: wp.array[wp.int32],
                          unconverged: wp.array[wp.int32], unconverged_step: wp.array[wp.int32]):
    """Per world e this substep (launch dim N): ``counts[e]`` and ``step_counts[e]`` += 1 where the solver flagged a
    capacity overflow (``overflow[e] & capacity_bits``) or the probe contacts dropped some of the world's contacts
    (``probe_overflow[e] != 0``; a [1] zero array when there are none); ``unconverged[e]`` and
    ``unconverged_step[e]`` += 1 where it stopped at its iteration limit (``overflow[e] & unconverged_bits``)."""
    e = wp.tid()
    bits = overflow[e]
    dropped = int(0)
    if probe_overflow.shape[0] > e:
        dropped = probe_overflow[e]
    if (bits & capacity_bits) != 0 or dropped != 0:
        counts[e] = counts[e] + 1
        step_counts[e] = step_counts[e] + 1
    if (bits & unconverged_bits) != 0:
        unconverged[e] = unconverged[e] + 1
        unconverged_step[e] = unconverged_step[e] + 1


def count_overflow_reference(overflow, probe_overflow, capacity_bits: int, unconverged_bits: int, counts, step_counts,
                             unconverged, unconverged_step):
    """numpy reference of ``count_overflow_kernel``; returns new (counts, step_counts, unconverged,
    unconverged_step)."""
    bits = np.asarray(overflow, np.int64)
    dropped = np.zeros(len(bits), np.int64)
    po = np.asarray(probe_overflow, np.int64)
    dropped[: min(len(po), len(bits))] = po[: len(bits)]
    cap = ((bits & capacity_bits) != 0) | (dropped != 0)
    unc = (bits & unconverged_bits) != 0
    return (np.asarray(counts) + cap, np.asarray(step_counts) + cap, np.asarray(unconverged) + unc,
            np.asarray(unconverged_step) + unc)
