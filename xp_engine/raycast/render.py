"""The depth render: one launch per frame, every pixel of every env against the terrain columns and the robot's
own shapes, with a slow numpy reference.

A ray's terrain hit comes from the DDA of ``dda`` (two-level by default); its shape hits from ``shapes``, after a
bounding-sphere cull. A ray that starts inside one of the robot's shapes ignores that shape (as a back-face-culling
rasterizer would). Misses read ``far``. Depth images are float32 [m], shape [N, H, W], z-depth.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from xp_engine.kernels.height_grid import HeightGrid
from xp_engine.raycast.dda import ray_terrain_blocks, ray_terrain_columns, ray_terrain_columns_reference
from xp_engine.raycast.rays import camera_ray, camera_rays_reference, quat_to_matrix
from xp_engine.raycast.shapes import ray_shape_exact_reference, ray_shape_local


@wp.kernel
def render_depth_kernel(
    body_q: wp.array(dtype=wp.transform),
    bodies_per_env: int,
    pitch_rad: wp.array(dtype=float),
    env_mask: wp.array(dtype=int),
    mount_pos_b: wp.vec3,
    focal_px: float,
    near_m: float,
    far_m: float,
    grid: HeightGrid,
    block_top_m: wp.array2d(dtype=float),
    block_cells: int,
    two_level: int,
    env_top_m: wp.array(dtype=float),
    shape_count: int,
    shape_kind: wp.array(dtype=int),
    shape_size: wp.array(dtype=wp.vec3),
    shape_bound_m: wp.array(dtype=float),
    shape_q_w: wp.array(dtype=wp.transform),
    shape_ok: wp.array(dtype=int),
    depth_m: wp.array3d(dtype=float),
):
    """Z-depth [m] of every pixel of every masked env, dim (N, H, W), into ``depth_m`` [N, H, W].

    ``env_top_m`` [N] bounds the terrain height within the camera's reach (``env_top_kernel``); rays are clipped to
    the slab below it before the DDA starts. ``two_level`` != 0 traverses ``block_top_m`` blocks first
    (``ray_terrain_blocks``), else cells only. ``shape_count`` = 0 renders the terrain only. Envs with
    ``env_mask[e] == 0`` are left untouched. A non-finite camera pose (diverged env) reads ``far_m`` everywhere.
    """
    e, row, col = wp.tid()
    if env_mask[e] == 0:
        return
    height = depth_m.shape[1]
    width = depth_m.shape[2]
    o, d = camera_ray(
        body_q[e * bodies_per_env], mount_pos_b, pitch_rad[e], row, col, focal_px, 0.5 * float(width),
        0.5 * float(height),
    )
    if not (wp.isfinite(o) and wp.isfinite(d)):
        depth_m[e, row, col] = far_m
        return
    t_hit = far_m
    t = float(-1.0)
    if two_level != 0:
        t = ray_terrain_blocks(grid, block_top_m, block_cells, env_top_m[e], o, d, near_m, far_m)
    else:
        t = ray_terrain_columns(grid, env_top_m[e], o, d, near_m, far_m)
    if t >= 0.0:
        t_hit = t
    dd = wp.dot(d, d)
    inv_len = 1.0 / wp.sqrt(dd)
    for s in range(shape_count):
        k = e * shape_count + s
        if shape_ok[k] == 0:
            continue
        xf = shape_q_w[k]
        p = wp.transform_get_translation(xf)
        # Bounding-sphere cull: skip shapes the ray passes by, or that lie wholly behind near / beyond t_hit.
        w = p - o
        t_c = wp.dot(w, d) / dd
        radius = shape_bound_m[s]
        if wp.length_sq(w) - t_c * t_c * dd > radius * radius:
            continue
        if t_c - radius * inv_len > t_hit or t_c + radius * inv_len < near_m:
            continue
        q = wp.transform_get_rotation(xf)
        t = ray_shape_local(shape_kind[s], wp.quat_rotate_inv(q, o - p), wp.quat_rotate_inv(q, d), shape_size[s])
        if t >= near_m and t < t_hit:
            t_hit = t
    depth_m[e, row, col] = t_hit


def render_depth_reference(
    body_q: np.ndarray, bodies_per_env: int, pitch_rad: np.ndarray, *, width: int, height: int, fov_deg: float,
    mount_pos_b, near_m: float, far_m: float, heights_m: np.ndarray, origin_xy_m, cell_m: float,
    shapes=None,
) -> np.ndarray:
    """Reference of ``render_depth_kernel`` (slow loops): body_q [N * B, 7] (p, q xyzw) -> z-depth [N, H, W] [m]."""
    n = pitch_rad.shape[0]
    out = np.full((n, height, width), far_m)
    for e in range(n):
        trunk = body_q[e * bodies_per_env]
        origin, dirs = camera_rays_reference(trunk[:3], trunk[3:], mount_pos_b, pitch_rad[e], width, height, fov_deg)
        if not (np.all(np.isfinite(origin)) and np.all(np.isfinite(dirs))):
            continue
        poses = []
        if shapes is not None:
            for s in range(shapes.count):
                body = body_q[e * bodies_per_env + shapes.body_index[s]]
                rot_b = quat_to_matrix(body[3:])
                poses.append((body[:3] + rot_b @ shapes.pos_b[s], rot_b @ quat_to_matrix(shapes.quat_b[s])))
        for r in range(height):
            for c in range(width):
                d = dirs[r, c]
                t = ray_terrain_columns_reference(heights_m, origin_xy_m, cell_m, origin, d, near_m, far_m)
                best = t if t >= 0.0 else far_m
                for s, (p, rot) in enumerate(poses):
                    t = ray_shape_exact_reference(int(shapes.kind[s]), rot.T @ (origin - p), rot.T @ d, shapes.size[s])
                    if near_m <= t < best:
                        best = t
                out[e, r, c] = best
    return out

