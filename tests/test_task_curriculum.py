"""Terrain curriculum: thresholds at their boundaries, resampling past the top, column assignment."""

import pytest
import torch

from xp_engine.task.curriculum import assign_columns, initial_levels, update_levels


def test_promote_demote_at_boundaries():
    # v_cmd 0.5 m/s over 20 s: threshold 10 m, promote if dist > 8 m, demote if dist < 4 m (both strict).
    # Distances are exact in float32 (powers of two or small integers).
    dist = torch.tensor([8.5, 8.0, 6.0, 4.0, 3.5, 0.0])
    levels = torch.tensor([2, 2, 2, 2, 2, 0])
    new = update_levels(
        levels, dist, torch.full((6,), 0.5), 20.0, torch.ones(6, dtype=torch.bool), 0.8, 0.4, num_levels=10
    )
    # 8.5 > 8 -> 3; 8 on the threshold stays 2; 6 stays; 4 on the threshold stays; 3.5 < 4 -> 1; 0 at level 0 -> 0.
    assert new.tolist() == [3, 2, 2, 2, 1, 0]


def test_only_reset_envs_move():
    levels = torch.tensor([2, 2])
    new = update_levels(
        levels, torch.tensor([100.0, 0.0]), torch.full((2,), 0.5), 20.0, torch.tensor([False, False]), 0.8, 0.4, 10
    )
    assert new.tolist() == [2, 2]


def test_top_level_is_resampled():
    g = torch.Generator().manual_seed(0)
    n = 2000
    levels = torch.full((n,), 9)
    new = update_levels(
        levels,
        torch.full((n,), 20.0),
        torch.full((n,), 0.5),
        20.0,
        torch.ones(n, dtype=torch.bool),
        0.8,
        0.4,
        10,
        generator=g,
    )
    # Promoted past the last level (9 -> 10): a uniform draw in [0, 10).
    assert int(new.min()) == 0 and int(new.max()) == 9
    assert torch.bincount(new, minlength=10).min() > 100


def test_initial_levels_and_columns():
    g = torch.Generator().manual_seed(1)
    lv = initial_levels(4000, 5, generator=g)
    assert lv.dtype == torch.int64 and int(lv.min()) == 0 and int(lv.max()) == 5
    # floor(i / (N / cols)): 10 envs over 4 columns (2.5 envs per column).
    assert assign_columns(10, 4).tolist() == [0, 0, 0, 1, 1, 2, 2, 2, 3, 3]
    cols = assign_columns(6144, 10)
    assert cols.tolist() == (torch.arange(6144, dtype=torch.float64) / (6144 / 10)).floor().long().tolist()


def test_uniform_mode_draws_every_reset_level_over_all_rows():
    g = torch.Generator().manual_seed(0)
    n = 2000
    levels = torch.full((n,), 3)
    reset = torch.arange(n) % 2 == 0
    # the distances would promote (even envs) under the adaptive rule; uniform ignores them
    new = update_levels(levels, torch.full((n,), 20.0), torch.full((n,), 0.5), 20.0, reset, 0.8, 0.4, 10,
                        generator=g, mode="uniform")
    assert (new[~reset] == 3).all()
    counts = torch.bincount(new[reset], minlength=10)
    assert counts.numel() == 10 and counts.min() > 60, counts
    with pytest.raises(ValueError, match="curriculum mode must be 'adaptive' or 'uniform', got 'frozen'"):
        update_levels(levels, torch.zeros(n), torch.full((n,), 0.5), 20.0, reset, 0.8, 0.4, 10, mode="frozen")


def test_task_cfg_refuses_an_unknown_curriculum():
    from xp_engine.task.config import TaskCfg

    assert TaskCfg().curriculum == "adaptive"
    with pytest.raises(ValueError, match=r"TaskCfg.curriculum must be one of \('adaptive', 'uniform'\), got 'up'"):
        TaskCfg(curriculum="up")
