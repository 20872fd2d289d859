"""Sim-to-sim: an exported policy for one A1 in plain MuJoCo on the CPU, scored with the evaluation's metrics.

    python -m xp_engine.sim2sim --policy logs/xp_engine/<run>/exported/policy.pt
    python -m xp_engine.sim2sim --policy EXPORTED --terrain gap --difficulty 0.75 --seconds 20 --seed 1 --out DIR

The policy (TorchScript ``policy.pt`` with its ``policy_io.json`` beside it: ``forward(policy [B, 583], scandots
[B, 132]) -> actions [B, 12]``) acts on one robot in the ``mujoco`` package: its own integrator, collision
detection and solver, nothing of Newton or Warp (``model.py``). The robot is the packaged A1 URDF compiled by
MuJoCo; the terrain is the course's ``TerrainMap`` as training's contacts see it, the reference mesh's vertical
walls as static boxes over an MJCF heightfield floor (``--ramps``: the plain heightfield, every jump a one-cell
ramp): the first lane of the evaluation course (``xp_engine/evaluation/courses.py``) of ``--terrain`` at
``--difficulty``, or ``flat`` level ground. The
observations are assembled as ``ParkourEnv`` assembles them, by the same functions (``task.py``: proprio 53 with
the 10 Hz heading hold, history 10 x 53 with columns 6:8 zeroed, scandots from the held 10 Hz heights and the
current base height, waypoints); the explicit PD (Kp 40, Kd 1, URDF effort limits) runs at 5 ms x decimation 4.
No domain randomization and no pushes: the robot is the nominal A1. One trial: from the spawn to a fall, the last
waypoint, or ``--seconds``.

Reported as ``xp_engine.evaluate`` reports (``evaluation/metrics.py``, ``evaluation/report.py``): MXD, MXD in the
goals-reached form, MEV, fell, time to fall; printed as one line and written to ``--out`` as ``sim2sim.json``
(the evaluation report's schema plus the trial's trajectory summary) and ``sim2sim.md``. Bad input: one-line
error, exit code 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

__all__ = ["main", "parse_args", "run"]

DEFAULT_TASK = "parkour_teacher"


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m xp_engine.sim2sim", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", required=True, help="exported policy.pt (policy_io.json beside it), or its folder, or a shipped policy "
                   "(pretrained:teacher, pretrained:student)")
    from xp_engine.terrain.registry import EVAL_TERRAINS

    p.add_argument("--terrain", default="demo", help=f"{' | '.join(EVAL_TERRAINS)} | flat (default demo)")
    p.add_argument("--difficulty", type=float, default=0.5, help="course difficulty in [0, 1] (default 0.5)")
    p.add_argument("--seconds", type=float, default=30.0, help="simulated time [s] (default 30)")
    p.add_argument("--seed", type=int, default=0, help="course, start pose and command seed")
    p.add_argument("--out", default=None, help="output folder (default logs/xp_engine/sim2sim/<run>/<terrain>)")
    p.add_argument("--task", default=None, help="env preset of the policy (default: policy_io.json's task)")
    p.add_argument("--v-cmd", type=float, default=None, help="fixed forward command [m/s] (default: drawn as the env)")
    p.add_argument("--action-delay", type=int, default=0, help="action latency [policy steps] (default 0, as the "
                   "evaluation's fresh env)")
    p.add_argument("--integrator", default="implicitfast", help="implicitfast | implicit | euler | rk4")
    p.add_argument("--friction", type=float, default=1.0, help="contact friction coefficient (default 1.0)")
    p.add_argument("--ramps", action="store_true", help="the plain heightfield's one-cell ramps instead of the "
                   "reference mesh's vertical walls (boxes over a heightfield floor)")
    p.add_argument("--default-pose", action="store_true", help="start at the default joint angles (the env adds "
                   "U(0, 0.9) rad per joint)")
    return p.parse_args(argv)


def _run_name(policy_path: Path) -> str:
    parent = policy_path.parent.parent if policy_path.parent.name == "exported" else policy_path.parent
    return parent.name or policy_path.stem


def run(args: argparse.Namespace) -> dict:
    """Run the trial of ``args`` and write its files; returns the report dict (``sim2sim.json``)."""
    import mujoco
    import torch

    from xp_engine.evaluation.report import build_report, markdown_report, policy_entry
    from xp_engine.outputs import dir_problem
    from xp_engine.sim2sim.model import INTEGRATORS, MujocoCfg
    from xp_engine.sim2sim.policy import Sim2SimError, load_exported_policy
    from xp_engine.sim2sim.rollout import exported_trial, sim2sim_course
    from xp_engine.task.env_cfg import ENV_PRESETS

    if not (math.isfinite(args.seconds) and args.seconds > 0):
        raise Sim2SimError(f"--seconds must be a finite time > 0 [s], got {args.seconds}")
    if not (math.isfinite(args.difficulty) and 0.0 <= args.difficulty <= 1.0):
        raise Sim2SimError(f"--difficulty must lie in [0, 1], got {args.difficulty}")
    if args.integrator not in INTEGRATORS:
        raise Sim2SimError(f"--integrator must be one of {', '.join(INTEGRATORS)}, got {args.integrator!r}")
    if not (math.isfinite(args.friction) and args.friction >= 0):
        raise Sim2SimError(f"--friction must be a finite coefficient >= 0, got {args.friction}")
    if args.v_cmd is not None and not (math.isfinite(args.v_cmd) and args.v_cmd > 0):
        raise Sim2SimError(f"--v-cmd must be a speed > 0 [m/s], got {args.v_cmd}")
    if args.out:  # a named folder is checked before a shipped policy's export is rebuilt or the policy loaded
        why = dir_problem(args.out)
        if why:
            raise Sim2SimError(f"--out {args.out!r}: {why}")
    from xp_engine.pretrained import is_pretrained, resolve

    if is_pretrained(args.policy):  # a shipped policy: the teacher's export is rebuilt from its weights once
        path = Path(resolve(args.policy.split("@", 1)[0]))
        if path.name == "model.pt":
            from xp_engine.pretrained.teacher_export import teacher_export

            path = teacher_export(path, path.parent / "config.json")
        args.policy = str(path)
    from xp_engine.sim2sim.rollout import SIM2SIM_TERRAINS

    if args.terrain not in SIM2SIM_TERRAINS:
        raise Sim2SimError(f"unknown terrain {args.terrain!r}; known: {', '.join(SIM2SIM_TERRAINS)}")
    policy_path = Path(args.policy)
    torch.set_num_threads(1)  # a batch of one: threads only add overhead
    policy = load_exported_policy(policy_path)  # checks the contract before the task is looked at
    name = _run_name(policy.path)
    out = Path(args.out) if args.out else Path("logs/xp_engine/sim2sim") / name / args.terrain
    why = dir_problem(out)
    if why:
        raise Sim2SimError(f"--out {str(out)!r}: {why}")
    task = args.task or policy.io.get("task") or DEFAULT_TASK
    if task not in ENV_PRESETS:
        raise Sim2SimError(f"task {task!r} is not known; known: {', '.join(sorted(ENV_PRESETS))}")
    env_cfg = ENV_PRESETS[task](num_envs=1, device="cpu")
    if env_cfg.task.blind != (policy.input_sizes[1] == 0):
        raise Sim2SimError(f"task {task!r} is {'blind' if env_cfg.task.blind else 'not blind'} but the policy takes "
                           f"{policy.input_sizes[1]} scandots")
    if abs(float(policy.io["policy_dt_s"]) - env_cfg.task.policy_dt_s) > 1e-9:
        raise Sim2SimError(f"policy_dt_s {policy.io['policy_dt_s']} s differs from task {task!r}'s "
                           f"{env_cfg.task.policy_dt_s} s")
    if not 0 <= args.action_delay <= env_cfg.task.max_action_delay:
        raise Sim2SimError(f"--action-delay must be in [0, {env_cfg.task.max_action_delay}], got {args.action_delay}")
    if args.default_pose:
        env_cfg = dataclasses.replace(env_cfg, reset_joint_offset_rad=(0.0, 0.0))
    course = sim2sim_course(args.terrain, env_cfg.terrain, difficulty=args.difficulty, seed=args.seed)
    mcfg = MujocoCfg(integrator=args.integrator, friction=args.friction, terrain_walls=not args.ramps)
    trial = exported_trial(policy, course, env_cfg, mujoco_cfg=mcfg, seconds=args.seconds, seed=args.seed,
                           action_delay_steps=args.action_delay, v_cmd_mps=args.v_cmd)

    protocol = {"simulator": f"mujoco {mujoco.__version__} (CPU)", "robots": 1, "seconds": args.seconds,
                "seed": args.seed, "terrains": [args.terrain], "difficulties": [args.difficulty],
                "integrator": args.integrator, "friction": args.friction, "terrain": "ramps" if args.ramps else "walls",
                "action_delay_steps": args.action_delay,
                "v_cmd_mps": args.v_cmd if args.v_cmd is not None else "drawn",
                "start_pose": "default" if args.default_pose else "default + U(0, 0.9) rad",
                "domain_randomization": "none", "pushes": "none",
                "command": "python -m xp_engine.sim2sim " + " ".join(getattr(args, "argv", []))}
    entry = policy_entry({args.terrain: trial.metrics}, checkpoint=str(policy.path), task=task, mode="deploy",
                         contact_path="mujoco (plain, CPU)")
    report = build_report(protocol, {name: entry})
    z = trial.root_pos_w[:, 2]
    steps, dt = trial.steps, env_cfg.task.policy_dt_s
    report["trial"] = {"steps": steps, "simulated_s": steps * dt, "wall_s": trial.wall_s,
                       "real_time_factor": steps * dt / max(trial.wall_s, 1e-9),
                       "goals_reached": trial.goals_reached, "num_goals": course.terrain.num_goals,
                       "start_xyz_m": trial.root_pos_w[0].tolist(), "end_xyz_m": trial.root_pos_w[-1].tolist(),
                       "base_height_m": {"mean": float(z.mean()), "min": float(z.min()), "max": float(z.max())},
                       "x_start_m": float(course.x_start_m[0]), "x_end_m": float(course.x_end_m[0])}
    out.mkdir(parents=True, exist_ok=True)
    report["files"] = {"json": str(out / "sim2sim.json"), "markdown": str(out / "sim2sim.md")}
    (out / "sim2sim.json").write_text(json.dumps(report, indent=2, allow_nan=False) + "\n")
    (out / "sim2sim.md").write_text(markdown_report(report).replace("# Parkour evaluation", "# Sim-to-sim (plain "
                                                                                            "MuJoCo)", 1))
    return report


def summary_line(report: dict) -> str:
    """The printed line: terrain, the evaluation's metrics, timing, where the JSON went."""
    pol = next(iter(report["policies"].values()))
    t = next(iter(pol["terrains"].values()))
    pr, tr = report["protocol"], report["trial"]

    def m(key: str) -> str:
        v = t[key]["mean"]
        return "n/a" if v is None else f"{v:.3f}"

    fell = "no" if not t["fell"]["mean"] else f"yes at {t['time_to_fall_s']['mean']:.2f} s"
    return (f"[xp_engine.sim2sim] {pr['terrains'][0]} d={pr['difficulties'][0]:.2f} seed {pr['seed']}: MXD {m('mxd')}"
            f" | MXD goals {m('mxd_goals')} ({tr['goals_reached']}/{tr['num_goals']} waypoints) | MEV {m('mev')} | "
            f"fell {fell} | {tr['steps']} steps ({tr['simulated_s']:.1f} s) in {tr['wall_s']:.1f} s, "
            f"{tr['real_time_factor']:.1f}x real time; wrote {report['files']['json']}")


def main(argv=None) -> int:
    """CLI entry point (``xp-sim2sim``)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv)
    args.argv = argv
    from xp_engine.sim2sim.policy import Sim2SimError

    try:
        report = run(args)
    except (Sim2SimError, ValueError) as err:
        text = str(err).strip().splitlines()
        print(f"error: {text[0] if text else type(err).__name__}", file=sys.stderr)
        return 2
    print(summary_line(report))
    return 0
