"""Rays against the column terrain: a 2-D DDA over the height grid, its two-level (block-skipping) form, the block
maxima that bound it, and a brute-force numpy reference.

Terrain model: a 2.5-D grid of flat-top columns. Cell (i, j) spans world x in ``[x_i - cell/2, x_i + cell/2]``
(same in y), its top is ``heights_m[i, j]``, and it extends down forever, so height jumps between cells are
vertical walls (the "vertical faces at steps" mesh, exact at cell resolution). Outside the grid there is nothing.

Traversal: a 2-D DDA (Amanatides & Woo) over the cells under the ray visits at most ``ray length / cell`` x 2
cells (about 40-80 at 5 cm cells and 2 m range), with no acceleration structure beyond the block maxima. A ray
whose start lies inside a column (camera below ground) hits it at ``t_min``.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from xp_engine.kernels.height_grid import HeightGrid
from xp_engine.raycast.rays import BIG, DIR_EPS


@wp.func
def dda_axis_start(g0: float, dg: float, t_start: float, cells: int):
    """DDA state along one grid axis for the ray ``g(t) = g0 + t dg`` in cell units (cell k spans [k, k + 1)).

    Returns the cell at ``t_start`` (clamped to [0, cells)), the step (+1, -1, or 0 when the ray is parallel to
    the axis), the ``t`` of the next cell boundary and the ``t`` per cell.
    """
    cell = wp.clamp(int(wp.floor(g0 + t_start * dg)), 0, cells - 1)
    step = int(0)
    t_next = float(BIG)
    dt = float(0.0)
    if dg > DIR_EPS:
        step = 1
        t_next = (float(cell + 1) - g0) / dg
        dt = 1.0 / dg
    elif dg < -DIR_EPS:
        step = -1
        t_next = (float(cell) - g0) / dg
        dt = -1.0 / dg
    return cell, step, t_next, dt


@wp.func
def clip_below_top(oz: float, dz: float, top_m: float, t0: float, t1: float):
    """``[t0, t1]`` clipped to the slab below ``top_m`` (nothing above the highest column top can be hit); an empty
    interval (``t0 > t1``) when the ray never goes below it."""
    lo = t0
    hi = t1
    if dz < 0.0:
        if oz > top_m:
            lo = wp.max(lo, (top_m - oz) / dz)
    elif dz > 0.0:
        hi = wp.min(hi, (top_m - oz) / dz)
    elif oz > top_m:
        lo = float(BIG)
        hi = float(-BIG)
    return lo, hi


@wp.func
def _ray_columns(
    heights_m: wp.array2d(dtype=float), origin_x_m: float, origin_y_m: float, inv_cell: float, top_m: float,
    o: wp.vec3, d: wp.vec3, t_min: float, t_max: float,
) -> float:
    """``ray_terrain_columns`` on the grid's fields in float32 (``inv_cell`` = cells per metre)."""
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
    if wp.abs(dgx) > DIR_EPS:
        ta = -gx0 / dgx
        tb = (float(nx) - gx0) / dgx
        t0 = wp.max(t0, wp.min(ta, tb))
        t1 = wp.min(t1, wp.max(ta, tb))
    elif gx0 < 0.0 or gx0 >= float(nx):
        return -1.0
    if wp.abs(dgy) > DIR_EPS:
        ta = -gy0 / dgy
        tb = (float(ny) - gy0) / dgy
        t0 = wp.max(t0, wp.min(ta, tb))
        t1 = wp.min(t1, wp.max(ta, tb))
    elif gy0 < 0.0 or gy0 >= float(ny):
        return -1.0
    oz = o[2]
    dz = d[2]
    t0, t1 = clip_below_top(oz, dz, top_m, t0, t1)
    if t0 > t1:
        return -1.0

    i, step_i, t_next_x, dt_x = dda_axis_start(gx0, dgx, t0, nx)
    j, step_j, t_next_y, dt_y = dda_axis_start(gy0, dgy, t0, ny)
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
def ray_terrain_columns(grid: HeightGrid, top_m: float, o: wp.vec3, d: wp.vec3, t_min: float, t_max: float) -> float:
    """First ``t`` in [t_min, t_max] where ``o + t d`` enters a terrain column of ``grid``, or -1 on a miss.
    Nothing above ``top_m`` [m] is searched."""
    return _ray_columns(
        grid.heights_m, float(grid.origin_x_m), float(grid.origin_y_m), float(grid.cells_per_m), top_m, o, d, t_min,
        t_max,
    )


@wp.func
def ray_terrain_blocks(
    grid: HeightGrid, block_top_m: wp.array2d(dtype=float), block_cells: int, top_m: float, o: wp.vec3, d: wp.vec3,
    t_min: float, t_max: float,
) -> float:
    """Same result as ``ray_terrain_columns``, by a two-level DDA: blocks of ``block_cells`` x ``block_cells`` cells
    whose maxima ``block_top_m`` stay below the ray over the block are skipped whole; the others run the cell DDA
    on the ray's t-interval inside the block."""
    heights_m = grid.heights_m
    origin_x_m = float(grid.origin_x_m)
    origin_y_m = float(grid.origin_y_m)
    inv_cell = float(grid.cells_per_m)
    bx = block_top_m.shape[0]
    by = block_top_m.shape[1]
    inv_block = inv_cell / float(block_cells)
    # Block coordinates: block I spans cells [I * K, (I + 1) * K), i.e. gx / K in [I, I + 1).
    gx0 = ((o[0] - origin_x_m) * inv_cell + 0.5) / float(block_cells)
    gy0 = ((o[1] - origin_y_m) * inv_cell + 0.5) / float(block_cells)
    dgx = d[0] * inv_block
    dgy = d[1] * inv_block
    oz = o[2]
    dz = d[2]
    t0, t1 = clip_below_top(oz, dz, top_m, t_min, t_max)
    if t0 > t1:
        return -1.0
    i, step_i, t_next_x, dt_x = dda_axis_start(gx0, dgx, t0, bx)
    j, step_j, t_next_y, dt_y = dda_axis_start(gy0, dgy, t0, by)
    t_enter = t0
    for _step in range(bx + by + 2):
        t_exit = wp.min(wp.min(t_next_x, t_next_y), t1)
        block_top = block_top_m[i, j]
        if oz + wp.min(t_enter * dz, t_exit * dz) <= block_top:
            t = _ray_columns(heights_m, origin_x_m, origin_y_m, inv_cell, block_top, o, d, t_enter, t_exit)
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
    grid: HeightGrid,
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
    origin_x_m = float(grid.origin_x_m)
    origin_y_m = float(grid.origin_y_m)
    scale = float(grid.cells_per_m) / float(block_cells)
    i0 = wp.clamp(int(wp.floor((cam[0] - reach_m - origin_x_m) * scale + 0.5 / float(block_cells))), 0, bx - 1)
    i1 = wp.clamp(int(wp.floor((cam[0] + reach_m - origin_x_m) * scale + 0.5 / float(block_cells))), 0, bx - 1)
    j0 = wp.clamp(int(wp.floor((cam[1] - reach_m - origin_y_m) * scale + 0.5 / float(block_cells))), 0, by - 1)
    j1 = wp.clamp(int(wp.floor((cam[1] + reach_m - origin_y_m) * scale + 0.5 / float(block_cells))), 0, by - 1)
    top = float(-BIG)
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            top = wp.max(top, block_top_m[i, j])
    env_top_m[e] = top
