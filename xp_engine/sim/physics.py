"""The batched physics core: N A1 worlds over one shared static terrain, stepped as one CUDA graph.

``PhysicsCore`` knows nothing of rewards or observations. It exposes the simulation state as zero-copy torch
views of Warp arrays (bound once; writes through a view are seen by the sim), takes joint position targets
through a torch view, and resets any subset of envs through a mask (no index lists, no host sync).

Frames and units: world frame z up; quaternions xyzw (Warp order); root position = trunk frame origin [m];
root linear velocity = trunk COM velocity in world [m/s]; angular velocity in world [rad/s]. Joint order is the
robot file's DFS order (for the packaged A1: FR, FL, RR, RL x (hip, thigh, calf)).
"""

from __future__ import annotations

import contextlib

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import torch
import warp as wp

from xp_engine.devices import resolve_device
from xp_engine.sim import kernels as K
from xp_engine.sim.build_timer import BuildTimer
from xp_engine.sim.config import SimCfg
from xp_engine.sim.robot import a1_urdf_path
from xp_engine.sim.terrain_shapes import add_terrain_shapes
from xp_engine.terrain.map import TerrainMap

def _load_robot(builder, path: Path, cfg: SimCfg) -> None:
    """Add the robot file (URDF or MJCF) to ``builder`` as a floating-base articulation.

    Fixed joints are collapsed (their child links merge into the parent body), except those whose child is a foot
    link (``cfg.foot_link_names``): the foot stays its own body, as the reference keeps it (Isaac Gym with
    ``dont_collapse`` on the A1's toe joints), so its contact forces are the foot's alone."""
    if not path.is_file():
        raise ValueError(f"SimCfg.robot_file {str(path)!r} does not exist (give a URDF or MJCF file path)")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise ValueError(f"SimCfg.robot_file {str(path)!r} does not parse as XML: {err}") from None
    xform = wp.transform((0.0, 0.0, cfg.init_height_m), wp.quat_identity())
    try:
        if root.tag == "robot":
            builder.add_urdf(str(path), xform=xform, floating=True, collapse_fixed_joints=False,
                             enable_self_collisions=False, hide_visuals=True)
        elif root.tag == "mujoco":
            builder.add_mjcf(str(path), xform=xform, floating=True, collapse_fixed_joints=False,
                             enable_self_collisions=False, hide_visuals=True)
        else:
            raise ValueError(f"SimCfg.robot_file {str(path)!r}: root element <{root.tag}> is neither <robot> (URDF) "
                             "nor <mujoco> (MJCF)")
        import newton

        feet = set(cfg.foot_link_names)
        keep = [j for j in range(builder.joint_count) if int(builder.joint_type[j]) == int(newton.JointType.FIXED)
                and builder.body_label[builder.joint_child[j]].split("/")[-1] in feet]
        builder.collapse_fixed_joints(joints_to_keep=keep)
    except ValueError:
        raise
    except Exception as err:  # importer errors deep inside Newton
        raise ValueError(f"SimCfg.robot_file {str(path)!r} could not be imported: {err}") from err


def box_as_capsule(half_extents) -> tuple[str, tuple[float, float, float], tuple[float, float, float, float]]:
    """The capsule standing for a box of ``half_extents`` (x, y, z) [m] in its shape frame (``leg_boxes_as_capsules``):
    ("capsule", (radius, half height of the axis segment, 0), quaternion xyzw that turns the capsule's local z onto
    the box's longest axis). Radius: the larger half extent across that axis; the capsule spans the box's length."""
    h = [float(v) for v in half_extents[:3]]
    axis = int(np.argmax(h))
    radius = max(h[i] for i in range(3) if i != axis)
    half_height = max(h[axis] - radius, 0.0)
    c = float(np.sqrt(0.5))
    rot = {0: (0.0, c, 0.0, c), 1: (-c, 0.0, 0.0, c), 2: (0.0, 0.0, 0.0, 1.0)}[axis]  # z -> x, z -> y, none
    return "capsule", (radius, half_height, 0.0), rot


class PhysicsCore:
    """N robots over one terrain; ``step()`` advances one policy step (``decimation`` substeps) as one graph.

    Torch views (shape [num_envs, ...], on the sim device, bound once):
        root_pos_w [N, 3] m, root_quat_w [N, 4] xyzw, root_lin_vel_w [N, 3] m/s, root_ang_vel_w [N, 3] rad/s,
        joint_pos [N, J] rad, joint_vel [N, J] rad/s, body_pose_w [N, B, 7], body_vel_w [N, B, 6] (lin, ang),
        foot_pos_w [N, F, 3] m, foot_force_w [N, F, 3] N, body_force_w [N, B, 3] N, torque [N, J] N m,
        joint_pos_target [N, J] rad (write actions here), kp_scale / kd_scale [N, J] (per-env gain scales),
        overflow_count [N] int32 (substeps with a capacity overflow: solver rows or contacts, or probe contacts
        dropped at the per-world cap; cumulative), overflow_step [N] int32 (the same, this policy step only),
        solver_unconverged_count [N] int32 (substeps where the solver or its line search stopped at its iteration
        limit; cumulative; not an overflow, nothing is dropped), solver_unconverged_step [N] int32 (this step).
    Reset buffers (write rows, set ``reset_mask``, call ``reset()``): reset_root_pose [N, 7], reset_root_vel [N, 6],
        reset_joint_pos [N, J], reset_joint_vel [N, J], reset_mask [N] bool.
    """

    def __init__(self, cfg: SimCfg, terrain: TerrainMap | None = None, spawn_xyz_m: np.ndarray | None = None):
        import newton

        self.cfg = cfg
        self.device = resolve_device(cfg.device)
        self.torch_device = torch.device("cpu" if self.device == "cpu" else self.device)
        n = self.num_envs = cfg.num_envs
        if self.device.startswith("cuda"):
            # One stream for Warp and torch: torch ops on the state views are ordered with the Warp launches and
            # graph replays without any synchronization (torch's legacy default stream cannot be captured).
            torch.cuda.set_device(self.torch_device)
            torch.cuda.set_stream(torch.cuda.ExternalStream(wp.get_stream(self.device).cuda_stream,
                                                            device=self.torch_device))

        timer = self.build_timer = BuildTimer("sim")
        robot = newton.ModelBuilder()
        newton.solvers.SolverMuJoCo.register_custom_attributes(robot)
        robot.default_shape_cfg.mu = cfg.friction
        robot.rigid_gap = cfg.contact_gap_m  # Newton's default (0.1 m) makes MuJoCo keep every contact within 10 cm
        _load_robot(robot, Path(cfg.robot_file) if cfg.robot_file else a1_urdf_path(), cfg)
        self.coords_per_env = robot.joint_coord_count
        self.dofs_per_env = robot.joint_dof_count
        self.bodies_per_env = robot.body_count
        self.num_joints = self.dofs_per_env - 6
        if len(cfg.default_joint_pos_rad) != self.num_joints:
            raise ValueError(f"SimCfg.default_joint_pos_rad has {len(cfg.default_joint_pos_rad)} entries but the robot "
                             f"has {self.num_joints} actuated joints")
        self.body_names = [lbl.split("/")[-1] for lbl in robot.body_label]
        fixed = int(newton.JointType.FIXED)
        self.joint_names = [lbl.split("/")[-1] for j, lbl in enumerate(robot.joint_label)
                            if j > 0 and int(robot.joint_type[j]) != fixed]
        """The actuated joints (the free root and the fixed foot joints left out), in DOF order."""
        try:
            self.foot_bodies = [self.body_names.index(nm) for nm in cfg.foot_link_names]
        except ValueError:
            raise ValueError(f"SimCfg.foot_link_names {cfg.foot_link_names} are not all links of the robot "
                             f"(links: {self.body_names})") from None
        # The template pose only seeds MuJoCo's capacity estimate at construction: keep it clear of the terrain
        # (a pose inside a box would make MuJoCo size nconmax for a deep penetration); resets place the robots.
        lift_m = float(terrain.heights_m.max()) if isinstance(terrain, TerrainMap) else 0.0
        self._configure_robot(robot, newton, lift_m)
        self.effort_limit_nm = np.asarray(robot.joint_effort_limit[6:], dtype=np.float32)

        timer.mark("robot")
        scene = newton.ModelBuilder()
        scene.rigid_gap = cfg.contact_gap_m
        scene.replicate(robot, n)
        if terrain is None:
            self.terrain_shapes = [scene.add_ground_plane(cfg=newton.ModelBuilder.ShapeConfig(mu=cfg.friction))]
        else:
            if not isinstance(terrain, TerrainMap):
                raise ValueError(f"terrain must be a TerrainMap or None, got {type(terrain).__name__}")
            terrain.validate()
            self.terrain_shapes = add_terrain_shapes(scene, terrain, cfg.contact_path, cfg.terrain_walls, cfg.friction,
                                                     leg_tops=cfg.leg_top_boxes)
            """The terrain's global shape ids (``sim/terrain_shapes.py``): the heightfield or mesh, then wall boxes."""
        self.terrain_top_shapes = {sid for sid in self.terrain_shapes
                                   if str(scene.shape_label[sid]).startswith("terrain_top_")}
        """The boxes under the obstacle tops (``SimCfg.leg_top_boxes``), a subset of ``terrain_shapes``."""
        self.terrain = terrain
        timer.mark("replicate")
        self.model = scene.finalize(device=self.device)
        timer.mark("finalize")
        self.shapes_per_env = robot.shape_count
        self._newton = newton
        self._set_contact_priority()
        self._set_leg_terrain_masks()
        self._set_joint_limit_solref()
        self._build_solver(newton)
        timer.mark("solver")
        self._build_buffers(spawn_xyz_m)
        self._build_sensors(newton)
        self._bind_views()
        timer.mark("buffers_sensors")
        self.use_graph = cfg.use_cuda_graph and wp.get_device(self.device).is_cuda
        self._step_graph = self._reset_graph = None
        self._inline = False
        self.reset_mask[:] = True
        self.reset()
        self._simulate()  # warm-up: compiles kernels, allocates lazy solver buffers
        self.reset()
        wp.synchronize_device(self.device)
        timer.mark("warmup")
        if self.use_graph:
            with wp.ScopedCapture(device=self.device) as cap:
                self._simulate()
            self._step_graph = cap.graph
            with wp.ScopedCapture(device=self.device) as cap:
                self._reset_impl()
            self._reset_graph = cap.graph
            timer.mark("capture")
        self.overflow_count.zero_()
        self.overflow_step.zero_()
        self.solver_unconverged_count.zero_()
        self.solver_unconverged_step.zero_()
        self.reset_mask[:] = False

    # ----------------------------------------------------------------------------------------------- build
    def _configure_robot(self, robot, newton, lift_m: float) -> None:
        cfg = self.cfg
        robot.joint_q[:3] = [0.0, 0.0, cfg.init_height_m + max(lift_m, 0.0) + 0.05]
        robot.joint_q[7:] = list(cfg.default_joint_pos_rad)
        mode_drive = int(newton.JointTargetMode.POSITION)
        mode_none = int(newton.JointTargetMode.NONE)
        for j in range(self.num_joints):
            d = 6 + j
            robot.joint_armature[d] = cfg.armature_kgm2
            robot.joint_target_q[7 + j] = cfg.default_joint_pos_rad[j]
            if cfg.pd_mode == "drive":
                robot.joint_target_ke[d] = cfg.kp_nm_per_rad
                robot.joint_target_kd[d] = cfg.kd_nms_per_rad
                robot.joint_target_mode[d] = mode_drive
            else:
                robot.joint_target_ke[d] = 0.0
                robot.joint_target_kd[d] = 0.0
                robot.joint_target_mode[d] = mode_none
        # Which robot shapes collide (with the terrain: worlds never collide with each other, self-collision is off).
        keep = {"all": None, "feet": set(), "feet_trunk": {0}}[cfg.terrain_colliders]
        collide_bit = int(newton.ShapeFlags.COLLIDE_SHAPES)
        if cfg.cylinders_as_capsules:  # same (radius, half-height) layout, same local Z axis
            for s in range(robot.shape_count):
                if int(robot.shape_type[s]) == int(newton.GeoType.CYLINDER):
                    robot.shape_type[s] = newton.GeoType.CAPSULE
        if cfg.leg_boxes_as_capsules:
            for s in range(robot.shape_count):
                b = robot.shape_body[s]
                if int(robot.shape_type[s]) == int(newton.GeoType.BOX) and b != 0 and b not in self.foot_bodies:
                    kind, scale, rot = box_as_capsule(robot.shape_scale[s])
                    tf = robot.shape_transform[s]
                    robot.shape_transform[s] = wp.transform(wp.transform_get_translation(tf),
                                                            wp.mul(wp.transform_get_rotation(tf), wp.quat(*rot)))
                    robot.shape_type[s], robot.shape_scale[s] = newton.GeoType.CAPSULE, scale
        for s in range(robot.shape_count):
            body = robot.shape_body[s]
            size = robot.shape_scale[s]
            tiny = max(size) < 0.002  # the 1 mm IMU box merged into the trunk
            is_foot = body in self.foot_bodies and int(robot.shape_type[s]) == int(newton.GeoType.SPHERE)
            on = not tiny and (keep is None or is_foot or body in keep)
            flags = int(robot.shape_flags[s])
            robot.shape_flags[s] = (flags | collide_bit) if on else (flags & ~collide_bit)
        self.foot_shapes_local = [s for s in range(robot.shape_count)
                                  if robot.shape_body[s] in self.foot_bodies
                                  and int(robot.shape_type[s]) == int(newton.GeoType.SPHERE)]
        self.foot_shapes_local.sort(key=lambda s: self.foot_bodies.index(robot.shape_body[s]))

    def _set_contact_priority(self) -> None:
        """``friction_combine="average"``: robot shapes get MuJoCo geom priority 1 over the terrain's 0, so a contact
        uses the robot shape's friction (which ``set_friction`` makes the average) instead of MuJoCo's max."""
        attrs = getattr(self.model, "mujoco", None)
        priority = getattr(attrs, "geom_priority", None)
        if priority is None:
            raise RuntimeError("the Newton model has no mujoco.geom_priority attribute (Newton upgrade?): "
                               "SimCfg.friction_combine='average' needs it")
        p = priority.numpy()
        p[: self.num_envs * self.shapes_per_env] = 1 if self.cfg.friction_combine == "average" else 0
        priority.assign(p)

    def _set_leg_terrain_masks(self) -> None:
        """``SimCfg.legs_on_heightfield=False`` on the ``mujoco`` path: MuJoCo masks by which the legs collide with the
        wall boxes only. Heightfield contype 1, wall boxes 2, top boxes (``SimCfg.leg_top_boxes``) 4 (conaffinity 0);
        feet and trunk conaffinity 3, other colliding robot shapes 2, or 6 with the top boxes (contype 0: robots
        never collide with each other)."""
        if self.cfg.legs_on_heightfield or self.cfg.contact_path != "mujoco" or self.terrain is None:
            return
        attrs = getattr(self.model, "mujoco", None)
        contype, conaff = getattr(attrs, "contype", None), getattr(attrs, "conaffinity", None)
        domain = getattr(attrs, "collision_mask_domain", None)  # one domain: Newton keeps the masks as given
        if contype is None or conaff is None or domain is None:
            raise RuntimeError("the Newton model has no mujoco.contype / conaffinity / collision_mask_domain attributes "
                               "(Newton upgrade?): "
                               "SimCfg.legs_on_heightfield=False needs them")
        import newton

        flags = self.model.shape_flags.numpy()
        collide = (flags & int(newton.ShapeFlags.COLLIDE_SHAPES)) != 0
        body = self.model.shape_body.numpy()
        ct, ca = np.zeros(len(flags), np.int32), np.zeros(len(flags), np.int32)
        n_robot = self.num_envs * self.shapes_per_env
        local_body = body[:n_robot] % self.bodies_per_env
        full = (local_body == 0) | np.isin(local_body, self.foot_bodies)  # trunk and feet: floor and boxes
        ca[:n_robot] = np.where(collide[:n_robot], np.where(full, 3, 6 if self.cfg.leg_top_boxes else 2), 0)
        ct[self.terrain_shapes[0]] = 1
        for sid in self.terrain_shapes[1:]:
            ct[sid] = 4 if sid in self.terrain_top_shapes else 2
        contype.assign(ct)
        conaff.assign(ca)
        domain.assign(np.zeros(len(flags), domain.numpy().dtype))

    def _set_joint_limit_solref(self) -> None:
        """``SimCfg.joint_limit_solref``: every limited joint gets this raw MuJoCo (timeconst, damping ratio) instead
        of Newton's conversion of the force-space limit gains (``mujoco.solreflimit_mode`` RAW)."""
        if self.cfg.joint_limit_solref is None:
            return
        attrs = getattr(self.model, "mujoco", None)
        solref, mode = getattr(attrs, "solreflimit", None), getattr(attrs, "solreflimit_mode", None)
        if solref is None or mode is None:
            raise RuntimeError("the Newton model has no mujoco.solreflimit(_mode) attributes (Newton upgrade?): "
                               "SimCfg.joint_limit_solref needs them (or set it to None)")
        from newton._src.solvers.mujoco.constants import SOLREF_MODE_RAW

        values = solref.numpy()
        values[:] = tuple(float(v) for v in self.cfg.joint_limit_solref)
        solref.assign(values)
        modes = mode.numpy()
        modes[:] = int(SOLREF_MODE_RAW)
        mode.assign(modes)

    def _limited_dofs_per_env(self) -> int:
        """DOFs of one env with a finite joint range (one constraint row each when at the limit)."""
        d = self.dofs_per_env
        lo, hi = self.model.joint_limit_lower.numpy()[:d], self.model.joint_limit_upper.numpy()[:d]
        return int(np.count_nonzero((lo > -1e9) | (hi < 1e9)))

    def _overflow_masks(self) -> tuple[int, int]:
        """(capacity bits, unconverged bits) of the solver's per-world overflow observable."""
        import mujoco_warp

        types = mujoco_warp.OverflowType
        unconverged = int(types.ITERATIONS) | int(types.LS_ITERATIONS)
        if unconverged != K.UNCONVERGED_BITS:
            raise RuntimeError("mujoco_warp's OverflowType bits moved (upgrade?): update sim/kernels.UNCONVERGED_BITS")
        bits = self.solver.OverflowBits
        capacity = (int(types.ALL) & ~unconverged) | int(bits.CONTACT_PIPELINE) | int(bits.SOLVER_NCONMAX)
        return capacity, unconverged

    def _build_solver(self, newton) -> None:
        cfg = self.cfg
        self.limited_dofs_per_env = self._limited_dofs_per_env()
        self.njmax = cfg.resolved_njmax(self.limited_dofs_per_env)
        """Constraint rows per world the solver holds (``SimCfg.njmax``, or its worst case)."""
        args = dict(njmax=self.njmax, nconmax=cfg.nconmax, iterations=cfg.solver_iterations,
                    ls_iterations=cfg.ls_iterations, cone=cfg.cone, solver="newton", integrator="implicitfast",
                    use_mujoco_contacts=(cfg.contact_path == "mujoco"))
        args.update(cfg.extra_solver_args)
        self.solver = newton.solvers.SolverMuJoCo(self.model, **args)
        mjw_model = getattr(self.solver, "mjw_model", None)
        if mjw_model is not None and not cfg.print_overflow_warnings:
            # overflows are counted on device (overflow_count); per-substep device printf would flood the log
            mjw_model.opt.warn_overflow = 0
        self.state_0, self.state_1 = self.model.state(), self.model.state()
        self.control = self.model.control()
        self.probe_contacts = None
        if cfg.contact_path == "probes" and isinstance(self.terrain, TerrainMap):
            from xp_engine.sim.probe_contacts import ProbeContacts

            self.probe_contacts = ProbeContacts(self.model, self.terrain, self.solver.get_max_contact_count(),
                                                cfg.contact_gap_m, self.num_envs, self.device,
                                                max_per_world=cfg.nconmax if cfg.cap_contacts_per_world else None,
                                                walls=cfg.terrain_walls, probe_spacing_m=cfg.probe_spacing_m)
            self.pipeline, self.contacts = None, self.probe_contacts.contacts
        else:
            self._build_pipeline(newton)
        kinds = self.solver.ObservableKind
        self.obs_substep = self.solver.observables({kinds.OVERFLOW}, contacts=self.contacts)
        self.obs_last = self.solver.observables({kinds.OVERFLOW, kinds.CONTACT_F}, contacts=self.contacts)
        self._capacity_bits, self._unconverged_bits = self._overflow_masks()

    def _build_pipeline(self, newton) -> None:
        cfg = self.cfg
        rigid_max = self.solver.get_max_contact_count() if cfg.contact_path == "mujoco" else None
        pipe_args = dict(rigid_contact_max=rigid_max, soft_contact_max=0)
        if isinstance(self.terrain, TerrainMap):
            colliding = int(np.count_nonzero(self.model.shape_flags.numpy() & int(newton.ShapeFlags.COLLIDE_SHAPES)))
            pipe_args["max_triangle_pairs"] = max(1_000_000, cfg.triangle_pairs_per_shape * colliding)
        pipe_args.update(cfg.collision_args)
        self.pipeline = newton.CollisionPipeline(self.model, **pipe_args)
        self.contacts = self.pipeline.contacts()

    def _collide(self, state) -> None:
        """Terrain contacts for ``state`` into ``self.contacts`` (Newton pipeline or the probe kernel)."""
        if self.probe_contacts is None:
            self.pipeline.collide(state, self.contacts)
        else:
            self.probe_contacts.collide(state)

    def _build_buffers(self, spawn_xyz_m) -> None:
        n, j, dev = self.num_envs, self.num_joints, self.device
        f = len(self.foot_bodies)
        self._q_target = wp.zeros((n, j), dtype=float, device=dev)
        self._kp_scale = wp.ones((n, j), dtype=float, device=dev)
        self._kd_scale = wp.ones((n, j), dtype=float, device=dev)
        self._kp = wp.full(j, self.cfg.kp_nm_per_rad, dtype=float, device=dev)
        self._kd = wp.full(j, self.cfg.kd_nms_per_rad, dtype=float, device=dev)
        self._effort = wp.array(self.effort_limit_nm, dtype=float, device=dev)
        self._torque = wp.zeros((n, j), dtype=float, device=dev)
        self._joint_f_scratch = wp.zeros(self.model.joint_dof_count, dtype=float, device=dev)
        self._foot_pos = wp.zeros((n, f), dtype=wp.vec3, device=dev)
        self._foot_bodies = wp.array(self.foot_bodies, dtype=int, device=dev)
        self._overflow_count = wp.zeros(n, dtype=wp.int32, device=dev)
        self._overflow_step = wp.zeros(n, dtype=wp.int32, device=dev)
        self._unconverged_count = wp.zeros(n, dtype=wp.int32, device=dev)
        self._unconverged_step = wp.zeros(n, dtype=wp.int32, device=dev)
        self._no_probe_overflow = wp.zeros(1, dtype=wp.int32, device=dev)
        self._reset_mask = wp.zeros(n, dtype=wp.bool, device=dev)
        self._world_mask = wp.zeros(self.model.world_count + 1, dtype=wp.bool, device=dev)
        self._reset_root_pose = wp.zeros((n, 7), dtype=float, device=dev)
        self._reset_root_vel = wp.zeros((n, 6), dtype=float, device=dev)
        self._reset_joint_pos = wp.zeros((n, j), dtype=float, device=dev)
        self._reset_joint_vel = wp.zeros((n, j), dtype=float, device=dev)
        if spawn_xyz_m is None:
            side = int(np.ceil(np.sqrt(n)))
            idx = np.arange(n)
            sp = self.cfg.spawn_spacing_m
            spawn_xyz_m = np.stack([(idx // side - (side - 1) / 2) * sp, (idx % side - (side - 1) / 2) * sp,
                                    np.zeros(n)], axis=1)
        spawn = np.asarray(spawn_xyz_m, dtype=np.float32)
        if spawn.shape != (n, 3) or not np.all(np.isfinite(spawn)):
            raise ValueError(f"spawn_xyz_m must be a finite array of shape ({n}, 3), got {spawn.shape}")
        pose = np.zeros((n, 7), dtype=np.float32)
        pose[:, :3] = spawn + np.array([0.0, 0.0, self.cfg.init_height_m], dtype=np.float32)
        pose[:, 6] = 1.0
        self._reset_root_pose.assign(pose)
        self._reset_joint_pos.assign(np.tile(np.asarray(self.cfg.default_joint_pos_rad, dtype=np.float32), (n, 1)))
        self._q_target.assign(self._reset_joint_pos)

    def _build_sensors(self, newton) -> None:
        from newton.sensors import SensorContact

        n, spe, bpe = self.num_envs, self.shapes_per_env, self.bodies_per_env
        feet = [e * spe + s for e in range(n) for s in self.foot_shapes_local]
        self.foot_sensor = SensorContact(self.model, sensing_shapes=feet, request_contact_attributes=False)
        self.body_sensor = SensorContact(self.model, sensing_bodies=list(range(n * bpe)),
                                         request_contact_attributes=False)

    def collision_shapes(self):
        """Env 0's robot collision shapes as plain data (``sim/shapes.py``: kinds by name, sizes, body poses)."""
        from xp_engine.sim.shapes import env0_shapes

        return env0_shapes(self)

    @property
    def foot_pos_wp(self) -> wp.array:
        """Foot (toe centre) positions in the world [N, 4] vec3 as a Warp array, rewritten every step; the torch view
        is ``foot_pos_w``."""
        return self._foot_pos

    def _bind_views(self) -> None:
        n, c, d, b = self.num_envs, self.coords_per_env, self.dofs_per_env, self.bodies_per_env
        t = wp.to_torch
        q = t(self.state_0.joint_q).view(n, c)
        qd = t(self.state_0.joint_qd).view(n, d)
        self.root_pos_w, self.root_quat_w, self.joint_pos = q[:, :3], q[:, 3:7], q[:, 7:]
        self.root_lin_vel_w, self.root_ang_vel_w, self.joint_vel = qd[:, :3], qd[:, 3:6], qd[:, 6:]
        self.joint_q_all, self.joint_qd_all = q, qd
        self.body_pose_w = t(self.state_0.body_q).view(n, b, 7)
        self.body_vel_w = t(self.state_0.body_qd).view(n, b, 6)
        self.foot_pos_w = t(self._foot_pos).view(n, -1, 3)
        self.foot_force_w = t(self.foot_sensor.total_force).view(n, -1, 3)
        self.body_force_w = t(self.body_sensor.total_force).view(n, b, 3)
        self.torque = t(self._torque)
        self.joint_pos_target = t(self._q_target)
        self.kp_scale, self.kd_scale = t(self._kp_scale), t(self._kd_scale)
        self.overflow_count = t(self._overflow_count)
        self.overflow_step = t(self._overflow_step)
        self.solver_unconverged_count = t(self._unconverged_count)
        self.solver_unconverged_step = t(self._unconverged_step)
        self.reset_mask = t(self._reset_mask)
        self.reset_root_pose, self.reset_root_vel = t(self._reset_root_pose), t(self._reset_root_vel)
        self.reset_joint_pos, self.reset_joint_vel = t(self._reset_joint_pos), t(self._reset_joint_vel)
        self.joint_target_q_ctrl = t(self.control.joint_target_q).view(n, c)[:, 7:] if self.control.joint_target_q is not None else None

    # ------------------------------------------------------------------------------------------------ step
    def _simulate(self) -> None:
        newton_contacts = self.cfg.contact_path != "mujoco"
        steps = self.cfg.decimation
        n, j = self.num_envs, self.num_joints
        if self.cfg.pd_mode == "drive":
            self._copy_targets_to_control()
        self._overflow_step.zero_()
        self._unconverged_step.zero_()
        probe_overflow = (self.probe_contacts.world_overflow if self.probe_contacts is not None
                          else self._no_probe_overflow)
        held = int(self.cfg.held_substep)  # SimCfg.held_substep: one substep with the last torques, first
        total = held + steps
        for i in range(total):
            k = i - held  # the PD substep's index; negative for the held one
            s_in, s_out = self.state_0, self.state_1
            joint_f = self.control.joint_f if self.cfg.pd_mode == "torque" else self._joint_f_scratch
            if k >= 0:
                wp.launch(K.pd_torque_kernel, dim=(n, j), device=self.device,
                          inputs=[s_in.joint_q, s_in.joint_qd, self._q_target, self._kp_scale, self._kd_scale,
                                  self._kp, self._kd, self._effort, self.coords_per_env, self.dofs_per_env, 7, 6],
                          outputs=[joint_f, self._torque])
            last = i == total - 1
            obs = self.obs_last if last else self.obs_substep
            if newton_contacts and (k < 0 or k % self.cfg.collide_every_substeps == 0):
                self._collide(s_in)
            self.solver.step(s_in, s_out, self.control, self.contacts if (newton_contacts or last) else None,
                             self.cfg.dt_s, observables=obs)
            wp.launch(K.count_overflow_kernel, dim=n, device=self.device,
                      inputs=[obs.overflow, probe_overflow, self._capacity_bits, self._unconverged_bits],
                      outputs=[self._overflow_count, self._overflow_step, self._unconverged_count,
                               self._unconverged_step])
            if last and total % 2 == 1:
                self.state_0.assign(s_out)
            else:
                self.state_0, self.state_1 = s_out, s_in
        self._post_step()

    def _copy_targets_to_control(self) -> None:
        wp.launch(_copy_targets_kernel, dim=(self.num_envs, self.num_joints), device=self.device,
                  inputs=[self._q_target, self.coords_per_env, 7], outputs=[self.control.joint_target_q])

    def _post_step(self) -> None:
        wp.launch(K.foot_positions_kernel, dim=(self.num_envs, len(self.foot_bodies)), device=self.device,
                  inputs=[self.state_0.body_q, self._foot_bodies, self.bodies_per_env, wp.vec3(*self.cfg.foot_offset_m)],
                  outputs=[self._foot_pos])
        self.foot_sensor.update(None, self.contacts, observables=self.obs_last)
        self.body_sensor.update(None, self.contacts, observables=self.obs_last)

    @contextlib.contextmanager
    def inline_launches(self):
        """Within this context ``step`` and ``reset`` issue their kernels directly instead of replaying their
        graphs, so that an enclosing capture (the env's post-physics step graph) records them: a CUDA graph cannot be
        launched on a stream that is being captured."""
        saved, self._inline = self._inline, True
        try:
            yield self
        finally:
            self._inline = saved

    def step(self) -> None:
        """Advance one policy step: ``decimation`` substeps of PD + physics, then feet and contact sensors."""
        if self._step_graph is not None and not self._inline:
            wp.capture_launch(self._step_graph)
        else:
            self._simulate()

    # ----------------------------------------------------------------------------------------------- reset
    def _reset_impl(self) -> None:
        wp.launch(K.masked_reset_kernel, dim=self.num_envs, device=self.device,
                  inputs=[self._reset_mask, self._reset_root_pose, self._reset_root_vel, self._reset_joint_pos,
                          self._reset_joint_vel, self.coords_per_env, self.dofs_per_env],
                  outputs=[self.state_0.joint_q, self.state_0.joint_qd, self._world_mask])
        self.solver.reset(self.state_0, world_mask=self._world_mask, flags=self._newton.StateFlags.NONE)
        self._newton.eval_fk(self.model, self.state_0.joint_q, self.state_0.joint_qd, self.state_0,
                             mask=self._reset_mask)
        wp.launch(K.foot_positions_kernel, dim=(self.num_envs, len(self.foot_bodies)), device=self.device,
                  inputs=[self.state_0.body_q, self._foot_bodies, self.bodies_per_env, wp.vec3(*self.cfg.foot_offset_m)],
                  outputs=[self._foot_pos])

    def reset(self) -> None:
        """Reset every env whose ``reset_mask`` entry is True to the ``reset_*`` buffers (others untouched)."""
        if self._reset_graph is not None and not self._inline:
            wp.capture_launch(self._reset_graph)
        else:
            self._reset_impl()

    # --------------------------------------------------------------------------------------- model params
    def effective_friction(self, mu_robot: torch.Tensor) -> torch.Tensor:
        """The friction coefficient a contact of robot friction ``mu_robot`` with the terrain gets: (mu_robot +
        mu_terrain) / 2 with ``friction_combine="average"`` (the reference's PhysX), max(mu_robot, mu_terrain) with
        ``"max"`` (MuJoCo's rule)."""
        mu_t = float(self.cfg.friction)
        if self.cfg.friction_combine == "average":
            return 0.5 * (mu_robot + mu_t)
        return torch.clamp(mu_robot, min=mu_t)

    def set_friction(self, mu_per_env: torch.Tensor) -> None:
        """Robot friction coefficient of each env, shape [N] (the randomized draw; build/reset time, not per step).

        With ``friction_combine="average"`` the robot shapes store the combined (mu + mu_terrain) / 2 and take
        precedence at the contact (geom priority), so the solver uses exactly the reference's coefficient; with
        ``"max"`` they store ``mu`` and MuJoCo takes max(mu, mu_terrain)."""
        mu = wp.to_torch(self.model.shape_material_mu)
        per_env = mu[: self.num_envs * self.shapes_per_env].view(self.num_envs, self.shapes_per_env)
        draw = mu_per_env.to(per_env.device, per_env.dtype).view(-1, 1)
        per_env[:] = 0.5 * (draw + float(self.cfg.friction)) if self.cfg.friction_combine == "average" else draw
        self.solver.notify_model_changed(self._newton.ModelFlags.SHAPE_PROPERTIES)

    def set_base_mass_com(self, added_mass_kg: torch.Tensor, com_shift_m: torch.Tensor) -> None:
        """Add mass [kg] (shape [N]) to the trunk and shift its COM [m] (shape [N, 3]); build time only."""
        b = self.bodies_per_env
        mass = wp.to_torch(self.model.body_mass).view(self.num_envs, b)
        com = wp.to_torch(self.model.body_com).view(self.num_envs, b, 3)
        inv = wp.to_torch(self.model.body_inv_mass).view(self.num_envs, b)
        if not hasattr(self, "_base_mass0"):
            self._base_mass0, self._base_com0 = mass[:, 0].clone(), com[:, 0].clone()
        mass[:, 0] = self._base_mass0 + added_mass_kg.to(mass.device)
        inv[:, 0] = 1.0 / mass[:, 0]
        com[:, 0] = self._base_com0 + com_shift_m.to(com.device)
        self.solver.notify_model_changed(self._newton.ModelFlags.BODY_INERTIAL_PROPERTIES)

    def set_gain_scales(self, kp_scale: torch.Tensor, kd_scale: torch.Tensor) -> None:
        """Per-env per-joint motor-strength factors on Kp and Kd, shape [N, J] (both PD modes)."""
        self.kp_scale[:] = kp_scale
        self.kd_scale[:] = kd_scale
        if self.cfg.pd_mode == "drive":
            ke = wp.to_torch(self.model.joint_target_ke).view(self.num_envs, self.dofs_per_env)
            kd = wp.to_torch(self.model.joint_target_kd).view(self.num_envs, self.dofs_per_env)
            ke[:, 6:] = self.cfg.kp_nm_per_rad * kp_scale
            kd[:, 6:] = self.cfg.kd_nms_per_rad * kd_scale
            self.solver.notify_model_changed(self._newton.ModelFlags.JOINT_DOF_FORCE_PROPERTIES)

    @property
    def total_mass_kg(self) -> float:
        """Mass of one robot [kg] (env 0)."""
        return float(self.model.body_mass.numpy()[: self.bodies_per_env].sum())


@wp.kernel
def _copy_targets_kernel(q_target: wp.array2d[float], coords_per_env: int, base_coords: int,
                         joint_target_q: wp.array[float]):
    e, j = wp.tid()
    joint_target_q[e * coords_per_env + base_coords + j] = q_target[e, j]
