"""Domain randomization draws (reference ``domain_rand``): per-env physical parameters and push velocities.

All draws use one ``torch.Generator`` in a fixed order, so a seed reproduces the same envs. Per-env parameters
are drawn once at build time (the reference never resamples them); the sim applies mass, COM and friction, the
torque law applies the motor strengths, and ``observations.write_priv_latent`` exposes them to the teacher.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from xp_engine.task.config import TaskCfg

__all__ = ["DomainParams", "push_velocities", "sample_domain_params"]


@dataclass(frozen=True)
class DomainParams:
    """Per-env physical parameters (nominal values where a randomization is switched off)."""

    friction: torch.Tensor
    """Friction coefficient of every robot shape, [N] (nominal 1.0)."""
    friction_bucket: torch.Tensor
    """Index of the env's friction bucket, [N] int64 (0 when not randomized)."""
    added_mass_kg: torch.Tensor
    """Mass added to the trunk [kg], [N] (nominal 0)."""
    com_shift_m: torch.Tensor
    """Trunk COM shift, trunk frame [m], [N, 3] (nominal 0)."""
    kp_strength: torch.Tensor
    """Kp factor per joint, [N, 12] (nominal 1)."""
    kd_strength: torch.Tensor
    """Kd factor per joint, [N, 12] (nominal 1)."""


def _uniform(shape, lo: float, hi: float, generator, device) -> torch.Tensor:
    return lo + (hi - lo) * torch.rand(shape, generator=generator, device=device)


def sample_domain_params(
    num_envs: int,
    cfg: TaskCfg,
    generator: torch.Generator | None = None,
    device: str | torch.device = "cpu",
    num_joints: int = 12,
) -> DomainParams:
    """Draw every env's physical parameters (build time).

    Friction: ``cfg.friction_buckets`` values U(friction_range), then one bucket per env. Added mass
    U(added_mass_range_kg); COM shift U(com_shift_range_m) per axis; Kp and Kd factors U(motor_strength_range),
    independent per env and joint. Draw order: buckets, bucket ids, mass, COM, Kp, Kd (fixed, for seeding).

    Args:
        num_envs: N.
        cfg: Ranges and on/off switches.
        generator: RNG on ``device`` (``None`` = the default generator).
        device: Torch device of the outputs.
        num_joints: Actuated joints (12).
    """
    n = num_envs
    if cfg.randomize_friction:
        buckets = _uniform((cfg.friction_buckets,), *cfg.friction_range, generator, device)
        bucket = torch.randint(0, cfg.friction_buckets, (n,), generator=generator, device=device)
        friction = buckets[bucket]
    else:
        bucket = torch.zeros(n, dtype=torch.int64, device=device)
        friction = torch.ones(n, device=device)
    if cfg.randomize_base_mass:
        mass = _uniform((n,), *cfg.added_mass_range_kg, generator, device)
    else:
        mass = torch.zeros(n, device=device)
    if cfg.randomize_base_com:
        com = _uniform((n, 3), *cfg.com_shift_range_m, generator, device)
    else:
        com = torch.zeros(n, 3, device=device)
    if cfg.randomize_motor:
        kp = _uniform((n, num_joints), *cfg.motor_strength_range, generator, device)
        kd = _uniform((n, num_joints), *cfg.motor_strength_range, generator, device)
    else:
        kp = torch.ones(n, num_joints, device=device)
        kd = torch.ones(n, num_joints, device=device)
    return DomainParams(
        friction=friction, friction_bucket=bucket, added_mass_kg=mass, com_shift_m=com, kp_strength=kp, kd_strength=kd
    )


def push_velocities(
    num_envs: int, cfg: TaskCfg, generator: torch.Generator | None = None, device: str | torch.device = "cpu"
) -> torch.Tensor:
    """Push velocities U(-push_max_vel_xy_mps, +push_max_vel_xy_mps) per axis, world xy [m/s], [N, 2].

    The reference *sets* (not adds) the base v_xy of all envs to this every ``cfg.push_interval_steps``
    ``common_step_counter`` steps, when ``cfg.push_robots``.
    """
    v = cfg.push_max_vel_xy_mps
    return _uniform((num_envs, 2), -v, v, generator, device)
