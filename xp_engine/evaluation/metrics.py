"""The evaluation metrics as pure torch functions (torch in, torch out; no physics), and the trial recorder.

Definitions (see docs/results.md):

- **MXD** (the paper's mean x-displacement, https://arxiv.org/abs/2309.14341 Table 2): the x-progress of a robot
  through its course, normalized to [0, 1]: ``clip((x_max - x_start) / (x_end - x_start), 0, 1)`` with ``x_start``
  the spawn x, ``x_end`` the x of the course's last waypoint and ``x_max`` the largest base x of the trial; a
  robot that reached the last waypoint scores 1.
- **MXD, goals form** (the reference code's "mean number of waypoints",
  https://github.com/chengxuxin/extreme-parkour ``legged_gym/scripts/evaluate.py``): waypoints reached divided
  by ``num_goals - 1``, clipped to [0, 1].
- **MEV** (mean edge violation): feet in contact standing on an x-edge cell, summed over the four feet, per step.
- **falls**: 1 when the trial ended by a termination that is not a time-out (roll, pitch, height, divergence).
- **time to first fall**: the simulated time [s] at which the trial fell (robots that did not fall have none).

A *trial* is one robot's run from its spawn until its first episode ends (fall, or the last waypoint reached) or
the horizon. The terminal step of an ended trial is not counted: the env has already overwritten that robot's
state with the reset.
"""

from __future__ import annotations

import math

import torch

__all__ = ["TrialRecorder", "feet_on_edge_count", "goals_fraction", "mean_std", "x_progress"]


def x_progress(x_max: torch.Tensor, x_start: torch.Tensor, x_end: torch.Tensor,
               finished: torch.Tensor | None = None) -> torch.Tensor:
    """The paper's MXD of each robot: x-progress through the course in [0, 1], shape [N] float.

    Args:
        x_max: Largest base x [m] of each trial, [N].
        x_start: Spawn x [m] of each robot's course, [N].
        x_end: x [m] of the course's last waypoint, [N] (must exceed ``x_start``).
        finished: Robots that reached the last waypoint, [N] bool; they score 1.
    """
    length = x_end - x_start
    if bool((length <= 0).any()):
        raise ValueError("x_end must be greater than x_start for every robot (the course runs along +x)")
    p = ((x_max - x_start) / length).clamp(0.0, 1.0)
    if finished is not None:
        p = torch.where(finished, torch.ones_like(p), p)
    return p


def goals_fraction(goals_reached: torch.Tensor, num_goals: int) -> torch.Tensor:
    """The reference code's MXD form: waypoints reached / (num_goals - 1), clipped to [0, 1], shape [N] float.

    Args:
        goals_reached: Waypoints reached (the env's ``cur_goal_idx``), [N] (int or float).
        num_goals: Waypoints per course (8).
    """
    if num_goals < 2:
        raise ValueError(f"num_goals must be >= 2, got {num_goals}")
    return (goals_reached.float() / float(num_goals - 1)).clamp(0.0, 1.0)


def feet_on_edge_count(foot_pos_w: torch.Tensor, contact: torch.Tensor, edge_mask: torch.Tensor,
                       origin_xy_m: tuple[float, float], cell_m: float) -> torch.Tensor:
    """Feet in contact whose nearest terrain cell is an edge cell, per robot, shape [N] int64.

    The cell rule is the edge kernels' (``floor((x - origin) / cell + 0.5)``, clipped to the grid).

    Args:
        foot_pos_w: Foot positions, world [m], [N, F, >=2].
        contact: Foot contact (the env's ``contact_filt``), [N, F] bool.
        edge_mask: Edge cells of the height grid, [nx, ny] bool (axis 0 = x).
        origin_xy_m: World xy [m] of cell (0, 0).
        cell_m: Cell size [m].
    """
    nx, ny = edge_mask.shape
    i = torch.floor((foot_pos_w[..., 0] - origin_xy_m[0]) / cell_m + 0.5).long().clamp(0, nx - 1)
    j = torch.floor((foot_pos_w[..., 1] - origin_xy_m[1]) / cell_m + 0.5).long().clamp(0, ny - 1)
    on_edge = edge_mask[i, j]
    return (on_edge & contact.bool()).sum(dim=-1)


def mean_std(values: torch.Tensor) -> dict:
    """``{"mean", "std", "n"}`` of the finite entries of ``values`` (population std); NaN when there are none."""
    v = values.detach().double().flatten()
    v = v[torch.isfinite(v)]
    n = int(v.numel())
    if n == 0:
        return {"mean": math.nan, "std": math.nan, "n": 0}
    return {"mean": float(v.mean()), "std": float(v.std(correction=0)), "n": n}


class TrialRecorder:
    """Accumulates one trial per robot from per-step tensors (pure torch: any trajectory can be fed to it).

    Call ``record`` after every policy step with the state the env reports, then ``result``.
    """

    def __init__(self, root_xy_w: torch.Tensor, x_start: torch.Tensor, x_end: torch.Tensor, step_dt_s: float,
                 num_goals: int):
        """``root_xy_w``: base xy [m] at the start, [N, 2]; ``x_start`` / ``x_end``: [N] (see ``x_progress``)."""
        n, dev = root_xy_w.shape[0], root_xy_w.device
        self.x_start, self.x_end = x_start.to(dev).float(), x_end.to(dev).float()
        self.step_dt_s, self.num_goals = float(step_dt_s), int(num_goals)
        self.active = torch.ones(n, dtype=torch.bool, device=dev)
        self.x_max = root_xy_w[:, 0].float().clone()
        self.edge_sum = torch.zeros(n, dtype=torch.long, device=dev)
        self.steps = torch.zeros(n, dtype=torch.long, device=dev)
        self.end_step = torch.full((n,), -1, dtype=torch.long, device=dev)
        self.fell = torch.zeros(n, dtype=torch.bool, device=dev)
        self.goals_at_end = torch.zeros(n, dtype=torch.float32, device=dev)
        self._k = 0

    def record(self, root_xy_w: torch.Tensor, edge_count: torch.Tensor, done: torch.Tensor, fell: torch.Tensor,
               goals_reached_at_done: torch.Tensor) -> None:
        """One policy step.

        Args:
            root_xy_w: Base xy [m] after the step, [N, 2] (for robots with ``done`` this is already the reset
                pose and is ignored).
            edge_count: Feet in contact on edge cells this step (``feet_on_edge_count``), [N].
            done: The episode ended this step, [N] bool.
            fell: It ended by a fall (not a time-out), [N] bool.
            goals_reached_at_done: Waypoints reached by the episode that ended (read where ``done``), [N].
        """
        self._k += 1
        done = done.bool()
        valid = self.active & ~done
        self.x_max = torch.where(valid, torch.maximum(self.x_max, root_xy_w[:, 0].float()), self.x_max)
        self.edge_sum += torch.where(valid, edge_count.long(), 0)
        self.steps += valid.long()
        ended = self.active & done
        self.end_step = torch.where(ended, self._k, self.end_step)
        self.fell |= ended & fell.bool()
        self.goals_at_end = torch.where(ended, goals_reached_at_done.float(), self.goals_at_end)
        self.active &= ~done

    def result(self, goals_reached_now: torch.Tensor) -> dict[str, torch.Tensor]:
        """Per-robot metrics [N]: ``mxd``, ``mxd_goals``, ``mev``, ``fell`` (0/1), ``time_to_fall_s`` (NaN when
        it did not fall), ``steps`` (counted steps). ``goals_reached_now``: waypoints reached by the trials
        still running at the horizon."""
        goals = torch.where(self.active, goals_reached_now.float().to(self.active.device), self.goals_at_end)
        mxd_goals = goals_fraction(goals, self.num_goals)
        finished = goals >= self.num_goals  # the env ends the course when the index passes the last waypoint
        mxd = x_progress(self.x_max, self.x_start, self.x_end, finished)
        mev = self.edge_sum.double() / self.steps.clamp(min=1).double()
        ttf = torch.where(self.fell, self.end_step.double() * self.step_dt_s, torch.full_like(mev, math.nan))
        return {"mxd": mxd.double(), "mxd_goals": mxd_goals.double(), "mev": mev, "fell": self.fell.double(),
                "time_to_fall_s": ttf, "steps": self.steps.double()}
