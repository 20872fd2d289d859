"""Camera rays of the depth camera, and the ray-maths constants the other raycast modules share.

Convention: camera frame before pitch = trunk frame axes (x forward, y left, z up). Pixel (row r, col c) of a
W x H image looks along ``d_cam = (1, (cx - c - 0.5) / f, (cy - r - 0.5) / f)`` with ``cx = W / 2``, ``cy = H / 2``
and ``f = (W / 2) / tan(fov / 2)`` [px]: row 0 is the top, column 0 the left of the image. The camera is pitched
about the trunk y axis by ``pitch`` (positive looks down), then carried by the trunk pose. Because the forward
component of ``d_cam`` is 1, the ray parameter ``t`` of ``o + t * d`` *is* the z-depth [m].
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

BIG = wp.constant(1.0e30)
"""Stand-in for infinity in ray parameters."""
DIR_EPS = wp.constant(1.0e-12)
"""Direction components below this magnitude count as parallel to an axis."""


@wp.func
def camera_ray(
    trunk_q_w: wp.transform, mount_pos_b: wp.vec3, pitch_rad: float, row: int, col: int, focal_px: float,
    cx_px: float, cy_px: float,
):
    """World origin [m] and direction (forward component 1 in the camera frame) of the ray through a pixel centre."""
    a = (cx_px - (float(col) + 0.5)) / focal_px
    b = (cy_px - (float(row) + 0.5)) / focal_px
    cp = wp.cos(pitch_rad)
    sp = wp.sin(pitch_rad)
    # R_y(pitch) @ (1, a, b): positive pitch turns the forward axis towards -z (looks down).
    d_b = wp.vec3(cp + sp * b, a, -sp + cp * b)
    origin_w = wp.transform_point(trunk_q_w, mount_pos_b)
    dir_w = wp.transform_vector(trunk_q_w, d_b)
    return origin_w, dir_w


def quat_to_matrix(q_xyzw: np.ndarray) -> np.ndarray:
    """Rotation matrix [3, 3] (float64) of a quaternion (x, y, z, w), normalised first."""
    x, y, z, w = (float(v) for v in q_xyzw)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def camera_rays_reference(
    trunk_pos_w: np.ndarray, trunk_quat_w: np.ndarray, mount_pos_b, pitch_rad: float, width: int, height: int,
    fov_deg: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Reference of ``camera_ray`` for one camera: origin [3] and directions [H, W, 3] (float64, world frame)."""
    focal = 0.5 * width / math.tan(0.5 * math.radians(fov_deg))
    cols, rows = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    d_cam = np.stack([np.ones_like(cols), (0.5 * width - cols) / focal, (0.5 * height - rows) / focal], axis=-1)
    c, s = math.cos(pitch_rad), math.sin(pitch_rad)
    rot_pitch = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    rot_trunk = quat_to_matrix(trunk_quat_w)
    dirs = d_cam @ (rot_trunk @ rot_pitch).T
    origin = np.asarray(trunk_pos_w, np.float64) + rot_trunk @ np.asarray(mount_pos_b, np.float64)
    return origin, dirs
