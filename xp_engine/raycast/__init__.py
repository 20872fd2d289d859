"""Batched depth camera: Warp raycasting of the terrain (2-D DDA over height columns) and of the robot's own shapes.

Public surface: ``DepthCameraCfg`` (camera model, timing, artifacts), ``RobotShapes`` / ``ShapeKind`` (the robot's
collision primitives), ``DepthCamera`` (buffers, ``render`` / ``step`` / ``reset``). The Warp kernels, each with
its numpy reference, live in one module per job: ``rays`` (camera rays), ``dda`` (rays against the terrain columns),
``shapes`` (rays against the robot's primitives), ``render`` (the per-pixel render), ``postprocess`` (artifacts,
crop / resize / normalise, frame ring) and ``schedule`` (render cadence, pitch draws).
``python -m xp_engine.raycast.preview --out depth.png`` draws what the student sees.
"""

from xp_engine.raycast.camera import DepthCamera
from xp_engine.raycast.config import DepthCameraCfg, RobotShapes, ShapeKind

__all__ = ["DepthCamera", "DepthCameraCfg", "RobotShapes", "ShapeKind"]
