"""Loading a trained policy for play/evaluation, and the input spec written beside an exported policy.

Two policy files are understood:
- an rsl-rl checkpoint ``model_<it>.pt`` in a run folder written by ``xp_engine.train`` (the run's
  ``config.json`` beside it names the task and the PPO settings);
- an exported TorchScript ``exported/policy.pt``, whose input is the actor observation groups concatenated in
  the order that ``exported/policy_io.json`` lists (the same file tells a robot-side deployment the sizes).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import os
from collections.abc import Callable
from pathlib import Path

import torch

from xp_engine.learning.ppo import PPOCfg, atomic_write

POLICY_IO_FILE = "policy_io.json"
RUN_CONFIG_FILE = "config.json"

Policy = Callable[[object], torch.Tensor]
"""``policy(obs TensorDict) -> actions [N, 12]`` (deterministic)."""


def policy_io_spec(env, ppo_cfg: PPOCfg, task: str) -> dict:
    """What an exported policy reads and writes: groups in concatenation order with their sizes, and units."""
    obs = env.get_observations()
    groups = list(ppo_cfg.actor_obs_groups)
    return {
        "task": task,
        "input_groups": groups,
        "input_sizes": [int(obs[g].shape[-1]) for g in groups],
        "input_size": int(sum(obs[g].shape[-1] for g in groups)),
        "num_actions": int(env.num_actions),
        "action_scale_rad": float(env.task_cfg.action_scale),
        "action_clip": float(env.task_cfg.action_clip),
        "default_joint_pos_rad": [float(v) for v in env.sim.cfg.default_joint_pos_rad],
        "joint_order": "FR, FL, RR, RL x (hip, thigh, calf)",
        "policy_dt_s": float(env.step_dt),
        "q_target": "default_joint_pos_rad + action_scale_rad * clip(action, -action_clip, action_clip)",
    }


def write_json_atomic(obj: dict, path: str | os.PathLike, default: Callable | None = None) -> None:
    """Write ``obj`` as JSON (``default`` as in ``json.dump``) through ``ppo.atomic_write``."""

    def write(tmp: str) -> None:
        with open(tmp, "w") as f:
            json.dump(obj, f, indent=2, default=default)

    atomic_write(str(path), write, suffix=".json")


def ppo_cfg_from_dict(d: dict) -> PPOCfg:
    """A PPOCfg from its ``dataclasses.asdict`` JSON form (lists back to tuples; unknown keys are an error)."""
    names = {f.name: f for f in dataclasses.fields(PPOCfg)}
    unknown = sorted(set(d) - set(names))
    if unknown:
        raise ValueError(f"run config 'ppo' has unknown fields {unknown}; known: {sorted(names)}")
    return PPOCfg(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


def read_run_config(policy_path: str | os.PathLike) -> dict:
    """The run's ``config.json`` (task, ppo) for a checkpoint in a run folder, or for ``exported/policy.pt`` the
    ``policy_io.json`` beside it. ValueError naming the missing file otherwise."""
    p = Path(policy_path)
    for cand in (p.parent / POLICY_IO_FILE, p.parent / RUN_CONFIG_FILE, p.parent.parent / RUN_CONFIG_FILE):
        if cand.is_file():
            return {"path": str(cand), **json.loads(cand.read_text())}
    raise ValueError(f"no {RUN_CONFIG_FILE} or {POLICY_IO_FILE} next to {str(p)!r}: pass --task, or keep the policy "
                     "in the run folder that xp_engine.train wrote")


def is_torchscript(path: str | os.PathLike) -> bool:
    """True when ``path`` is a TorchScript archive (``policy.pt`` export), False for a plain checkpoint."""
    try:
        torch.jit.load(str(path), map_location="cpu")
        return True
    except (RuntimeError, ValueError):
        return False


def load_policy(path: str | os.PathLike, env, ppo_cfg: PPOCfg | None = None, input_groups=None) -> Policy:
    """A deterministic policy on ``env.device`` from a checkpoint or a TorchScript export.

    Args:
        path: ``model_<it>.pt`` (rsl-rl checkpoint) or ``exported/policy.pt`` (TorchScript).
        env: The ``ParkourEnv`` the policy will act in (its observation groups must match the training's).
        ppo_cfg: Network settings of the checkpoint (needed for a checkpoint; read from the run config by the
            caller).
        input_groups: Concatenation order of a TorchScript policy's input (``policy_io.json``).
    """
    path = str(path)
    if not os.path.isfile(path):
        raise ValueError(f"policy file {path!r} does not exist")
    dev = env.device
    if is_torchscript(path):
        if not input_groups:
            raise ValueError(f"{path!r} is a TorchScript policy: its input groups are needed ({POLICY_IO_FILE})")
        net = torch.jit.load(path, map_location=dev).eval()
        groups = list(input_groups)

        @torch.no_grad()
        def jit_policy(obs) -> torch.Tensor:
            return net(torch.cat([obs[g] for g in groups], dim=-1))

        return jit_policy
    if ppo_cfg is None:
        raise ValueError(f"{path!r} is an rsl-rl checkpoint: its PPO settings are needed (run {RUN_CONFIG_FILE})")
    from xp_engine.learning.ppo import make_runner

    with contextlib.redirect_stdout(io.StringIO()):  # rsl-rl prints the networks when it builds them
        runner = make_runner(env, ppo_cfg, log_dir=None, device=str(dev))
    runner.load(path, map_location=str(dev))
    net = runner.get_inference_policy(device=str(dev))

    @torch.no_grad()
    def policy(obs) -> torch.Tensor:
        return net(obs)

    return policy
