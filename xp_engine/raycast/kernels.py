"""Warp kernels of the batched depth camera, each with a plain numpy reference ``<name>_reference()`` beside it.

Conventions:
- Camera frame before pitch = trunk frame axes (x forward, y left, z up). Pixel (row r, col c) of a W x H image
  looks along ``d_cam = (1, (cx - c - 0.5) / f, (cy - r - 0.5) / f)`` with ``cx = W / 2``, ``cy = H / 2`` and
  ``f = (W / 2) / tan(fov / 2)`` [px]: row 0 is the top, column 0 the left of the image. The camera is pitched
  about the trunk y axis by ``pitch`` (positive looks down), then carried by the trunk pose. Because the forward
  component of ``d_cam`` is 1, the ray parameter ``t`` of ``o + t * d`` *is* the z-depth [m].
- Terrain = 2.5-D grid of flat-top columns: cell (i, j) spans world x in ``[x_i - cell/2, x_i + cell/2]`` (same in
  y), its top is ``heights_m[i, j]``, and it extends down forever, so height jumps between cells are vertical
  walls (the "vertical faces at steps" mesh, exact at cell resolution). Outside the grid there is nothing.
- The terrain is traversed with a 2-D DDA (Amanatides & Woo) over the cells under the ray: at most
  ``ray length / cell`` x 2 cells (about 40-80 at 5 cm cells and 2 m range), with no acceleration structure.
  A ray whose start lies inside a column (camera below ground) reads ``near`` ("blocked"); a ray that starts
  inside one of the robot's shapes ignores that shape (as a back-face-culling rasterizer would).
- Misses read ``far``. Depth images are float32 [m], shape [N, H, W], z-depth.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

_BIG = wp.constant(1.0e30)
_DIR_EPS = wp.constant(1.0e-12)

# RNG stream salts (xor-ed into the seed) so pitch draws, jitter draws and pixel noise are independent.
SALT_PITCH = wp.constant(0x1F3D5B79)
SALT_JITTER = wp.constant(0x2C1B3C6D)
SALT_PIXEL = wp.constant(0x297A2D39)

SHAPE_SPHERE = wp.constant(0)
SHAPE_BOX = wp.constant(1)
SHAPE_CAPSULE = wp.constant(2)
SHAPE_CYLINDER = wp.constant(3)


# ------------------------------------------------------------------------------------------------------------------
# Camera rays
# ------------------------------------------------------------------------------------------------------------------


@wp.func
def camera_ray(
    trunk_q_w: wp.transform, mount_pos_b: wp.vec3, pitch_rad: float, row: int, col: int, focal_px: float,
    cx_px: float, cy_px: float,
):
    """World origin [m] and direction (forward component 1 in the camera frame) of the ray through a pixel centre."""
    a = (cx_px - (float(col) + 0.5)) / focal_px
    b = (cy_px - (float(row) + 0.5)) / focal_px
    cp = wp.cos(pitch_rad)
    sp = wp.sin(pitch_rad)
    # R_y(pitch) @ (1, a, b): positive pitch turns the forward axis towards -z (looks down).
    d_b = wp.vec3(cp + sp * b, a, -sp + cp * b)
    origin_w = wp.transform_point(trunk_q_w, mount_pos_b)
    dir_w = wp.transform_vector(trunk_q_w, d_b)
    return origin_w, dir_w


def _quat_to_matrix(q_xyzw: np.ndarray) -> np.ndarray:
    x, y, z, w = (float(v) for v in q_xyzw)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def camera_rays_reference(
    trunk_pos_w: np.ndarray, trunk_quat_w: np.ndarray, mount_pos_b, pitch_rad: float, width: int, height: int,
    fov_deg: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Reference of ``camera_ray`` for one camera: origin [3] and directions [H, W, 3] (float64, world frame)."""
    focal = 0.5 * width / math.tan(0.5 * math.radians(fov_deg))
    cols, rows = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    d_cam = np.stack([np.ones_like(cols), (0.5 * width - cols) / focal, (0.5 * height - rows) / focal], axis=-1)
    c, s = math.cos(pitch_rad), math.sin(pitch_rad)
    rot_pitch = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    rot_trunk = _quat_to_matrix(trunk_quat_w)
    dirs = d_cam @ (rot_trunk @ rot_pitch).T
    origin = np.asarray(trunk_pos_w, np.float64) + rot_trunk @ np.asarray(mount_pos_b, np.float64)
    return origin, dirs


# ------------------------------------------------------------------------------------------------------------------
# Terrain: 2-D DDA over flat-top columns
# ------------------------------------------------------------------------------------------------------------------


@wp.func
def ray_terrain_columns(
    heights_m: wp.array2d(dtype=float), origin_x_m: float, origin_y_m: float, inv_cell: float, top_m: float,
    o: wp.vec3, d: wp.vec3, t_min: float, t_max: float,
) -> float:
    """First ``t`` in [t_min, t_max] where ``o + t d`` enters a terrain column, or -1 on a miss."""
    nx = heights_m.shape[0]
    ny = heights_m.shape[1]
    # Grid coordinates: cell i spans gx in [i, i + 1) (the +0.5 turns sample points into cell centres).
    gx0 = (o[0] - origin_x_m) * inv_cell + 0.5
    gy0 = (o[1] - origin_y_m) * inv_cell + 0.5
    dgx = d[0] * inv_cell
    dgy = d[1] * inv_cell
    t0 = t_min
    t1 = t_max
    # Clip to the grid's footprint [0, nx] x [0, ny].
    if wp.abs(dgx) > _DIR_EPS:
        ta = -gx0 / dgx
        tb = (float(nx) - gx0) / dgx
        t0 = wp.max(t0, wp.min(ta, tb))
        t1 = wp.min(t1, wp.max(ta, tb))
    elif gx0 < 0.0 or gx0 >= float(nx):
        return -1.0
    if wp.abs(dgy) > _DIR_EPS:
        ta = -gy0 / dgy
        tb = (float(ny) - gy0) / dgy
        t0 = wp.max(t0, wp.min(ta, tb))
        t1 = wp.min(t1, wp.max(ta, tb))
    elif gy0 < 0.0 or gy0 >= float(ny):
        return -1.0
    # Clip to the slab below the highest column top: nothing above it can be hit.
    oz = o[2]
    dz = d[2]
    if dz < 0.0:
        if oz > top_m:
            t0 = wp.max(t0, (top_m - oz) / dz)
    elif dz > 0.0:
        t1 = wp.min(t1, (top_m - oz) / dz)
    elif oz > top_m:
        return -1.0
    if t0 > t1:
        return -1.0

    i = wp.clamp(int(wp.floor(gx0 + t0 * dgx)), 0, nx - 1)
    j = wp.clamp(int(wp.floor(gy0 + t0 * dgy)), 0, ny - 1)
    step_i = int(0)
    step_j = int(0)
    t_next_x = float(_BIG)
    t_next_y = float(_BIG)
    dt_x = float(0.0)
    dt_y = float(0.0)
    if dgx > _DIR_EPS:
        step_i = 1
        t_next_x = (float(i + 1) - gx0) / dgx
        dt_x = 1.0 / dgx
    elif dgx < -_DIR_EPS:
        step_i = -1
        t_next_x = (float(i) - gx0) / dgx
        dt_x = -1.0 / dgx
    if dgy > _DIR_EPS:
        step_j = 1
        t_next_y = (float(j + 1) - gy0) / dgy
        dt_y = 1.0 / dgy
    elif dgy < -_DIR_EPS:
        step_j = -1
        t_next_y = (float(j) - gy0) / dgy
        dt_y = -1.0 / dgy

    t_enter = t0
    for _step in range(nx + ny + 2):
        t_exit = wp.min(wp.min(t_next_x, t_next_y), t1)
        h = heights_m[i, j]
        if oz + t_enter * dz <= h:
            return t_enter  # side wall of this column (or the ray starts inside it)
        if oz + t_exit * dz <= h:
            return wp.max(t_enter, (h - oz) / dz)  # top face; dz < 0 here
        if t_exit >= t1:
            return -1.0
        if t_next_x < t_next_y:
            i += step_i
            t_enter = t_next_x
            t_next_x += dt_x
        else:
            j += step_j
            t_enter = t_next_y
            t_next_y += dt_y
        if i < 0 or i >= nx or j < 0 or j >= ny:
            return -1.0
    return -1.0


@wp.func
def ray_terrain_blocks(
    heights_m: wp.array2d(dtype=float), block_top_m: wp.array2d(dtype=float), block_cells: int, origin_x_m: float,
    origin_y_m: float, inv_cell: float, top_m: float, o: wp.vec3, d: wp.vec3, t_min: float, t_max: float,
) -> float:
    """Same result as ``ray_terrain_columns``, by a two-level DDA: blocks of ``block_cells`` x ``block_cells`` cells
    whose maxima ``block_top_m`` stay below the ray over the block are skipped whole; the others run the cell DDA
    on the ray's t-interval inside the block."""
    bx = block_top_m.shape[0]
    by = block_top_m.shape[1]
    inv_block = inv_cell / float(block_cells)
    # Block coordinates: block I spans cells [I * K, (I + 1) * K), i.e. gx / K in [I, I + 1).
    gx0 = ((o[0] - origin_x_m) * inv_cell + 0.5) / float(block_cells)
    gy0 = ((o[1] - origin_y_m) * inv_cell + 0.5) / float(block_cells)
    dgx = d[0] * inv_block
    dgy = d[1] * inv_block
    t0 = t_min
    t1 = t_max
    oz = o[2]
    dz = d[2]
    if dz < 0.0:
        if oz > top_m:
            t0 = wp.max(t0, (top_m - oz) / dz)
    elif dz > 0.0:
        t1 = wp.min(t1, (top_m - oz) / dz)
    elif oz > top_m:
        return -1.0
    if t0 > t1:
        return -1.0
    i = wp.clamp(int(wp.floor(gx0 + t0 * dgx)), 0, bx - 1)
    j = wp.clamp(int(wp.floor(gy0 + t0 * dgy)), 0, by - 1)
    step_i = int(0)
    step_j = int(0)
    t_next_x = float(_BIG)
    t_next_y = float(_BIG)
    dt_x = float(0.0)
    dt_y = float(0.0)
    if dgx > _DIR_EPS:
        step_i = 1
        t_next_x = (float(i + 1) - gx0) / dgx
        dt_x = 1.0 / dgx
    elif dgx < -_DIR_EPS:
        step_i = -1
        t_next_x = (float(i) - gx0) / dgx
        dt_x = -1.0 / dgx
    if dgy > _DIR_EPS:
        step_j = 1
        t_next_y = (float(j + 1) - gy0) / dgy
        dt_y = 1.0 / dgy
    elif dgy < -_DIR_EPS:
        step_j = -1
        t_next_y = (float(j) - gy0) / dgy
        dt_y = -1.0 / dgy
    t_enter = t0
    for _step in range(bx + by + 2):
        t_exit = wp.min(wp.min(t_next_x, t_next_y), t1)
        block_top = block_top_m[i, j]
        if oz + wp.min(t_enter * dz, t_exit * dz) <= block_top:
            t = ray_terrain_columns(
                heights_m, origin_x_m, origin_y_m, inv_cell, block_top, o, d, t_enter, t_exit
            )
            if t >= 0.0:
                return t
        if t_exit >= t1:
            return -1.0
        if t_next_x < t_next_y:
            i += step_i
            t_enter = t_next_x
            t_next_x += dt_x
        else:
            j += step_j
            t_enter = t_next_y
            t_next_y += dt_y
        if i < 0 or i >= bx or j < 0 or j >= by:
            return -1.0
    return -1.0


def ray_terrain_columns_reference(
    heights_m: np.ndarray, origin_xy_m, cell_m: float, o: np.ndarray, d: np.ndarray, t_min: float, t_max: float
) -> float:
    """Brute-force reference of ``ray_terrain_columns``: slab test against every column box (float64)."""
    nx, ny = heights_m.shape
    xc = origin_xy_m[0] + np.arange(nx) * cell_m
    yc = origin_xy_m[1] + np.arange(ny) * cell_m
    lo = np.stack(np.broadcast_arrays(xc[:, None] - 0.5 * cell_m, yc[None, :] - 0.5 * cell_m, -np.inf), -1)
    hi = np.stack(np.broadcast_arrays(xc[:, None] + 0.5 * cell_m, yc[None, :] + 0.5 * cell_m, heights_m), -1)
    t_near = np.full((nx, ny), -np.inf)
    t_far = np.full((nx, ny), np.inf)
    for k in range(3):
        if abs(d[k]) < 1e-15:
            outside = (o[k] < lo[..., k]) | (o[k] > hi[..., k])
            t_near[outside] = np.inf
            continue
        with np.errstate(invalid="ignore"):
            ta = (lo[..., k] - o[k]) / d[k]
            tb = (hi[..., k] - o[k]) / d[k]
        t_near = np.maximum(t_near, np.minimum(ta, tb))
        t_far = np.minimum(t_far, np.maximum(ta, tb))
    entry = np.maximum(t_near, t_min)  # a ray starting inside a column hits it at t_min
    valid = (entry <= t_far) & (entry <= t_max)
    return float(entry[valid].min()) if np.any(valid) else -1.0


def terrain_column_mesh(heights_m: np.ndarray, origin_xy_m, cell_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Triangle mesh of the column terrain: a flat quad per cell top plus a vertical quad at every height jump.

    Used only to measure the ``wp.Mesh`` alternative and to cross-check the DDA. Returns vertices [V, 3] float32 [m]
    and triangles [T, 3] int32 (top faces wound counter-clockwise seen from above).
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


# ------------------------------------------------------------------------------------------------------------------
# Robot shapes (local frame of the shape; the direction need not be unit; -1 = miss or ray starts inside)
# ------------------------------------------------------------------------------------------------------------------


@wp.func
def ray_sphere_local(o: wp.vec3, d: wp.vec3, radius: float) -> float:
    """Entry ``t`` of the ray into a sphere of ``radius`` [m] about the origin, or -1."""
    a = wp.dot(d, d)
    b = wp.dot(o, d)
    c = wp.dot(o, o) - radius * radius
    if c <= 0.0:
        return -1.0
    disc = b * b - a * c
    if disc < 0.0 or b >= 0.0:
        return -1.0
    return (-b - wp.sqrt(disc)) / a


@wp.func
def ray_box_local(o: wp.vec3, d: wp.vec3, half_m: wp.vec3) -> float:
    """Entry ``t`` of the ray into the box [-half, half]^3 [m], or -1."""
    t_near = float(-_BIG)
    t_far = float(_BIG)
    for k in range(3):
        if wp.abs(d[k]) < _DIR_EPS:
            if wp.abs(o[k]) > half_m[k]:
                return -1.0
        else:
            ta = (-half_m[k] - o[k]) / d[k]
            tb = (half_m[k] - o[k]) / d[k]
            t_near = wp.max(t_near, wp.min(ta, tb))
            t_far = wp.min(t_far, wp.max(ta, tb))
    if t_near > t_far or t_near < 0.0:
        return -1.0
    return t_near


@wp.func
def _ray_side_z(o: wp.vec3, d: wp.vec3, radius: float, half_h: float) -> float:
    """Entry ``t`` into the lateral surface of the z-axis cylinder |z| <= half_h, x^2 + y^2 <= r^2, or -1."""
    a = d[0] * d[0] + d[1] * d[1]
    if a < _DIR_EPS:
        return -1.0
    b = o[0] * d[0] + o[1] * d[1]
    c = o[0] * o[0] + o[1] * o[1] - radius * radius
    disc = b * b - a * c
    if c <= 0.0 or disc < 0.0 or b >= 0.0:
        return -1.0
    t = (-b - wp.sqrt(disc)) / a
    if wp.abs(o[2] + t * d[2]) > half_h:
        return -1.0
    return t


@wp.func
def _min_hit(t_best: float, t: float) -> float:
    if t >= 0.0 and (t_best < 0.0 or t < t_best):
        return t
    return t_best


@wp.func
def ray_capsule_local(o: wp.vec3, d: wp.vec3, radius: float, half_h: float) -> float:
    """Entry ``t`` into a capsule (segment z in [-half_h, half_h], radius [m]), or -1."""
    seg_z = wp.clamp(o[2], -half_h, half_h)
    if wp.length_sq(o - wp.vec3(0.0, 0.0, seg_z)) <= radius * radius:
        return -1.0
    # First entry into a union of convex pieces = the earliest entry into any piece (the origin is outside all).
    t = _ray_side_z(o, d, radius, half_h)
    t = _min_hit(t, ray_sphere_local(o - wp.vec3(0.0, 0.0, half_h), d, radius))
    t = _min_hit(t, ray_sphere_local(o + wp.vec3(0.0, 0.0, half_h), d, radius))
    return t


@wp.func
def ray_cylinder_local(o: wp.vec3, d: wp.vec3, radius: float, half_h: float) -> float:
    """Entry ``t`` into a capped cylinder (axis z, |z| <= half_h, radius [m]), or -1."""
    r2 = radius * radius
    if o[0] * o[0] + o[1] * o[1] <= r2 and wp.abs(o[2]) <= half_h:
        return -1.0
    t = _ray_side_z(o, d, radius, half_h)
    if wp.abs(d[2]) > _DIR_EPS:
        for k in range(2):
            cap_z = wp.where(k == 0, half_h, -half_h)
            tc = (cap_z - o[2]) / d[2]
            px = o[0] + tc * d[0]
            py = o[1] + tc * d[1]
            if tc >= 0.0 and px * px + py * py <= r2 and wp.abs(o[2]) > half_h:
                t = _min_hit(t, tc)
    return t


@wp.func
def ray_shape_local(kind: int, o: wp.vec3, d: wp.vec3, size: wp.vec3) -> float:
    """Dispatch on ``ShapeKind``: entry ``t`` of the ray (in the shape frame) into the shape, or -1."""
    if kind == SHAPE_SPHERE:
        return ray_sphere_local(o, d, size[0])
    if kind == SHAPE_BOX:
        return ray_box_local(o, d, size)
    if kind == SHAPE_CAPSULE:
        return ray_capsule_local(o, d, size[0], size[1])
    return ray_cylinder_local(o, d, size[0], size[1])


def _shape_inside_reference(kind: int, p: np.ndarray, size: np.ndarray) -> np.ndarray:
    """Point-in-shape test, p [..., 3] in the shape frame (closed set)."""
    r, hh = size[0], size[1]
    if kind == 0:
        return np.linalg.norm(p, axis=-1) <= r
    if kind == 1:
        return np.all(np.abs(p) <= size, axis=-1)
    radial = np.hypot(p[..., 0], p[..., 1])
    if kind == 2:
        dz = np.maximum(np.abs(p[..., 2]) - hh, 0.0)
        return np.hypot(radial, dz) <= r
    return (radial <= r) & (np.abs(p[..., 2]) <= hh)


def ray_shape_local_reference(kind: int, o, d, size, t_max: float = 10.0, samples: int = 200001) -> float:
    """Reference of ``ray_shape_local`` by dense sampling of ``t`` in [0, t_max] (accurate to t_max / samples).

    Independent of the closed forms: the entry is the first sample inside the shape; a ray whose origin is inside
    reads -1, as in the kernel.
    """
    o, d, size = (np.asarray(v, np.float64) for v in (o, d, size))
    if _shape_inside_reference(kind, o[None], size)[0]:
        return -1.0
    t = np.linspace(0.0, t_max, samples)
    inside = _shape_inside_reference(kind, o[None] + t[:, None] * d[None], size)
    return float(t[np.argmax(inside)]) if np.any(inside) else -1.0


# ------------------------------------------------------------------------------------------------------------------
# Kernels
# ------------------------------------------------------------------------------------------------------------------


def block_max_heights(heights_m: np.ndarray, block: int) -> np.ndarray:
    """Max height [m] of each ``block`` x ``block`` group of cells, shape [ceil(nx / block), ceil(ny / block)]."""
    nx, ny = heights_m.shape
    bx, by = -(-nx // block), -(-ny // block)
    padded = np.full((bx * block, by * block), -np.inf, np.float32)
    padded[:nx, :ny] = heights_m
    return padded.reshape(bx, block, by, block).max(axis=(1, 3))


@wp.kernel
def env_top_kernel(
    body_q: wp.array(dtype=wp.transform),
    bodies_per_env: int,
    mount_pos_b: wp.vec3,
    reach_m: float,
    block_top_m: wp.array2d(dtype=float),
    block_cells: int,
    origin_x_m: float,
    origin_y_m: float,
    inv_cell: float,
    env_top_m: wp.array(dtype=float),
):
    """Highest terrain [m] within ``reach_m`` (in x and y) of each env's camera, from block maxima, dim (N).

    An upper bound, so clipping rays to the slab below it never loses a hit; it lets rays that look up or over
    low ground skip most of their cells. A non-finite pose gives NaN (the render writes ``far`` for it anyway).
    """
    e = wp.tid()
    cam = wp.transform_point(body_q[e * bodies_per_env], mount_pos_b)
    bx = block_top_m.shape[0]
    by = block_top_m.shape[1]
    if not wp.isfinite(cam):
        env_top_m[e] = wp.nan
        return
    scale = inv_cell / float(block_cells)
    i0 = wp.clamp(int(wp.floor((cam[0] - reach_m - origin_x_m) * scale + 0.5 / float(block_cells))), 0, bx - 1)
    i1 = wp.clamp(int(wp.floor((cam[0] + reach_m - origin_x_m) * scale + 0.5 / float(block_cells))), 0, bx - 1)
    j0 = wp.clamp(int(wp.floor((cam[1] - reach_m - origin_y_m) * scale + 0.5 / float(block_cells))), 0, by - 1)
    j1 = wp.clamp(int(wp.floor((cam[1] + reach_m - origin_y_m) * scale + 0.5 / float(block_cells))), 0, by - 1)
    top = float(-_BIG)
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            top = wp.max(top, block_top_m[i, j])
    env_top_m[e] = top


@wp.kernel
def shape_poses_kernel(
    body_q: wp.array(dtype=wp.transform),
    shape_body: wp.array(dtype=int),
    shape_q_b: wp.array(dtype=wp.transform),
    bodies_per_env: int,
    shape_q_w: wp.array(dtype=wp.transform),
    shape_ok: wp.array(dtype=int),
):
    """World pose of every robot shape, dim (N, S): ``shape_q_w[e * S + s]``; ``shape_ok`` = 0 for non-finite poses."""
    e, s = wp.tid()
    shape_count = shape_body.shape[0]
    xf = wp.transform_multiply(body_q[e * bodies_per_env + shape_body[s]], shape_q_b[s])
    ok = wp.isfinite(wp.transform_get_translation(xf)) and wp.isfinite(wp.transform_get_rotation(xf))
    shape_q_w[e * shape_count + s] = xf
    shape_ok[e * shape_count + s] = wp.where(ok, 1, 0)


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
    heights_m: wp.array2d(dtype=float),
    origin_x_m: float,
    origin_y_m: float,
    inv_cell: float,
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
        t = ray_terrain_blocks(
            heights_m, block_top_m, block_cells, origin_x_m, origin_y_m, inv_cell, env_top_m[e], o, d, near_m, far_m
        )
    else:
        t = ray_terrain_columns(heights_m, origin_x_m, origin_y_m, inv_cell, env_top_m[e], o, d, near_m, far_m)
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
                rot_b = _quat_to_matrix(body[3:])
                poses.append((body[:3] + rot_b @ shapes.pos_b[s], rot_b @ _quat_to_matrix(shapes.quat_b[s])))
        for r in range(height):
            for c in range(width):
                d = dirs[r, c]
                t = ray_terrain_columns_reference(heights_m, origin_xy_m, cell_m, origin, d, near_m, far_m)
                best = t if t >= 0.0 else far_m
                for s, (p, rot) in enumerate(poses):
                    t = _ray_shape_exact_reference(int(shapes.kind[s]), rot.T @ (origin - p), rot.T @ d, shapes.size[s])
                    if near_m <= t < best:
                        best = t
                out[e, r, c] = best
    return out


def _ray_shape_exact_reference(kind: int, o: np.ndarray, d: np.ndarray, size: np.ndarray) -> float:
    """Closed-form float64 ray-shape entry (used by ``render_depth_reference``; itself checked by sampling)."""
    size = np.asarray(size, np.float64)
    if _shape_inside_reference(kind, o[None], size)[0]:
        return -1.0
    cands = []

    def sphere(center, r):
        oc = o - center
        a, b, c = d @ d, oc @ d, oc @ oc - r * r
        disc = b * b - a * c
        if disc >= 0 and b < 0:
            cands.append((-b - math.sqrt(disc)) / a)

    def side(r, hh):
        a = d[0] ** 2 + d[1] ** 2
        b = o[0] * d[0] + o[1] * d[1]
        c = o[0] ** 2 + o[1] ** 2 - r * r
        if a > 0 and b * b - a * c >= 0:
            t = (-b - math.sqrt(b * b - a * c)) / a
            if t >= 0 and abs(o[2] + t * d[2]) <= hh:
                cands.append(t)

    if kind == 0:
        sphere(np.zeros(3), size[0])
    elif kind == 1:
        with np.errstate(divide="ignore", invalid="ignore"):
            ta, tb = (-size - o) / d, (size - o) / d
        lo = np.where(d == 0, np.where(np.abs(o) <= size, -np.inf, np.inf), np.minimum(ta, tb))
        hi = np.where(d == 0, np.inf, np.maximum(ta, tb))
        if lo.max() <= hi.min() and lo.max() >= 0:
            cands.append(lo.max())
    elif kind == 2:
        side(size[0], size[1])
        sphere(np.array([0, 0, size[1]]), size[0])
        sphere(np.array([0, 0, -size[1]]), size[0])
    else:
        side(size[0], size[1])
        for z in (size[1], -size[1]):
            if d[2] != 0:
                t = (z - o[2]) / d[2]
                if t >= 0 and np.hypot(o[0] + t * d[0], o[1] + t * d[1]) <= size[0]:
                    cands.append(t)
    return float(min(cands)) if cands else -1.0


# ------------------------------------------------------------------------------------------------------------------
# Sensor artifacts, post-processing and the frame ring
# ------------------------------------------------------------------------------------------------------------------


@wp.func
def _frame_key(seed: int, env: int, render_count: int) -> wp.uint32:
    """RNG key of one env's frame: different for every env and every render."""
    return wp.rand_init(wp.int32(wp.rand_init(seed ^ SALT_PIXEL, env)), render_count)


@wp.kernel
def depth_artifacts_kernel(
    depth_m: wp.array3d(dtype=float),
    env_mask: wp.array(dtype=int),
    render_count: wp.array(dtype=int),
    seed: int,
    noise_std_m: float,
    dropout_prob: float,
    hole_m: float,
    edge_noise_prob: float,
    edge_threshold_m: float,
    out_depth_m: wp.array3d(dtype=float),
):
    """Sensor artifacts on a clean z-depth image [m], dim (N, H, W): flying pixels at edges, Gaussian noise, holes.

    Order: edge noise (pixel moved a U(0, 1) fraction towards its farthest 4-neighbour when that neighbour differs
    by more than ``edge_threshold_m``, with probability ``edge_noise_prob``), then ``+ N(0, noise_std_m)``, then a
    hole (``hole_m``) with probability ``dropout_prob``.
    """
    e, row, col = wp.tid()
    if env_mask[e] == 0:
        return
    height = depth_m.shape[1]
    width = depth_m.shape[2]
    state = wp.rand_init(wp.int32(_frame_key(seed, e, render_count[e])), row * width + col)
    d = depth_m[e, row, col]
    if edge_noise_prob > 0.0:
        target = d
        for k in range(4):
            rr = wp.clamp(row + wp.where(k == 0, -1, wp.where(k == 1, 1, 0)), 0, height - 1)
            cc = wp.clamp(col + wp.where(k == 2, -1, wp.where(k == 3, 1, 0)), 0, width - 1)
            dn = depth_m[e, rr, cc]
            if wp.abs(dn - d) > wp.abs(target - d):
                target = dn
        u = wp.randf(state)
        frac = wp.randf(state)
        if wp.abs(target - d) > edge_threshold_m and u < edge_noise_prob:
            d = d + frac * (target - d)
    if noise_std_m > 0.0:
        d = d + noise_std_m * wp.randn(state)
    if dropout_prob > 0.0 and wp.randf(state) < dropout_prob:
        d = hole_m
    out_depth_m[e, row, col] = d


@wp.func
def _cubic_weight(x: float) -> float:
    """Keys cubic convolution kernel with A = -0.75 (PyTorch's ``upsample_bicubic2d``), x = |distance| [px]."""
    a = -0.75
    x = wp.abs(x)
    if x <= 1.0:
        return ((a + 2.0) * x - (a + 3.0)) * x * x + 1.0
    if x < 2.0:
        return ((a * x - 5.0 * a) * x + 8.0 * a) * x - 4.0 * a
    return 0.0


@wp.kernel
def process_depth_kernel(
    depth_m: wp.array3d(dtype=float),
    env_mask: wp.array(dtype=int),
    crop_top: int,
    crop_left: int,
    crop_height: int,
    crop_width: int,
    near_m: float,
    far_m: float,
    push_mode: int,
    latency_renders: int,
    render_count: wp.array(dtype=int),
    image: wp.array3d(dtype=float),
    ring: wp.array4d(dtype=float),
    policy_image: wp.array3d(dtype=float),
):
    """Crop, clip to [near, far], bicubic resize, normalise to [-0.5, 0.5]; optionally push into the frame ring.

    dim (N, OH, OW). ``image`` [N, OH, OW] gets the new frame. ``push_mode`` 0: nothing else; 1: write the frame
    into ring slot ``render_count % L`` and copy slot ``(render_count - latency) % L`` to ``policy_image``;
    2 (episode start): write it into every slot and into ``policy_image``. Resize = PyTorch bicubic
    (``align_corners=False``, no antialias, A = -0.75, edge samples clamped), the reference's torchvision
    ``Resize``; the result is clamped to [-0.5, 0.5] because bicubic overshoots at depth edges.
    """
    e, oy, ox = wp.tid()
    if env_mask[e] == 0:
        return
    out_h = image.shape[1]
    out_w = image.shape[2]
    sy = (float(oy) + 0.5) * float(crop_height) / float(out_h) - 0.5
    sx = (float(ox) + 0.5) * float(crop_width) / float(out_w) - 0.5
    iy = int(wp.floor(sy))
    ix = int(wp.floor(sx))
    fy = sy - float(iy)
    fx = sx - float(ix)
    # Sum weighted differences to one tap: the weights sum to 1, and this keeps flat regions exactly flat in float32.
    base = wp.clamp(
        depth_m[e, crop_top + wp.clamp(iy, 0, crop_height - 1), crop_left + wp.clamp(ix, 0, crop_width - 1)],
        near_m, far_m,
    )
    acc = float(0.0)
    for m in range(4):
        wy = _cubic_weight(fy - float(m - 1))
        if wy != 0.0:
            y = crop_top + wp.clamp(iy + m - 1, 0, crop_height - 1)
            for n in range(4):
                wx = _cubic_weight(fx - float(n - 1))
                x = crop_left + wp.clamp(ix + n - 1, 0, crop_width - 1)
                acc += wy * wx * (wp.clamp(depth_m[e, y, x], near_m, far_m) - base)
    acc += base
    value = wp.clamp((acc - near_m) / (far_m - near_m) - 0.5, -0.5, 0.5)
    image[e, oy, ox] = value
    ring_len = ring.shape[1]
    if push_mode == 1:
        count = render_count[e]
        ring[e, count % ring_len, oy, ox] = value
        policy_image[e, oy, ox] = ring[e, ((count - latency_renders) % ring_len + ring_len) % ring_len, oy, ox]
    elif push_mode == 2:
        for s in range(ring_len):
            ring[e, s, oy, ox] = value
        policy_image[e, oy, ox] = value


def _cubic_weight_reference(x: np.ndarray) -> np.ndarray:
    a = -0.75
    x = np.abs(x)
    return np.where(
        x <= 1.0,
        ((a + 2.0) * x - (a + 3.0)) * x * x + 1.0,
        np.where(x < 2.0, ((a * x - 5.0 * a) * x + 8.0 * a) * x - 4.0 * a, 0.0),
    )


def bicubic_resize_reference(image: np.ndarray, out_h: int, out_w: int) -> np.ndarray:
    """PyTorch-style bicubic resize (align_corners=False, A = -0.75, clamped taps): [N, H, W] -> [N, out_h, out_w]."""
    _, h, w = image.shape

    def weights(in_size: int, out_size: int) -> np.ndarray:
        mat = np.zeros((out_size, in_size))
        for o in range(out_size):
            src = (o + 0.5) * in_size / out_size - 0.5
            base = math.floor(src)
            for k in range(-1, 3):
                mat[o, min(max(base + k, 0), in_size - 1)] += _cubic_weight_reference(np.array(src - (base + k)))
        return mat

    return np.einsum("yh,nhw,xw->nyx", weights(h, out_h), image.astype(np.float64), weights(w, out_w))


def process_depth_reference(
    depth_m: np.ndarray, crop: tuple[int, int, int, int], near_m: float, far_m: float, out_size: tuple[int, int]
) -> np.ndarray:
    """Reference of ``process_depth_kernel``'s image: [N, H, W] z-depth [m] -> [N, OH, OW] in [-0.5, 0.5]."""
    top, bottom, left, right = crop
    h, w = depth_m.shape[1:]
    cropped = np.clip(depth_m[:, top : h - bottom, left : w - right], near_m, far_m)
    resized = bicubic_resize_reference(cropped, *out_size)
    return np.clip((resized - near_m) / (far_m - near_m) - 0.5, -0.5, 0.5)


@wp.kernel
def schedule_tick_kernel(
    steps_since_render: wp.array(dtype=int),
    next_interval: wp.array(dtype=int),
    render_count: wp.array(dtype=int),
    update_every: int,
    jitter_steps: int,
    seed: int,
    due: wp.array(dtype=int),
    frame_updated: wp.array(dtype=wp.bool),
):
    """One policy step of every env's render schedule, dim (N): ``due[e]`` = 1 when env e renders now.

    The next render is scheduled ``update_every + U{-jitter, .., jitter}`` steps later.
    """
    e = wp.tid()
    steps = steps_since_render[e] + 1
    is_due = steps >= next_interval[e]
    if is_due:
        steps = 0
        count = render_count[e] + 1
        render_count[e] = count
        interval = update_every
        if jitter_steps > 0:
            state = wp.rand_init(wp.int32(wp.rand_init(seed ^ SALT_JITTER, e)), count)
            interval += wp.randi(state, -jitter_steps, jitter_steps + 1)
        next_interval[e] = wp.max(interval, 1)
    steps_since_render[e] = steps
    due[e] = wp.where(is_due, 1, 0)
    frame_updated[e] = is_due


@wp.kernel
def schedule_reset_kernel(
    env_mask: wp.array(dtype=wp.bool),
    steps_since_render: wp.array(dtype=int),
    next_interval: wp.array(dtype=int),
    render_count: wp.array(dtype=int),
    update_every: int,
    jitter_steps: int,
    seed: int,
    resample_pitch: int,
    pitch_lo_rad: float,
    pitch_hi_rad: float,
    pitch_rad: wp.array(dtype=float),
    due: wp.array(dtype=int),
    frame_updated: wp.array(dtype=wp.bool),
):
    """Episode start of the masked envs, dim (N): render now, restart the schedule, optionally redraw the pitch."""
    e = wp.tid()
    if not env_mask[e]:
        due[e] = 0
        return
    count = render_count[e] + 1
    render_count[e] = count
    steps_since_render[e] = 0
    interval = update_every
    if jitter_steps > 0:
        state = wp.rand_init(wp.int32(wp.rand_init(seed ^ SALT_JITTER, e)), count)
        interval += wp.randi(state, -jitter_steps, jitter_steps + 1)
    next_interval[e] = wp.max(interval, 1)
    if resample_pitch != 0:
        state = wp.rand_init(wp.int32(wp.rand_init(seed ^ SALT_PITCH, e)), count)
        pitch_rad[e] = wp.randf(state, pitch_lo_rad, pitch_hi_rad)
    due[e] = 1
    frame_updated[e] = True


@wp.kernel
def draw_pitch_kernel(seed: int, pitch_lo_rad: float, pitch_hi_rad: float, pitch_rad: wp.array(dtype=float)):
    """Initial per-env pitch [rad] ~ U(lo, hi), dim (N)."""
    e = wp.tid()
    state = wp.rand_init(wp.int32(wp.rand_init(seed ^ SALT_PITCH, e)), 0)
    pitch_rad[e] = wp.randf(state, pitch_lo_rad, pitch_hi_rad)
