"""Configuration of the batched depth camera (the student's only exteroceptive sensor).

Defaults reproduce the reference camera (extreme-parkour ``LeggedRobotCfg.depth`` with ``use_camera``): an Intel
RealSense D435 stand-in mounted 0.27 m ahead of and 0.03 m above the trunk origin, 87 degree horizontal FOV,
106 x 60 pixels, crop of 2 bottom rows and 4 columns per side, clip to [0, 2] m, bicubic resize to 58 x 87,
normalisation to [-0.5, 0.5], a new frame every 5 policy steps (10 Hz) and a policy frame that is one render old.
Every sensor artifact is off by default, as in the reference (``dis_noise = 0``).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np


def _finite(values) -> bool:
    return bool(np.all(np.isfinite(np.asarray(values, dtype=np.float64))))


@dataclass(frozen=True, kw_only=True)
class DepthCameraCfg:
    """Depth camera model, timing and sensor artifacts. Validated on construction (``ValueError`` names the field)."""

    width: int = 106
    """Rendered image width [px]."""
    height: int = 60
    """Rendered image height [px]."""
    fov_deg: float = 87.0
    """Horizontal field of view [deg], in (0, 180). Pixels are square, so the vertical FOV follows from the aspect."""
    mount_pos_b: tuple[float, float, float] = (0.27, 0.0, 0.03)
    """Camera position in the trunk (body 0) frame [m]."""
    pitch_range_deg: tuple[float, float] = (-5.0, 5.0)
    """Per-env camera pitch about the trunk y axis is drawn uniformly from this range [deg]; positive looks down."""
    resample_pitch_on_reset: bool = True
    """Draw a new pitch for an env on every reset (the reference draws it once, at env creation)."""
    near_m: float = 0.0
    """Near clip plane as a z-depth [m]; geometry closer than this is not seen."""
    far_m: float = 2.0
    """Far clip plane as a z-depth [m]; rays that hit nothing closer read as ``far_m``."""
    crop: tuple[int, int, int, int] = (0, 2, 4, 4)
    """Pixels removed from the (top, bottom, left, right) of the rendered image before resizing."""
    out_size: tuple[int, int] = (58, 87)
    """(height, width) of the processed image handed to the policy [px]; reached by bicubic resize."""
    update_every: int = 5
    """Render a new frame every this many policy steps (5 at 50 Hz control = 10 Hz)."""
    latency_renders: int = 1
    """The policy sees the frame rendered this many renders ago (the reference hands over ``buffer[:, -2]``: 1)."""
    self_hits: bool = True
    """Render the robot's own collision shapes, so legs raised in front of the camera occlude the terrain."""
    noise_std_m: float = 0.0
    """Std of additive Gaussian depth noise per pixel [m]; 0 disables."""
    dropout_prob: float = 0.0
    """Probability that a pixel becomes a hole; 0 disables."""
    dropout_reads_far: bool = False
    """Holes (dropouts and edge holes) read as ``far_m`` when True, else as 0 (what a RealSense reports)."""
    edge_noise_prob: float = 0.0
    """Probability that a pixel on a depth edge becomes a "flying pixel": its depth is moved a uniform fraction of
    the way towards its farthest 4-neighbour; 0 disables."""
    edge_threshold_m: float = 0.1
    """Depth jump to a 4-neighbour [m] above which a pixel counts as lying on an edge."""
    frame_jitter_steps: int = 0
    """Per-env frame-time jitter: each env's next render is due ``update_every + U{-j, .., j}`` policy steps after
    its previous one (j = this value, < ``update_every``); 0 gives the fixed cadence."""
    seed: int = 0
    """Seed of the device-side RNG (pitch draws, noise, dropouts, jitter)."""

    def __post_init__(self) -> None:
        def bad(field: str, why: str) -> None:
            raise ValueError(f"DepthCameraCfg.{field}: {why} (got {getattr(self, field)!r})")

        for field in ("width", "height"):
            if int(getattr(self, field)) != getattr(self, field) or getattr(self, field) < 1:
                bad(field, "must be a positive integer number of pixels")
        if not (math.isfinite(self.fov_deg) and 0.0 < self.fov_deg < 180.0):
            bad("fov_deg", "horizontal field of view must lie in (0, 180) degrees")
        if len(self.mount_pos_b) != 3 or not _finite(self.mount_pos_b):
            bad("mount_pos_b", "must be 3 finite numbers [m]")
        if len(self.pitch_range_deg) != 2 or not _finite(self.pitch_range_deg):
            bad("pitch_range_deg", "must be 2 finite numbers [deg]")
        lo, hi = self.pitch_range_deg
        if lo > hi or max(abs(lo), abs(hi)) >= 90.0:
            bad("pitch_range_deg", "needs low <= high, both inside (-90, 90) degrees")
        if not (math.isfinite(self.near_m) and self.near_m >= 0.0):
            bad("near_m", "must be finite and >= 0 [m]")
        if not (math.isfinite(self.far_m) and self.far_m > self.near_m):
            bad("far_m", f"must be finite and > near_m = {self.near_m} [m]")
        if len(self.crop) != 4 or any(int(c) != c or c < 0 for c in self.crop):
            bad("crop", "must be 4 non-negative integers (top, bottom, left, right)")
        top, bottom, left, right = self.crop
        if self.height - top - bottom < 1 or self.width - left - right < 1:
            bad("crop", f"leaves no pixels of the {self.height} x {self.width} image")
        if len(self.out_size) != 2 or any(int(s) != s or s < 1 for s in self.out_size):
            bad("out_size", "must be 2 positive integers (height, width)")
        if int(self.update_every) != self.update_every or self.update_every < 1:
            bad("update_every", "must be an integer >= 1 [policy steps]")
        if int(self.latency_renders) != self.latency_renders or self.latency_renders < 0:
            bad("latency_renders", "must be an integer >= 0 [renders]")
        if not (math.isfinite(self.noise_std_m) and self.noise_std_m >= 0.0):
            bad("noise_std_m", "must be finite and >= 0 [m]")
        for field in ("dropout_prob", "edge_noise_prob"):
            if not (0.0 <= getattr(self, field) <= 1.0):
                bad(field, "must be a probability in [0, 1]")
        if not (math.isfinite(self.edge_threshold_m) and self.edge_threshold_m > 0.0):
            bad("edge_threshold_m", "must be finite and > 0 [m]")
        if int(self.frame_jitter_steps) != self.frame_jitter_steps or not (
            0 <= self.frame_jitter_steps < self.update_every
        ):
            bad("frame_jitter_steps", f"must be an integer in [0, update_every = {self.update_every})")

    @property
    def focal_px(self) -> float:
        """Pinhole focal length [px] (same along both axes: square pixels)."""
        return 0.5 * self.width / math.tan(0.5 * math.radians(self.fov_deg))

    @property
    def crop_size(self) -> tuple[int, int]:
        """(height, width) of the cropped image [px] (58 x 98 by default)."""
        top, bottom, left, right = self.crop
        return (self.height - top - bottom, self.width - left - right)

    @property
    def ring_len(self) -> int:
        """Frames kept per env: the newest plus ``latency_renders`` older ones."""
        return self.latency_renders + 1

    @property
    def artifacts_enabled(self) -> bool:
        """True when any sensor artifact is switched on (an extra kernel then runs on every render)."""
        return self.noise_std_m > 0.0 or self.dropout_prob > 0.0 or self.edge_noise_prob > 0.0


class ShapeKind(enum.IntEnum):
    """Collision primitive kinds understood by the raycaster (values stored in ``RobotShapes.kind``)."""

    SPHERE = 0
    """``size[0]`` = radius [m]."""
    BOX = 1
    """``size`` = half extents [m] along the shape's local x, y, z."""
    CAPSULE = 2
    """``size[0]`` = radius, ``size[1]`` = half-height of the segment along the local z axis [m]."""
    CYLINDER = 3
    """``size[0]`` = radius, ``size[1]`` = half-height along the local z axis [m] (capped, flat ends)."""


@dataclass(frozen=True)
class RobotShapes:
    """The robot's own collision shapes, identical for every env (filled by the sim from the Newton model).

    Attributes:
        body_index: Body of each shape within one env (0 = trunk .. B - 1), shape [S], int32.
        kind: ``ShapeKind`` of each shape, shape [S], int32.
        pos_b: Shape origin in its body frame [m], shape [S, 3], float32.
        quat_b: Shape orientation in its body frame (x, y, z, w), shape [S, 4], float32.
        size: Shape dimensions [m], shape [S, 3], float32 (meaning per ``ShapeKind``).
    """

    body_index: np.ndarray
    kind: np.ndarray
    pos_b: np.ndarray
    quat_b: np.ndarray
    size: np.ndarray

    def __post_init__(self) -> None:
        count = np.shape(self.body_index)[0] if np.ndim(self.body_index) == 1 else -1
        if count < 0:
            raise ValueError(f"RobotShapes.body_index must have shape [S], got {np.shape(self.body_index)}")
        for field, shape in (("kind", (count,)), ("pos_b", (count, 3)), ("quat_b", (count, 4)), ("size", (count, 3))):
            if np.shape(getattr(self, field)) != shape:
                raise ValueError(f"RobotShapes.{field} must have shape {shape}, got {np.shape(getattr(self, field))}")
        if count and (np.min(self.body_index) < 0):
            raise ValueError("RobotShapes.body_index must be >= 0")
        if count and not np.all(np.isin(self.kind, [k.value for k in ShapeKind])):
            raise ValueError(f"RobotShapes.kind must hold ShapeKind values {[k.value for k in ShapeKind]}")
        for field in ("pos_b", "quat_b", "size"):
            if not _finite(getattr(self, field)):
                raise ValueError(f"RobotShapes.{field} must be finite")
        if count and np.any(np.asarray(self.size)[:, 0] <= 0.0):
            raise ValueError("RobotShapes.size[:, 0] (radius or half extent x) must be > 0 [m]")
        if count and np.any(np.abs(np.linalg.norm(np.asarray(self.quat_b, dtype=np.float64), axis=1) - 1.0) > 1e-3):
            raise ValueError("RobotShapes.quat_b must hold unit quaternions (x, y, z, w)")

    @property
    def count(self) -> int:
        """Number of shapes S per env."""
        return int(np.shape(self.body_index)[0])

    @staticmethod
    def empty() -> RobotShapes:
        """No shapes: the camera sees only the terrain."""
        return RobotShapes(
            body_index=np.zeros(0, np.int32),
            kind=np.zeros(0, np.int32),
            pos_b=np.zeros((0, 3), np.float32),
            quat_b=np.zeros((0, 4), np.float32),
            size=np.zeros((0, 3), np.float32),
        )

    def bound_radius_m(self) -> np.ndarray:
        """Radius [m] of a sphere about each shape origin that encloses the shape, shape [S], float32."""
        size = np.asarray(self.size, dtype=np.float64)
        radius = np.where(
            self.kind == ShapeKind.SPHERE,
            size[:, 0],
            np.where(
                self.kind == ShapeKind.BOX,
                np.linalg.norm(size, axis=1),
                np.where(self.kind == ShapeKind.CAPSULE, size[:, 0] + size[:, 1], np.hypot(size[:, 0], size[:, 1])),
            ),
        )
        return (radius * (1.0 + 1e-4) + 1e-6).astype(np.float32)
