"""Terrain curriculum (reference ``_update_terrain_curriculum``): levels are terrain rows, columns are types.

At an env's reset, with T the episode length [s] and dist the xy distance from the env's spawn origin:
promote (+1) if dist > promote_frac * v_cmd * T, demote (-1) if dist < demote_frac * v_cmd * T (reference 0.8 and
0.4, so 6-16 m for v_cmd in [0.3, 0.8]). Both comparisons are strict, so dist exactly on a threshold stays. A level
that reaches ``num_levels`` is resampled uniformly in [0, num_levels); levels never go below 0. Mode ``uniform``
(``TaskCfg.curriculum``) draws every reset env's level uniformly in [0, num_levels) instead.
"""

from __future__ import annotations

import torch

__all__ = ["assign_columns", "initial_levels", "update_levels"]


def update_levels(
    levels: torch.Tensor,
    dist_m: torch.Tensor,
    v_cmd: torch.Tensor,
    episode_length_s: float,
    reset_mask: torch.Tensor,
    promote_frac: float,
    demote_frac: float,
    num_levels: int,
    generator: torch.Generator | None = None,
    mode: str = "adaptive",
) -> torch.Tensor:
    """New terrain levels after a reset; envs outside ``reset_mask`` keep theirs.

    Args:
        levels: Current level per env, shape [N], int64.
        dist_m: xy distance of the base from the env's origin at reset [m], shape [N].
        v_cmd: Commanded forward speed of the ending episode [m/s], shape [N].
        episode_length_s: Episode length [s] (``TaskCfg.episode_length_s``).
        reset_mask: Envs being reset, shape [N], bool.
        promote_frac: ``TaskCfg.curriculum_promote_frac`` (0.8).
        demote_frac: ``TaskCfg.curriculum_demote_frac`` (0.4).
        num_levels: Number of terrain rows (10).
        generator: RNG for the resampled levels (on the tensors' device; ``None`` = the default generator,
            which is the graph-capture-safe choice on CUDA).
        mode: ``adaptive`` (the rule above) or ``uniform`` (a uniform draw for every reset env).

    Returns:
        New levels, shape [N], same dtype as ``levels`` (a fresh tensor; copy it into the state buffer).
    """
    threshold = v_cmd * episode_length_s
    up = dist_m > promote_frac * threshold
    down = dist_m < demote_frac * threshold
    moved = levels + up.to(levels.dtype) - down.to(levels.dtype)
    random_level = torch.randint(
        0, num_levels, levels.shape, generator=generator, device=levels.device, dtype=levels.dtype
    )
    if mode == "uniform":
        moved = random_level
    elif mode == "adaptive":
        moved = torch.where(moved >= num_levels, random_level, moved.clamp(min=0))
    else:
        raise ValueError(f"curriculum mode must be 'adaptive' or 'uniform', got {mode!r}")
    return torch.where(reset_mask, moved, levels)


def initial_levels(
    num_envs: int, max_init_level: int, generator: torch.Generator | None = None, device: str | torch.device = "cpu"
) -> torch.Tensor:
    """Initial levels drawn uniformly from [0, max_init_level] inclusive, shape [num_envs], int64 (build time)."""
    return torch.randint(0, max_init_level + 1, (num_envs,), generator=generator, device=device, dtype=torch.int64)


def assign_columns(num_envs: int, num_cols: int, device: str | torch.device = "cpu") -> torch.Tensor:
    """Terrain column (type) of each env, floor(i / (num_envs / num_cols)), shape [num_envs], int64.

    Envs are spread evenly over the columns in index order and keep their column for the whole run. Computed
    as the exact integer floor(i * num_cols / num_envs), the same value without float rounding.
    """
    return torch.arange(num_envs, device=device, dtype=torch.int64) * num_cols // num_envs
