"""Terrain contacts from xp_engine's probe-sphere kernel for a Newton model (``SimCfg.contact_path="probes"``).

Builds the probe table of every colliding robot shape once, owns a ``newton.Contacts`` buffer sized like MuJoCo's
contact capacity, and rewrites it on ``collide(state)`` (graph-capturable: launches only).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from xp_engine.kernels import hfield_contacts as HC
from xp_engine.kernels.height_grid import shared_height_grid
from xp_engine.terrain.map import TerrainMap


class ProbeContacts:
    """``contacts``: the newton.Contacts the solver reads; ``probes_per_env``; ``overflow_count`` [1] int32 torch view
    (detections whose contacts did not all fit the buffer, cumulative); ``world_count`` / ``world_overflow`` [N] int32
    (each world's contacts at the last detection before the per-world cap, and 1 where the cap dropped some).

    ``max_per_world``: contacts one world may write (None: no per-world cap, any share of ``capacity``); ``walls``:
    the reference mesh's vertical faces at jumps (``SimCfg.terrain_walls``), else the plain grid's ramps;
    ``probe_spacing_m``: the box probes' lattice spacing (``SimCfg.probe_spacing_m``; None: the terrain cell)."""

    def __init__(self, model, terrain: TerrainMap, capacity: int, gap_m: float, num_envs: int, device: str,
                 max_per_world: int | None = None, walls: bool = True, probe_spacing_m: float | None = None):
        import newton

        from xp_engine.sim.shapes import geo_kind_names

        kinds, body = model.shape_type.numpy(), model.shape_body.numpy()
        names = geo_kind_names()
        kind_names = [names.get(int(k), f"geo{int(k)}") for k in kinds]
        collide = (model.shape_flags.numpy() & int(newton.ShapeFlags.COLLIDE_SHAPES)) != 0
        robot_shapes = np.flatnonzero(collide & (body >= 0))
        unsupported = sorted({kind_names[s] for s in robot_shapes} - set(HC.PROBE_KINDS))
        if unsupported:
            raise ValueError(f"SimCfg.contact_path='probes' supports {HC.PROBE_KINDS} robot shapes; this robot has "
                             f"colliding shapes of kind {unsupported} (use contact_path='newton')")
        self.terrain, self.gap_m, self.device = terrain, float(gap_m), device
        self.terrain_shape = int(np.flatnonzero(kinds == int(newton.GeoType.HFIELD))[0])
        self.terrain_margin = float(model.shape_margin.numpy()[self.terrain_shape])
        self.shape_margin = model.shape_margin
        spacing_m = terrain.cell_m if probe_spacing_m is None else float(probe_spacing_m)
        table = HC.build_probes(robot_shapes, kind_names, model.shape_scale.numpy(), model.shape_transform.numpy(), body,
                                spacing_m)
        self.probes = {"shape": wp.array(table["shape"], dtype=wp.int32, device=device),
                       "body": wp.array(table["body"], dtype=wp.int32, device=device),
                       "local": wp.array(table["local"], dtype=wp.vec3, device=device),
                       "radius": wp.array(table["radius"], dtype=wp.float32, device=device)}
        self.probes_per_env = len(table["shape"]) // num_envs
        self.grid = shared_height_grid(terrain, device)
        """The terrain (``kernels.height_grid``): the process's one device copy of the map."""
        self.walls = HC.make_terrain_walls(terrain.heights_m, terrain.cell_m, terrain.vertical_step_m, device,
                                           enabled=walls)
        """The reference mesh's vertical faces (``SimCfg.terrain_walls``; ``enabled`` 0: the plain grid's ramps)."""
        self.contacts = newton.Contacts(capacity, 0, device=device)
        self.probe_of_contact = wp.full(capacity, -1, dtype=wp.int32, device=device)
        self._overflow = wp.zeros(1, dtype=wp.int32, device=device)
        self.overflow_count = wp.to_torch(self._overflow)
        self.bodies_per_env = int(model.body_count) // num_envs
        self.max_per_world = int(max_per_world) if max_per_world is not None else 1 << 30
        self.world_count = wp.zeros(num_envs, dtype=wp.int32, device=device)
        self.world_overflow = wp.zeros(num_envs, dtype=wp.int32, device=device)

    def collide(self, state) -> None:
        """Rewrite ``contacts`` for the bodies of ``state`` (``state.body_q``)."""
        HC.hfield_probe_contacts(state.body_q, self.probes, self.grid, self.gap_m, self.terrain_shape,
                                 self.terrain_margin, self.shape_margin, self.contacts, self.probe_of_contact,
                                 self._overflow, self.device, world_count=self.world_count,
                                 world_overflow=self.world_overflow, bodies_per_world=self.bodies_per_env,
                                 max_per_world=self.max_per_world, walls=self.walls)
