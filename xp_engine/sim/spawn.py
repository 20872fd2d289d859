"""Spawn heights that keep every collider of the reset pose out of the terrain (host, build time).

The env spawns the trunk ``init_height_m`` above each sub-terrain's spawn point (the reference: 0.42 m over an
origin at z = 0) with the joints at default + U(0, 0.9) rad, clipped to the limits. The lowest collider of that pose
is a toe: the calf's upper limit keeps the knee bent by at least 0.916 rad, so a leg reaches at most
``A1_MAX_REACH_M`` below the thigh joint (at trunk-origin height), plus the toe radius. Where the terrain under the
robot's footprint rises above that, ``spawn_lift_m`` lifts the spawn by the difference (0 elsewhere), so no reset
starts a body inside a stone, hurdle or rough bump.
"""

from __future__ import annotations

import math

import numpy as np

from xp_engine.terrain.map import TerrainMap

A1_MAX_REACH_M = 2 * 0.2 * math.cos(0.5 * 0.916297857297) + 0.02
"""Deepest a toe's bottom gets below its thigh joint [m]: thigh and calf 0.2 m each, knee bent >= 0.916 rad (the
calf's upper limit), toe radius 0.02 m (0.379 m)."""
FOOTPRINT_X_M = (-0.6, 0.35)
"""Footprint of the A1 at its reset poses along the trunk's x [m] (colliders reach -0.54 .. 0.29; yaw 0 at reset)."""
FOOTPRINT_Y_M = (-0.35, 0.35)
"""Footprint along y [m] (colliders reach about +-0.34)."""


def footprint_max_height(terrain: TerrainMap, xy_m: np.ndarray, x_range_m=FOOTPRINT_X_M,
                         y_range_m=FOOTPRINT_Y_M) -> np.ndarray:
    """Highest terrain sample [m] in the box ``x_range_m`` x ``y_range_m`` around each point of ``xy_m`` [..., 2]."""
    xy = np.asarray(xy_m, np.float64)
    flat = xy.reshape(-1, 2)
    h = terrain.heights_m
    c, (x0, y0) = terrain.cell_m, terrain.origin_xy_m
    out = np.empty(len(flat), np.float32)
    for k, (x, y) in enumerate(flat):
        i0 = int(np.clip(math.floor((x + x_range_m[0] - x0) / c), 0, h.shape[0] - 1))
        i1 = int(np.clip(math.ceil((x + x_range_m[1] - x0) / c), 0, h.shape[0] - 1))
        j0 = int(np.clip(math.floor((y + y_range_m[0] - y0) / c), 0, h.shape[1] - 1))
        j1 = int(np.clip(math.ceil((y + y_range_m[1] - y0) / c), 0, h.shape[1] - 1))
        out[k] = h[i0:i1 + 1, j0:j1 + 1].max()
    return out.reshape(xy.shape[:-1])


def spawn_lift_m(terrain: TerrainMap, init_height_m: float, max_reach_m: float = A1_MAX_REACH_M) -> np.ndarray:
    """Lift [m] of each sub-terrain's spawn, shape [rows, cols]: how far the terrain under the footprint rises above
    the lowest point of the reset pose (spawn z + ``init_height_m`` - ``max_reach_m``), at least 0."""
    spawn = np.asarray(terrain.spawn_xyz_m, np.float64)
    top = footprint_max_height(terrain, spawn[..., :2])
    lowest = spawn[..., 2] + float(init_height_m) - float(max_reach_m)
    return np.maximum(top - lowest, 0.0).astype(np.float32)
