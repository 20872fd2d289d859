"""How far a depth student is from its teacher on the states it drives itself into, against what reading no terrain
at all would give.

    python benchmarks/student_floor.py --student pretrained:student --num-envs 16 --steps 240 --device cpu \
        --heading oracle --out floor.json

A student export (``exported/policy.pt`` or ``pretrained:student``) drives the training task (``parkour_student``:
its map, curriculum levels and randomization) for ``--steps`` env steps, fed its own heading (``prediction``, as
deployed) or the waypoints' (``oracle``); the teacher (``--teacher``, default the shipped one) labels every step as
DAgger does (history latent, true priv_explicit). Per step, mean over the robots, after ``--skip`` steps:

- ``student``: the student's action error ||a_teacher - a_student||;
- ``blind_mean_latent``: the teacher's error with its scan latent replaced by the running mean of its scan latent
  (the ``blind_floor`` of the training curve): what a depth latent that reads nothing of the frame allows;
- ``zero_latent``: the same with a zero scan latent;
- ``estimated_velocity``: the teacher with its estimator's priv_explicit (the floor a perfect depth latent leaves);
- ``depth_latent_to_scan``: ||z_depth - z_scan||, with both latents' norms; ``heading_error_rad``: |predicted -
  waypoint delta_yaw|.

A student whose error sits at ``blind_mean_latent`` has learned to act without the terrain, whatever its depth
encoder outputs. Prints and writes one JSON object.
"""

from __future__ import annotations

import argparse
import platform
import time

KEYS = ("student", "blind_mean_latent", "zero_latent", "estimated_velocity", "depth_latent_to_scan",
        "depth_latent_norm", "scan_latent_norm", "heading_error_rad")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--student", required=True, help="a depth student's exported/policy.pt, or pretrained:student")
    p.add_argument("--teacher", default="pretrained", help="the teacher checkpoint that labels (default: shipped)")
    p.add_argument("--task", default="parkour_student", choices=("parkour_student", "smoke_student"))
    p.add_argument("--heading", choices=("prediction", "oracle"), default="prediction")
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--steps", type=int, default=240)
    p.add_argument("--skip", type=int, default=10, help="first steps left out of the means (the GRU warms up)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="cpu")
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    if args.steps <= args.skip:
        p.error(f"--steps ({args.steps}) must be larger than --skip ({args.skip})")

    import torch

    from xp_engine import train
    from xp_engine.contract import HEADING
    from xp_engine.learning.distill import StudentCfg, StudentRunner, student_meta, teacher_actions
    from xp_engine.learning.runner import read_checkpoint
    from xp_engine.learning.student import GRU_HIDDEN, HIDDEN_DIM, LATENT_DIM
    from xp_engine.pretrained import resolve
    from xp_engine.task.env import ParkourEnv
    from xp_engine.task.env_cfg import ENV_PRESETS
    from xp_engine.train_student import TEACHER_OF, depth_layout

    torch.manual_seed(args.seed)
    env_cfg = ENV_PRESETS[args.task](num_envs=args.num_envs, device=args.device)
    env = ParkourEnv(env_cfg)
    cfg = StudentCfg(num_steps_per_env=args.steps, updates_per_window=1)  # only its teacher is used
    meta = student_meta({**train.expected_obs_layout(env_cfg), **depth_layout(env_cfg)}, cfg, args.task,
                        TEACHER_OF[args.task])
    runner = StudentRunner(env, cfg, log_dir=None, device=str(env.device), meta=meta)
    runner.load_teacher(read_checkpoint(resolve(args.teacher)))
    teacher = runner.alg._raw_teacher.eval()
    student_path = resolve(args.student)
    export = torch.jit.load(student_path, map_location=args.device).eval()
    hidden = torch.zeros(args.num_envs, HIDDEN_DIM, device=env.device)
    sums = {k: 0.0 for k in KEYS}
    scan_mean = None
    counted = 0
    obs = env.get_observations()
    t0 = time.perf_counter()
    with torch.inference_mode():
        for t in range(args.steps):
            actions, hidden, yaw = export.step(obs["depth"], obs["policy"], hidden, obs["depth_fresh"],
                                               args.heading == "oracle")
            label = teacher_actions(teacher, obs)
            scan = teacher.scan_encoder(teacher.split(obs)["scandots"])
            batch_mean = scan.mean(0, keepdim=True)
            scan_mean = batch_mean.clone() if scan_mean is None else scan_mean.lerp_(batch_mean, 0.01)
            if t >= args.skip:
                depth_latent = hidden[:, GRU_HIDDEN:GRU_HIDDEN + LATENT_DIM]
                errs = {"student": actions,
                        "blind_mean_latent": teacher_actions(teacher, obs, scan_mean.expand_as(scan)),
                        "zero_latent": teacher_actions(teacher, obs, torch.zeros_like(scan)),
                        "estimated_velocity": teacher_actions(teacher, obs, use_estimator=True)}
                for k, a in errs.items():
                    sums[k] += float(torch.linalg.vector_norm(a - label, dim=-1).mean())
                sums["depth_latent_to_scan"] += float(torch.linalg.vector_norm(depth_latent - scan, dim=-1).mean())
                sums["depth_latent_norm"] += float(torch.linalg.vector_norm(depth_latent, dim=-1).mean())
                sums["scan_latent_norm"] += float(torch.linalg.vector_norm(scan, dim=-1).mean())
                sums["heading_error_rad"] += float((yaw[:, 0] - obs["policy"][:, HEADING.start]).abs().mean())
                counted += 1
            obs, _, _, _ = env.step(actions)
    means = {k: v / counted for k, v in sums.items()}
    out = {"bench": "student_floor", "device": args.device, "host": platform.node(), "task": args.task,
           "student": args.student, "teacher": args.teacher, "heading": args.heading, "num_envs": args.num_envs,
           "steps": args.steps, "skip": args.skip, "seed": args.seed, "wall_s": time.perf_counter() - t0,
           "check": {"finite": bool(all(v == v and abs(v) < float("inf") for v in means.values()))},
           "mean": means, "date": time.strftime("%Y-%m-%d")}
    from _common import emit_json

    emit_json(out, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
