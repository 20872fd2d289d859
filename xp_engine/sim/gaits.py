"""Scripted joint-target sources for benchmarks, smoke runs and USD rollouts (no policy needed)."""

from __future__ import annotations

import math

import torch

# Diagonal pairs of a trot: FR+RL swing together, FL+RR half a period later (leg order FR, FL, RR, RL).
_TROT_PHASE = (0.0, math.pi, math.pi, 0.0)


def trot_targets(time_s: float, default_pos: torch.Tensor, *, freq_hz: float = 2.0, thigh_amp_rad: float = 0.3,
                 calf_amp_rad: float = 0.5, out: torch.Tensor | None = None) -> torch.Tensor:
    """Joint targets [rad] of an in-place trot at time ``time_s`` [s]; default_pos [N, 12] -> [N, 12].

    Each leg lifts (thigh forward, calf folded) during half of its cycle and stays at the default pose during the
    other half, diagonal pairs in anti-phase.
    """
    n = default_pos.shape[0]
    out = torch.empty_like(default_pos) if out is None else out
    out.copy_(default_pos)
    for leg, phase in enumerate(_TROT_PHASE):
        lift = max(0.0, math.sin(2.0 * math.pi * freq_hz * time_s + phase))
        out[:, 3 * leg + 1] += thigh_amp_rad * lift
        out[:, 3 * leg + 2] -= calf_amp_rad * lift
    del n
    return out


def random_targets(default_pos: torch.Tensor, generator: torch.Generator, *, scale_rad: float = 0.25,
                   out: torch.Tensor | None = None) -> torch.Tensor:
    """Default pose plus uniform noise in [-scale_rad, scale_rad] per joint; [N, 12] -> [N, 12]."""
    noise = torch.rand(default_pos.shape, generator=generator, device=default_pos.device) * 2.0 - 1.0
    out = torch.empty_like(default_pos) if out is None else out
    torch.add(default_pos, noise, alpha=scale_rad, out=out)
    return out
