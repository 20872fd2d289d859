"""The physics core's collision shapes as plain data: kinds by name, so no module outside ``sim/`` needs Newton's
geometry type numbers or its shape arrays."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def geo_kind_names() -> dict[int, str]:
    """Newton GeoType value -> shape kind name ("sphere", "capsule", "cylinder", "box", "hfield", ...)."""
    import newton

    return {int(g): g.name.lower() for g in newton.GeoType}


@dataclass(frozen=True)
class CollisionShapes:
    """Shapes of one env's robot (every env has the same), in their body frames.

    Attributes:
        index: [S] shape ids in the Newton model (env 0).
        body: [S] body id of each shape (env 0's; ``% bodies_per_env`` gives the link index).
        kind: [S] kind names ("sphere", "capsule", "cylinder", "box", ...).
        scale: [S, 3] Newton's size: sphere (r,), capsule / cylinder (r, half height along z), box half extents [m].
        xform: [S, 7] pose in the body frame, position [m] then quaternion xyzw.
        collides: [S] whether the shape collides.
    """

    index: np.ndarray
    body: np.ndarray
    kind: tuple[str, ...]
    scale: np.ndarray
    xform: np.ndarray
    collides: np.ndarray

    @property
    def count(self) -> int:
        return len(self.kind)


def env0_shapes(core) -> CollisionShapes:
    """The ``CollisionShapes`` of env 0 of a ``PhysicsCore``."""
    import newton

    model, s = core.model, core.shapes_per_env
    names = geo_kind_names()
    flags = model.shape_flags.numpy()[:s]
    return CollisionShapes(index=np.arange(s, dtype=np.int32), body=model.shape_body.numpy()[:s].astype(np.int32),
                           kind=tuple(names.get(int(k), f"geo{int(k)}") for k in model.shape_type.numpy()[:s]),
                           scale=model.shape_scale.numpy()[:s].astype(np.float32),
                           xform=model.shape_transform.numpy()[:s].astype(np.float32),
                           collides=(flags & int(newton.ShapeFlags.COLLIDE_SHAPES)) != 0)
