"""The terrain height grid as one Warp struct, and the one device copy of a ``TerrainMap``'s grid per process.

``HeightGrid`` carries what a kernel needs to read the terrain: the device heights and the grid geometry. Kernels
take it by value (one launch argument instead of ``heights, x0, y0, cell``). Fields:

- ``heights_m``: wp.array2d float32 [nx, ny], ground height [m]; cell (i, j) is at world
  ``x = origin_x_m + i * cell_m``, ``y = origin_y_m + j * cell_m`` (axis 0 = x, the ``TerrainMap`` convention).
- ``origin_x_m``, ``origin_y_m``: float64, world xy [m] of cell (0, 0).
- ``cell_m``: float64, cell size [m] (> 0); ``cells_per_m``: float64, ``1 / cell_m`` [1/m].
- ``nx``, ``ny``: int32, the grid shape (``heights_m.shape``).

``shared_height_grid(terrain_map, device)`` uploads a map's heights once per (map, device) and hands every caller
of the process the same struct, so the env's kernels, the depth camera and tools share one device copy.
``make_height_grid`` builds an unshared grid from a numpy array (tests, ad-hoc grids).
"""

from __future__ import annotations

import math
import weakref
from typing import TYPE_CHECKING

import numpy as np
import warp as wp

from xp_engine.kernels.common import check_cell, check_heights_numpy, check_heights_warp

if TYPE_CHECKING:
    from xp_engine.terrain.map import TerrainMap


@wp.struct
class HeightGrid:
    """Device height grid [m] and its geometry (module doc); pass it to kernels by value."""

    heights_m: wp.array2d(dtype=wp.float32)
    origin_x_m: wp.float64
    origin_y_m: wp.float64
    cell_m: wp.float64
    cells_per_m: wp.float64
    nx: wp.int32
    ny: wp.int32


_SHARED: dict[int, dict[str, HeightGrid]] = {}
"""id(TerrainMap) -> {device alias: HeightGrid}; an entry leaves when its map is garbage-collected."""


def _check_origin(origin_xy_m, name: str = "origin_xy_m") -> tuple[float, float]:
    """Two finite numbers [m]."""
    try:
        xy = np.asarray(origin_xy_m, dtype=np.float64)
    except (TypeError, ValueError):
        xy = None
    if xy is None or xy.shape != (2,) or not np.all(np.isfinite(xy)):
        raise ValueError(f"{name} must be two finite numbers (world xy [m] of cell (0, 0)), got {origin_xy_m!r}")
    return float(xy[0]), float(xy[1])


def make_height_grid(heights_m, origin_xy_m, cell_m: float, device=None) -> HeightGrid:
    """Validate a numpy height grid and upload it to ``device`` as a new (unshared) ``HeightGrid``.

    Args:
        heights_m: float [nx, ny], ground heights [m], finite, at least 2 x 2.
        origin_xy_m: World xy [m] of cell (0, 0).
        cell_m: Cell size [m], > 0.
        device: Warp device (None: the current default).

    Raises ValueError naming ``heights_m``, ``origin_xy_m`` or ``cell_m`` for a bad input.
    """
    h = np.ascontiguousarray(check_heights_numpy(heights_m))
    x0, y0 = _check_origin(origin_xy_m)
    cell = check_cell(cell_m)
    grid = HeightGrid()
    grid.heights_m = wp.array(h, dtype=wp.float32, device=device)
    grid.origin_x_m = x0
    grid.origin_y_m = y0
    grid.cell_m = cell
    grid.cells_per_m = 1.0 / cell
    grid.nx, grid.ny = (int(n) for n in h.shape)
    return grid


def shared_height_grid(terrain_map: TerrainMap, device=None) -> HeightGrid:
    """The one ``HeightGrid`` of ``terrain_map`` on ``device`` in this process (uploaded at the first call).

    Later calls with the same map object and device return the same struct (same ``heights_m`` array). The copy is
    taken at the first call: edit a map's heights in place after that and the device grid does not follow (build a
    new ``TerrainMap`` instead).
    """
    dev = wp.get_device(device)
    per_device = _SHARED.get(id(terrain_map))
    if per_device is None:
        per_device = _SHARED[id(terrain_map)] = {}
        weakref.finalize(terrain_map, _SHARED.pop, id(terrain_map), None)
    grid = per_device.get(dev.alias)
    if grid is None:
        grid = make_height_grid(terrain_map.heights_m, terrain_map.origin_xy_m, terrain_map.cell_m, device=dev)
        per_device[dev.alias] = grid
    return grid


def check_height_grid(grid, name: str = "height_grid") -> None:
    """A ``HeightGrid`` with a 2-D float32 device array and consistent geometry (host fields only, no device
    read-back, so it is safe inside a CUDA-graph capture); ValueError naming the field otherwise."""
    if not isinstance(grid, HeightGrid.cls):
        raise ValueError(f"{name} must be a HeightGrid (kernels.height_grid.shared_height_grid or make_height_grid), "
                         f"got {type(grid).__name__}")
    check_heights_warp(grid.heights_m, f"{name}.heights_m")
    if (grid.nx, grid.ny) != tuple(grid.heights_m.shape):
        raise ValueError(f"{name}.nx, {name}.ny = ({grid.nx}, {grid.ny}) do not match heights_m.shape "
                         f"{tuple(grid.heights_m.shape)}")
    check_cell(grid.cell_m, f"{name}.cell_m")
    if not math.isclose(grid.cells_per_m * grid.cell_m, 1.0, rel_tol=1e-9):
        raise ValueError(f"{name}.cells_per_m must be 1 / cell_m, got {grid.cells_per_m} for cell_m = {grid.cell_m}")
    _check_origin((grid.origin_x_m, grid.origin_y_m), f"{name}.origin_x_m/origin_y_m")
