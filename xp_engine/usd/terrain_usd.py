"""Terrain -> USD: the ground mesh (vertical faces at steps and gaps), one named prim per sub-terrain, waypoints.

Layout under ``/World/Terrain`` (all coordinates world frame [m], z up):
    Ground                      UsdGeom.Mesh from ``heightfield_to_mesh``: vertex id = i * ny + j for cell (i, j)
    SubTerrains/r{row}_c{col}_{type}   Xform with xp:terrainType, xp:difficulty, xp:row, xp:col, xp:spawn_xyz_m,
                                       xp:bounds_xy_m (x0, y0, x1, y1)
        Waypoints               UsdGeom.Points, the sub-terrain's goals in order
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from xp_engine.terrain.map import TerrainMap, TerrainType
from xp_engine.terrain.mesh import heightfield_to_mesh
from xp_engine.usd.stage import WORLD_PATH, check_out_path, new_stage, save_stage

TERRAIN_PATH = f"{WORLD_PATH}/Terrain"
GROUND_PATH = f"{TERRAIN_PATH}/Ground"
SUBTERRAINS_PATH = f"{TERRAIN_PATH}/SubTerrains"
COLOR_MODES = ("height", "type")

WAYPOINT_WIDTH_M = 0.12
"""Display diameter [m] of a waypoint point."""

# Low -> high: dark blue-grey pits, grey-green ground, sand, light stone tops.
_HEIGHT_STOPS = np.array([[0.16, 0.20, 0.30], [0.42, 0.48, 0.42], [0.72, 0.66, 0.50], [0.92, 0.90, 0.86]])
_TYPE_COLORS = {
    TerrainType.PARKOUR: (0.80, 0.45, 0.30),
    TerrainType.HURDLE: (0.35, 0.55, 0.80),
    TerrainType.STEP: (0.55, 0.75, 0.40),
    TerrainType.GAP: (0.75, 0.40, 0.65),
    TerrainType.FLAT: (0.65, 0.65, 0.60),
    TerrainType.DEMO: (0.85, 0.75, 0.35),
}
_BORDER_COLOR = (0.45, 0.45, 0.45)


def sub_terrain_name(terrain_map: TerrainMap, row: int, col: int) -> str:
    """Prim name of sub-terrain (row, col), e.g. ``r0_c3_gap``."""
    return f"r{row}_c{col}_{TerrainType(int(terrain_map.type_ids[row, col])).name.lower()}"


def height_colors(z_m: np.ndarray) -> np.ndarray:
    """RGB in [0, 1] per height [m], shape [V] -> [V, 3], float32: a fixed gradient over the map's height range."""
    z = np.asarray(z_m, dtype=np.float64)
    lo, hi = float(z.min()), float(z.max())
    t = (z - lo) / (hi - lo) if hi - lo > 1e-6 else np.zeros_like(z)
    pos = t * (len(_HEIGHT_STOPS) - 1)
    k = np.minimum(pos.astype(np.int64), len(_HEIGHT_STOPS) - 2)
    f = (pos - k)[:, None]
    return ((1 - f) * _HEIGHT_STOPS[k] + f * _HEIGHT_STOPS[k + 1]).astype(np.float32)


def type_colors(terrain_map: TerrainMap) -> np.ndarray:
    """RGB in [0, 1] per grid vertex by its sub-terrain's type (border grey), shape [nx * ny, 3], float32."""
    nx, ny = terrain_map.heights_m.shape
    border = round(terrain_map.border_m / terrain_map.cell_m)
    lx, ly = (round(s / terrain_map.cell_m) for s in terrain_map.sub_size_m)
    row = (np.arange(nx) - border) // lx
    col = (np.arange(ny) - border) // ly
    inside = ((row >= 0) & (row < terrain_map.num_rows))[:, None] & ((col >= 0) & (col < terrain_map.num_cols))[None]
    palette = np.array([_TYPE_COLORS[t] for t in TerrainType] + [_BORDER_COLOR], dtype=np.float32)
    ids = np.full((nx, ny), len(TerrainType), dtype=np.int64)
    r = np.clip(row, 0, terrain_map.num_rows - 1)
    c = np.clip(col, 0, terrain_map.num_cols - 1)
    ids[inside] = terrain_map.type_ids[r[:, None], c[None, :]][inside]
    return palette[ids.ravel()]


def _custom(prim: Usd.Prim, name: str, type_name: Sdf.ValueTypeName, value) -> None:
    prim.CreateAttribute(f"xp:{name}", type_name, custom=True).Set(value)


def add_terrain(stage: Usd.Stage, terrain_map: TerrainMap, *, color_by: str = "height") -> UsdGeom.Mesh:
    """Author the terrain of ``terrain_map`` under ``/World/Terrain``; returns the ground mesh.

    Args:
        stage: Stage from ``new_stage`` (z up, metres).
        terrain_map: The map; its mesh has nx * ny vertices and 2 (nx - 1)(ny - 1) triangles.
        color_by: ``"height"`` (gradient over the height range) or ``"type"`` (one colour per terrain type).
    """
    if color_by not in COLOR_MODES:
        raise ValueError(f"color_by must be one of {COLOR_MODES}, got {color_by!r}")
    vertices, triangles = heightfield_to_mesh(terrain_map)
    root = UsdGeom.Xform.Define(stage, TERRAIN_PATH).GetPrim()
    nx, ny = terrain_map.heights_m.shape
    _custom(root, "cell_m", Sdf.ValueTypeNames.Float, float(terrain_map.cell_m))
    _custom(root, "border_m", Sdf.ValueTypeNames.Float, float(terrain_map.border_m))
    _custom(root, "grid_shape", Sdf.ValueTypeNames.Int2, Gf.Vec2i(nx, ny))
    _custom(root, "origin_xy_m", Sdf.ValueTypeNames.Float2, Gf.Vec2f(*map(float, terrain_map.origin_xy_m)))
    _custom(root, "sub_size_m", Sdf.ValueTypeNames.Float2, Gf.Vec2f(*map(float, terrain_map.sub_size_m)))

    mesh = UsdGeom.Mesh.Define(stage, GROUND_PATH)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(vertices, dtype=np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(triangles), 3, dtype=np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(triangles, dtype=np.int32).ravel()))
    mesh.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, vertices.min(axis=0))),
                                         Gf.Vec3f(*map(float, vertices.max(axis=0)))]))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)  # a polygonal surface: viewers must not smooth it
    mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)  # triangles are counter-clockwise seen from +z
    mesh.CreateDoubleSidedAttr(True)
    colors = height_colors(vertices[:, 2]) if color_by == "height" else type_colors(terrain_map)
    mesh.CreateDisplayColorPrimvar(UsdGeom.Tokens.vertex).Set(Vt.Vec3fArray.FromNumpy(colors))

    UsdGeom.Scope.Define(stage, SUBTERRAINS_PATH)
    length, width = terrain_map.sub_size_m
    for row in range(terrain_map.num_rows):
        for col in range(terrain_map.num_cols):
            path = f"{SUBTERRAINS_PATH}/{sub_terrain_name(terrain_map, row, col)}"
            prim = UsdGeom.Xform.Define(stage, path).GetPrim()
            _custom(prim, "terrainType", Sdf.ValueTypeNames.Token,
                    TerrainType(int(terrain_map.type_ids[row, col])).name.lower())
            _custom(prim, "difficulty", Sdf.ValueTypeNames.Float, float(terrain_map.difficulty[row, col]))
            _custom(prim, "row", Sdf.ValueTypeNames.Int, row)
            _custom(prim, "col", Sdf.ValueTypeNames.Int, col)
            _custom(prim, "spawn_xyz_m", Sdf.ValueTypeNames.Float3,
                    Gf.Vec3f(*map(float, terrain_map.spawn_xyz_m[row, col])))
            _custom(prim, "bounds_xy_m", Sdf.ValueTypeNames.Float4,
                    Gf.Vec4f(row * length, col * width, (row + 1) * length, (col + 1) * width))
            goals = np.ascontiguousarray(terrain_map.goals_xyz_m[row, col], dtype=np.float32)
            points = UsdGeom.Points.Define(stage, f"{path}/Waypoints")
            points.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(goals))
            points.CreateWidthsAttr(Vt.FloatArray([WAYPOINT_WIDTH_M] * len(goals)))
            points.SetWidthsInterpolation(UsdGeom.Tokens.vertex)
            points.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set(Vt.Vec3fArray([Gf.Vec3f(1.0, 0.85, 0.1)]))
            half = 0.5 * WAYPOINT_WIDTH_M
            points.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, goals.min(axis=0) - half)),
                                                   Gf.Vec3f(*map(float, goals.max(axis=0) + half))]))
    return mesh


def export_terrain(terrain_map: TerrainMap, out_path: str | os.PathLike, *, color_by: str = "height",
                   layer_data: dict | None = None, policy_dt_s: float = 0.02) -> Path:
    """Write ``terrain_map`` as a static stage to ``out_path`` (.usda / .usdc / .usd), atomically; returns the path.

    ``layer_data`` (str/int/float values) goes to the root layer's customLayerData (e.g. the seed).
    """
    path = check_out_path(out_path)
    if color_by not in COLOR_MODES:
        raise ValueError(f"color_by must be one of {COLOR_MODES}, got {color_by!r}")
    stage = new_stage(time_codes_per_second=1.0 / policy_dt_s)
    add_terrain(stage, terrain_map, color_by=color_by)
    if layer_data:
        stage.GetRootLayer().customLayerData = dict(layer_data)
    return save_stage(stage, path)
