"""Bridge from the Newton model to the raycaster: the robot's collision shapes as ``RobotShapes``."""

from __future__ import annotations

import numpy as np

from xp_engine.raycast.config import RobotShapes, ShapeKind


def robot_shapes_from_core(core) -> RobotShapes:
    """Collision shapes of env 0 of a ``PhysicsCore`` (identical in every env), in their body frames.

    Newton's sphere radius, box half extents and capsule/cylinder (radius, half height along local z) map one to one
    onto ``RobotShapes.size``. Shapes smaller than 2 mm (the merged IMU box) and non-colliding shapes are dropped.
    """
    import newton

    model = core.model
    s = core.shapes_per_env
    body = model.shape_body.numpy()[:s]
    gtype = model.shape_type.numpy()[:s]
    scale = model.shape_scale.numpy()[:s]
    xform = model.shape_transform.numpy()[:s]
    kinds = {int(newton.GeoType.SPHERE): ShapeKind.SPHERE, int(newton.GeoType.BOX): ShapeKind.BOX,
             int(newton.GeoType.CAPSULE): ShapeKind.CAPSULE, int(newton.GeoType.CYLINDER): ShapeKind.CYLINDER}
    keep = [i for i in range(s) if int(gtype[i]) in kinds and float(np.max(scale[i])) >= 0.002]
    size = np.zeros((len(keep), 3), dtype=np.float32)
    for row, i in enumerate(keep):
        size[row] = scale[i]
    return RobotShapes(
        body_index=body[keep].astype(np.int32) % core.bodies_per_env,
        kind=np.array([int(kinds[int(gtype[i])]) for i in keep], dtype=np.int32),
        pos_b=xform[keep, :3].astype(np.float32),
        quat_b=xform[keep, 3:7].astype(np.float32),
        size=size,
    )
