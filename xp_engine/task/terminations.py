"""Episode ends (reference ``check_termination``): falls and tilts terminate; the time limit and finishing the
course are time-outs (PPO bootstraps them). There is no contact termination and no termination reward.
"""

from __future__ import annotations

import torch

__all__ = ["check_termination"]


def check_termination(
    roll: torch.Tensor,
    pitch: torch.Tensor,
    root_height_w: torch.Tensor,
    episode_length: torch.Tensor,
    reached_last: torch.Tensor,
    *,
    max_episode_steps: int,
    max_roll_rad: float = 1.5,
    max_pitch_rad: float = 1.5,
    fall_height_m: float = -0.25,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Which envs end this step, and which of those are time-outs.

    Args:
        roll: [rad], [N].
        pitch: [rad], [N].
        root_height_w: Base world z [m], [N] (absolute: ground 0, pits below).
        episode_length: Steps taken in the episode, [N] int (after this step's increment).
        reached_last: Course finished (``GoalStep.reached_last``), [N] bool.
        max_episode_steps: ``TaskCfg.max_episode_steps`` (1000); a time-out when ``episode_length >`` this.
        max_roll_rad: Terminate when |roll| > this.
        max_pitch_rad: Terminate when |pitch| > this.
        fall_height_m: Terminate when the base z < this.

    Returns:
        ``(reset, time_out)``, each [N] bool; ``time_out`` implies ``reset``.
    """
    time_out = (episode_length > max_episode_steps) | reached_last
    fell = (roll.abs() > max_roll_rad) | (pitch.abs() > max_pitch_rad) | (root_height_w < fall_height_m)
    return time_out | fell, time_out
