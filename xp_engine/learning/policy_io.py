"""Loading a trained policy for play/evaluation, and the input spec written beside an exported policy.

Two policy files are understood:
- an rsl-rl checkpoint ``model_<it>.pt`` in a run folder written by ``xp_engine.train`` (the run's
  ``config.json`` beside it names the task and the PPO settings);
- an exported TorchScript ``exported/policy.pt`` of the deployable teacher, ``forward(policy, scandots)``;
  ``exported/policy_io.json`` beside it states the contract a robot-side deployment follows.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Callable
from pathlib import Path

import torch

from xp_engine.contract import POLICY, PROPRIO_DOC, SCANDOTS
from xp_engine.learning.ppo import PPOCfg, atomic_write

POLICY_IO_FILE = "policy_io.json"
RUN_CONFIG_FILE = "config.json"

Policy = Callable[[object], torch.Tensor]
"""``policy(obs TensorDict) -> actions [N, 12]`` (deterministic)."""


def policy_io_spec(env, ppo_cfg: PPOCfg, task: str) -> dict:
    """The contract of the exported deployable policy: its inputs (names, sizes, layout, units), output, timing;
    the inputs as the env's ``obs_contract`` publishes them."""
    pol, scan = env.obs_contract[POLICY], env.obs_contract[SCANDOTS]
    n_scan = scan.width if SCANDOTS in ppo_cfg.actor_obs_groups else 0
    return {
        "task": task,
        "inputs": [
            {"name": POLICY, "shape": ["batch", pol.width], "layout": pol.doc, "proprio": PROPRIO_DOC},
            {"name": SCANDOTS, "shape": ["batch", n_scan], "layout": scan.doc},
        ],
        "outputs": [{"name": "actions", "shape": ["batch", int(env.num_actions)]}],
        "input_groups": [POLICY, SCANDOTS],
        "input_sizes": [pol.width, n_scan],
        "runs_inside": ["estimator (base velocity)", "history encoder (latent)"],
        **action_contract(env),
    }


def action_contract(env) -> dict:
    """What every exported policy's actions mean on the robot: scale, clip, default pose, joint order, period."""
    return {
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


class MissingRunConfig(ValueError):
    """No ``config.json`` / ``policy_io.json`` beside a policy file (one that is there but unreadable is a plain
    ValueError)."""


def read_run_config(policy_path: str | os.PathLike) -> dict:
    """The run's ``config.json`` (task, ppo) for a checkpoint in a run folder, or for ``exported/policy.pt`` the
    ``policy_io.json`` beside it. ValueError naming the missing file otherwise (or the policy file, when it does
    not exist)."""
    p = Path(policy_path)
    if not p.is_file():
        raise ValueError(f"policy file {str(p)!r} does not exist")
    for cand in (p.parent / POLICY_IO_FILE, p.parent / RUN_CONFIG_FILE, p.parent.parent / RUN_CONFIG_FILE):
        if cand.is_file():
            try:
                run = json.loads(cand.read_text())
            except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
                raise ValueError(f"{str(cand)!r} does not parse as JSON: {str(err).splitlines()[0]}") from None
            if not isinstance(run, dict):
                raise ValueError(f"{str(cand)!r} must hold a JSON object, got {type(run).__name__}")
            return {"path": str(cand), **run}
    raise MissingRunConfig(f"no {RUN_CONFIG_FILE} or {POLICY_IO_FILE} next to {str(p)!r}: keep the policy in the run "
                           "folder that xp_engine.train wrote (an export also runs with --task)")


def is_torchscript(path: str | os.PathLike) -> bool:
    """True when ``path`` is a TorchScript archive (``policy.pt`` export), False for a plain checkpoint."""
    try:
        torch.jit.load(str(path), map_location="cpu")
        return True
    except Exception:  # noqa: BLE001 (any file that does not load as TorchScript is not an export)
        return False


def check_policy_file(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a TorchScript export (True) or a teacher checkpoint (False), checked before any env is
    built; ValueError naming the file when it does not exist, cannot be read, or is a depth student's checkpoint
    (played and evaluated through its export) or some other file."""
    path = str(path)
    if not os.path.isfile(path):
        raise ValueError(f"policy file {path!r} does not exist")
    if is_torchscript(path):
        return True
    from xp_engine.learning.runner import read_checkpoint

    try:
        read_checkpoint(path)
    except ValueError as err:
        if "depth-student checkpoint" in str(err):
            raise ValueError(f"{path!r} is a depth-student checkpoint: a student is played and evaluated through "
                             f"its export, {str(Path(path).parent / 'exported' / 'policy.pt')!r}") from None
        raise
    return False


def run_config_for(path: str | os.PathLike, jit: bool, task: str | None) -> dict:
    """``read_run_config(path)``; with ``task`` given (``--task``), a TorchScript export needs no run config (its
    input groups default), while a checkpoint still does (its network settings are there, not in the task)."""
    try:
        return read_run_config(path)
    except MissingRunConfig:
        if jit and task is not None:
            return {"path": str(path)}
        if jit:
            raise
        raise ValueError(f"no {RUN_CONFIG_FILE} next to checkpoint {str(path)!r}: its network settings are in the "
                         f"{RUN_CONFIG_FILE} of the run folder xp_engine.train wrote (--task does not give them); "
                         "keep the checkpoint there, or pass its exported/policy.pt") from None


def build_actor(env, ppo_cfg: PPOCfg):
    """A ``ParkourActor`` for ``env``'s observations with ``ppo_cfg``'s network (untrained)."""
    from rsl_rl.utils import resolve_class

    cls, cfg = resolve_class(ppo_cfg.actor_cfg())
    obs = env.get_observations()
    return cls(obs, {"actor": list(ppo_cfg.actor_obs_groups)}, "actor", env.num_actions, **cfg).to(env.device)


def load_policy(path: str | os.PathLike, env, ppo_cfg: PPOCfg | None = None, input_groups=None,
                mode: str = "deploy", heading: str = "prediction") -> Policy:
    """A deterministic policy on ``env.device`` from a checkpoint or a TorchScript export.

    Args:
        path: ``model_<it>.pt`` (checkpoint) or ``exported/policy.pt`` (TorchScript of the deployable teacher).
        env: The ``ParkourEnv`` the policy will act in.
        ppo_cfg: Network settings of a checkpoint (the run's config.json).
        input_groups: Input groups of a TorchScript policy (``policy_io.json``), default ["policy", "scandots"].
        mode: For a checkpoint: ``deploy`` (history encoder + estimator: what the export runs) or ``privileged``
            (privileged encoder + estimator: the actor as it acts in training).
        heading: For a depth student's export: ``prediction`` (its own heading, as deployed) or ``oracle`` (the
            waypoints' heading fed to its actor). The student's policy keeps ``heading_error_sum`` [N] and
            ``heading_frames`` [N]: |predicted - waypoint delta_yaw| [rad] summed over each robot's new frames.
    """
    path = str(path)
    if not os.path.isfile(path):
        raise ValueError(f"policy file {path!r} does not exist")
    if mode not in ("deploy", "privileged"):
        raise ValueError(f"load_policy: mode must be 'deploy' or 'privileged', got {mode!r}")
    dev = env.device
    if is_torchscript(path):
        net = torch.jit.load(path, map_location=dev).eval()
        groups = list(input_groups or ["policy", "scandots"])
        n = env.num_envs
        if "hidden" in groups:  # the depth student's export: recurrent state carried here, one row per env
            obs0 = env.get_observations()
            if "depth" not in obs0.keys():
                raise ValueError(f"{path!r} is a depth student: it needs a task with the depth camera "
                                 "(e.g. parkour_student)")
            from xp_engine.learning.student import HIDDEN_DIM

            if heading not in ("prediction", "oracle"):
                raise ValueError(f"heading must be 'prediction' or 'oracle', got {heading!r}")
            oracle = heading == "oracle"
            if oracle and not hasattr(net, "step"):
                raise ValueError(f"{path!r} was exported without the oracle-heading entry (step); export it again "
                                 "with this version")
            hidden = torch.zeros(n, HIDDEN_DIM, device=dev)
            err_sum = torch.zeros(n, device=dev)
            frames = torch.zeros(n, device=dev)

            @torch.no_grad()
            def student_policy(obs) -> torch.Tensor:
                fresh = obs["depth_fresh"]
                if oracle:
                    actions, h, yaw = net.step(obs["depth"], obs["policy"], hidden, fresh, True)
                else:
                    actions, h, yaw = net(obs["depth"], obs["policy"], hidden, fresh)
                new = fresh.view(-1)
                err_sum.add_((yaw[:, 0] - obs["policy"][:, 6]).abs() * new)
                frames.add_(new)
                hidden.copy_(h)
                return actions

            def reset() -> None:
                hidden.zero_()
                err_sum.zero_()
                frames.zero_()

            student_policy.heading_error_sum, student_policy.heading_frames = err_sum, frames
            student_policy.reset = reset
            return student_policy

        @torch.no_grad()
        def jit_policy(obs) -> torch.Tensor:
            scan = obs["scandots"] if "scandots" in groups else torch.zeros(n, 0, device=dev)
            return net(obs["policy"], scan)

        return jit_policy
    if ppo_cfg is None:
        raise ValueError(f"{path!r} is a checkpoint: its PPO settings are needed (run {RUN_CONFIG_FILE})")
    from xp_engine.learning.runner import read_checkpoint

    ckpt = read_checkpoint(path, map_location=str(dev))
    actor = build_actor(env, ppo_cfg)
    try:
        actor.load_state_dict(ckpt["actor_state_dict"], strict=True)
    except RuntimeError as err:
        raise ValueError(f"{path!r} holds another network than this run config describes: "
                         f"{str(err).splitlines()[0]}") from None
    actor.eval()
    actor.hist_encoding = mode == "deploy"
    actor.use_estimator = True

    @torch.no_grad()
    def policy(obs) -> torch.Tensor:
        return actor(obs)

    return policy
