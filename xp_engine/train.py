"""Train a parkour policy with rsl-rl PPO on the xp_engine env.

    python -m xp_engine.train                      # embedded default: tiny smoke run on a CPU, full teacher on a GPU
    python -m xp_engine.train --task parkour_teacher --num-envs 4096 --max-iterations 15000
    python -m xp_engine.train --resume logs/xp_engine/<run>/model_500.pt

Today this is plain rsl-rl PPO on the full parkour env (proprio + history, scandots and privileged state as actor
inputs; ROA, the velocity estimator and the depth student come next). Logs and checkpoints go to
``--log-dir/<run>`` (TensorBoard event files, ``model_<it>.pt`` written atomically, the resolved config), and the
final policy is exported as TorchScript (``exported/policy.pt``) and ONNX (``exported/policy.onnx``).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time


def default_task_for(device: str) -> tuple[str, int, int]:
    """(task preset, num_envs, iterations) of the embedded default on this device."""
    if device.startswith("cuda"):
        return "parkour_teacher", 4096, 15000
    return "smoke", 8, 3


def _json_default(o):
    if dataclasses.is_dataclass(o):
        return dataclasses.asdict(o)
    return str(o)


def parse_args(argv=None) -> argparse.Namespace:
    from xp_engine.task.env_cfg import ENV_PRESETS

    p = argparse.ArgumentParser(prog="python -m xp_engine.train", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", choices=sorted(ENV_PRESETS), default=None, help="env preset (default: by device)")
    p.add_argument("--num-envs", type=int, default=None)
    p.add_argument("--max-iterations", type=int, default=None)
    p.add_argument("--device", default=None, help="cpu | cuda | cuda:N (default: CUDA when available)")
    p.add_argument("--contact-path", choices=("newton", "probes", "mujoco"), default=None,
                   help="terrain contacts (SimCfg.contact_path; default: the preset's, probes)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--log-dir", default="logs/xp_engine")
    p.add_argument("--run-name", default=None)
    p.add_argument("--resume", default=None, metavar="CKPT", help="checkpoint to continue from (model_<it>.pt)")
    p.add_argument("--save-interval", type=int, default=None)
    p.add_argument("--no-export", action="store_true", help="skip the TorchScript/ONNX export at the end")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    from xp_engine.sim.physics import resolve_device

    try:
        device = resolve_device(args.device)
    except ValueError as err:
        print(f"error: --device: {err}", file=sys.stderr)
        return 2
    task, num_envs, iters = default_task_for(device)
    task = args.task or task
    num_envs = args.num_envs if args.num_envs is not None else num_envs
    iters = args.max_iterations if args.max_iterations is not None else iters
    if num_envs < 1:
        print("error: --num-envs must be >= 1", file=sys.stderr)
        return 2
    if iters < 1:
        print("error: --max-iterations must be >= 1", file=sys.stderr)
        return 2
    if args.resume and not os.path.isfile(args.resume):
        print(f"error: --resume: checkpoint {args.resume!r} does not exist", file=sys.stderr)
        return 2

    import torch

    from xp_engine.learning.ppo import PPOCfg, make_runner
    from xp_engine.task.env import ParkourEnv
    from xp_engine.task.env_cfg import ENV_PRESETS

    torch.manual_seed(args.seed)
    env_cfg = dataclasses.replace(ENV_PRESETS[task](num_envs=num_envs, device=device), seed=args.seed)
    if args.contact_path:
        env_cfg = dataclasses.replace(env_cfg, sim=dataclasses.replace(env_cfg.sim, contact_path=args.contact_path))
    ppo_cfg = PPOCfg()
    if env_cfg.task.blind:
        ppo_cfg = ppo_cfg.replace(actor_obs_groups=("policy", "privileged"))
    if args.save_interval:
        ppo_cfg = ppo_cfg.replace(save_interval=args.save_interval)
    run = args.run_name or time.strftime("%Y-%m-%d_%H-%M-%S") + f"_{task}"
    log_dir = os.path.join(args.log_dir, run)
    os.makedirs(log_dir, exist_ok=True)
    from xp_engine.learning.policy_io import RUN_CONFIG_FILE, write_json_atomic

    write_json_atomic({"task": task, "env": env_cfg, "ppo": ppo_cfg, "args": vars(args)},
                      os.path.join(log_dir, RUN_CONFIG_FILE), default=_json_default)

    print(f"[xp_engine.train] task={task} num_envs={num_envs} iterations={iters} device={device} log_dir={log_dir}")
    t0 = time.perf_counter()
    if device.startswith("cuda"):
        print("[xp_engine.train] building the env; the first run on a machine compiles its CUDA kernels "
              "(about 2-3 min on an H100, cached afterwards)", flush=True)
    env = ParkourEnv(env_cfg)
    print(f"[xp_engine.train] env built in {time.perf_counter() - t0:.1f} s (map {env.terrain.heights_m.shape}, "
          f"{env.terrain.num_rows}x{env.terrain.num_cols} sub-terrains)")
    runner = make_runner(env, ppo_cfg, log_dir=log_dir, device=str(env.device))
    if args.resume:
        runner.load(args.resume)
        # the checkpoint holds iteration `iter` completed: continue with the next one (rsl-rl would redo it)
        runner.current_learning_iteration += 1
        print(f"[xp_engine.train] resumed from {args.resume}: continuing at iteration "
              f"{runner.current_learning_iteration}")
    t1 = time.perf_counter()
    runner.learn(num_learning_iterations=iters, init_at_random_ep_len=True)
    steps = iters * ppo_cfg.num_steps_per_env * num_envs
    dt = time.perf_counter() - t1
    print(f"[xp_engine.train] {iters} iterations, {steps} env steps in {dt:.1f} s ({steps / dt:,.0f} env steps/s)")
    if not args.no_export:
        from xp_engine.learning.policy_io import policy_io_spec

        out = export_policy(runner, log_dir, io_spec=policy_io_spec(env, ppo_cfg, task))
        print(f"[xp_engine.train] exported the policy to {out}")
    print(f"[xp_engine.train] done: checkpoints and TensorBoard logs in {log_dir}")
    return 0


def export_policy(runner, log_dir: str, io_spec: dict | None = None) -> str:
    """Write ``exported/policy.pt`` (TorchScript), ``exported/policy.onnx`` and, given ``io_spec``,
    ``exported/policy_io.json`` (input groups and sizes, action scale, joint order) atomically: each file is written
    into a scratch folder beside ``exported/`` and moved into place, so a failed export never leaves a partial
    file under the final name. Returns the ``exported`` folder."""
    import logging
    import shutil
    import tempfile
    import warnings

    out = os.path.join(log_dir, "exported")
    os.makedirs(out, exist_ok=True)
    scratch = tempfile.mkdtemp(prefix=".export-", dir=log_dir)
    try:
        runner.export_policy_to_jit(scratch, filename="policy.pt")
        os.replace(os.path.join(scratch, "policy.pt"), os.path.join(out, "policy.pt"))
        if io_spec is not None:
            from xp_engine.learning.policy_io import POLICY_IO_FILE, write_json_atomic

            write_json_atomic(io_spec, os.path.join(out, POLICY_IO_FILE))
        try:
            onnx_log = logging.getLogger("torch.onnx")
            level, onnx_log.level = onnx_log.level, logging.ERROR
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                runner.export_policy_to_onnx(scratch, filename="policy.onnx")
            onnx_log.setLevel(level)
            os.replace(os.path.join(scratch, "policy.onnx"), os.path.join(out, "policy.onnx"))
        except Exception as err:  # ONNX export needs onnx + onnxscript; TorchScript is always written
            print(f"[xp_engine.train] ONNX export skipped: {err}")
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return out


if __name__ == "__main__":
    sys.exit(main())
