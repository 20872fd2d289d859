"""The terrain as static Newton shapes, as each contact path needs it to see the reference mesh's vertical walls.

``SimCfg.terrain_walls`` (default True) gives every path the terrain's shape as the probe contacts see it:
- ``probes``: one heightfield of the map; the probe kernel itself puts the walls in (``kernels.hfield_contacts``);
- ``mujoco``: MuJoCo's own contacts collide a mesh by its convex hull, so a heightfield of the floor plus static
  boxes whose faces are the walls (``terrain.walls``, the same builder as plain MuJoCo's ``sim2sim``), at most
  ``MAX_WALL_BOXES`` of them (evaluation courses, not the full training map);
- ``newton``: the reference's triangle mesh (``terrain.mesh``, jumps in whole height units), zero-area triangles
  left out; Newton's pipeline collides non-convex meshes triangle by triangle. Building it costs host time that
  grows with the map (CPU: 6-10 s for an evaluation course against 1-4 s for the heightfield; 332 s for the full
  training map against 43 s, in Newton's mesh finalize and MuJoCo compiling the mesh geom SolverMuJoCo exports).
With ``terrain_walls=False`` the ``mujoco`` and ``newton`` paths get the plain heightfield, whose every jump is a
one-cell ramp.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from xp_engine.terrain.map import TerrainMap
from xp_engine.terrain.mesh import heightfield_to_mesh
from xp_engine.terrain.walls import HFIELD_BASE_M, top_boxes, wall_boxes

MAX_WALL_BOXES = 5000
"""Most wall boxes the ``mujoco`` path takes. MuJoCo Warp lists every geom pair of the model when it builds
(ngeom^2 / 2: 1.2 billion for the full training map's 48,656 boxes, which did not build in 15 min on the CPU) and its
broadphase tests every box against every robot shape of every world; an evaluation course needs 260-1,020 boxes."""


def terrain_heightfield(terrain: TerrainMap, heights_m: np.ndarray | None = None):
    """Newton heightfield (row = y, col = x) of ``heights_m`` (float [nx, ny] on the map's grid, default the map's
    heights; row = x, col = y) and its world transform."""
    import newton

    h = np.ascontiguousarray((terrain.heights_m if heights_m is None else heights_m).T, dtype=np.float32)
    ny, nx = h.shape
    hx, hy = 0.5 * (nx - 1) * terrain.cell_m, 0.5 * (ny - 1) * terrain.cell_m
    lo, hi = float(h.min()), float(h.max())
    if hi - lo < 1e-4:
        hi = lo + 1e-4
    hf = newton.Heightfield(h, ny, nx, hx=hx, hy=hy, min_z=lo, max_z=hi)
    cx, cy = terrain.origin_xy_m[0] + hx, terrain.origin_xy_m[1] + hy
    return hf, wp.transform((cx, cy, 0.0), wp.quat_identity())


def terrain_mesh(terrain: TerrainMap):
    """The reference mesh of ``terrain`` as a static ``newton.Mesh`` (world frame): vertical faces at jumps of more
    than 1.5 cells' height in whole ``vertical_step_m`` units; triangles of zero area (collapsed at a jump) dropped."""
    import newton

    vertices, triangles = heightfield_to_mesh(terrain, in_height_units=True)
    a, b, c = (vertices[triangles[:, k]].astype(np.float64) for k in range(3))
    area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    keep = triangles[area2 > 1e-6 * terrain.cell_m ** 2]
    return newton.Mesh(vertices, keep.ravel(), compute_inertia=False, is_solid=False)


def add_terrain_shapes(scene, terrain: TerrainMap, contact_path: str, walls: bool, friction: float,
                       leg_tops: bool = False) -> list[int]:
    """Add ``terrain`` to the Newton builder ``scene`` as ``contact_path`` needs it (module docstring); the first
    shape is labelled ``terrain``, wall boxes ``terrain_wall_<k>``, and with ``leg_tops`` (``mujoco`` path with
    walls: ``SimCfg.leg_top_boxes``) the boxes under the obstacle tops ``terrain_top_<k>`` after them
    (``terrain.walls.top_boxes``). Returns the new shape ids."""
    import newton

    cfg = newton.ModelBuilder.ShapeConfig(mu=friction)
    if walls and contact_path == "newton":
        return [scene.add_shape_mesh(-1, mesh=terrain_mesh(terrain), cfg=cfg, label="terrain")]
    boxes = wall_boxes(terrain) if walls and contact_path == "mujoco" else None
    tops = top_boxes(terrain) if leg_tops and boxes is not None else None
    n_tops = tops.count if tops is not None else 0
    if boxes is not None and boxes.count + n_tops > MAX_WALL_BOXES:
        raise ValueError(f"SimCfg.terrain_walls: this map needs {boxes.count + n_tops} wall boxes on the mujoco contact path, "
                         f"more than MuJoCo Warp can take ({MAX_WALL_BOXES}: it lists every geom pair); use a smaller "
                         "map (an evaluation course needs about 1,000), contact_path='probes' or 'newton' (walls "
                         "without boxes), or terrain_walls=False (the heightfield's one-cell ramps)")
    hf, xf = terrain_heightfield(terrain, None if boxes is None else boxes.floor_m)
    if not scene.has_custom_attribute("mujoco:hfield_base"):  # SolverMuJoCo reads the heightfield's base from it
        newton.solvers.SolverMuJoCo.register_custom_attributes(scene)
    shapes = [scene.add_shape_heightfield(xform=xf, heightfield=hf, cfg=cfg, label="terrain",
                                          custom_attributes={"mujoco:hfield_base": HFIELD_BASE_M})]
    for k in range(boxes.count if boxes is not None else 0):
        (hx, hy, hz), centre = boxes.half_m[k], boxes.center_m[k]
        shapes.append(scene.add_shape_box(-1, xform=wp.transform(tuple(centre), wp.quat_identity()), hx=hx, hy=hy,
                                          hz=hz, cfg=cfg, label=f"terrain_wall_{k}"))
    for k in range(n_tops):
        (hx, hy, hz), centre = tops.half_m[k], tops.center_m[k]
        shapes.append(scene.add_shape_box(-1, xform=wp.transform(tuple(centre), wp.quat_identity()), hx=hx, hy=hy,
                                          hz=hz, cfg=cfg, label=f"terrain_top_{k}"))
    return shapes
