"""Edge mask of a height grid, and the per-foot "is this foot on an edge cell" lookup (Warp + numpy references).

Edge rule. A neighbour *rises* above a cell when it is higher by more than ``threshold_m`` (default 1.5 *
cell_m = 0.075 m at 5 cm, the reference's ``slope_treshold``). With ``vertical_step_m > 0`` (the terrain's
height quantum, 5 mm) the comparison is made, as the reference makes it, in whole height units: ``round(h /
vertical_step_m)`` against ``threshold_m / vertical_step_m`` (15 units), so a jump of exactly the threshold is
never an edge (float32 metres flag some of them). The raw mask is then dilated by ``radius_m`` (reference
``edge_width_thresh`` 0.05 m = one cell), which also covers the first cell on the high side, so a foot "within
5 cm of an edge" on either side is flagged.

Modes:
- ``"x"`` (default, the reference: ``move_x != 0`` of ``convert_heightfield_to_trimesh`` in extreme-parkour's
  ``legged_gym/utils/terrain.py``, then ``binary_dilation`` by ``ones((3, 1))``): a cell is a raw edge when
  exactly one of its x-neighbours rises above it (the reference adds +1 for the next and -1 for the previous, so
  a one-cell trench, lower than both, sums to 0 and is not an edge); dilation along x only. ``trenches=True``
  also marks one-cell trenches (either neighbour rising), an option.
- ``"xy"`` (an option): a neighbour of the 8 (x, y and both diagonals) rising above the cell, so stone sides and
  band sides count too; dilation by a disk of ``radius_m``. A diagonal neighbour is sqrt(2) cells away, so its
  threshold is sqrt(2) * threshold_m (the same slope); with the axis threshold, 5 cm roughness of +-0.06 m alone
  reports diagonal "jumps" on flat ground, while every real vertical jump is still seen by the axis neighbours.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import warp as wp

from xp_engine.kernels.common import check_array, check_cell, check_heights_numpy
from xp_engine.kernels.height_grid import HeightGrid, check_height_grid

EDGE_MODES = ("x", "xy")
REFERENCE_MAX_SLOPE = 1.5
"""Reference slope_treshold: a rise above 1.5 cell sizes per cell is a jump (0.075 m at 5 cm, 0.15 m at 10 cm)."""
REFERENCE_EDGE_RADIUS_M = 0.05
"""Reference edge_width_thresh [m]."""

_NEIGHBOURS = {
    "x": ((1, 0), (-1, 0)),
    "xy": ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)),
}


def default_threshold_m(cell_m: float) -> float:
    """The reference jump threshold [m] for a grid of ``cell_m``: 1.5 * cell_m."""
    return REFERENCE_MAX_SLOPE * check_cell(cell_m)


def _check_mode(mode: str) -> str:
    if mode not in EDGE_MODES:
        raise ValueError(f"mode must be one of {EDGE_MODES}, got {mode!r}")
    return mode


def _footprint(mode: str, radius_m: float, cell_m: float) -> tuple[int, int, float]:
    """(radius in whole cells along x, along y, squared radius in cells^2 with slack) of the dilation."""
    if not (math.isfinite(radius_m) and radius_m >= 0):
        raise ValueError(f"radius_m must be a finite radius >= 0 [m], got {radius_m}")
    r_cells = radius_m / cell_m
    rc = math.floor(r_cells + 1e-6)  # reference: int(0.05 / 0.05) = 1, int(0.05 / 0.1) = 0
    return rc, (rc if mode == "xy" else 0), r_cells * r_cells + 1e-6


def _check_threshold(threshold_m: float | None, cell_m: float) -> float:
    thr = default_threshold_m(cell_m) if threshold_m is None else float(threshold_m)
    if not (math.isfinite(thr) and thr >= 0):
        raise ValueError(f"threshold_m must be a finite height >= 0 [m], got {threshold_m}")
    return thr


def _check_vertical_step(vertical_step_m: float) -> float:
    vs = float(vertical_step_m)
    if not (math.isfinite(vs) and vs >= 0):
        raise ValueError(f"vertical_step_m must be a finite height quantum >= 0 [m] (0: compare metres), got "
                         f"{vertical_step_m}")
    return vs


def _thresholds(threshold_m: float | None, cell: float, vs: float) -> tuple[float, float]:
    """(axis, diagonal) thresholds in the comparison's unit: height units when ``vs > 0``, else metres.

    The default axis threshold in units is the reference's ``slope_treshold * (horizontal_scale / vertical_scale)``
    (1.5 * 10 = 15.0 at 5 cm / 5 mm)."""
    thr = _check_threshold(threshold_m, cell)
    if vs > 0:
        thr = REFERENCE_MAX_SLOPE * (cell / vs) if threshold_m is None else thr / vs
    return thr, thr * math.sqrt(2.0)


# ----------------------------------------------------------------------------------------------------------
# Warp


@wp.func
def _level(h: wp.array2d(dtype=wp.float32), i: int, j: int, vs: wp.float64) -> wp.float64:
    """Height of cell (i, j) in the comparison's unit: whole height units round(h / vs) when vs > 0, else metres."""
    if vs > wp.float64(0.0):
        return wp.floor(wp.float64(h[i, j]) / vs + wp.float64(0.5))
    return wp.float64(h[i, j])


@wp.func
def _rises(h: wp.array2d(dtype=wp.float32), i: int, j: int, di: int, dj: int, hc: wp.float64, thr: wp.float64,
           vs: wp.float64) -> bool:
    """True when neighbour (i + di, j + dj) exists and is higher than ``hc`` by more than ``thr``."""
    ni = i + di
    nj = j + dj
    if ni < 0 or ni >= h.shape[0] or nj < 0 or nj >= h.shape[1]:
        return False
    return _level(h, ni, nj, vs) - hc > thr


@functools.cache
def _make_edge_mask_kernel(mode: str, trenches: bool):
    diagonal = mode == "xy"
    either = diagonal or trenches  # xy, or x with trenches: any rising neighbour; x: exactly one x-neighbour

    @wp.func
    def raw_edge(h: wp.array2d(dtype=wp.float32), i: int, j: int, thr: wp.float64, thr_diag: wp.float64,
                 vs: wp.float64) -> bool:
        hc = _level(h, i, j, vs)
        nxt = _rises(h, i, j, 1, 0, hc, thr, vs)
        prv = _rises(h, i, j, -1, 0, hc, thr, vs)
        e = nxt != prv
        if wp.static(either):
            e = nxt or prv
        if wp.static(diagonal):
            e = e or _rises(h, i, j, 0, 1, hc, thr, vs) or _rises(h, i, j, 0, -1, hc, thr, vs)
            e = e or _rises(h, i, j, 1, 1, hc, thr_diag, vs) or _rises(h, i, j, 1, -1, hc, thr_diag, vs)
            e = e or _rises(h, i, j, -1, 1, hc, thr_diag, vs) or _rises(h, i, j, -1, -1, hc, thr_diag, vs)
        return e

    @wp.kernel(module="unique", enable_backward=False)
    def edge_mask_kernel(
        grid: HeightGrid,
        thr: wp.float64,
        thr_diag: wp.float64,
        vs: wp.float64,
        rx: int,
        ry: int,
        r2: float,
        out: wp.array2d(dtype=wp.bool),
    ):
        i, j = wp.tid()
        h = grid.heights_m
        hit = bool(False)  # noqa: UP018 (a Warp dynamic variable, assigned in the loop)
        for di in range(-rx, rx + 1):
            for dj in range(-ry, ry + 1):
                ci = i + di
                cj = j + dj
                inside = ci >= 0 and ci < h.shape[0] and cj >= 0 and cj < h.shape[1]
                if inside and float(di * di + dj * dj) <= r2 and raw_edge(h, ci, cj, thr, thr_diag, vs):
                    hit = True
        out[i, j] = hit

    return edge_mask_kernel


@wp.kernel(enable_backward=False)
def _feet_on_edge_kernel(
    mask: wp.array2d(dtype=wp.bool),
    grid: HeightGrid,
    foot_pos_w: wp.array2d(dtype=wp.vec3),
    out: wp.array2d(dtype=wp.bool),
):
    e, f = wp.tid()
    p = foot_pos_w[e, f]
    # Nearest cell (the reference's round((xy + border) / cell)), clamped to the grid; float64 so the cell choice
    # matches the numpy reference away from exact half-cell ties.
    half = wp.float64(0.5)
    i = wp.clamp(int(wp.floor((wp.float64(p[0]) - grid.origin_x_m) / grid.cell_m + half)), 0, mask.shape[0] - 1)
    j = wp.clamp(int(wp.floor((wp.float64(p[1]) - grid.origin_y_m) / grid.cell_m + half)), 0, mask.shape[1] - 1)
    out[e, f] = mask[i, j]


def compute_edge_mask(
    height_grid: HeightGrid,
    out_mask: wp.array,
    *,
    mode: str = "x",
    threshold_m: float | None = None,
    radius_m: float = REFERENCE_EDGE_RADIUS_M,
    vertical_step_m: float = 0.0,
    trenches: bool = False,
) -> None:
    """Write the edge mask of a height grid into ``out_mask``.

    Args:
        height_grid: ``HeightGrid`` of ground heights [m], [nx, ny] (``kernels.height_grid.shared_height_grid``).
        out_mask: Caller-owned wp.array2d bool [nx, ny] on the grid's device.
        mode: ``"x"`` (reference) or ``"xy"``.
        threshold_m: Jump threshold [m]; None = 1.5 * cell_m (reference).
        radius_m: Dilation radius [m] (reference 0.05).
        vertical_step_m: Height quantum [m] of the grid (``TerrainMap.vertical_step_m``, reference 0.005): jumps
            are compared in whole units of it; 0 compares metres.
        trenches: x mode: also mark one-cell trenches (the reference does not).
    """
    check_height_grid(height_grid)
    heights_m = height_grid.heights_m
    cell = float(height_grid.cell_m)
    mode = _check_mode(mode)
    vs = _check_vertical_step(vertical_step_m)
    thr, thr_diag = _thresholds(threshold_m, cell, vs)
    rx, ry, r2 = _footprint(mode, radius_m, cell)
    check_array(out_mask, "out_mask", wp.bool, heights_m.shape, heights_m.device)
    wp.launch(
        _make_edge_mask_kernel(mode, bool(trenches)),
        dim=heights_m.shape,
        inputs=[height_grid, thr, thr_diag, vs, rx, ry, r2],
        outputs=[out_mask],
        device=heights_m.device,
    )


def feet_on_edge(
    edge_mask: wp.array,
    height_grid: HeightGrid,
    foot_pos_w: wp.array,
    out_on_edge: wp.array,
) -> None:
    """Look up, for every foot, whether its nearest cell is an edge cell.

    Args:
        edge_mask: wp.array2d bool [nx, ny] from ``compute_edge_mask``.
        height_grid: The ``HeightGrid`` the mask was computed on (its origin [m] and cell size [m] place the feet).
        foot_pos_w: wp.array2d vec3 [num_envs, num_feet], world foot positions [m] (z is ignored).
        out_on_edge: Caller-owned wp.array2d bool [num_envs, num_feet]. Feet off the map use the nearest border cell.
    """
    if not isinstance(edge_mask, wp.array) or edge_mask.ndim != 2 or edge_mask.dtype != wp.bool:
        raise ValueError("edge_mask must be a 2-D wp.array of bool [nx, ny]")
    check_height_grid(height_grid)
    if tuple(edge_mask.shape) != (height_grid.nx, height_grid.ny):
        raise ValueError(f"edge_mask has shape {tuple(edge_mask.shape)}, but the height grid is "
                         f"({height_grid.nx}, {height_grid.ny})")
    if height_grid.heights_m.device != edge_mask.device:
        raise ValueError(f"height_grid is on {height_grid.heights_m.device}, edge_mask on {edge_mask.device}")
    if not isinstance(foot_pos_w, wp.array) or foot_pos_w.ndim != 2 or foot_pos_w.dtype != wp.vec3:
        raise ValueError("foot_pos_w must be a 2-D wp.array of vec3 [num_envs, num_feet]")
    check_array(foot_pos_w, "foot_pos_w", wp.vec3, foot_pos_w.shape, edge_mask.device)
    check_array(out_on_edge, "out_on_edge", wp.bool, foot_pos_w.shape, edge_mask.device)
    wp.launch(
        _feet_on_edge_kernel,
        dim=foot_pos_w.shape,
        inputs=[edge_mask, height_grid, foot_pos_w],
        outputs=[out_on_edge],
        device=edge_mask.device,
    )


# ----------------------------------------------------------------------------------------------------------
# numpy references


def edge_mask_reference(
    heights_m: np.ndarray,
    cell_m: float,
    *,
    mode: str = "x",
    threshold_m: float | None = None,
    radius_m: float = REFERENCE_EDGE_RADIUS_M,
    vertical_step_m: float = 0.0,
    trenches: bool = False,
) -> np.ndarray:
    """numpy reference of ``compute_edge_mask``: bool [nx, ny].

    Loops over the (few) neighbour and dilation offsets; each step compares shifted copies of the grid (float64
    height units when ``vertical_step_m > 0``, else the float32 metres widened to float64, as the kernel).
    """
    h = check_heights_numpy(heights_m)
    cell = check_cell(cell_m)
    mode = _check_mode(mode)
    vs = _check_vertical_step(vertical_step_m)
    thr, thr_diag = _thresholds(threshold_m, cell, vs)
    h = h.astype(np.float64)  # the kernel's float64 comparison of the float32 heights
    if vs > 0:
        h = np.floor(h / vs + 0.5)
    thresholds = {1: thr, 2: thr_diag}  # by di^2 + dj^2 of the neighbour
    rx, ry, r2 = _footprint(mode, radius_m, cell)
    nx, ny = h.shape

    def rises(di: int, dj: int) -> np.ndarray:
        """[nx, ny]: the neighbour (i + di, j + dj) exists and rises above (i, j) by more than the threshold."""
        out = np.zeros((nx, ny), dtype=bool)
        i0, i1 = max(0, -di), nx - max(0, di)
        j0, j1 = max(0, -dj), ny - max(0, dj)
        out[i0:i1, j0:j1] = h[i0 + di : i1 + di, j0 + dj : j1 + dj] - h[i0:i1, j0:j1] > thresholds[di * di + dj * dj]
        return out

    nxt, prv = rises(1, 0), rises(-1, 0)
    if mode == "x" and not trenches:
        raw = nxt != prv  # the reference's move_x != 0: +1 for a rising next cell, -1 for a rising previous one
    else:
        raw = nxt | prv
    if mode == "xy":
        for di, dj in _NEIGHBOURS["xy"][2:]:
            raw |= rises(di, dj)
    mask = np.zeros((nx, ny), dtype=bool)
    for di in range(-rx, rx + 1):
        for dj in range(-ry, ry + 1):
            if di * di + dj * dj > r2:
                continue
            # mask[i, j] |= raw[i + di, j + dj]
            i0, i1 = max(0, -di), nx - max(0, di)
            j0, j1 = max(0, -dj), ny - max(0, dj)
            mask[i0:i1, j0:j1] |= raw[i0 + di : i1 + di, j0 + dj : j1 + dj]
    return mask


def feet_on_edge_reference(
    edge_mask: np.ndarray, origin_xy_m: tuple[float, float], cell_m: float, foot_pos_w: np.ndarray
) -> np.ndarray:
    """numpy reference of ``feet_on_edge``: foot_pos_w [num_envs, num_feet, >=2] -> bool [num_envs, num_feet]."""
    mask = np.asarray(edge_mask, dtype=bool)
    cell = check_cell(cell_m)
    feet = np.asarray(foot_pos_w, dtype=np.float64)
    out = np.zeros(feet.shape[:2], dtype=bool)
    for e in range(feet.shape[0]):
        for f in range(feet.shape[1]):
            i = int(np.floor((feet[e, f, 0] - origin_xy_m[0]) / cell + 0.5))
            j = int(np.floor((feet[e, f, 1] - origin_xy_m[1]) / cell + 0.5))
            out[e, f] = mask[min(max(i, 0), mask.shape[0] - 1), min(max(j, 0), mask.shape[1] - 1)]
    return out
