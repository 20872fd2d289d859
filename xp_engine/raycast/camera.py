"""``DepthCamera``: N front depth cameras rendered in one Warp launch, post-processed and delayed like the reference.

Per policy step (``step``), everything is Warp launches on buffers allocated once, with no host sync and no Python
branching on device data, so the call can sit inside a captured CUDA graph:

1. ``schedule.schedule_tick_kernel`` (N): the "is a render due" decision is made **on the device**, per env, from a step
   counter (``update_every`` steps, plus optional per-env jitter). One graph therefore serves every step; on
   steps where no env is due the render launch exits at once (a few tens of microseconds at 4096 envs).
2. ``dda.env_top_kernel`` (N): highest terrain within the camera's reach (from 8 x 8-cell block maxima), so rays skip
   the empty space above it; ``shapes.shape_poses_kernel`` (N, S), only with ``self_hits``: world poses of the robot's
   collision shapes.
3. ``render.render_depth_kernel`` (N, H, W): z-depth [m] of due envs against terrain columns (2-D DDA) and shapes.
4. ``postprocess.depth_artifacts_kernel`` (N, H, W), only when an artifact is enabled in the config.
5. ``postprocess.process_depth_kernel`` (N, OH, OW): crop, clip, bicubic resize, normalise, push into the ring,
   and copy the frame rendered ``latency_renders`` renders ago into ``policy_frame``.

``reset(env_mask, body_q)`` starts the episode of the masked envs: a fresh frame is rendered for them now and
copied into every ring slot and into ``policy_frame`` (the reference fills its buffer with copies of the first
frame), and their render schedule restarts, so their next frame comes ``update_every`` steps later. (The
reference renders on a global ``counter % 5`` cadence instead, so its first in-episode interval is 1-5 steps.)

Graph capture: the Warp arrays passed as ``body_q`` are baked into a captured graph, so pass the same array
(Newton's post-frame ``state.body_q``) on every call. Torch views are made once in ``__init__``; update them only
in place.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import warp as wp

from xp_engine.kernels.height_grid import HeightGrid, shared_height_grid
from xp_engine.raycast import dda, postprocess, render, schedule, shapes
from xp_engine.raycast.config import DepthCameraCfg, RobotShapes
from xp_engine.terrain.map import TerrainMap

BLOCK_CELLS = 8
"""Cells per side of the height blocks whose maxima bound the terrain near each camera (0.4 m at 5 cm cells)."""


def _pad_rows(values: np.ndarray, rows: int, dtype) -> np.ndarray:
    """``values`` [S, ...] padded with zero rows to [rows, ...] (rows >= S)."""
    values = np.asarray(values, dtype)
    return np.concatenate([values, np.zeros((rows - values.shape[0], *values.shape[1:]), dtype)])


class DepthCamera:
    """Batched depth camera for ``num_envs`` robots on one terrain.

    Buffers (Warp arrays, each also exposed as a torch tensor sharing its memory):
        depth_m: Raw z-depth [m] of the latest render, shape [N, H, W]; misses read ``far_m``.
        image: Latest processed frame, normalised to [-0.5, 0.5] (far = +0.5), shape [N, OH, OW].
        ring: The last ``latency_renders + 1`` processed frames per env, shape [N, L, OH, OW].
        policy_frame: The frame handed to the policy (``latency_renders`` renders old), shape [N, OH, OW].
        frame_updated: True for envs whose ``policy_frame`` changed during the last ``step``/``reset``, shape [N].
        pitch_rad: Camera pitch about the trunk y axis [rad] (positive looks down), shape [N].
        depth_noisy_m: Raw z-depth [m] after sensor artifacts, shape [N, H, W]; None when all artifacts are off.
    """

    def __init__(
        self,
        cfg: DepthCameraCfg,
        terrain_map: TerrainMap,
        robot_shapes: RobotShapes | None,
        num_envs: int,
        device: str | wp.context.Device,
        bodies_per_env: int,
        *,
        pitch_rad: wp.array | None = None,
        block_cells: int = BLOCK_CELLS,
        two_level_dda: bool = True,
    ) -> None:
        """Allocate every buffer; the terrain heights are the process's shared device copy of the map
        (``kernels.height_grid.shared_height_grid``), only the block maxima are the camera's own.

        Args:
            cfg: Camera model, timing and artifacts.
            terrain_map: Height grid; each cell is rendered as a flat-top column (vertical walls at steps).
            robot_shapes: The robot's collision shapes (same for every env); None or empty renders terrain only.
            num_envs: N.
            device: Warp device ("cpu", "cuda:0", ...).
            bodies_per_env: B, rows of ``body_q`` per env (env-major, body 0 = trunk carries the camera).
            pitch_rad: Optional caller-owned per-env pitch [rad], float32 [N], on ``device``; drawn from the
                config range when omitted. Redrawn on reset when ``cfg.resample_pitch_on_reset``.
            block_cells: Side of the height blocks [cells] whose maxima bound the terrain (per env and per block).
            two_level_dda: Skip whole blocks that lie below the ray (two-level DDA); False walks every cell.
        """
        if int(block_cells) != block_cells or block_cells < 1:
            raise ValueError(f"block_cells must be a positive integer, got {block_cells!r}")
        if int(num_envs) != num_envs or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if int(bodies_per_env) != bodies_per_env or bodies_per_env < 1:
            raise ValueError(f"bodies_per_env must be a positive integer, got {bodies_per_env!r}")
        shapes = robot_shapes if robot_shapes is not None else RobotShapes.empty()
        if shapes.count and int(np.max(shapes.body_index)) >= bodies_per_env:
            raise ValueError(
                f"RobotShapes.body_index reaches {int(np.max(shapes.body_index))}, "
                f"but bodies_per_env = {bodies_per_env}"
            )
        self.cfg = cfg
        self.num_envs = int(num_envs)
        self.bodies_per_env = int(bodies_per_env)
        self.device = wp.get_device(device)
        n, dev = self.num_envs, self.device
        h, w = cfg.height, cfg.width
        out_h, out_w = cfg.out_size

        self.height_grid: HeightGrid = shared_height_grid(terrain_map, dev)
        """The terrain on the device: the process's one ``HeightGrid`` of ``terrain_map`` (shared with the env)."""
        self._block_cells = int(block_cells)
        self._two_level = int(bool(two_level_dda))
        heights = np.asarray(terrain_map.heights_m, dtype=np.float32)
        self._block_top_m = wp.array(dda.block_max_heights(heights, self._block_cells), dtype=float, device=dev)
        self._env_top_m = wp.zeros(n, dtype=float, device=dev)
        # Farthest xy reach of any ray: z-depth far times the longest pixel direction (a corner pixel), plus margin.
        half_w, half_h = 0.5 * cfg.width / cfg.focal_px, 0.5 * cfg.height / cfg.focal_px
        self._reach_m = cfg.far_m * math.sqrt(1.0 + half_w**2 + half_h**2) + float(terrain_map.cell_m)

        self._shape_count = shapes.count if cfg.self_hits else 0
        s = max(shapes.count, 1)  # keep arrays non-empty so kernel signatures stay fixed
        shape_q_b = np.zeros((s, 7), np.float32)
        shape_q_b[:, 6] = 1.0
        shape_q_b[: shapes.count, :3] = shapes.pos_b
        shape_q_b[: shapes.count, 3:] = shapes.quat_b / np.linalg.norm(shapes.quat_b, axis=1, keepdims=True)
        self._shape_body = wp.array(_pad_rows(shapes.body_index, s, np.int32), dtype=int, device=dev)
        self._shape_kind = wp.array(_pad_rows(shapes.kind, s, np.int32), dtype=int, device=dev)
        self._shape_size = wp.array(_pad_rows(shapes.size, s, np.float32), dtype=wp.vec3, device=dev)
        self._shape_bound = wp.array(_pad_rows(shapes.bound_radius_m(), s, np.float32), dtype=float, device=dev)
        self._shape_q_b = wp.array(shape_q_b, dtype=wp.transform, device=dev)
        self._shape_q_w = wp.zeros(n * s, dtype=wp.transform, device=dev)
        self._shape_ok = wp.zeros(n * s, dtype=int, device=dev)

        self._depth_m = wp.full((n, h, w), cfg.far_m, dtype=float, device=dev)
        self._depth_noisy_m = wp.zeros((n, h, w), dtype=float, device=dev) if cfg.artifacts_enabled else None
        self._image = wp.full((n, out_h, out_w), 0.5, dtype=float, device=dev)
        self._ring = wp.full((n, cfg.ring_len, out_h, out_w), 0.5, dtype=float, device=dev)
        self._policy_frame = wp.full((n, out_h, out_w), 0.5, dtype=float, device=dev)
        self._frame_updated = wp.zeros(n, dtype=wp.bool, device=dev)
        self._due = wp.zeros(n, dtype=int, device=dev)
        self._all_envs = wp.ones(n, dtype=int, device=dev)
        self._steps_since_render = wp.zeros(n, dtype=int, device=dev)
        self._next_interval = wp.full(n, cfg.update_every, dtype=int, device=dev)
        self._render_count = wp.zeros(n, dtype=int, device=dev)

        self._pitch_lo_rad, self._pitch_hi_rad = (math.radians(v) for v in cfg.pitch_range_deg)
        if pitch_rad is None:
            self._pitch_rad = wp.zeros(n, dtype=float, device=dev)
            wp.launch(
                schedule.draw_pitch_kernel, dim=n, inputs=[cfg.seed, self._pitch_lo_rad, self._pitch_hi_rad],
                outputs=[self._pitch_rad], device=dev,
            )
        else:
            if pitch_rad.dtype != wp.float32 or pitch_rad.shape != (n,) or pitch_rad.device != dev:
                raise ValueError(f"pitch_rad must be a float32 wp.array of shape ({n},) on {dev}")
            self._pitch_rad = pitch_rad

        self.depth_m: torch.Tensor = wp.to_torch(self._depth_m)
        self.image: torch.Tensor = wp.to_torch(self._image)
        self.ring: torch.Tensor = wp.to_torch(self._ring)
        self.policy_frame: torch.Tensor = wp.to_torch(self._policy_frame)
        self.frame_updated: torch.Tensor = wp.to_torch(self._frame_updated)
        self.pitch_rad: torch.Tensor = wp.to_torch(self._pitch_rad)
        self.depth_noisy_m: torch.Tensor | None = (
            None if self._depth_noisy_m is None else wp.to_torch(self._depth_noisy_m)
        )
        """Z-depth [m] after sensor artifacts, shape [N, H, W]; None when every artifact is off."""

    # --------------------------------------------------------------------------------------------------------------

    def _check_body_q(self, body_q: wp.array) -> None:
        expected = (self.num_envs * self.bodies_per_env,)
        if body_q.dtype != wp.transform or body_q.shape != expected or body_q.device != self.device:
            raise ValueError(
                f"body_q must be a wp.array of wp.transform with shape {expected} on {self.device}, got "
                f"dtype {body_q.dtype.__name__}, shape {body_q.shape} on {body_q.device}"
            )

    def _render_masked(self, body_q: wp.array, env_mask: wp.array, push_mode: int, post_process: bool = True) -> None:
        cfg, dev = self.cfg, self.device
        n, h, w = self._depth_m.shape
        mount = wp.vec3(*cfg.mount_pos_b)
        wp.launch(
            dda.env_top_kernel, dim=n,
            inputs=[
                body_q, self.bodies_per_env, mount, self._reach_m, self._block_top_m, self._block_cells,
                self.height_grid,
            ],
            outputs=[self._env_top_m], device=dev,
        )
        if self._shape_count:
            wp.launch(
                shapes.shape_poses_kernel, dim=(n, self._shape_count),
                inputs=[body_q, self._shape_body, self._shape_q_b, self.bodies_per_env],
                outputs=[self._shape_q_w, self._shape_ok], device=dev,
            )
        wp.launch(
            render.render_depth_kernel, dim=(n, h, w),
            inputs=[
                body_q, self.bodies_per_env, self._pitch_rad, env_mask, mount, cfg.focal_px, cfg.near_m, cfg.far_m,
                self.height_grid, self._block_top_m, self._block_cells,
                self._two_level, self._env_top_m, self._shape_count, self._shape_kind, self._shape_size,
                self._shape_bound, self._shape_q_w, self._shape_ok,
            ],
            outputs=[self._depth_m], device=dev,
        )
        if not post_process:
            return
        source = self._depth_m
        if self._depth_noisy_m is not None:
            hole_m = cfg.far_m if cfg.dropout_reads_far else 0.0
            wp.launch(
                postprocess.depth_artifacts_kernel, dim=(n, h, w),
                inputs=[
                    self._depth_m, env_mask, self._render_count, cfg.seed, cfg.noise_std_m, cfg.dropout_prob, hole_m,
                    cfg.edge_noise_prob, cfg.edge_threshold_m,
                ],
                outputs=[self._depth_noisy_m], device=dev,
            )
            source = self._depth_noisy_m
        top, _, left, _ = cfg.crop
        crop_h, crop_w = cfg.crop_size
        wp.launch(
            postprocess.process_depth_kernel, dim=self._image.shape,
            inputs=[
                source, env_mask, top, left, crop_h, crop_w, cfg.near_m, cfg.far_m, push_mode, cfg.latency_renders,
                self._render_count,
            ],
            outputs=[self._image, self._ring, self._policy_frame], device=dev,
        )

    def render(self, body_q: wp.array, *, post_process: bool = True) -> None:
        """Render every env now into ``depth_m`` and (with ``post_process``) ``image``; the ring is not touched.

        Args:
            body_q: Body poses (p, q xyzw) [m], wp.transform [N * B], env-major (Newton's ``state.body_q``).
            post_process: Also run artifacts and crop/clip/resize/normalise into ``image``.
        """
        self._check_body_q(body_q)
        self._render_masked(body_q, self._all_envs, push_mode=0, post_process=post_process)

    def step(self, body_q: wp.array) -> None:
        """Advance every env's render schedule by one policy step; due envs render and push a frame.

        ``policy_frame`` then holds, for each env, the frame rendered ``latency_renders`` renders ago, and
        ``frame_updated`` marks the envs whose ``policy_frame`` changed. Graph-capturable.
        """
        self._check_body_q(body_q)
        cfg = self.cfg
        wp.launch(
            schedule.schedule_tick_kernel, dim=self.num_envs,
            inputs=[self._steps_since_render, self._next_interval, self._render_count, cfg.update_every,
                    cfg.frame_jitter_steps, cfg.seed],
            outputs=[self._due, self._frame_updated], device=self.device,
        )
        self._render_masked(body_q, self._due, push_mode=1)

    def reset(self, env_mask: wp.array | torch.Tensor, body_q: wp.array) -> None:
        """Start the episode of the masked envs: redraw pitch (if configured), render, fill their ring.

        Args:
            env_mask: bool [N] (Warp array or torch tensor on the camera's device); True = reset this env.
            body_q: Body poses after the reset (see ``render``).
        """
        self._check_body_q(body_q)
        if isinstance(env_mask, torch.Tensor):
            env_mask = wp.from_torch(env_mask, dtype=wp.bool)
        if env_mask.dtype != wp.bool or env_mask.shape != (self.num_envs,) or env_mask.device != self.device:
            raise ValueError(f"env_mask must be bool of shape ({self.num_envs},) on {self.device}")
        cfg = self.cfg
        wp.launch(
            schedule.schedule_reset_kernel, dim=self.num_envs,
            inputs=[
                env_mask, self._steps_since_render, self._next_interval, self._render_count, cfg.update_every,
                cfg.frame_jitter_steps, cfg.seed, int(cfg.resample_pitch_on_reset), self._pitch_lo_rad,
                self._pitch_hi_rad, self._pitch_rad,
            ],
            outputs=[self._due, self._frame_updated], device=self.device,
        )
        self._render_masked(body_q, self._due, push_mode=2)

    def set_pitch(self, pitch_rad: np.ndarray | torch.Tensor) -> None:
        """Overwrite every env's pitch [rad], shape [N] (host-side input, validated; not for the graph path)."""
        values = pitch_rad.detach().cpu().numpy() if isinstance(pitch_rad, torch.Tensor) else np.asarray(pitch_rad)
        values = np.asarray(values, dtype=np.float64).reshape(-1)
        if values.shape != (self.num_envs,):
            raise ValueError(f"pitch_rad must have shape ({self.num_envs},), got {values.shape}")
        if not np.all(np.isfinite(values)) or np.any(np.abs(values) >= 0.5 * math.pi):
            raise ValueError("pitch_rad must be finite and inside (-pi/2, pi/2) [rad]")
        self._pitch_rad.assign(values.astype(np.float32))
