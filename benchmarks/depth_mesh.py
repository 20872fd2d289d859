"""The triangle-mesh alternative to the column DDA, measured by ``depth.py --mesh``: the column terrain as a mesh
and a terrain-only render through ``wp.mesh_query_ray`` on its BVH (also a cross-check of the DDA in the tests).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from xp_engine.raycast.rays import camera_ray


def terrain_column_mesh(heights_m: np.ndarray, origin_xy_m, cell_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Triangle mesh of the column terrain: a flat quad per cell top plus a vertical quad at every height jump.

    Returns vertices [V, 3] float32 [m] and triangles [T, 3] int32 (top faces wound counter-clockwise seen from
    above).
    """
    h = np.asarray(heights_m, np.float64)
    nx, ny = h.shape
    x_edges = origin_xy_m[0] + (np.arange(nx + 1) - 0.5) * cell_m
    y_edges = origin_xy_m[1] + (np.arange(ny + 1) - 0.5) * cell_m
    ii, jj = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    ii, jj, hh = ii.ravel(), jj.ravel(), h.ravel()
    corners = [(0, 0), (1, 0), (1, 1), (0, 1)]
    verts = [np.stack([x_edges[ii + a], y_edges[jj + b], hh], -1) for a, b in corners]
    top_v = np.stack(verts, 1).reshape(-1, 3)
    base = 4 * np.arange(nx * ny)
    tris = [np.stack([base, base + 1, base + 2], -1), np.stack([base, base + 2, base + 3], -1)]
    all_v = [top_v]
    count = top_v.shape[0]
    # Walls between x-neighbours (at x_edges[i + 1]) and y-neighbours (at y_edges[j + 1]).
    for axis in (0, 1):
        a = h[:-1, :] if axis == 0 else h[:, :-1]
        b = h[1:, :] if axis == 0 else h[:, 1:]
        wi, wj = np.nonzero(a != b)
        if wi.size == 0:
            continue
        z0 = np.minimum(a[wi, wj], b[wi, wj])
        z1 = np.maximum(a[wi, wj], b[wi, wj])
        if axis == 0:
            x = x_edges[wi + 1]
            p0, p1 = np.stack([x, y_edges[wj]], -1), np.stack([x, y_edges[wj + 1]], -1)
        else:
            y = y_edges[wj + 1]
            p0, p1 = np.stack([x_edges[wi], y], -1), np.stack([x_edges[wi + 1], y], -1)
        quad = np.stack(
            [np.column_stack(pair) for pair in ((p0, z0), (p1, z0), (p1, z1), (p0, z1))], 1
        ).reshape(-1, 3)
        qb = count + 4 * np.arange(wi.size)
        tris += [np.stack([qb, qb + 1, qb + 2], -1), np.stack([qb, qb + 2, qb + 3], -1)]
        all_v.append(quad)
        count += quad.shape[0]
    return np.concatenate(all_v).astype(np.float32), np.concatenate(tris).astype(np.int32)



@wp.kernel
def render_depth_mesh_kernel(
    body_q: wp.array(dtype=wp.transform),
    bodies_per_env: int,
    pitch_rad: wp.array(dtype=float),
    mount_pos_b: wp.vec3,
    focal_px: float,
    far_m: float,
    mesh_id: wp.uint64,
    depth_m: wp.array3d(dtype=float),
):
    """Terrain-only z-depth via ``wp.mesh_query_ray`` on a BVH (the measured alternative to the DDA), dim (N, H, W)."""
    e, row, col = wp.tid()
    height = depth_m.shape[1]
    width = depth_m.shape[2]
    o, d = camera_ray(
        body_q[e * bodies_per_env], mount_pos_b, pitch_rad[e], row, col, focal_px, 0.5 * float(width),
        0.5 * float(height),
    )
    t_hit = far_m
    if wp.isfinite(o) and wp.isfinite(d):
        query = wp.mesh_query_ray(mesh_id, o, d, far_m)
        if query.result:
            t_hit = query.t
    depth_m[e, row, col] = t_hit
