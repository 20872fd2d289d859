"""Distillation throughput: env steps/s, depth frames/s and peak GPU memory of DAgger iterations of the student.

    python benchmarks/distill.py --device cuda:0 --num-envs 1024 --steps 120 --iterations 5 --out distill.json
    python benchmarks/distill.py --device cpu                  # tiny: 2 envs, 10 steps, 2 iterations

An untrained teacher (the student's speed does not depend on the weights) is loaded into a ``StudentRunner`` on
the student task (``smoke_student`` on a CPU, ``parkour_student`` on CUDA), and whole iterations (rollout with the
student acting and the teacher labelling, then the one BPTT gradient step) are timed after ``--warmup``
iterations (kernel compile, CUDA graph capture, allocator growth excluded). Prints and writes one JSON object.
"""

from __future__ import annotations

import argparse
import platform
import time


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default="cpu")
    p.add_argument("--num-envs", type=int, default=None)
    p.add_argument("--steps", type=int, default=None, help="env steps per iteration (the BPTT window)")
    p.add_argument("--iterations", type=int, default=None)
    p.add_argument("--warmup", type=int, default=1)
    p.add_argument("--task", default=None)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    cuda = args.device.startswith("cuda")
    n = args.num_envs or (2048 if cuda else 2)
    steps = args.steps or (120 if cuda else 10)
    iters = args.iterations or (5 if cuda else 2)
    task = args.task or ("parkour_student" if cuda else "smoke_student")

    import torch

    from xp_engine import train
    from xp_engine.learning.distill import StudentCfg, StudentRunner, student_meta
    from xp_engine.learning.policy_io import build_actor
    from xp_engine.train_student import depth_layout
    from xp_engine.task.env import ParkourEnv
    from xp_engine.task.env_cfg import ENV_PRESETS

    if cuda:
        torch.backends.cuda.matmul.allow_tf32 = True
        torch.backends.cudnn.allow_tf32 = True
    env_cfg = ENV_PRESETS[task](num_envs=n, device=args.device)
    t0 = time.perf_counter()
    env = ParkourEnv(env_cfg)
    build_s = time.perf_counter() - t0
    cfg = StudentCfg(num_steps_per_env=steps, logger="tensorboard")
    meta = student_meta({**train.expected_obs_layout(env_cfg), **depth_layout(env_cfg)}, cfg, task, task)
    runner = StudentRunner(env, cfg, log_dir=None, device=str(env.device), meta=meta)
    teacher = build_actor(env, cfg.teacher)
    runner.load_teacher({"actor_state_dict": teacher.state_dict()})

    def sync():
        if cuda:
            torch.cuda.synchronize()

    runner.learn(args.warmup)
    sync()
    if cuda:
        torch.cuda.reset_peak_memory_stats()
    frames0 = env._depth.frames_rendered
    t1 = time.perf_counter()
    runner.learn(iters)
    sync()
    dt = time.perf_counter() - t1
    frames = (env._depth.frames_rendered - frames0) * n
    out = {"bench": "distill", "device": args.device, "gpu": torch.cuda.get_device_name() if cuda else None,
           "host": platform.node(), "task": task, "num_envs": n, "steps_per_iteration": steps, "iterations": iters,
           "env_steps_per_s": iters * steps * n / dt, "depth_frames_per_s": frames / dt, "s_per_iteration": dt / iters,
           "peak_gpu_mem_gib": torch.cuda.max_memory_allocated() / 2**30 if cuda else None,
           "env_build_s": build_s, "date": time.strftime("%Y-%m-%d")}
    from _common import emit_json

    emit_json(out, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
