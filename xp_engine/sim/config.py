"""Configuration of the physics core (frozen, validated at construction)."""

from __future__ import annotations

from dataclasses import dataclass, field

from xp_engine.sim.robot import DEFAULT_JOINT_POS_RAD, FOOT_LINK_NAMES, FOOT_OFFSET_M

PD_MODES = ("torque", "drive")
CONTACT_PATHS = ("mujoco", "newton", "probes")
TERRAIN_COLLIDERS = ("all", "feet_trunk", "feet")
FRICTION_COMBINE = ("average", "max")
LEGACY_CAPACITY = {"njmax": 160, "nconmax": 48, "cap_contacts_per_world": False}
"""The solver capacities before the worst-case sizing (``SimCfg(**LEGACY_CAPACITY)``), for comparisons."""


@dataclass(frozen=True, kw_only=True)
class SimCfg:
    """Physics-core settings.

    ``pd_mode``: ``"torque"`` computes tau = kp_scale*Kp*(q_target - q) - kd_scale*Kd*qd, clipped to the effort
    limits, in an xp_engine Warp kernel at every substep and writes it to ``control.joint_f`` (the reference's
    explicit PD); ``"drive"`` uses Newton joint-target drives (MuJoCo position actuators, damping implicit).
    ``contact_path``: ``"mujoco"`` = MuJoCo's own collision detection on the heightfield (with ``terrain_walls``, a
    floor heightfield plus wall boxes); ``"newton"`` = Newton's CollisionPipeline feeding contacts to MuJoCo (no toe
    tunnelling at sharp steps; docs/design.md; with ``terrain_walls``, on the reference mesh); ``"probes"``
    (the default: 4x the Newton pipeline's speed on the parkour map on an H100, the same falls per sub-terrain on
    the CPU) = xp_engine's probe-sphere heightfield kernel
    (``kernels/hfield_contacts.py``: spheres, capsule axes, box corners and edges against the triangulated grid) feeding
    MuJoCo the same way (on a ground plane it falls back to the Newton pipeline). ``terrain_colliders``: which robot shapes collide at all
    (robots never collide with each other or themselves): ``"all"`` link shapes, ``"feet_trunk"``, ``"feet"``.
    """

    num_envs: int = 4
    device: str | None = None
    """Warp device: "cpu", "cuda", "cuda:N", or None for CUDA when available, else CPU."""
    robot_file: str | None = None
    """URDF or MJCF path; None = the A1 shipped in the package."""
    dt_s: float = 0.005
    decimation: int = 4
    kp_nm_per_rad: float = 40.0
    kd_nms_per_rad: float = 1.0
    pd_mode: str = "torque"
    held_substep: bool = False
    """Run one more physics substep at the start of every policy step with the previous substep's torques held (no
    PD update), so a policy step advances ``decimation + 1`` substeps of physics. This is what the reference's
    Isaac Gym env does in effect: its ``reset_idx`` calls ``gym.simulate`` once more for all envs whenever any env
    resets (nearly every step with thousands of envs), after the step's observations were read from the state of
    the ``decimation``-th substep and before the next action's PD substeps. ``pd_mode="torque"`` only."""
    armature_kgm2: float = 0.0
    default_joint_pos_rad: tuple[float, ...] = DEFAULT_JOINT_POS_RAD
    foot_link_names: tuple[str, ...] = FOOT_LINK_NAMES
    """Links carrying the feet (label suffixes), in foot order. A foot link on a fixed joint stays its own body (the
    reference's A1: the toes); the calves (``*_lower``, with ``foot_offset_m=CALF_FOOT_OFFSET_M``) merge the toes."""
    foot_offset_m: tuple[float, float, float] = FOOT_OFFSET_M
    """Foot centre in each foot link's frame [m]."""
    init_height_m: float = 0.42
    spawn_spacing_m: float = 1.0
    """Spacing of the default spawn grid when no spawn positions are given [m]."""
    contact_path: str = "probes"
    terrain_colliders: str = "all"
    cylinders_as_capsules: bool = True
    """Collide the robot file's cylinders (the A1's hip and shoulder) as capsules of the same radius and axis
    length, as the reference does (Isaac Gym ``replace_cylinder_with_capsule``)."""
    legs_on_heightfield: bool = True
    """``mujoco`` path: the legs (every robot shape but the feet and the trunk) collide with the floor heightfield as
    well as with the wall boxes. False: with the wall boxes only (MuJoCo contype/conaffinity masks), the feet and the
    trunk with both; MuJoCo Warp's box- and capsule-heightfield contacts push legs above the ground down
    (docs/results.md), a leg then meets the ground at the obstacles' walls and tops only."""
    leg_top_boxes: bool = False
    """``mujoco`` path with ``legs_on_heightfield=False``: boxes under the obstacle tops as well
    (``terrain.walls.top_boxes``: squares 5 cm or more above the map's median floor), which only the legs collide
    with (the feet and the trunk keep the floor heightfield there), so that a leg meets an obstacle's top and not
    only its ring of walls. Measured on the evaluation courses it does not bring the path nearer the probes
    (docs/results.md); off by default."""
    leg_boxes_as_capsules: bool = False
    """Collide the legs' boxes (the reference's thigh and calf boxes) as capsules along each box's long axis, of
    the box's length and of radius its larger cross-section half extent; the trunk box and the foot spheres stay."""
    terrain_walls: bool = True
    """Every contact path: the terrain as the reference's mesh has it, with vertical faces where neighbouring cells
    differ by more than 1.5 cells' height (0.075 m at 5 cm cells; hurdles, steps, gap edges, stone sides), instead
    of the plain heightfield's one-cell ramps (docs/design.md "Walls, not ramps"): ``probes`` tests its probes
    against that mesh (``kernels.hfield_contacts``), ``newton`` collides with the mesh itself, ``mujoco`` with a
    floor heightfield plus static wall boxes (``sim/terrain_shapes.py``, ``terrain/walls.py``). False: every path
    collides with the map's heightfield as it is."""
    probe_spacing_m: float | None = None
    """``probes`` path: the largest distance between neighbouring probe points on a robot box's surface [m]
    (``kernels.hfield_contacts.shape_probes``); None: one terrain cell (5 cm). Closer points let less of a terrain
    edge pass between them into the box, at more probes per robot."""
    contact_gap_m: float = 0.005
    """Contact detection gap [m]: pairs closer than this become (inactive) MuJoCo contacts. Newton's default 0.1 m
    multiplies the contact count (a folded A1 leg has ~70 candidate contacts within 10 cm) and the solver cost."""
    triangle_pairs_per_shape: int = 48
    """Newton contact path on a heightfield: capacity of the narrow phase's triangle-pair buffer per colliding robot
    shape (Newton's own estimate is 128, about 818 MiB at 4096 envs). A walking A1 on the parkour map hands about
    80 triangles per substep to the narrow phase (CPU count, 2026-12-15, docs/design.md); one lying flat on 5 cm cells, by its
    shapes' footprints, about 360, i.e. 17 per shape."""
    collide_every_substeps: int = 1
    """Newton contact path: run collision detection every this many substeps (a divisor of ``decimation``; the first
    substep of each policy step always collides). In between, SolverMuJoCo keeps the contact set and recomputes
    each contact's distance and position from the bodies' poses (its contact fast path), so a contact that
    appears mid-window is found at the next detection: pair it with a ``contact_gap_m`` that covers the distance a
    foot travels meanwhile (about 1 m/s x the window)."""
    friction: float = 1.0
    """Friction coefficient of the terrain (the reference's terrain static/dynamic friction 1.0), and of the robot
    shapes until ``PhysicsCore.set_friction`` draws per-env values."""
    friction_combine: str = "average"
    """How a robot shape's friction and the terrain's combine at a contact. ``"average"`` (default): (mu_robot +
    mu_terrain) / 2, what the reference's PhysX gives (its default combine mode); the robot shapes carry the
    combined value and take precedence over the terrain (MuJoCo geom priority 1), so MuJoCo uses it as is.
    ``"max"``: MuJoCo's own rule, max(mu_robot, mu_terrain) (with the terrain at 1.0 no robot is ever slippery)."""
    nconmax: int = 96
    """Contacts per world. MuJoCo Warp pools them (``nconmax x num_envs`` in all); the ``probes`` path also caps each
    world at this many (``cap_contacts_per_world``), so that no world can need more constraint rows than ``njmax``.
    Measured on the CPU (``tests/test_capacity.py``, docs/design.md "No lost worlds"): an A1 lying on its side on
    rough ground makes up to 88 probe contacts (71 penetrating), on its back on stones 47, nose into a hurdle 42,
    and a robot dropped at random poses and speeds onto rough ground, stones and hurdles at most 82."""
    njmax: int | None = None
    """Constraint rows per world; None = the worst case of ``nconmax`` contacts, each with its friction-cone rows
    (pyramidal cone, condim 3: 4 rows; elliptic: 3), plus one row per limited joint (12 on the A1): 396 for the
    defaults. With the old sizing (``LEGACY_CAPACITY``: 160 rows for 48 contacts) a robot on its side needed 284
    rows; rows past ``njmax`` are dropped, some contacts lose their normal or half their friction pyramid."""
    cap_contacts_per_world: bool = True
    """``probes`` path: write at most ``nconmax`` contacts per world (the rest are dropped and counted in
    ``PhysicsCore.overflow_count``); False lets one world take any share of the pooled buffer, as before."""
    joint_limit_solref: tuple[float, float] | None = (0.01, 1.0)
    """MuJoCo (timeconst [s], damping ratio) of the joint limits: critically damped, with the shortest time constant
    MuJoCo resolves at ``dt_s`` = 5 ms (2 dt; its ``refsafe`` clamp). None keeps Newton's conversion of the builder's
    force-space limit gains (ke 1e4 N m/rad, kd 10 N m s/rad), which gives the A1's calves (0.0086 s, 0.24) and
    thighs (0.038 s, 0.11): underdamped springs that throw a joint 0.5 rad past its limit across its whole range and
    diverge within 40 ms (``tests/test_capacity.py``)."""
    solver_iterations: int = 20
    ls_iterations: int = 10
    cone: str = "pyramidal"
    use_cuda_graph: bool = True
    print_overflow_warnings: bool = False
    """Let mujoco_warp printf its capacity warnings from the device (off: overflows are counted in
    ``PhysicsCore.overflow_count`` instead, without flooding the log)."""
    extra_solver_args: dict = field(default_factory=dict)
    """Extra keyword arguments of ``newton.solvers.SolverMuJoCo``."""
    collision_args: dict = field(default_factory=dict)
    """Extra keyword arguments of ``newton.CollisionPipeline`` (e.g. ``max_triangle_pairs``, ``reduce_contacts``)."""

    def __post_init__(self) -> None:
        if not isinstance(self.num_envs, int) or self.num_envs < 1:
            raise ValueError(f"SimCfg.num_envs must be an integer >= 1, got {self.num_envs!r}")
        if not (self.dt_s > 0):
            raise ValueError(f"SimCfg.dt_s must be > 0 [s], got {self.dt_s}")
        if not isinstance(self.decimation, int) or self.decimation < 1:
            raise ValueError(f"SimCfg.decimation must be an integer >= 1, got {self.decimation!r}")
        if (not isinstance(self.collide_every_substeps, int) or self.collide_every_substeps < 1
                or self.decimation % self.collide_every_substeps != 0):
            raise ValueError(f"SimCfg.collide_every_substeps must be a positive divisor of decimation ({self.decimation}),"
                             f" got {self.collide_every_substeps!r}")
        if not isinstance(self.triangle_pairs_per_shape, int) or self.triangle_pairs_per_shape < 1:
            raise ValueError(f"SimCfg.triangle_pairs_per_shape must be an integer >= 1, got {self.triangle_pairs_per_shape!r}")
        for name in ("terrain_walls", "cap_contacts_per_world", "cylinders_as_capsules", "leg_boxes_as_capsules",
                     "legs_on_heightfield", "leg_top_boxes",
                     "use_cuda_graph"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"SimCfg.{name} must be True or False, got {getattr(self, name)!r}")
        if self.probe_spacing_m is not None and not (isinstance(self.probe_spacing_m, (int, float))
                                                     and 0 < self.probe_spacing_m < float("inf")):
            raise ValueError(f"SimCfg.probe_spacing_m must be None or a distance > 0 [m], got {self.probe_spacing_m!r}")
        if not (self.contact_gap_m >= 0):
            raise ValueError(f"SimCfg.contact_gap_m must be >= 0 [m], got {self.contact_gap_m}")
        if self.pd_mode not in PD_MODES:
            raise ValueError(f"SimCfg.pd_mode must be one of {PD_MODES}, got {self.pd_mode!r}")
        if not isinstance(self.held_substep, bool):
            raise ValueError(f"SimCfg.held_substep must be True or False, got {self.held_substep!r}")
        if self.held_substep and self.pd_mode != "torque":
            raise ValueError(f"SimCfg.held_substep holds the explicit PD torques: it needs pd_mode='torque', got "
                             f"{self.pd_mode!r}")
        if self.contact_path not in CONTACT_PATHS:
            raise ValueError(f"SimCfg.contact_path must be one of {CONTACT_PATHS}, got {self.contact_path!r}")
        if self.leg_top_boxes and (self.legs_on_heightfield or self.contact_path != "mujoco" or not self.terrain_walls):
            raise ValueError("SimCfg.leg_top_boxes gives legs that collide with boxes only the obstacle tops: it needs "
                             "contact_path='mujoco', terrain_walls=True and legs_on_heightfield=False, got "
                             f"contact_path={self.contact_path!r}, terrain_walls={self.terrain_walls}, "
                             f"legs_on_heightfield={self.legs_on_heightfield}")
        if self.terrain_colliders not in TERRAIN_COLLIDERS:
            raise ValueError(f"SimCfg.terrain_colliders must be one of {TERRAIN_COLLIDERS}, got {self.terrain_colliders!r}")
        if self.kp_nm_per_rad < 0 or self.kd_nms_per_rad < 0:
            raise ValueError("SimCfg.kp_nm_per_rad and kd_nms_per_rad must be >= 0")
        if self.friction_combine not in FRICTION_COMBINE:
            raise ValueError(f"SimCfg.friction_combine must be one of {FRICTION_COMBINE}, got {self.friction_combine!r}")
        if not (self.friction >= 0 and self.friction < float("inf")):
            raise ValueError(f"SimCfg.friction must be a finite coefficient >= 0, got {self.friction}")
        if not isinstance(self.nconmax, int) or self.nconmax < 1:
            raise ValueError(f"SimCfg.nconmax must be an integer >= 1 (contacts per world), got {self.nconmax!r}")
        if self.njmax is not None and (not isinstance(self.njmax, int) or self.njmax < 1):
            raise ValueError(f"SimCfg.njmax must be None or an integer >= 1 (constraint rows per world), got {self.njmax!r}")
        if self.joint_limit_solref is not None:
            tc_dr = tuple(self.joint_limit_solref)
            if len(tc_dr) != 2 or not all(isinstance(v, (int, float)) and 0 < v < float("inf") for v in tc_dr):
                raise ValueError("SimCfg.joint_limit_solref must be None or (timeconst s, damping ratio), both > 0, "
                                 f"got {self.joint_limit_solref!r}")
        if self.cone not in ("pyramidal", "elliptic"):
            raise ValueError(f"SimCfg.cone must be 'pyramidal' or 'elliptic', got {self.cone!r}")
        for name in ("extra_solver_args", "collision_args"):
            if not isinstance(getattr(self, name), dict):
                raise ValueError(f"SimCfg.{name} must be a dict of keyword arguments, got {getattr(self, name)!r}")
        if self.device is not None and not isinstance(self.device, str):
            raise ValueError(f"SimCfg.device must be a string such as 'cpu' or 'cuda:0', got {self.device!r}")

    @property
    def rows_per_contact(self) -> int:
        """Constraint rows of one condim-3 contact: 4 with the pyramidal cone (2 (condim - 1)), 3 with the elliptic."""
        return 4 if self.cone == "pyramidal" else 3

    def resolved_njmax(self, limited_dofs: int) -> int:
        """``njmax``, or the worst case ``nconmax x rows_per_contact + limited_dofs`` when it is None."""
        return self.njmax if self.njmax is not None else self.nconmax * self.rows_per_contact + int(limited_dofs)

    @property
    def policy_dt_s(self) -> float:
        """Policy period [s] = dt_s * decimation."""
        return self.dt_s * self.decimation
