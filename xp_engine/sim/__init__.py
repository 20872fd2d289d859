"""Physics core: the A1 on Newton (SolverMuJoCo / mujoco_warp), batched and graph-captured."""

from xp_engine.sim.config import SimCfg
from xp_engine.sim.robot import DEFAULT_JOINT_POS_RAD, JOINT_NAMES, LEG_NAMES, a1_urdf_path

__all__ = ["DEFAULT_JOINT_POS_RAD", "JOINT_NAMES", "LEG_NAMES", "PhysicsCore", "SimCfg", "a1_urdf_path"]


def __getattr__(name):
    if name == "PhysicsCore":
        from xp_engine.sim.physics import PhysicsCore

        return PhysicsCore
    raise AttributeError(name)
