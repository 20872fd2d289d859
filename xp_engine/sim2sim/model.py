"""One A1 on a ``TerrainMap`` in plain MuJoCo (the ``mujoco`` package on the CPU): its own integrator, collision
detection and constraint solver, nothing of Newton or Warp.

The robot is the packaged URDF (``xp_engine/assets/a1.urdf``) compiled by MuJoCo's own URDF importer, with a free
joint on the trunk; the toes stay bodies of their own (``fusestatic="false"``, as the physics core keeps them).
Robot geoms collide with the terrain only (no self collisions, as in the physics core). The terrain is the
reference mesh as training's probe contacts see it (``MujocoCfg.terrain_walls``, the default): an MJCF heightfield
of the floor (``terrain/walls.py``: the map with the walls' top edges lowered) plus static boxes whose faces are the
mesh's vertical walls (hurdles, step risers, gap edges, stone sides), since MuJoCo collides a mesh by its convex
hull; ``terrain_walls=False`` gives the plain heightfield of the map's samples, whose every jump is a one-cell ramp.
The heightfield has ``hfield_data[r, c] = heights[c, r]`` (MuJoCo's rows run along y, the map's axis 0 along x)
and spans exactly the map's sample points. The explicit PD of the physics core (``sim/kernels.py``
``pd_torque_kernel``: tau = Kp (q_target - q) - Kd qd, clipped to the URDF effort limits) is applied as
``qfrc_applied`` before every substep; ``decimation`` substeps of ``dt_s`` make one policy step.

Solver settings default to what Newton's SolverMuJoCo runs (``sim/physics.py``: implicitfast, Newton solver,
pyramidal cone, 20 iterations, 10 line-search iterations) with MuJoCo's default contact softness; friction is the
physics core's nominal contact coefficient (1.0: robot 1.0 and terrain 1.0 averaged).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import torch

from xp_engine.sim.robot import FOOT_LINK_NAMES, JOINT_NAMES, TRUNK_BODY, a1_urdf_path
from xp_engine.sim2sim.task import RobotState
from xp_engine.terrain.map import TerrainMap
from xp_engine.terrain.walls import HFIELD_BASE_M, MERGE_TOL_M, wall_boxes

INTEGRATORS = {"implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST, "euler": mujoco.mjtIntegrator.mjINT_EULER,
               "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT, "rk4": mujoco.mjtIntegrator.mjINT_RK4}
_URDF_MUJOCO_TAG = '<mujoco><compiler fusestatic="false" discardvisual="true" balanceinertia="false"/></mujoco>'


@dataclass(frozen=True, kw_only=True)
class MujocoCfg:
    """Physics settings of the MuJoCo robot (defaults = the physics core's ``SimCfg`` and its solver)."""

    dt_s: float = 0.005
    decimation: int = 4
    kp_nm_per_rad: float = 40.0
    kd_nms_per_rad: float = 1.0
    friction: float = 1.0
    integrator: str = "implicitfast"
    iterations: int = 20
    ls_iterations: int = 10
    cone: str = "pyramidal"
    terrain_walls: bool = True
    """The reference mesh's vertical walls as boxes over a floor heightfield (``add_terrain``); False: the plain
    heightfield's one-cell ramps."""

    def __post_init__(self) -> None:
        if not isinstance(self.terrain_walls, bool):
            raise ValueError(f"terrain_walls must be True or False, got {self.terrain_walls!r}")
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {sorted(INTEGRATORS)}, got {self.integrator!r}")
        if self.cone not in ("pyramidal", "elliptic"):
            raise ValueError(f"cone must be 'pyramidal' or 'elliptic', got {self.cone!r}")
        if not (self.dt_s > 0 and isinstance(self.decimation, int) and self.decimation >= 1):
            raise ValueError(f"need dt_s > 0 and an integer decimation >= 1, got {self.dt_s}, {self.decimation}")
        if not (self.friction >= 0 and np.isfinite(self.friction)):
            raise ValueError(f"friction must be a finite coefficient >= 0, got {self.friction}")


def robot_spec(urdf_path=None) -> mujoco.MjSpec:
    """The A1 URDF as an ``MjSpec`` with a free joint ``root`` on the trunk."""
    text = open(urdf_path or a1_urdf_path()).read()
    head = text.find(">", text.find("<robot")) + 1
    spec = mujoco.MjSpec.from_string(text[:head] + _URDF_MUJOCO_TAG + text[head:])
    spec.body("trunk").add_freejoint(name="root")
    return spec


def add_terrain(spec: mujoco.MjSpec, terrain: TerrainMap | None, friction: float, *, walls: bool = True,
                merge_tol_m: float = MERGE_TOL_M) -> tuple[np.ndarray, float] | None:
    """Add the terrain to ``spec``: the geom ``terrain``, a heightfield of the map (or a ground plane for None), and
    with ``walls`` the floor of ``terrain/walls.py`` as that heightfield plus static box geoms ``terrain_wall_<k>``
    (the reference mesh's vertical walls; ``merge_tol_m``: lip heights one box may span [m]). Returns the normalized
    heightfield data [nrow, ncol] and its elevation range [m] (to be written after compilation), or None."""
    world = spec.worldbody
    if terrain is None:
        world.add_geom(name="terrain", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1], contype=0, conaffinity=1,
                       friction=[friction, 0.005, 0.0001])
        return None
    boxes = wall_boxes(terrain, merge_tol_m=merge_tol_m) if walls else None
    floor = boxes.floor_m if boxes is not None else terrain.heights_m
    h = np.asarray(floor, dtype=np.float64).T  # [ny, nx]: MuJoCo row = y
    nrow, ncol = h.shape
    lo, hi = float(h.min()), float(h.max())
    span = max(hi - lo, 1e-4)
    hx, hy = 0.5 * (ncol - 1) * terrain.cell_m, 0.5 * (nrow - 1) * terrain.cell_m
    data = (h - lo) / span
    spec.add_hfield(name="terrain", nrow=nrow, ncol=ncol, size=[hx, hy, span, HFIELD_BASE_M],
                    userdata=data.ravel().tolist())
    geom = world.add_geom(name="terrain", type=mujoco.mjtGeom.mjGEOM_HFIELD,
                          pos=[terrain.origin_xy_m[0] + hx, terrain.origin_xy_m[1] + hy, lo], contype=0, conaffinity=1,
                          friction=[friction, 0.005, 0.0001])
    geom.hfieldname = "terrain"
    if boxes is not None:
        for k in range(boxes.count):
            world.add_geom(name=f"terrain_wall_{k}", type=mujoco.mjtGeom.mjGEOM_BOX, pos=boxes.center_m[k],
                           size=boxes.half_m[k], contype=0, conaffinity=1, friction=[friction, 0.005, 0.0001])
    return data, span


class MujocoA1:
    """One A1 in MuJoCo: ``reset`` to a pose, ``step`` one policy step towards joint targets, ``state``.

    Args:
        terrain: The map (a heightfield), or None for a ground plane at z = 0.
        cfg: Physics settings.
        urdf_path: Robot URDF (default: the packaged A1).
    """

    def __init__(self, terrain: TerrainMap | None, cfg: MujocoCfg | None = None, urdf_path=None):
        cfg = self.cfg = cfg or MujocoCfg()
        spec = robot_spec(urdf_path)
        opt = spec.option
        opt.timestep = cfg.dt_s
        opt.integrator = INTEGRATORS[cfg.integrator]
        opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
        opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL if cfg.cone == "pyramidal" else mujoco.mjtCone.mjCONE_ELLIPTIC
        opt.iterations, opt.ls_iterations = cfg.iterations, cfg.ls_iterations
        opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)  # a diverged state is a fall, not a teleport
        for geom in spec.geoms:  # robot shapes: collide with the terrain only
            geom.contype, geom.conaffinity = 1, 0
            geom.condim = 3
            geom.friction = [cfg.friction, 0.005, 0.0001]
        hfield = add_terrain(spec, terrain, cfg.friction, walls=cfg.terrain_walls)
        self.spec = spec
        self.model = spec.compile()
        if hfield is not None:
            self.model.hfield_data[:] = hfield[0].ravel().astype(np.float32)
        self.data = mujoco.MjData(self.model)
        self.terrain = terrain
        m = self.model
        names = [m.joint(j).name for j in range(m.njnt)]
        missing = [n for n in JOINT_NAMES if n not in names]
        if missing:
            raise ValueError(f"the robot file lacks the joints {missing} (joints: {names})")
        self.qadr = np.array([m.joint(n).qposadr[0] for n in JOINT_NAMES])
        self.vadr = np.array([m.joint(n).dofadr[0] for n in JOINT_NAMES])
        self.trunk = m.body("trunk").id
        self.feet = np.array([m.body(n).id for n in FOOT_LINK_NAMES])
        self.foot_geom_to_index = {g: f for f, b in enumerate(self.feet) for g in range(m.ngeom) if m.geom_bodyid[g] == b}
        self.effort_limit_nm = np.array([m.jnt_actfrcrange[m.joint(n).id][1] for n in JOINT_NAMES])
        if not np.all(self.effort_limit_nm > 0):
            self.effort_limit_nm = np.full(12, np.inf)
        self.kp = np.full(12, cfg.kp_nm_per_rad)
        self.kd = np.full(12, cfg.kd_nms_per_rad)
        self.torque = np.zeros(12)
        self.joint_lower = np.array([m.jnt_range[m.joint(n).id][0] for n in JOINT_NAMES])
        self.joint_upper = np.array([m.jnt_range[m.joint(n).id][1] for n in JOINT_NAMES])
        self._foot_force = np.zeros((4, 3))
        assert TRUNK_BODY == 0  # the trunk is the root body of the physics core's robot as here

    @property
    def total_mass_kg(self) -> float:
        return float(self.model.body_mass.sum())

    def reset(self, root_pos_w, joint_pos_rad, root_quat_xyzw=(0.0, 0.0, 0.0, 1.0)) -> None:
        """Place the robot (zero velocities) and compute its kinematics."""
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[0:3] = root_pos_w
        x, y, z, w = root_quat_xyzw
        d.qpos[3:7] = (w, x, y, z)
        d.qpos[self.qadr] = joint_pos_rad
        mujoco.mj_forward(self.model, d)
        self._foot_force[:] = 0.0

    def step(self, q_target_rad) -> None:
        """One policy step: ``decimation`` substeps of the explicit PD and ``mj_step``; the foot contact forces of
        the last substep are kept (as the physics core's contact sensors)."""
        m, d = self.model, self.data
        target = np.asarray(q_target_rad, dtype=np.float64)
        for _ in range(self.cfg.decimation):
            tau = self.kp * (target - d.qpos[self.qadr]) - self.kd * d.qvel[self.vadr]
            self.torque = np.clip(tau, -self.effort_limit_nm, self.effort_limit_nm)
            d.qfrc_applied[self.vadr] = self.torque
            mujoco.mj_step(m, d)
        self._foot_force = self._contact_forces()

    def _contact_forces(self) -> np.ndarray:
        """Net contact force on each foot, world frame [N], [4, 3] (contacts of the last ``mj_step``)."""
        m, d = self.model, self.data
        out = np.zeros((4, 3))
        f6 = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            for geom, sign in ((c.geom2, 1.0), (c.geom1, -1.0)):  # the force acts on geom2 along the normal
                f = self.foot_geom_to_index.get(int(geom))
                if f is not None:
                    mujoco.mj_contactForce(m, d, i, f6)
                    out[f] += sign * (c.frame.reshape(3, 3).T @ f6[:3])
        return out

    def state(self) -> RobotState:
        """The current state in the physics core's layout (``RobotState``), batch 1."""
        d = self.data
        q = np.empty(19)
        q[0:3] = d.qpos[0:3]
        w, x, y, z = d.qpos[3:7]
        q[3:7] = (x, y, z, w)
        q[7:] = d.qpos[self.qadr]
        rot = d.xmat[self.trunk].reshape(3, 3)
        ang_w = rot @ d.qvel[3:6]  # MuJoCo: free-joint angular velocity in the body frame
        com_offset = d.xipos[self.trunk] - d.xpos[self.trunk]
        qd = np.empty(18)
        qd[0:3] = d.qvel[0:3] + np.cross(ang_w, com_offset)  # trunk COM velocity, as the physics core's root
        qd[3:6] = ang_w
        qd[6:] = d.qvel[self.vadr]
        t = torch.float32
        return RobotState(joint_q=torch.as_tensor(q, dtype=t).view(1, 19),
                          joint_qd=torch.as_tensor(qd, dtype=t).view(1, 18),
                          foot_pos_w=torch.as_tensor(d.xpos[self.feet], dtype=t).view(1, 4, 3),
                          foot_force_w=torch.as_tensor(self._foot_force, dtype=t).view(1, 4, 3))
