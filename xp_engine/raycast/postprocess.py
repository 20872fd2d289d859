"""Post-processing of a rendered depth frame: sensor artifacts, then crop, clip, bicubic resize, normalise and the
frame ring, each Warp kernel with its numpy reference.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

SALT_PIXEL = wp.constant(0x297A2D39)
"""RNG stream salt (xor-ed into the seed) of the pixel noise; differs from the schedule's ``SALT_PITCH`` and
``SALT_JITTER`` so the three streams are independent."""


@wp.func
def _frame_key(seed: int, env: int, render_count: int) -> wp.uint32:
    """RNG key of one env's frame: different for every env and every render."""
    return wp.rand_init(wp.int32(wp.rand_init(seed ^ SALT_PIXEL, env)), render_count)


@wp.kernel
def depth_artifacts_kernel(
    depth_m: wp.array3d(dtype=float),
    env_mask: wp.array(dtype=int),
    render_count: wp.array(dtype=int),
    seed: int,
    noise_std_m: float,
    dropout_prob: float,
    hole_m: float,
    edge_noise_prob: float,
    edge_threshold_m: float,
    out_depth_m: wp.array3d(dtype=float),
):
    """Sensor artifacts on a clean z-depth image [m], dim (N, H, W): flying pixels at edges, Gaussian noise, holes.

    Order: edge noise (pixel moved a U(0, 1) fraction towards its farthest 4-neighbour when that neighbour differs
    by more than ``edge_threshold_m``, with probability ``edge_noise_prob``), then ``+ N(0, noise_std_m)``, then a
    hole (``hole_m``) with probability ``dropout_prob``.
    """
    e, row, col = wp.tid()
    if env_mask[e] == 0:
        return
    height = depth_m.shape[1]
    width = depth_m.shape[2]
    state = wp.rand_init(wp.int32(_frame_key(seed, e, render_count[e])), row * width + col)
    d = depth_m[e, row, col]
    if edge_noise_prob > 0.0:
        target = d
        for k in range(4):
            rr = wp.clamp(row + wp.where(k == 0, -1, wp.where(k == 1, 1, 0)), 0, height - 1)
            cc = wp.clamp(col + wp.where(k == 2, -1, wp.where(k == 3, 1, 0)), 0, width - 1)
            dn = depth_m[e, rr, cc]
            if wp.abs(dn - d) > wp.abs(target - d):
                target = dn
        u = wp.randf(state)
        frac = wp.randf(state)
        if wp.abs(target - d) > edge_threshold_m and u < edge_noise_prob:
            d = d + frac * (target - d)
    if noise_std_m > 0.0:
        d = d + noise_std_m * wp.randn(state)
    if dropout_prob > 0.0 and wp.randf(state) < dropout_prob:
        d = hole_m
    out_depth_m[e, row, col] = d


@wp.func
def _cubic_weight(x: float) -> float:
    """Keys cubic convolution kernel with A = -0.75 (PyTorch's ``upsample_bicubic2d``), x = |distance| [px]."""
    a = -0.75
    x = wp.abs(x)
    if x <= 1.0:
        return ((a + 2.0) * x - (a + 3.0)) * x * x + 1.0
    if x < 2.0:
        return ((a * x - 5.0 * a) * x + 8.0 * a) * x - 4.0 * a
    return 0.0


@wp.kernel
def process_depth_kernel(
    depth_m: wp.array3d(dtype=float),
    env_mask: wp.array(dtype=int),
    crop_top: int,
    crop_left: int,
    crop_height: int,
    crop_width: int,
    near_m: float,
    far_m: float,
    push_mode: int,
    latency_renders: int,
    render_count: wp.array(dtype=int),
    image: wp.array3d(dtype=float),
    ring: wp.array4d(dtype=float),
    policy_image: wp.array3d(dtype=float),
):
    """Crop, clip to [near, far], bicubic resize, normalise to [-0.5, 0.5]; optionally push into the frame ring.

    dim (N, OH, OW). ``image`` [N, OH, OW] gets the new frame. ``push_mode`` 0: nothing else; 1: write the frame
    into ring slot ``render_count % L`` and copy slot ``(render_count - latency) % L`` to ``policy_image``;
    2 (episode start): write it into every slot and into ``policy_image``. Resize = PyTorch bicubic
    (``align_corners=False``, no antialias, A = -0.75, edge samples clamped), the reference's torchvision
    ``Resize``; the result is clamped to [-0.5, 0.5] because bicubic overshoots at depth edges.
    """
    e, oy, ox = wp.tid()
    if env_mask[e] == 0:
        return
    out_h = image.shape[1]
    out_w = image.shape[2]
    sy = (float(oy) + 0.5) * float(crop_height) / float(out_h) - 0.5
    sx = (float(ox) + 0.5) * float(crop_width) / float(out_w) - 0.5
    iy = int(wp.floor(sy))
    ix = int(wp.floor(sx))
    fy = sy - float(iy)
    fx = sx - float(ix)
    # Sum weighted differences to one tap: the weights sum to 1, and this keeps flat regions exactly flat in float32.
    base = wp.clamp(
        depth_m[e, crop_top + wp.clamp(iy, 0, crop_height - 1), crop_left + wp.clamp(ix, 0, crop_width - 1)],
        near_m, far_m,
    )
    acc = float(0.0)
    for m in range(4):
        wy = _cubic_weight(fy - float(m - 1))
        if wy != 0.0:
            y = crop_top + wp.clamp(iy + m - 1, 0, crop_height - 1)
            for n in range(4):
                wx = _cubic_weight(fx - float(n - 1))
                x = crop_left + wp.clamp(ix + n - 1, 0, crop_width - 1)
                acc += wy * wx * (wp.clamp(depth_m[e, y, x], near_m, far_m) - base)
    acc += base
    value = wp.clamp((acc - near_m) / (far_m - near_m) - 0.5, -0.5, 0.5)
    image[e, oy, ox] = value
    ring_len = ring.shape[1]
    if push_mode == 1:
        count = render_count[e]
        ring[e, count % ring_len, oy, ox] = value
        policy_image[e, oy, ox] = ring[e, ((count - latency_renders) % ring_len + ring_len) % ring_len, oy, ox]
    elif push_mode == 2:
        for s in range(ring_len):
            ring[e, s, oy, ox] = value
        policy_image[e, oy, ox] = value


def _cubic_weight_reference(x: np.ndarray) -> np.ndarray:
    a = -0.75
    x = np.abs(x)
    return np.where(
        x <= 1.0,
        ((a + 2.0) * x - (a + 3.0)) * x * x + 1.0,
        np.where(x < 2.0, ((a * x - 5.0 * a) * x + 8.0 * a) * x - 4.0 * a, 0.0),
    )


def bicubic_resize_reference(image: np.ndarray, out_h: int, out_w: int) -> np.ndarray:
    """PyTorch-style bicubic resize (align_corners=False, A = -0.75, clamped taps): [N, H, W] -> [N, out_h, out_w]."""
    _, h, w = image.shape

    def weights(in_size: int, out_size: int) -> np.ndarray:
        mat = np.zeros((out_size, in_size))
        for o in range(out_size):
            src = (o + 0.5) * in_size / out_size - 0.5
            base = math.floor(src)
            for k in range(-1, 3):
                mat[o, min(max(base + k, 0), in_size - 1)] += _cubic_weight_reference(np.array(src - (base + k)))
        return mat

    return np.einsum("yh,nhw,xw->nyx", weights(h, out_h), image.astype(np.float64), weights(w, out_w))


def process_depth_reference(
    depth_m: np.ndarray, crop: tuple[int, int, int, int], near_m: float, far_m: float, out_size: tuple[int, int]
) -> np.ndarray:
    """Reference of ``process_depth_kernel``'s image: [N, H, W] z-depth [m] -> [N, OH, OW] in [-0.5, 0.5]."""
    top, bottom, left, right = crop
    h, w = depth_m.shape[1:]
    cropped = np.clip(depth_m[:, top : h - bottom, left : w - right], near_m, far_m)
    resized = bicubic_resize_reference(cropped, *out_size)
    return np.clip((resized - near_m) / (far_m - near_m) - 0.5, -0.5, 0.5)

