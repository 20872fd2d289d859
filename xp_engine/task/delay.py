"""Action latency: a fixed ring buffer of past policy actions and the reference's step-based delay schedule.

Reference (``legged_robot.py`` ``step``): the raw policy action is pushed into an 8-slot history, and the action
applied is ``history[:, -delay - 1]``, i.e. the one from ``delay`` policy steps ago (delay 0 = this step's). The
delay is one value for all envs, taken from ``action_curr_step = [0, 1]``, popped every 192000 env steps.
"""

from __future__ import annotations

import torch

__all__ = ["ActionDelayBuffer", "DelaySchedule"]


class ActionDelayBuffer:
    """Ring buffer of the last ``max_delay + 1`` actions, [N, max_delay + 1, A], allocated once.

    The write position is a 0-dim device tensor, so ``push`` and ``delayed`` do no host sync and no allocation
    of state, and can be captured in a CUDA graph.

    Args:
        num_envs: N.
        num_actions: A (12).
        max_delay: Largest supported delay [policy steps] (``TaskCfg.max_action_delay``).
        device: Torch device.
    """

    def __init__(self, num_envs: int, num_actions: int, max_delay: int = 8, device: str | torch.device = "cpu"):
        if max_delay < 0:
            raise ValueError(f"max_delay must be >= 0, got {max_delay}")
        self.max_delay = max_delay
        self.capacity = max_delay + 1
        self.buf = torch.zeros(num_envs, self.capacity, num_actions, device=device)
        """History [N, max_delay + 1, A]; slot ``head`` holds the newest action."""
        self.head = torch.zeros((), dtype=torch.int64, device=device)
        """Slot of the newest action, 0-dim int64."""

    def push(self, actions: torch.Tensor) -> None:
        """Store this step's policy actions, shape [N, A] (call once per policy step, before ``delayed``)."""
        self.head.add_(1).remainder_(self.capacity)
        self.buf.index_copy_(1, self.head.view(1), actions.unsqueeze(1))

    def delayed(self, delay_steps: int | torch.Tensor) -> torch.Tensor:
        """Actions from ``delay_steps`` policy steps ago, shape [N, A] (0 = the newest push).

        Args:
            delay_steps: Python int in [0, max_delay], or a 0-dim int64 device tensor (clamped to that range;
                use the tensor form inside a captured graph so the delay can change between replays).
        """
        if isinstance(delay_steps, int):
            if not 0 <= delay_steps <= self.max_delay:
                raise ValueError(f"delay_steps must be in [0, {self.max_delay}], got {delay_steps}")
            slot = torch.remainder(self.head - delay_steps, self.capacity)
        else:
            slot = torch.remainder(self.head - delay_steps.to(torch.int64).clamp(0, self.max_delay), self.capacity)
        return self.buf.index_select(1, slot.view(1)).squeeze(1)

    def latest(self) -> torch.Tensor:
        """The newest pushed action (the reference's ``action_history_buf[:, -1]``, the "last action" obs), [N, A]."""
        return self.buf.index_select(1, self.head.view(1)).squeeze(1)

    def reset(self, mask: torch.Tensor, fill: torch.Tensor | None = None) -> None:
        """Clear the history of the envs in ``mask`` ([N] bool), in place.

        By default (as the reference) every slot becomes zero, so a fresh episode's delayed actions are zero
        until enough steps have been pushed. With ``fill`` ([N, A]) every slot of a masked env becomes that
        env's row of ``fill`` instead (e.g. the current action, to avoid a zero-action transient).
        """
        m = mask.view(-1, 1, 1)
        if fill is None:
            self.buf.masked_fill_(m, 0.0)
        else:
            self.buf.copy_(torch.where(m, fill.unsqueeze(1), self.buf))


class DelaySchedule:
    """Delay [policy steps] as a function of the total env steps taken (the vectorized env's step count).

    ``delay_at(t) = steps[min(t // update_every, len(steps) - 1)]``: with the reference ``steps = (0, 1)`` and
    ``update_every = 192000``, no delay before env step 192000 and 1 step (20 ms) from then on.

    Args:
        steps: Delay of each stage, e.g. ``TaskCfg.action_delay_steps``.
        update_every: Env steps per stage, ``TaskCfg.delay_update_env_steps``.
    """

    def __init__(self, steps: tuple[int, ...] = (0, 1), update_every: int = 192000):
        if len(steps) == 0 or any((not isinstance(s, int)) or s < 0 for s in steps):
            raise ValueError(f"steps must be a non-empty sequence of ints >= 0, got {steps}")
        if update_every < 1:
            raise ValueError(f"update_every must be >= 1, got {update_every}")
        self.steps = tuple(steps)
        self.update_every = update_every

    def delay_at(self, env_steps: int) -> int:
        """Delay [policy steps] in force at env step ``env_steps`` (a host-side Python int)."""
        if env_steps < 0:
            raise ValueError(f"env_steps must be >= 0, got {env_steps}")
        return self.steps[min(env_steps // self.update_every, len(self.steps) - 1)]
