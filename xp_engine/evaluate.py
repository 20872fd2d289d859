"""Evaluate parkour policies with the paper's metrics, per terrain type, and write the tables.

    python -m xp_engine.evaluate --checkpoint logs/xp_engine/<run>/model_1500.pt
    python -m xp_engine.evaluate --checkpoint CKPT --num-envs 256 --seconds 30 --seed 0 --terrains hurdle gap
    python -m xp_engine.evaluate --compare ours=logs/xp_engine/<a>/model_1500.pt logs/xp_engine/<b>/model_1500.pt

For each terrain (stones = tilted stepping stones, hurdle, step, gap, demo = the mixed demo course) a course of
that type only at fixed difficulties (``xp_engine/evaluation/courses.py``); every robot starts at its lane's
start, one trial each, curriculum off. Reported per terrain and in total, mean +- std over robots: MXD (the
paper's x-progress in [0, 1], https://arxiv.org/abs/2309.14341), MXD in the reference code's waypoint form
(https://github.com/chengxuxin/extreme-parkour, legged_gym/scripts/evaluate.py), MEV (feet in contact on x-edge
cells per step), falls, and time to first fall. Written to ``--out``: eval.json, eval.md (tables made from the
JSON) and eval.png. Deterministic for a seed on a given device. Bad input: one-line error, exit code 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

from xp_engine.evaluation.courses import (
    DEFAULT_DIFFICULTIES,
    DEFAULT_LANES_PER_DIFFICULTY,
    EVAL_TERRAINS,
    build_course,
    check_terrain_names,
)
from xp_engine.outputs import dir_problem
from xp_engine.sim.config import CONTACT_PATHS


# ------------------------------------------------------------------------------------------ policy_io coupling
# The only three functions that know xp_engine.learning.policy_io: adapt them when that module changes.

def read_policy_run(path: str, task: str | None = None) -> dict:
    """The run config dict (with "task") of a policy file (``policy_io.run_config_for``: with ``task`` given, an
    export needs none), with the run's saved ``env`` config when the run folder has one (an export's:
    ``config.json`` beside it or in its run folder)."""
    import json

    from xp_engine.learning.policy_io import RUN_CONFIG_FILE, is_torchscript, run_config_for

    run = run_config_for(path, is_torchscript(path), task)
    if "env" not in run:
        p = Path(path)
        for cand in (p.parent / RUN_CONFIG_FILE, p.parent.parent / RUN_CONFIG_FILE):
            if cand.is_file():
                try:
                    saved = json.loads(cand.read_text())
                except (OSError, ValueError):
                    break
                if isinstance(saved, dict) and "env" in saved and saved.get("task") == run.get("task"):
                    run = {**run, "env": saved["env"], "env_path": str(cand)}
                break
    return run


def check_policy_file(path: str) -> None:
    """ValueError unless ``path`` is an export or a readable teacher checkpoint (``policy_io.check_policy_file``)."""
    from xp_engine.learning.policy_io import check_policy_file as check

    check(path)


def load_eval_policy(path: str, env, run: dict):
    """A deterministic ``policy(obs TensorDict) -> actions [N, 12]`` for ``env`` (``policy_io.load_policy``)."""
    from xp_engine.learning.policy_io import is_torchscript, load_policy, ppo_cfg_from_dict

    ppo_cfg = None if is_torchscript(path) or "ppo" not in run else ppo_cfg_from_dict(run["ppo"])
    return load_policy(path, env, ppo_cfg, input_groups=run.get("input_groups"), mode=run.get("mode", "deploy"),
                       heading=run.get("student_heading", "prediction"))


# ------------------------------------------------------------------------------------------------- helpers
class EvalError(ValueError):
    """Bad input: printed as one line, exit code 2."""


def policy_name(spec: str) -> tuple[str, str]:
    """``name=path`` or ``path`` (named by its run folder: the parent, or the grandparent of ``exported/``; a shipped
    policy ``pretrained:NAME`` by its NAME)."""
    from xp_engine.pretrained import is_pretrained

    if is_pretrained(spec):
        base = spec.split("@", 1)[0]
        return base.split(":", 1)[1] if ":" in base else "teacher", spec
    if "=" in spec and not Path(spec).exists():
        name, path = spec.split("=", 1)
        if not name or not path:
            raise EvalError(f"policy {spec!r}: use PATH or NAME=PATH")
        return name, path
    p = Path(spec)
    parent = p.parent.parent if p.parent.name == "exported" else p.parent
    return (parent.name or p.stem), spec


def unique_names(specs: list[str]) -> list[tuple[str, str]]:
    out, seen = [], {}
    for spec in specs:
        name, path = policy_name(spec)
        seen[name] = seen.get(name, 0) + 1
        out.append((name if seen[name] == 1 else f"{name}#{seen[name]}", path))
    return out


def _one_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[0] if text else ''}"


EVAL_TASK_OVERRIDES = {"randomize_base_mass": False, "randomize_base_com": False, "push_robots": True,
                       "push_interval_s": 6.0}
"""The reference's evaluation script (legged_gym/scripts/evaluate.py): mass and COM randomization off, pushes
every 6 s (friction and motor-strength randomization stay as trained)."""
EVAL_COMMAND_RESAMPLE_S = 60.0
"""Commands are resampled every 60 s there, so never within a 30 s trial (here: never within the horizon)."""
EVAL_CAMERA_PITCH_DEG = (0.0, 1.0)
"""The depth camera's pitch range of the reference's evaluation and play [deg] (training: -5..5)."""


def evaluation_protocol() -> dict:
    """The randomization and command settings every evaluation applies, for the report."""
    return {**EVAL_TASK_OVERRIDES, "command_resample_s": f">= max({EVAL_COMMAND_RESAMPLE_S}, horizon + 1)",
            "camera_pitch_deg": list(EVAL_CAMERA_PITCH_DEG)}


def hardware_name(device: str) -> str:
    """The GPU's name for a CUDA device, else the CPU's model name (``/proc/cpuinfo``, or ``platform``)."""
    import platform

    import torch

    if str(device).startswith("cuda") and torch.cuda.is_available():
        return torch.cuda.get_device_name(torch.device(device))
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def source_commit() -> str:
    """The git commit of the checkout this package runs from (``+dirty`` with local changes), or ``unknown``;
    ``XP_ENGINE_COMMIT`` overrides it (a copy of the tree without its ``.git``)."""
    import os
    import subprocess

    if os.environ.get("XP_ENGINE_COMMIT"):
        return os.environ["XP_ENGINE_COMMIT"]

    root = Path(__file__).resolve().parent.parent
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("+dirty" if dirty else "") if head else "unknown"


def run_record(device: str, wall_s: float) -> dict:
    """What a reader needs to trust an evaluation: hardware, date (UTC), commit and wall time [s]."""
    import datetime

    return {"hardware": hardware_name(device), "date_utc": datetime.datetime.now(datetime.timezone.utc)
            .strftime("%Y-%m-%dT%H:%M:%SZ"), "commit": source_commit(), "wall_s": round(float(wall_s), 1)}


def saved_env_cfg(run: dict, args):
    """The env config the run trained with (its ``config.json``'s ``env``, at this evaluation's env count and
    device), or None when the run saved none or saved one of an older layout (``run['env_note']`` says which)."""
    from xp_engine.task.cfg_io import env_cfg_from_dict
    from xp_engine.task.env_cfg import with_overrides

    if not isinstance(run.get("env"), dict):
        run["env_note"] = "preset (the run saved no env config)"
        return None
    try:
        cfg = env_cfg_from_dict(run["env"])
    except (ValueError, TypeError) as err:
        run["env_note"] = f"preset (the run's env config does not fit this version: {_one_line(err)})"
        return None
    run["env_note"] = "the run's saved env config"
    return with_overrides(cfg, num_envs=args.num_envs, device=args.device)


SIM_ARGS_WITH_THEIR_OWN_FLAG = {"num_envs": "--num-envs", "device": "--device", "contact_path": "--contact-path",
                                 "terrain_walls": "--ramps"}


def sim_arg(text: str) -> tuple[str, object]:
    """argparse type of ``--sim-arg`` (here and in the benchmarks, also their ``--collision-arg``): ``KEY=VALUE``
    with VALUE parsed as JSON where it is JSON (``false``, ``2000000``), else kept as a string."""
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE (VALUE as JSON, e.g. contact_gap_m=0.02), got {text!r}")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


def check_sim_args(pairs) -> dict:
    """The ``--sim-arg`` overrides as a dict; EvalError naming a key that is not a SimCfg field or has its own
    flag."""
    from xp_engine.sim.config import SimCfg

    fields = {f.name for f in dataclasses.fields(SimCfg)}
    out = {}
    for key, value in pairs:
        if key in SIM_ARGS_WITH_THEIR_OWN_FLAG:
            raise EvalError(f"--sim-arg {key}: use {SIM_ARGS_WITH_THEIR_OWN_FLAG[key]}")
        if key not in fields:
            raise EvalError(f"--sim-arg {key}: not a SimCfg field (fields: {', '.join(sorted(fields))})")
        out[key] = tuple(value) if isinstance(value, list) else value
    return out


def env_cfg_for(task: str, run: dict, args, seconds: float):
    """The env config of ``task`` for evaluation: the run's contact path (or ``--contact-path``), the terrain's
    vertical walls in it (``--ramps``: the plain heightfield's ramps), the seed, and episodes that outlast the horizon
    (one trial per robot)."""
    from xp_engine.task.env_cfg import ENV_PRESETS

    if task not in ENV_PRESETS:
        raise EvalError(f"task {task!r} is not known; known: {', '.join(sorted(ENV_PRESETS))}")
    cfg = saved_env_cfg(run, args) or ENV_PRESETS[task](num_envs=args.num_envs, device=args.device)
    contact = args.contact_path or run.get("env", {}).get("sim", {}).get("contact_path")
    sim = dataclasses.replace(cfg.sim, contact_path=contact) if contact else cfg.sim
    if getattr(args, "ramps", False):
        sim = dataclasses.replace(sim, terrain_walls=False)
    overrides = check_sim_args(getattr(args, "sim_arg", []))
    if overrides:
        try:
            sim = dataclasses.replace(sim, **overrides)
        except (TypeError, ValueError) as err:
            raise EvalError(f"--sim-arg: {err}") from None
    dt = cfg.task.policy_dt_s
    task_cfg = dataclasses.replace(cfg.task, episode_length_s=seconds + 2 * dt, **EVAL_TASK_OVERRIDES,
                                   command_resample_s=max(EVAL_COMMAND_RESAMPLE_S, seconds + 1.0))
    depth = (dataclasses.replace(cfg.depth, pitch_range_deg=EVAL_CAMERA_PITCH_DEG) if cfg.depth is not None
             else None)
    return dataclasses.replace(cfg, sim=sim, task=task_cfg, depth=depth, seed=args.seed)


def evaluate_policy(name: str, path: str, args, *, make_policy=None) -> dict:
    """Evaluate one policy file on every terrain; returns per terrain the per-robot metric tensors and info."""
    from xp_engine.evaluation.rollout import ProgressBar, run_course
    from xp_engine.pretrained import resolve
    from xp_engine.task.env import ParkourEnv

    path = resolve(path)
    mode = getattr(args, "mode", "deploy")
    for suffix in ("@privileged", "@deploy"):
        if path.endswith(suffix):
            path, mode = path[: -len(suffix)], suffix[1:]
    if not Path(path).is_file():
        raise EvalError(f"policy file {path!r} does not exist")
    try:
        run = {**read_policy_run(path, args.task), "mode": mode,
               "student_heading": getattr(args, "student_heading", "prediction")}
    except ValueError as err:
        if make_policy is None:  # a file that is no policy at all says so, not which run config it lacks
            try:
                check_policy_file(path)
            except ValueError as bad:
                raise EvalError(str(bad)) from None
        raise EvalError(str(err)) from None
    task = args.task or run.get("task")
    if task is None:
        raise EvalError(f"{run.get('path', path)} names no task: pass --task")
    env_cfg_for(task, run, args, args.seconds)  # an unknown task stops here with its error
    if make_policy is None:  # the real loader: a file it cannot load stops the run before any env is built
        try:
            check_policy_file(path)
        except ValueError as err:
            raise EvalError(str(err)) from None
    make_policy = make_policy or load_eval_policy
    per_terrain, info = {}, {"checkpoint": str(path), "task": task, "mode": mode}
    info["env_config"] = "preset"
    for terrain in args.terrains:
        cfg = env_cfg_for(task, run, args, args.seconds)
        info["env_config"] = run.get("env_note", "preset")
        course = build_course(terrain, cfg.terrain, difficulties=args.difficulties,
                              lanes_per_difficulty=args.lanes, seed=args.seed)
        env = ParkourEnv(cfg, terrain=course.terrain)
        info["contact_path"] = env.sim.cfg.contact_path
        info["terrain_walls"] = env.sim.cfg.terrain_walls
        try:
            policy = make_policy(path, env, run)
            probe = policy(env.get_observations())
            if tuple(probe.shape) != (env.num_envs, env.num_actions):
                raise ValueError(f"actions of shape {tuple(probe.shape)}, expected {(env.num_envs, env.num_actions)}")
        except Exception as err:  # noqa: BLE001 (any loader failure is a mismatch between checkpoint and task)
            raise EvalError(f"checkpoint {path!r} does not match task {task!r}: {_one_line(err)}") from None
        if hasattr(policy, "reset"):  # the probe above stepped the policy's own state
            policy.reset()
        steps = max(1, round(args.seconds / env.step_dt))
        bar = ProgressBar(f"[xp_engine.evaluate] {name} {terrain:>6}", steps) if not args.quiet else None
        per_terrain[terrain] = run_course(env, policy, course, steps, progress=bar.update if bar else None)
        sim = env.sim  # the rollout's physics health: substeps with a capacity overflow or at the solver's limit
        info.setdefault("sim_counters", {})[terrain] = {
            "overflow_substeps": int(sim.overflow_count.sum()), "unconverged_substeps":
            int(sim.solver_unconverged_count.sum()), "diverged_resets": int(env.diverged_total),
            "substeps": int(steps * (sim.cfg.decimation + int(sim.cfg.held_substep)) * env.num_envs),
            "nconmax": int(sim.cfg.nconmax)}
        if hasattr(policy, "heading_error_sum"):  # a depth student: its heading error per robot
            err = (policy.heading_error_sum / policy.heading_frames.clamp(min=1.0)).detach().cpu()
            per_terrain[terrain]["heading_error_rad"] = err
        del env
    return {"info": info, "terrains": per_terrain}


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m xp_engine.evaluate", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--checkpoint", help="model_<it>.pt of a run, its exported/policy.pt, or a shipped policy "
                   "(pretrained:teacher, pretrained:student)")
    g.add_argument("--compare", nargs="+", metavar="[NAME=]CKPT", help="several policies in one table")
    p.add_argument("--task", default=None, help="env preset (default: each run's)")
    p.add_argument("--num-envs", type=int, default=256, help="robots per terrain")
    p.add_argument("--seconds", type=float, default=30.0, help="simulated time per terrain [s]")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--terrains", nargs="+", default=list(EVAL_TERRAINS), metavar="NAME",
                   help=f"of: {' '.join(EVAL_TERRAINS)} (default: all)")
    p.add_argument("--difficulties", nargs="+", type=float, default=list(DEFAULT_DIFFICULTIES),
                   help="fixed difficulties in [0, 1] of each course's lanes")
    p.add_argument("--lanes", type=int, default=DEFAULT_LANES_PER_DIFFICULTY,
                   help="differently seeded lanes per difficulty")
    p.add_argument("--contact-path", choices=CONTACT_PATHS, default=None, help="terrain contacts (default: the run's)")
    p.add_argument("--ramps", action="store_true", help="collide with the plain heightfield's one-cell ramps instead "
                   "of the reference mesh's vertical walls (SimCfg.terrain_walls=False)")
    p.add_argument("--device", default=None, help="cpu | cuda | cuda:N (default: CUDA when available)")
    p.add_argument("--out", default=None, help="output folder (default: logs/xp_engine/eval/<first policy name>)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--per-robot", action="store_true", help="eval.json also lists every robot's values per terrain")
    p.add_argument("--student-heading", choices=("prediction", "oracle"), default="prediction",
                   help="a depth student's export feeds its actor its own heading (as deployed, the default) or the "
                        "waypoints' (the paper's oracle-heading baseline)")
    p.add_argument("--sim-arg", type=sim_arg, action="append", default=[], metavar="KEY=VALUE",
                   help="override one SimCfg field of the evaluated env (VALUE as JSON, e.g. contact_gap_m=0.02 or "
                        "cone=elliptic); repeatable")
    p.add_argument("--mode", choices=("deploy", "privileged"), default="deploy",
                   help="a teacher checkpoint acts as deployed (history encoder + estimator, the default) or as in "
                        "training (privileged encoder + estimator); a NAME=CKPT@privileged entry overrides it")
    return p.parse_args(argv)


def main(argv=None, *, make_policy=None) -> int:
    """CLI entry point; ``make_policy(path, env, run)`` replaces the checkpoint loader (tests)."""
    args = parse_args(argv)
    try:
        if args.num_envs < 1:
            raise EvalError(f"--num-envs must be >= 1, got {args.num_envs}")
        if not (math.isfinite(args.seconds) and args.seconds > 0):
            raise EvalError(f"--seconds must be a finite time > 0 [s], got {args.seconds}")
        if args.lanes < 1:
            raise EvalError(f"--lanes must be >= 1, got {args.lanes}")
        if any(not (0.0 <= d <= 1.0) for d in args.difficulties):
            raise EvalError(f"--difficulties must lie in [0, 1], got {args.difficulties}")
        args.terrains = list(check_terrain_names(args.terrains))
        check_sim_args(args.sim_arg)
        specs = unique_names([args.checkpoint] if args.checkpoint else args.compare)
        from xp_engine.devices import resolve_device

        args.device = resolve_device(args.device)
        out = Path(args.out) if args.out else Path("logs/xp_engine/eval") / specs[0][0]
        why = dir_problem(out)
        if why:
            raise EvalError(f"--out {str(out)!r}: {why}")
        t0 = time.perf_counter()
        results = {name: evaluate_policy(name, path, args, make_policy=make_policy) for name, path in specs}
    except (EvalError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2

    from xp_engine.evaluation.report import build_report, policy_entry, write_report

    wall_s = time.perf_counter() - t0
    protocol = {"num_envs": args.num_envs, "seconds": args.seconds, "seed": args.seed, "device": str(args.device),
                **run_record(args.device, wall_s), "randomization": evaluation_protocol(),
                "terrains": args.terrains, "difficulties": list(args.difficulties), "lanes": args.lanes,
                "contact_path": args.contact_path or "run's", "terrain": "ramps" if args.ramps else "walls",
                "student_heading": args.student_heading, "sim_args": check_sim_args(args.sim_arg),
                "command": "python -m xp_engine.evaluate "
                + " ".join(sys.argv[1:] if argv is None else argv)}
    policies = {name: policy_entry(r["terrains"], per_robot=args.per_robot, **r["info"]) for name, r in results.items()}
    report = build_report(protocol, policies)
    paths = write_report(report, out)
    print(f"[xp_engine.evaluate] {len(specs)} policy(ies) x {len(args.terrains)} terrain(s) in "
          f"{wall_s:.1f} s; wrote {paths['markdown']}, {paths['json']}, {paths['png']}")
    from xp_engine.evaluation.report import markdown_table

    print(markdown_table(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
