"""Multi-GPU scaling of teacher training: end-to-end env steps/s for 1, 2, 4, 8 GPUs at a fixed per-GPU env count.

    python benchmarks/scaling.py --gpus 1 2 4 8 --num-envs 4096 --iterations 40 --warmup 10 --out scaling.json

Each point is a ``torchrun --nproc_per_node=G -m xp_engine.train`` run from scratch (NCCL, one process per GPU);
the figure is the whole job's env steps per second over the iterations after the warm-up, from the run's
``curve.json`` (rank 0's iteration times; the ranks step together because gradients are averaged every
minibatch). Scaling efficiency = steps/s at G GPUs / (G x steps/s at 1 GPU).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(__file__))
from _common import device_info, write_json  # noqa: E402


def run_point(gpus: int, num_envs: int, iterations: int, warmup: int, log_dir: str, extra: list[str]) -> dict:
    cmd = [sys.executable, "-m", "torch.distributed.run", f"--nproc_per_node={gpus}", "--master_port=29533",
           "-m", "xp_engine.train", "--task", "parkour_teacher", "--num-envs", str(num_envs),
           "--max-iterations", str(warmup + iterations), "--log-dir", log_dir, "--run-name", f"g{gpus}",
           "--no-export", *extra]
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        return {"bench": "scaling", "gpus": gpus, "error": (out.stdout + out.stderr)[-2000:]}
    curve = json.load(open(os.path.join(log_dir, f"g{gpus}", "curve.json")))[warmup:]
    it_s = statistics.fmean(c["collect_s"] + c["update_s"] for c in curve)
    steps = 24 * num_envs * gpus
    return {"bench": "scaling", "gpus": gpus, "num_envs_per_gpu": num_envs, "iterations": len(curve),
            "warmup": warmup, "iteration_s": it_s, "env_steps_per_s": steps / it_s,
            "collect_s": statistics.fmean(c["collect_s"] for c in curve),
            "update_s": statistics.fmean(c["update_s"] for c in curve)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--gpus", nargs="+", type=int, default=[1, 2, 4])
    p.add_argument("--num-envs", type=int, default=4096, help="envs per GPU")
    p.add_argument("--iterations", type=int, default=40)
    p.add_argument("--warmup", type=int, default=10)
    p.add_argument("--out", default=None)
    p.add_argument("train_args", nargs="*", help="extra xp_engine.train flags (after --)")
    args = p.parse_args(argv)
    records = []
    with tempfile.TemporaryDirectory() as tmp:
        for g in args.gpus:
            records.append(run_point(g, args.num_envs, args.iterations, args.warmup, tmp, args.train_args))
            write_json(records[-1:], device_info("cuda:0"), None)
    base = next((r for r in records if r.get("gpus") == 1 and "env_steps_per_s" in r), None)
    for r in records:
        if base is not None and "env_steps_per_s" in r:
            r["scaling_efficiency"] = r["env_steps_per_s"] / (r["gpus"] * base["env_steps_per_s"])
    header = device_info("cuda:0")
    header["command"] = " ".join(["python", "benchmarks/scaling.py", *(argv if argv is not None else sys.argv[1:])])
    write_json(records, header, args.out, print_records=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
