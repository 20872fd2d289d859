"""Bridge from the Newton model to the raycaster: the robot's collision shapes as ``RobotShapes``."""

from __future__ import annotations

import numpy as np

from xp_engine.raycast.config import RobotShapes, ShapeKind


def robot_shapes_from_core(core) -> RobotShapes:
    """Collision shapes of env 0 of a ``PhysicsCore`` (identical in every env), in their body frames.

    The core's sphere radius, box half extents and capsule/cylinder (radius, half height along local z) map one to one
    onto ``RobotShapes.size``. Shapes smaller than 2 mm (the merged IMU box) and non-colliding shapes are dropped.
    """
    sh = core.collision_shapes()
    kinds = {"sphere": ShapeKind.SPHERE, "box": ShapeKind.BOX, "capsule": ShapeKind.CAPSULE,
             "cylinder": ShapeKind.CYLINDER}
    body, scale, xform = sh.body, sh.scale, sh.xform
    keep = [i for i in range(sh.count) if sh.kind[i] in kinds and float(np.max(scale[i])) >= 0.002]
    size = np.zeros((len(keep), 3), dtype=np.float32)
    for row, i in enumerate(keep):
        size[row] = scale[i]
    return RobotShapes(
        body_index=body[keep].astype(np.int32) % core.bodies_per_env,
        kind=np.array([int(kinds[sh.kind[i]]) for i in keep], dtype=np.int32),
        pos_b=xform[keep, :3].astype(np.float32),
        quat_b=xform[keep, 3:7].astype(np.float32),
        size=size,
    )
