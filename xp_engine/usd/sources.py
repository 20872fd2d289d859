"""Pluggable action sources for exported rollouts: a registry name -> factory (no ``pxr`` here).

A factory takes a ``SourceContext`` (known before the physics is built, so a bad source fails fast) and returns an
``ActionSource``: ``source(step, core) -> actions [num_envs, num_joints]`` (policy units; the rollout applies
``q_target = q_default + action_scale * a``). ``step`` k is the policy step about to run, at time k * policy_dt [s];
``core`` is the ``PhysicsCore``, whose state a policy source reads to build its observation.

Registered now: ``"zero"`` (stand in the default pose), ``"trot"`` (the scripted in-place trot of
``xp_engine.sim.gaits``), ``"checkpoint"`` (a trained policy: it needs the env's observations, so it points to
``python -m xp_engine.play --checkpoint CKPT --usd OUT``, which records a policy rollout as USD; a custom loader can
be registered with ``register_action_source("checkpoint", factory, replace=True)``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from xp_engine.sim.config import SimCfg
from xp_engine.sim.gaits import trot_targets

ActionSource = Callable[[int, Any], torch.Tensor]
"""``source(step, core) -> actions`` [num_envs, num_joints], on ``core.torch_device``."""


@dataclass(frozen=True, kw_only=True)
class SourceContext:
    """What a factory may use to build its source."""

    sim_cfg: SimCfg
    """Physics settings of the rollout (num_envs, device, policy_dt_s, default_joint_pos_rad)."""
    action_scale: float
    """Joint target offset per action unit [rad]: q_target = q_default + action_scale * a."""
    checkpoint: str | None = None
    """Policy checkpoint path, for sources that load one."""


ActionSourceFactory = Callable[[SourceContext], ActionSource]


def _zero_source(ctx: SourceContext) -> ActionSource:
    """All-zero actions: every joint holds its default angle (standing)."""
    cache: dict[str, torch.Tensor] = {}

    def source(step: int, core) -> torch.Tensor:
        if "a" not in cache:
            cache["a"] = torch.zeros_like(core.reset_joint_pos)
        return cache["a"]

    return source


def _trot_source(ctx: SourceContext) -> ActionSource:
    """The scripted trot of ``gaits.trot_targets`` at time step * policy_dt, expressed as actions."""
    dt, scale = ctx.sim_cfg.policy_dt_s, ctx.action_scale

    def source(step: int, core) -> torch.Tensor:
        default = core.reset_joint_pos
        return (trot_targets(step * dt, default) - default) / scale

    return source


def _checkpoint_source(ctx: SourceContext) -> ActionSource:
    """A trained policy checkpoint: played in the env by `xp_engine.play` (a bare physics rollout cannot)."""
    if ctx.checkpoint is None:
        raise ValueError("action source 'checkpoint' needs a policy file: pass --checkpoint CKPT "
                         "(checkpoint= in the API)")
    if not Path(ctx.checkpoint).is_file():
        raise ValueError(f"checkpoint {ctx.checkpoint!r} does not exist or is not a file")
    raise ValueError(
        f"cannot play checkpoint {ctx.checkpoint!r} here: a policy needs the parkour env's observations (goals, "
        "history, scandots), which a bare physics rollout does not have. Record it with "
        f"`python -m xp_engine.play --checkpoint {ctx.checkpoint} --usd OUT.usd`, or register a loader with "
        "xp_engine.usd.sources.register_action_source('checkpoint', factory, replace=True)"
    )


ACTION_SOURCES: dict[str, ActionSourceFactory] = {
    "zero": _zero_source,
    "trot": _trot_source,
    "checkpoint": _checkpoint_source,
}
"""Registered action sources: name -> factory."""


def register_action_source(name: str, factory: ActionSourceFactory, *, replace: bool = False) -> None:
    """Register ``factory`` under ``name``; an existing name needs ``replace=True``."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"action source name must be a non-empty string, got {name!r}")
    if not callable(factory):
        raise TypeError(f"action source {name!r}: factory must be callable, got {type(factory).__name__}")
    if name in ACTION_SOURCES and not replace:
        raise ValueError(f"action source {name!r} is already registered; pass replace=True to override it")
    ACTION_SOURCES[name] = factory


def make_action_source(name: str, ctx: SourceContext) -> ActionSource:
    """Build the registered source ``name``; unknown names raise ``ValueError`` listing the known ones."""
    if name not in ACTION_SOURCES:
        raise ValueError(f"unknown action source {name!r}; known: {sorted(ACTION_SOURCES)}")
    return ACTION_SOURCES[name](ctx)
