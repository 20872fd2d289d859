"""Batched depth camera: Warp raycasting of the terrain (2-D DDA over height columns) and of the robot's own shapes.

Public surface: ``DepthCameraCfg`` (camera model, timing, artifacts), ``RobotShapes`` / ``ShapeKind`` (the robot's
collision primitives), ``DepthCamera`` (buffers, ``render`` / ``step`` / ``reset``). Kernels and their numpy
references live in ``xp_engine.raycast.kernels``. ``python -m xp_engine.raycast.preview --out depth.png`` draws what
the student sees.
"""

from xp_engine.raycast.camera import DepthCamera
from xp_engine.raycast.config import DepthCameraCfg, RobotShapes, ShapeKind

__all__ = ["DepthCamera", "DepthCameraCfg", "RobotShapes", "ShapeKind"]
