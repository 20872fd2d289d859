"""Render schedule of the depth camera (a frame every ``update_every`` policy steps, optional per-env jitter) and the
per-env camera pitch draws, all decided on the device.

The latency itself (the policy sees the frame rendered ``latency_renders`` renders ago) is the frame ring of
``postprocess.process_depth_kernel``, indexed by the ``render_count`` kept here.
"""

from __future__ import annotations

import warp as wp

# RNG stream salts (xor-ed into the seed) so pitch draws and jitter draws are independent (and independent of the
# pixel noise, ``postprocess.SALT_PIXEL``).
SALT_PITCH = wp.constant(0x1F3D5B79)
SALT_JITTER = wp.constant(0x2C1B3C6D)


@wp.kernel
def schedule_tick_kernel(
    steps_since_render: wp.array(dtype=int),
    next_interval: wp.array(dtype=int),
    render_count: wp.array(dtype=int),
    update_every: int,
    jitter_steps: int,
    seed: int,
    due: wp.array(dtype=int),
    frame_updated: wp.array(dtype=wp.bool),
):
    """One policy step of every env's render schedule, dim (N): ``due[e]`` = 1 when env e renders now.

    The next render is scheduled ``update_every + U{-jitter, .., jitter}`` steps later.
    """
    e = wp.tid()
    steps = steps_since_render[e] + 1
    is_due = steps >= next_interval[e]
    if is_due:
        steps = 0
        count = render_count[e] + 1
        render_count[e] = count
        interval = update_every
        if jitter_steps > 0:
            state = wp.rand_init(wp.int32(wp.rand_init(seed ^ SALT_JITTER, e)), count)
            interval += wp.randi(state, -jitter_steps, jitter_steps + 1)
        next_interval[e] = wp.max(interval, 1)
    steps_since_render[e] = steps
    due[e] = wp.where(is_due, 1, 0)
    frame_updated[e] = is_due


@wp.kernel
def schedule_reset_kernel(
    env_mask: wp.array(dtype=wp.bool),
    steps_since_render: wp.array(dtype=int),
    next_interval: wp.array(dtype=int),
    render_count: wp.array(dtype=int),
    update_every: int,
    jitter_steps: int,
    seed: int,
    resample_pitch: int,
    pitch_lo_rad: float,
    pitch_hi_rad: float,
    pitch_rad: wp.array(dtype=float),
    due: wp.array(dtype=int),
    frame_updated: wp.array(dtype=wp.bool),
):
    """Episode start of the masked envs, dim (N): render now, restart the schedule, optionally redraw the pitch."""
    e = wp.tid()
    if not env_mask[e]:
        due[e] = 0
        return
    count = render_count[e] + 1
    render_count[e] = count
    steps_since_render[e] = 0
    interval = update_every
    if jitter_steps > 0:
        state = wp.rand_init(wp.int32(wp.rand_init(seed ^ SALT_JITTER, e)), count)
        interval += wp.randi(state, -jitter_steps, jitter_steps + 1)
    next_interval[e] = wp.max(interval, 1)
    if resample_pitch != 0:
        state = wp.rand_init(wp.int32(wp.rand_init(seed ^ SALT_PITCH, e)), count)
        pitch_rad[e] = wp.randf(state, pitch_lo_rad, pitch_hi_rad)
    due[e] = 1
    frame_updated[e] = True


@wp.kernel
def draw_pitch_kernel(seed: int, pitch_lo_rad: float, pitch_hi_rad: float, pitch_rad: wp.array(dtype=float)):
    """Initial per-env pitch [rad] ~ U(lo, hi), dim (N)."""
    e = wp.tid()
    state = wp.rand_init(wp.int32(wp.rand_init(seed ^ SALT_PITCH, e)), 0)
    pitch_rad[e] = wp.randf(state, pitch_lo_rad, pitch_hi_rad)
