"""Velocity command (reference ``_resample_commands``): only the forward speed v_cmd is used by the task.

v_cmd ~ U(v_cmd_range_mps) is drawn at reset and whenever ``episode_length_buf % command_resample_steps == 0``.
The reference's heading/yaw command is computed but unused by observations and rewards, so it is not kept; its
``lin_vel_clip`` (0.2 m/s) never fires for the [0.3, 0.8] range and is not reproduced.
"""

from __future__ import annotations

import torch

__all__ = ["command_resample_due", "resample_commands"]


def command_resample_due(episode_length: torch.Tensor, resample_steps: int) -> torch.Tensor:
    """[N] bool: the envs whose command is resampled this step (``episode_length % resample_steps == 0``).

    Args:
        episode_length: Steps taken in the episode, [N] int.
        resample_steps: ``TaskCfg.command_resample_steps`` (300).
    """
    return torch.remainder(episode_length, resample_steps) == 0


def resample_commands(
    v_cmd: torch.Tensor,
    mask: torch.Tensor,
    v_range_mps: tuple[float, float],
    generator: torch.Generator | None = None,
) -> None:
    """Redraw v_cmd ~ U(v_range_mps) [m/s] for the envs in ``mask`` ([N] bool), in place on ``v_cmd`` ([N]).

    A value is drawn for every env (static shape) and kept only where ``mask``. ``generator`` must be on
    ``v_cmd``'s device (``None`` = the default generator, the graph-capture-safe choice on CUDA).
    """
    lo, hi = v_range_mps
    draw = lo + (hi - lo) * torch.rand(v_cmd.shape, generator=generator, device=v_cmd.device, dtype=v_cmd.dtype)
    v_cmd.copy_(torch.where(mask, draw, v_cmd))
