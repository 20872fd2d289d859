"""Ray-shape hits for the robot's own collision primitives (``ShapeKind``), with numpy references.

Every ``ray_*_local`` works in the local frame of the shape; the direction need not be unit (``t`` is in units of
``|d|``); -1 means a miss or a ray that starts inside the shape (ignored, as a back-face-culling rasterizer would).
``shape_poses_kernel`` carries the shapes into the world once per render.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from xp_engine.raycast.rays import BIG, DIR_EPS

# Values of ``ShapeKind`` (xp_engine.raycast.config), as Warp constants.
SHAPE_SPHERE = wp.constant(0)
SHAPE_BOX = wp.constant(1)
SHAPE_CAPSULE = wp.constant(2)
SHAPE_CYLINDER = wp.constant(3)


@wp.func
def ray_sphere_local(o: wp.vec3, d: wp.vec3, radius: float) -> float:
    """Entry ``t`` of the ray into a sphere of ``radius`` [m] about the origin, or -1."""
    a = wp.dot(d, d)
    b = wp.dot(o, d)
    c = wp.dot(o, o) - radius * radius
    if c <= 0.0:
        return -1.0
    disc = b * b - a * c
    if disc < 0.0 or b >= 0.0:
        return -1.0
    return (-b - wp.sqrt(disc)) / a


@wp.func
def ray_box_local(o: wp.vec3, d: wp.vec3, half_m: wp.vec3) -> float:
    """Entry ``t`` of the ray into the box [-half, half]^3 [m], or -1."""
    t_near = float(-BIG)
    t_far = float(BIG)
    for k in range(3):
        if wp.abs(d[k]) < DIR_EPS:
            if wp.abs(o[k]) > half_m[k]:
                return -1.0
        else:
            ta = (-half_m[k] - o[k]) / d[k]
            tb = (half_m[k] - o[k]) / d[k]
            t_near = wp.max(t_near, wp.min(ta, tb))
            t_far = wp.min(t_far, wp.max(ta, tb))
    if t_near > t_far or t_near < 0.0:
        return -1.0
    return t_near


@wp.func
def _ray_side_z(o: wp.vec3, d: wp.vec3, radius: float, half_h: float) -> float:
    """Entry ``t`` into the lateral surface of the z-axis cylinder |z| <= half_h, x^2 + y^2 <= r^2, or -1."""
    a = d[0] * d[0] + d[1] * d[1]
    if a < DIR_EPS:
        return -1.0
    b = o[0] * d[0] + o[1] * d[1]
    c = o[0] * o[0] + o[1] * o[1] - radius * radius
    disc = b * b - a * c
    if c <= 0.0 or disc < 0.0 or b >= 0.0:
        return -1.0
    t = (-b - wp.sqrt(disc)) / a
    if wp.abs(o[2] + t * d[2]) > half_h:
        return -1.0
    return t


@wp.func
def _min_hit(t_best: float, t: float) -> float:
    if t >= 0.0 and (t_best < 0.0 or t < t_best):
        return t
    return t_best


@wp.func
def ray_capsule_local(o: wp.vec3, d: wp.vec3, radius: float, half_h: float) -> float:
    """Entry ``t`` into a capsule (segment z in [-half_h, half_h], radius [m]), or -1."""
    seg_z = wp.clamp(o[2], -half_h, half_h)
    if wp.length_sq(o - wp.vec3(0.0, 0.0, seg_z)) <= radius * radius:
        return -1.0
    # First entry into a union of convex pieces = the earliest entry into any piece (the origin is outside all).
    t = _ray_side_z(o, d, radius, half_h)
    t = _min_hit(t, ray_sphere_local(o - wp.vec3(0.0, 0.0, half_h), d, radius))
    t = _min_hit(t, ray_sphere_local(o + wp.vec3(0.0, 0.0, half_h), d, radius))
    return t


@wp.func
def ray_cylinder_local(o: wp.vec3, d: wp.vec3, radius: float, half_h: float) -> float:
    """Entry ``t`` into a capped cylinder (axis z, |z| <= half_h, radius [m]), or -1."""
    r2 = radius * radius
    if o[0] * o[0] + o[1] * o[1] <= r2 and wp.abs(o[2]) <= half_h:
        return -1.0
    t = _ray_side_z(o, d, radius, half_h)
    if wp.abs(d[2]) > DIR_EPS:
        for k in range(2):
            cap_z = wp.where(k == 0, half_h, -half_h)
            tc = (cap_z - o[2]) / d[2]
            px = o[0] + tc * d[0]
            py = o[1] + tc * d[1]
            if tc >= 0.0 and px * px + py * py <= r2 and wp.abs(o[2]) > half_h:
                t = _min_hit(t, tc)
    return t


@wp.func
def ray_shape_local(kind: int, o: wp.vec3, d: wp.vec3, size: wp.vec3) -> float:
    """Dispatch on ``ShapeKind``: entry ``t`` of the ray (in the shape frame) into the shape, or -1."""
    if kind == SHAPE_SPHERE:
        return ray_sphere_local(o, d, size[0])
    if kind == SHAPE_BOX:
        return ray_box_local(o, d, size)
    if kind == SHAPE_CAPSULE:
        return ray_capsule_local(o, d, size[0], size[1])
    return ray_cylinder_local(o, d, size[0], size[1])


def _shape_inside_reference(kind: int, p: np.ndarray, size: np.ndarray) -> np.ndarray:
    """Point-in-shape test, p [..., 3] in the shape frame (closed set)."""
    r, hh = size[0], size[1]
    if kind == 0:
        return np.linalg.norm(p, axis=-1) <= r
    if kind == 1:
        return np.all(np.abs(p) <= size, axis=-1)
    radial = np.hypot(p[..., 0], p[..., 1])
    if kind == 2:
        dz = np.maximum(np.abs(p[..., 2]) - hh, 0.0)
        return np.hypot(radial, dz) <= r
    return (radial <= r) & (np.abs(p[..., 2]) <= hh)


def ray_shape_local_reference(kind: int, o, d, size, t_max: float = 10.0, samples: int = 200001) -> float:
    """Reference of ``ray_shape_local`` by dense sampling of ``t`` in [0, t_max] (accurate to t_max / samples).

    Independent of the closed forms: the entry is the first sample inside the shape; a ray whose origin is inside
    reads -1, as in the kernel.
    """
    o, d, size = (np.asarray(v, np.float64) for v in (o, d, size))
    if _shape_inside_reference(kind, o[None], size)[0]:
        return -1.0
    t = np.linspace(0.0, t_max, samples)
    inside = _shape_inside_reference(kind, o[None] + t[:, None] * d[None], size)
    return float(t[np.argmax(inside)]) if np.any(inside) else -1.0


def ray_shape_exact_reference(kind: int, o: np.ndarray, d: np.ndarray, size: np.ndarray) -> float:
    """Closed-form float64 ray-shape entry (the shape hits of ``render_depth_reference``), checked by sampling."""
    size = np.asarray(size, np.float64)
    if _shape_inside_reference(kind, o[None], size)[0]:
        return -1.0
    cands = []

    def sphere(center, r):
        oc = o - center
        a, b, c = d @ d, oc @ d, oc @ oc - r * r
        disc = b * b - a * c
        if disc >= 0 and b < 0:
            cands.append((-b - math.sqrt(disc)) / a)

    def side(r, hh):
        a = d[0] ** 2 + d[1] ** 2
        b = o[0] * d[0] + o[1] * d[1]
        c = o[0] ** 2 + o[1] ** 2 - r * r
        if a > 0 and b * b - a * c >= 0:
            t = (-b - math.sqrt(b * b - a * c)) / a
            if t >= 0 and abs(o[2] + t * d[2]) <= hh:
                cands.append(t)

    if kind == 0:
        sphere(np.zeros(3), size[0])
    elif kind == 1:
        with np.errstate(divide="ignore", invalid="ignore"):
            ta, tb = (-size - o) / d, (size - o) / d
        lo = np.where(d == 0, np.where(np.abs(o) <= size, -np.inf, np.inf), np.minimum(ta, tb))
        hi = np.where(d == 0, np.inf, np.maximum(ta, tb))
        if lo.max() <= hi.min() and lo.max() >= 0:
            cands.append(lo.max())
    elif kind == 2:
        side(size[0], size[1])
        sphere(np.array([0, 0, size[1]]), size[0])
        sphere(np.array([0, 0, -size[1]]), size[0])
    else:
        side(size[0], size[1])
        for z in (size[1], -size[1]):
            if d[2] != 0:
                t = (z - o[2]) / d[2]
                if t >= 0 and np.hypot(o[0] + t * d[0], o[1] + t * d[1]) <= size[0]:
                    cands.append(t)
    return float(min(cands)) if cands else -1.0


@wp.kernel
def shape_poses_kernel(
    body_q: wp.array(dtype=wp.transform),
    shape_body: wp.array(dtype=int),
    shape_q_b: wp.array(dtype=wp.transform),
    bodies_per_env: int,
    shape_q_w: wp.array(dtype=wp.transform),
    shape_ok: wp.array(dtype=int),
):
    """World pose of every robot shape, dim (N, S): ``shape_q_w[e * S + s]``; ``shape_ok`` = 0 for non-finite poses."""
    e, s = wp.tid()
    shape_count = shape_body.shape[0]
    xf = wp.transform_multiply(body_q[e * bodies_per_env + shape_body[s]], shape_q_b[s])
    ok = wp.isfinite(wp.transform_get_translation(xf)) and wp.isfinite(wp.transform_get_rotation(xf))
    shape_q_w[e * shape_count + s] = xf
    shape_ok[e * shape_count + s] = wp.where(ok, 1, 0)

