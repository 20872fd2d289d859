"""The reference mesh's vertical walls as a floor heightfield plus static boxes, for contact models that collide
with heightfields and convex shapes only (plain MuJoCo, the batched ``mujoco`` path): MuJoCo collides a mesh by its
convex hull, and a heightfield makes every jump a ramp one cell wide.

The reference mesh (``terrain.mesh``) moves the low vertex of every jump one cell onto the high one, so the low
ground runs flat up to the high vertex and the wall stands there. Rebuilt from two pieces:

- the **floor**: the height grid with every vertex above a jump whose low neighbour moved (a wall's top edge)
  lowered to that neighbour's height (the lowest, if several), so the floor runs flat up to the wall as on the mesh;
- **boxes** over the *wall squares*: the grid squares whose four vertices sit below no jump (none moves) and at
  least one of which was lowered. A box's faces stand on the grid lines of its squares (the wall's vertices), its
  top is the middle of the lowered vertices' own heights (the obstacle's lip), its bottom below the floor.

Inside an obstacle the floor keeps the true heights (rough tops, tilted stones), so the surface, max(floor, boxes),
is the mesh's everywhere except on the one ring of wall squares, where the box's flat top stands for the mesh's two
triangles: off by at most the height difference of neighbouring vertices there (sub-threshold roughness, the tilt
of a stone), plus the merge tolerance. Wall squares of (nearly) equal top merge greedily into few rectangles. A
one-vertex-wide ridge, a zero-thickness fin on the mesh, gets no box and keeps its heightfield ramps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from xp_engine.terrain.map import TerrainMap
from xp_engine.terrain.mesh import REFERENCE_MAX_SLOPE, jump_units, vertex_moves

HFIELD_BASE_M = 1.0
"""Thickness [m] of a MuJoCo heightfield's solid base below its lowest sample (the asset's fourth size), in plain
MuJoCo and on the batched ``mujoco`` path alike. MuJoCo collides a convex geom with a heightfield cell by cell, each
cell a prism from the base up to the surface; with a thin base (Newton's default 0.1 mm) a box or capsule that
sinks a few mm into ground at the lowest level is nearer the prism's bottom than its top and is pushed down
through it."""
MERGE_TOL_M = 0.02
"""Default spread [m] of the square tops one box may take (its top is the middle of their range)."""
FOOTING_M = 0.05
"""Depth [m] a box reaches below the lowest floor vertex under it (inside the heightfield's solid)."""


@dataclass(frozen=True)
class WallSquares:
    """Per-grid-square wall data of a height grid [nx, ny] (square (i, j) = vertices (i..i+1, j..j+1)).

    Attributes:
        floor_m: Floor heights [m], float64 [nx, ny]: the grid with the walls' top edges lowered.
        mask: Wall squares, bool [nx - 1, ny - 1].
        top_m: Box top [m] of each wall square, float64 [nx - 1, ny - 1], NaN elsewhere: the middle of its lowered
            vertices' own heights (the lip), so the box's flat top is off the mesh's lip by at most half their spread.
    """

    floor_m: np.ndarray
    mask: np.ndarray
    top_m: np.ndarray


def _vertices_any(squares: np.ndarray) -> np.ndarray:
    """Per vertex, whether any of the (up to four) squares around it is True: bool [nx, ny] of [nx - 1, ny - 1]."""
    nx, ny = squares.shape[0] + 1, squares.shape[1] + 1
    out = np.zeros((nx, ny), dtype=bool)
    for di in (0, 1):
        for dj in (0, 1):
            out[di:nx - 1 + di, dj:ny - 1 + dj] |= squares
    return out


def _square_corners(v: np.ndarray) -> np.ndarray:
    """The four corner values of every square, [4, nx - 1, ny - 1] of [nx, ny]."""
    return np.stack([v[:-1, :-1], v[1:, :-1], v[:-1, 1:], v[1:, 1:]])


MOVE_DIRECTIONS = ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (-1, -1))
"""Neighbour offsets (di, dj) the reference's move rule compares: along x, y and the main diagonal."""


def below_jump(units: np.ndarray, threshold: float) -> np.ndarray:
    """Vertices with a neighbour along x, y or the main diagonal (``MOVE_DIRECTIONS``) higher by more than
    ``threshold``, bool [nx, ny] (``units``, ``threshold`` as ``terrain.mesh.jump_units`` gives them)."""
    out = np.zeros(units.shape, dtype=bool)
    for di, dj in ((1, 0), (0, 1), (1, 1)):
        a = units[: units.shape[0] - di, : units.shape[1] - dj]
        b = units[di:, dj:]
        out[: units.shape[0] - di, : units.shape[1] - dj] |= b - a > threshold
        out[di:, dj:] |= a - b > threshold
    return out


def wall_squares(heights_m: np.ndarray, cell_m: float, vertical_step_m: float = 0.0,
                 max_slope: float = REFERENCE_MAX_SLOPE) -> WallSquares:
    """The floor and the wall squares of a height grid [m], float [nx, ny] (jumps as ``terrain.mesh.jump_units``)."""
    h = np.asarray(heights_m, dtype=np.float64)
    units, threshold = jump_units(h, cell_m, vertical_step_m, max_slope)
    shift_x, shift_y = vertex_moves(units, threshold)
    moved = (shift_x != 0) | (shift_y != 0)
    nx, ny = h.shape
    low_m = np.full(h.shape, np.inf)  # per vertex: the lowest moved neighbour below a jump from it (inf: none)
    for di, dj in MOVE_DIRECTIONS:
        top = (slice(max(-di, 0), nx - max(di, 0)), slice(max(-dj, 0), ny - max(dj, 0)))
        low = (slice(max(di, 0), nx - max(-di, 0)), slice(max(dj, 0), ny - max(-dj, 0)))
        drop = (units[top] - units[low] > threshold) & moved[low]
        low_m[top] = np.where(drop, np.minimum(low_m[top], h[low]), low_m[top])
    top_edge = np.isfinite(low_m)
    mask = ~_square_corners(below_jump(units, threshold)).any(axis=0) & _square_corners(top_edge).any(axis=0)
    # a top edge is lowered where a box restores its height, or where it moved itself (its place is the low side's);
    # an unmoved one in no wall square (a one-vertex ridge: the mesh's zero-thickness fin) keeps its height
    lowered = top_edge & (moved | _vertices_any(mask))
    lips = _square_corners(np.where(lowered, h, np.nan))
    with np.errstate(invalid="ignore"):  # squares without a lowered vertex (all NaN) are no wall squares
        top_m = 0.5 * (np.fmax.reduce(lips) + np.fmin.reduce(lips))
    return WallSquares(floor_m=np.where(lowered, low_m, h), mask=mask, top_m=np.where(mask, top_m, np.nan))


def merge_rectangles(mask: np.ndarray, values: np.ndarray, tol: float = 0.0) -> np.ndarray:
    """Greedy cover of the True cells of ``mask`` (bool [nx, ny]) by disjoint axis-aligned rectangles, each spanning
    ``values`` (float [nx, ny]) within ``tol``: from the first free cell in row-major order, grow along axis 1 (y), then
    along axis 0 (x) while a whole row fits. Returns int64 [K, 4] of half-open cell ranges (i0, i1, j0, j1)."""
    mask = np.asarray(mask, dtype=bool)
    values = np.asarray(values, dtype=np.float64)
    free = mask.copy()
    nx, ny = mask.shape
    out = []
    for i, j in zip(*np.nonzero(mask)):
        if not free[i, j]:
            continue
        lo = hi = values[i, j]
        j1 = j + 1
        while j1 < ny and free[i, j1] and max(hi, values[i, j1]) - min(lo, values[i, j1]) <= tol:
            lo, hi = min(lo, values[i, j1]), max(hi, values[i, j1])
            j1 += 1
        i1 = i + 1
        while i1 < nx and free[i1, j:j1].all():
            row = values[i1, j:j1]
            if max(hi, row.max()) - min(lo, row.min()) > tol:
                break
            lo, hi = min(lo, row.min()), max(hi, row.max())
            i1 += 1
        free[i:i1, j:j1] = False
        out.append((i, i1, j, j1))
    return np.asarray(out, dtype=np.int64).reshape(-1, 4)


@dataclass(frozen=True)
class WallBoxes:
    """A map's floor heightfield and wall boxes, world frame.

    Attributes:
        floor_m: Floor heights [m], float32 [nx, ny], on the map's grid (``TerrainMap.heights_m`` layout).
        rects: Grid squares of each box, int64 [K, 4]: half-open ranges (i0, i1, j0, j1).
        center_m: Box centres [m], float64 [K, 3].
        half_m: Box half extents [m], float64 [K, 3].
    """

    floor_m: np.ndarray
    rects: np.ndarray
    center_m: np.ndarray
    half_m: np.ndarray

    @property
    def count(self) -> int:
        """Number of boxes."""
        return int(self.rects.shape[0])

    def surface_at(self, xy_m: np.ndarray, floor_at) -> np.ndarray:
        """Height [m] of max(floor, boxes) at world points [m], [P, 2] -> [P]; ``floor_at(xy) -> [P]`` samples the
        floor (the caller's triangulation)."""
        xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
        z = np.asarray(floor_at(xy), dtype=np.float64).copy()
        lo, hi = self.center_m[:, :2] - self.half_m[:, :2], self.center_m[:, :2] + self.half_m[:, :2]
        top = self.center_m[:, 2] + self.half_m[:, 2]
        for k in range(self.count):
            inside = np.all((xy >= lo[k]) & (xy <= hi[k]), axis=1)
            z[inside] = np.maximum(z[inside], top[k])
        return z


def wall_boxes(terrain_map: TerrainMap, *, merge_tol_m: float = MERGE_TOL_M, footing_m: float = FOOTING_M,
               max_slope: float = REFERENCE_MAX_SLOPE) -> WallBoxes:
    """The floor and the merged wall boxes of ``terrain_map`` (jumps in whole ``vertical_step_m`` units, as the
    reference and the probe contacts compare them)."""
    if not merge_tol_m >= 0 or not footing_m >= 0:
        raise ValueError(f"merge_tol_m and footing_m must be >= 0 [m], got {merge_tol_m}, {footing_m}")
    ws = wall_squares(terrain_map.heights_m, terrain_map.cell_m, terrain_map.vertical_step_m, max_slope)
    rects = merge_rectangles(ws.mask, np.nan_to_num(ws.top_m), merge_tol_m)
    cell = float(terrain_map.cell_m)
    x0, y0 = (float(v) for v in terrain_map.origin_xy_m)
    center = np.empty((len(rects), 3))
    half = np.empty((len(rects), 3))
    for k, (i0, i1, j0, j1) in enumerate(rects):
        tops = ws.top_m[i0:i1, j0:j1][ws.mask[i0:i1, j0:j1]]
        top = 0.5 * float(tops.max() + tops.min())
        bottom = float(ws.floor_m[i0:i1 + 1, j0:j1 + 1].min()) - footing_m
        center[k] = (x0 + 0.5 * (i0 + i1) * cell, y0 + 0.5 * (j0 + j1) * cell, 0.5 * (top + bottom))
        half[k] = (0.5 * (i1 - i0) * cell, 0.5 * (j1 - j0) * cell, 0.5 * (top - bottom))
    return WallBoxes(floor_m=ws.floor_m.astype(np.float32), rects=rects, center_m=center, half_m=half)


TOP_RAISE_M = 0.05
"""Height [m] above the map's median floor height from which a square counts as an obstacle top (``top_boxes``)."""


def top_boxes(terrain_map: TerrainMap, *, min_raise_m: float = TOP_RAISE_M, merge_tol_m: float = MERGE_TOL_M,
              footing_m: float = FOOTING_M, max_slope: float = REFERENCE_MAX_SLOPE) -> WallBoxes:
    """Boxes under the obstacle tops inside the wall rings of ``wall_boxes``: every grid square that is no wall
    square and whose four floor vertices all stand ``min_raise_m`` or more above the map's median floor height (the
    tops of boxes, steps and platforms; not the ground, gap floors or stones over a pit), merged within
    ``merge_tol_m``; each box's top is the middle of its squares' floor heights, its bottom ``footing_m`` below their
    lowest vertex. For a contact model whose legs collide with boxes only (``SimCfg.leg_top_boxes``): the floor
    heightfield keeps the surface for the feet, the boxes give the legs the same tops. ``floor_m`` is the walls'
    floor."""
    if not min_raise_m >= 0 or not merge_tol_m >= 0 or not footing_m >= 0:
        raise ValueError(f"min_raise_m, merge_tol_m and footing_m must be >= 0 [m], got {min_raise_m}, {merge_tol_m}, "
                         f"{footing_m}")
    ws = wall_squares(terrain_map.heights_m, terrain_map.cell_m, terrain_map.vertical_step_m, max_slope)
    floor = ws.floor_m
    corners = _square_corners(floor)  # [4, nx - 1, ny - 1]
    mask = ~ws.mask & (corners.min(axis=0) >= float(np.median(floor)) + min_raise_m)
    mid = 0.5 * (corners.max(axis=0) + corners.min(axis=0))
    rects = merge_rectangles(mask, mid, merge_tol_m)
    cell = float(terrain_map.cell_m)
    x0, y0 = (float(v) for v in terrain_map.origin_xy_m)
    center, half = np.empty((len(rects), 3)), np.empty((len(rects), 3))
    for k, (i0, i1, j0, j1) in enumerate(rects):
        block = floor[i0:i1 + 1, j0:j1 + 1]
        top, bottom = 0.5 * float(block.max() + block.min()), float(block.min()) - footing_m
        center[k] = (x0 + 0.5 * (i0 + i1) * cell, y0 + 0.5 * (j0 + j1) * cell, 0.5 * (top + bottom))
        half[k] = (0.5 * (i1 - i0) * cell, 0.5 * (j1 - j0) * cell, 0.5 * (top - bottom))
    return WallBoxes(floor_m=floor.astype(np.float32), rects=rects, center_m=center, half_m=half)
