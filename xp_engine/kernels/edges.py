"""Edge mask of a height grid, and the per-foot "is this foot on an edge cell" lookup (Warp + numpy references).

Edge rule. A cell is a *raw* edge cell when one of its neighbours rises above it by more than ``threshold_m``:
it is the low-side cell of a jump, exactly the cells the reference marks with ``move_x != 0`` in
``convert_heightfield_to_trimesh`` (default threshold 1.5 * cell_m = 0.075 m at 5 cm). The mask is the raw
mask dilated by ``radius_m`` (reference ``edge_width_thresh`` 0.05 m = one cell), which also covers the first
cell on the high side, so a foot "within 5 cm of an edge" on either side is flagged.

Modes:
- ``"x"``: the reference. Neighbours and dilation along x only (jumps the robot walks across).
- ``"xy"`` (default): the 8 neighbours (x, y and both diagonals), so stone sides and band sides count too;
  dilation by a disk of ``radius_m``. A diagonal neighbour is sqrt(2) cells away, so its threshold is
  sqrt(2) * threshold_m (the same slope); with the axis threshold, 5 cm roughness of +-0.06 m alone reports
  diagonal "jumps" on flat ground, while every real vertical jump is still seen by the axis neighbours.

One deliberate difference from the reference: a cell lower than *both* x-neighbours (a one-cell trench) is an
edge here; the reference's ``move_x`` sums +1 and -1 there and misses it.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import warp as wp

from xp_engine.kernels.common import check_array, check_cell, check_heights_numpy, check_heights_warp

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


# ----------------------------------------------------------------------------------------------------------
# Warp


@wp.func
def _rises(h: wp.array2d(dtype=wp.float32), i: int, j: int, di: int, dj: int, hc: float, thr: float) -> bool:
    """True when neighbour (i + di, j + dj) exists and is higher than ``hc`` by more than ``thr``."""
    ni = i + di
    nj = j + dj
    if ni < 0 or ni >= h.shape[0] or nj < 0 or nj >= h.shape[1]:
        return False
    return h[ni, nj] - hc > thr


@functools.cache
def _make_edge_mask_kernel(mode: str):
    diagonal = mode == "xy"

    @wp.func
    def raw_edge(h: wp.array2d(dtype=wp.float32), i: int, j: int, thr: float, thr_diag: float) -> bool:
        hc = h[i, j]
        e = _rises(h, i, j, 1, 0, hc, thr) or _rises(h, i, j, -1, 0, hc, thr)
        if wp.static(diagonal):
            e = e or _rises(h, i, j, 0, 1, hc, thr) or _rises(h, i, j, 0, -1, hc, thr)
            e = e or _rises(h, i, j, 1, 1, hc, thr_diag) or _rises(h, i, j, 1, -1, hc, thr_diag)
            e = e or _rises(h, i, j, -1, 1, hc, thr_diag) or _rises(h, i, j, -1, -1, hc, thr_diag)
        return e

    @wp.kernel(module="unique", enable_backward=False)
    def edge_mask_kernel(
        h: wp.array2d(dtype=wp.float32),
        thr: float,
        thr_diag: float,
        rx: int,
        ry: int,
        r2: float,
        out: wp.array2d(dtype=wp.bool),
    ):
        i, j = wp.tid()
        hit = bool(False)  # noqa: UP018 (a Warp dynamic variable, assigned in the loop)
        for di in range(-rx, rx + 1):
            for dj in range(-ry, ry + 1):
                ci = i + di
                cj = j + dj
                inside = ci >= 0 and ci < h.shape[0] and cj >= 0 and cj < h.shape[1]
                if inside and float(di * di + dj * dj) <= r2 and raw_edge(h, ci, cj, thr, thr_diag):
                    hit = True
        out[i, j] = hit

    return edge_mask_kernel


@wp.kernel(enable_backward=False)
def _feet_on_edge_kernel(
    mask: wp.array2d(dtype=wp.bool),
    origin_x: wp.float64,
    origin_y: wp.float64,
    cell: wp.float64,
    foot_pos_w: wp.array2d(dtype=wp.vec3),
    out: wp.array2d(dtype=wp.bool),
):
    e, f = wp.tid()
    p = foot_pos_w[e, f]
    # Nearest cell (the reference's round((xy + border) / cell)), clamped to the grid; float64 so the cell choice
    # matches the numpy reference away from exact half-cell ties.
    half = wp.float64(0.5)
    i = wp.clamp(int(wp.floor((wp.float64(p[0]) - origin_x) / cell + half)), 0, mask.shape[0] - 1)
    j = wp.clamp(int(wp.floor((wp.float64(p[1]) - origin_y) / cell + half)), 0, mask.shape[1] - 1)
    out[e, f] = mask[i, j]


def compute_edge_mask(
    heights_m: wp.array,
    cell_m: float,
    out_mask: wp.array,
    *,
    mode: str = "xy",
    threshold_m: float | None = None,
    radius_m: float = REFERENCE_EDGE_RADIUS_M,
) -> None:
    """Write the edge mask of a height grid into ``out_mask``.

    Args:
        heights_m: wp.array2d float32 [nx, ny], ground height [m] (axis 0 = x).
        cell_m: Cell size [m].
        out_mask: Caller-owned wp.array2d bool [nx, ny] on the same device.
        mode: ``"x"`` (reference) or ``"xy"``.
        threshold_m: Jump threshold [m]; None = 1.5 * cell_m (reference).
        radius_m: Dilation radius [m] (reference 0.05).
    """
    check_heights_warp(heights_m)
    cell = check_cell(cell_m)
    mode = _check_mode(mode)
    thr = _check_threshold(threshold_m, cell)
    rx, ry, r2 = _footprint(mode, radius_m, cell)
    check_array(out_mask, "out_mask", wp.bool, heights_m.shape, heights_m.device)
    wp.launch(
        _make_edge_mask_kernel(mode),
        dim=heights_m.shape,
        inputs=[heights_m, thr, thr * math.sqrt(2.0), rx, ry, r2],
        outputs=[out_mask],
        device=heights_m.device,
    )


def feet_on_edge(
    edge_mask: wp.array,
    origin_xy_m: tuple[float, float],
    cell_m: float,
    foot_pos_w: wp.array,
    out_on_edge: wp.array,
) -> None:
    """Look up, for every foot, whether its nearest cell is an edge cell.

    Args:
        edge_mask: wp.array2d bool [nx, ny] from ``compute_edge_mask``.
        origin_xy_m: World xy [m] of cell (0, 0).
        cell_m: Cell size [m].
        foot_pos_w: wp.array2d vec3 [num_envs, num_feet], world foot positions [m] (z is ignored).
        out_on_edge: Caller-owned wp.array2d bool [num_envs, num_feet]. Feet off the map use the nearest border cell.
    """
    if not isinstance(edge_mask, wp.array) or edge_mask.ndim != 2 or edge_mask.dtype != wp.bool:
        raise ValueError("edge_mask must be a 2-D wp.array of bool [nx, ny]")
    cell = check_cell(cell_m)
    if not isinstance(foot_pos_w, wp.array) or foot_pos_w.ndim != 2 or foot_pos_w.dtype != wp.vec3:
        raise ValueError("foot_pos_w must be a 2-D wp.array of vec3 [num_envs, num_feet]")
    check_array(foot_pos_w, "foot_pos_w", wp.vec3, foot_pos_w.shape, edge_mask.device)
    check_array(out_on_edge, "out_on_edge", wp.bool, foot_pos_w.shape, edge_mask.device)
    wp.launch(
        _feet_on_edge_kernel,
        dim=foot_pos_w.shape,
        inputs=[edge_mask, float(origin_xy_m[0]), float(origin_xy_m[1]), cell, foot_pos_w],
        outputs=[out_on_edge],
        device=edge_mask.device,
    )


# ----------------------------------------------------------------------------------------------------------
# numpy references


def edge_mask_reference(
    heights_m: np.ndarray,
    cell_m: float,
    *,
    mode: str = "xy",
    threshold_m: float | None = None,
    radius_m: float = REFERENCE_EDGE_RADIUS_M,
) -> np.ndarray:
    """numpy reference of ``compute_edge_mask``: bool [nx, ny].

    Loops over the (few) neighbour and dilation offsets; each step compares shifted float32 copies of the grid.
    """
    h = check_heights_numpy(heights_m)
    cell = check_cell(cell_m)
    mode = _check_mode(mode)
    thr = _check_threshold(threshold_m, cell)
    thresholds = {1: np.float32(thr), 2: np.float32(thr * math.sqrt(2.0))}  # by di^2 + dj^2 of the neighbour
    rx, ry, r2 = _footprint(mode, radius_m, cell)
    nx, ny = h.shape
    raw = np.zeros((nx, ny), dtype=bool)
    for di, dj in _NEIGHBOURS[mode]:
        # raw[i, j] |= h[i + di, j + dj] - h[i, j] > thr, over the cells whose neighbour exists.
        i0, i1 = max(0, -di), nx - max(0, di)
        j0, j1 = max(0, -dj), ny - max(0, dj)
        rise = h[i0 + di : i1 + di, j0 + dj : j1 + dj] - h[i0:i1, j0:j1]
        raw[i0:i1, j0:j1] |= rise > thresholds[di * di + dj * dj]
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
