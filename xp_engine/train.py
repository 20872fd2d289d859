"""Train the Extreme Parkour teacher: rsl-rl PPO with ROA and the velocity estimator on the xp_engine env.

    python -m xp_engine.train                      # embedded default: tiny smoke run on a CPU, full teacher on a GPU
    python -m xp_engine.train --task parkour_teacher --num-envs 4096 --max-minutes 20
    python -m xp_engine.train --resume logs/xp_engine/<run>/model_500.pt --max-minutes 9   # next piece, same folder

The teacher (``xp_engine/learning/teacher.py``) reads proprio + history, scandots and the privileged state; it
learns a history encoder (ROA) and a velocity estimator so that its deployable form needs neither. Logs and
checkpoints go to ``--log-dir/<run>``: TensorBoard event files, ``model_<it>.pt`` (written atomically; loads with
``weights_only=True``), ``config.json``, ``curve.json`` / ``curve.png`` (reward, terrain level, goals, falls per
iteration), and at the end the deployable policy in ``exported/`` (TorchScript ``policy.pt``, ``policy.onnx``,
``policy_io.json``). ``--resume`` restores the models (with the observation normalizer), optimizers, iteration,
ROA schedule, terrain levels, step counter (action-delay schedule), logged episode statistics and random streams;
it respawns every robot at the start of its restored level, so mid-episode robot states, episode lengths and the
action / observation histories start afresh, and a resumed run's weights differ from an uninterrupted run's. It goes on in the checkpoint's folder when the checkpoint is the newest
there, else in a new folder ``<run>_resume<it>`` beside it (a later checkpoint is never overwritten;
``run_folder``). The console gets one line per iteration; rsl-rl's output goes to ``train.log`` in the run folder.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

from xp_engine.runs import (  # noqa: F401 (re-exported: the CLI's helpers live in runs.py)
    _json_default,
    check_run_args,
    checkpoint_iterations,
    expected_obs_layout,
    remove_unstarted_run,
    run_folder,
    sweep_stale_files,
)


def default_task_for(device: str) -> tuple[str, int, int]:
    """(task preset, num_envs, iterations) of the embedded default on this device."""
    if device.startswith("cuda"):
        return "parkour_teacher", 4096, 15000
    return "smoke", 8, 3


def parse_args(argv=None) -> argparse.Namespace:
    from xp_engine.sim.config import CONTACT_PATHS
    from xp_engine.task.env_cfg import ENV_PRESETS

    p = argparse.ArgumentParser(prog="python -m xp_engine.train", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", choices=sorted(ENV_PRESETS), default=None, help="env preset (default: by device)")
    p.add_argument("--num-envs", type=int, default=None)
    p.add_argument("--max-iterations", type=int, default=None)
    p.add_argument("--max-minutes", type=float, default=None,
                   help="stop after the first iteration that ends past this many minutes (and checkpoint it)")
    p.add_argument("--device", default=None, help="cpu | cuda | cuda:N (default: CUDA when available)")
    p.add_argument("--contact-path", choices=CONTACT_PATHS, default=None,
                   help="terrain contacts (SimCfg.contact_path; default: the preset's, probes)")
    p.add_argument("--held-substep", choices=("on", "off"), default=None,
                   help="one more physics substep per policy step with the last torques held, as the reference's "
                        "reset_idx does in effect (SimCfg.held_substep; default off)")
    p.add_argument("--ramps", action="store_true", help="collide with the plain heightfield's one-cell ramps instead "
                   "of the reference mesh's vertical walls (SimCfg.terrain_walls=False)")
    p.add_argument("--curriculum", choices=("adaptive", "uniform"), default=None,
                   help="how terrain levels move at a reset (TaskCfg.curriculum; default adaptive, the reference's: "
                        "up and down with the distance walked; uniform: every reset draws a level over all rows); a "
                        "resume keeps its run's")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--log-dir", default="logs/xp_engine")
    p.add_argument("--run-name", default=None, help="run folder name (default: date_task; must not exist yet)")
    p.add_argument("--resume", default=None, metavar="CKPT",
                   help="checkpoint to continue from (model_<it>.pt); without --run-name the run goes on in its folder")
    p.add_argument("--save-interval", type=int, default=None, help="iterations between checkpoints (default 100)")
    p.add_argument("--num-steps-per-env", type=int, default=None, metavar="STEPS",
                   help="env steps per iteration (teacher: PPO's rollout, default 24; --student: the BPTT window, "
                        "default 120 on CUDA; a resumed student keeps its checkpoint's)")
    p.add_argument("--obs-normalization", choices=("on", "off"), default=None,
                   help="empirical observation normalization (default on; the reference has none)")
    p.add_argument("--actor-velocity", choices=("estimate", "true"), default=None,
                   help="base velocity the teacher acts on: the estimator's (default, the reference) or the true one "
                        "(PPOCfg.act_with_estimate; the export always uses the estimator)")
    p.add_argument("--mixed-precision", action="store_true", help="bf16 autocast in the PPO update")
    p.add_argument("--graph-update", choices=("on", "off"), default=None,
                   help="replay each PPO minibatch step as a CUDA graph (default on; one GPU only: PPOCfg.graph_update)")
    p.add_argument("--compile", default=None, choices=("default", "max-autotune-no-cudagraphs"),
                   help="torch.compile the actor and critic")
    p.add_argument("--no-export", action="store_true", help="skip the TorchScript/ONNX export at the end")
    p.add_argument("--student", action="store_true",
                   help="distill a teacher (--teacher) into the depth student with DAgger instead of training PPO")
    p.add_argument("--teacher", default=None, metavar="CKPT",
                   help="teacher checkpoint for --student, or 'pretrained' (the teacher shipped with the package)")
    p.add_argument("--heading", choices=("mts", "mts-code", "both", "mask", "oracle"), default="mts",
                   help="heading the student is fed (--student; default mts, the paper's)")
    p.add_argument("--latent-loss", type=float, default=None, metavar="COEF",
                   help="--student: weight of the depth latent's distance to the teacher's scan latent "
                        "(StudentCfg.latent_loss_coef; 0 = the reference's action-only supervision)")
    p.add_argument("--heading-loss", type=float, default=None, metavar="COEF",
                   help="--student: weight of the heading error in the loss (StudentCfg.yaw_loss_coef, default 1 as "
                        "the reference)")
    p.add_argument("--updates-per-window", type=int, default=None, metavar="K",
                   help="--student: gradient steps per iteration, each over one chunk of the window "
                        "(StudentCfg.updates_per_window; 1 = the reference)")
    p.add_argument("--encoder-proprio", choices=("all", "no_yaw_rate", "attitude"), default=None,
                   help="--student: the proprio the depth encoder sees (StudentCfg.encoder_proprio; default all, as "
                        "the reference; no_yaw_rate: not the body yaw rate; attitude: roll and pitch only)")
    p.add_argument("--freeze-actor", type=int, default=None, metavar="STEPS",
                   help="--student: gradient steps at the start during which the actor keeps the teacher's weights "
                        "and only the depth encoder trains (StudentCfg.freeze_actor_updates; 0 = the reference)")
    p.add_argument("--mts-threshold", type=float, default=None, metavar="RAD",
                   help="--student: threshold of the mts / mts-code heading rules (StudentCfg.mts_threshold_rad, "
                        "default 0.6 as the paper)")
    return p.parse_args(argv)


def distributed_rank() -> tuple[int, int, int]:
    """(world size, global rank, local rank) from torchrun's environment (1, 0, 0 when not launched by it)."""
    return int(os.getenv("WORLD_SIZE", "1")), int(os.getenv("RANK", "0")), int(os.getenv("LOCAL_RANK", "0"))


def main(argv=None) -> int:
    return run_training(parse_args(argv))[0]


def run_training(args: argparse.Namespace):
    """The CLI's work; returns (exit code, the runner or None)."""
    if args.student:
        from xp_engine.train_student import run_student

        return run_student(args), None
    rc, runner = _train_teacher(args)
    return rc, runner


def _train_teacher(args: argparse.Namespace):
    def _fail(msg: str):
        print(f"error: {msg}", file=sys.stderr)
        return 2, None

    if args.teacher:
        return _fail("--teacher is the checkpoint to distill: it needs --student")
    for flag in ("latent_loss", "heading_loss", "updates_per_window", "encoder_proprio", "mts_threshold",
                 "freeze_actor"):
        if getattr(args, flag, None) is not None:
            return _fail(f"--{flag.replace('_', '-')} is a distillation setting: it needs --student")
    from xp_engine.devices import resolve_device

    world, rank, local_rank = distributed_rank()
    try:
        device = resolve_device(args.device)
    except ValueError as err:
        return _fail(f"--device: {err}")
    if world > 1 and device.startswith("cuda"):
        device = f"cuda:{local_rank}"  # torchrun: one process per GPU
    task, num_envs, iters = default_task_for(device)
    task = args.task or task
    num_envs = args.num_envs if args.num_envs is not None else num_envs
    iters = args.max_iterations if args.max_iterations is not None else iters
    bad = check_run_args(args, num_envs, iters)
    if bad:
        return _fail(bad)

    import torch

    from xp_engine.learning.policy_io import RUN_CONFIG_FILE, write_json_atomic
    from xp_engine.learning.ppo import PPOCfg
    from xp_engine.learning.runner import (
        check_checkpoint,
        check_checkpoint_tensors,
        checkpoint_meta,
        read_checkpoint,
    )
    from xp_engine.task.env_cfg import ENV_PRESETS, with_overrides, with_run_curriculum

    seed = args.seed + 1000 * rank  # each rank its own envs, curriculum draws and exploration noise
    env_cfg = dataclasses.replace(ENV_PRESETS[task](num_envs=num_envs, device=device), seed=seed)
    if args.contact_path:
        env_cfg = with_overrides(env_cfg, contact_path=args.contact_path)
    if args.held_substep:
        env_cfg = with_overrides(env_cfg, held_substep=args.held_substep == "on")
    if getattr(args, "ramps", False):
        env_cfg = with_overrides(env_cfg, terrain_walls=False)
    env_cfg = with_run_curriculum(env_cfg, getattr(args, "curriculum", None), args.resume)
    ppo_cfg = PPOCfg()
    if env_cfg.task.blind:
        ppo_cfg = ppo_cfg.replace(actor_obs_groups=("policy", "privileged"))
    if args.save_interval:
        ppo_cfg = ppo_cfg.replace(save_interval=args.save_interval)
    if args.num_steps_per_env:
        ppo_cfg = ppo_cfg.replace(num_steps_per_env=args.num_steps_per_env)
    if args.obs_normalization:
        ppo_cfg = ppo_cfg.replace(obs_normalization=args.obs_normalization == "on")
    if args.actor_velocity:
        ppo_cfg = ppo_cfg.replace(act_with_estimate=args.actor_velocity == "estimate")
    if args.mixed_precision:
        ppo_cfg = ppo_cfg.replace(use_mixed_precision=True)
    if args.compile:
        ppo_cfg = ppo_cfg.replace(torch_compile_mode=args.compile)
    if args.graph_update:
        ppo_cfg = ppo_cfg.replace(graph_update=args.graph_update == "on")
    meta = checkpoint_meta(expected_obs_layout(env_cfg), ppo_cfg, task)

    # Everything a user can get wrong is checked before the env is built and before any folder is made.
    resume_iter = None
    if args.resume:
        try:
            ckpt = read_checkpoint(args.resume)
            check_checkpoint(ckpt, meta, args.resume)
            check_checkpoint_tensors(ckpt, ppo_cfg.to_rsl_rl(), meta["obs_layout"], args.resume,
                                     num_levels=env_cfg.terrain.num_rows)
        except ValueError as err:
            return _fail(f"--resume: {err}")
        resume_iter = int(ckpt["iter"])
        del ckpt
    log_dir, bad, note = run_folder(args, task, check_new=rank == 0, resume_iter=resume_iter)
    if bad:
        return _fail(bad)
    if note and rank == 0:
        print(f"[xp_engine.train] {note}")
    removed = sweep_stale_files(args.log_dir) if rank == 0 else 0
    if removed:
        print(f"[xp_engine.train] removed {removed} temp file(s) a crashed run left in {args.log_dir}")

    torch.manual_seed(seed)
    if device.startswith("cuda") and ppo_cfg.tf32:
        torch.backends.cuda.matmul.allow_tf32 = True
        torch.backends.cudnn.allow_tf32 = True
    made = rank == 0 and not os.path.isdir(log_dir)
    if rank == 0:  # only rank 0 writes: config, TensorBoard, checkpoints, curve, exports
        os.makedirs(log_dir, exist_ok=True)
        write_json_atomic({"task": task, "env": env_cfg, "ppo": ppo_cfg, "args": vars(args), "world_size": world},
                          os.path.join(log_dir, RUN_CONFIG_FILE), default=_json_default)
    ranks = f" rank={rank}/{world}" if world > 1 else ""
    print(f"[xp_engine.train] task={task} num_envs={num_envs} iterations={iters} device={device}{ranks} "
          f"log_dir={log_dir}")
    t0 = time.perf_counter()
    if device.startswith("cuda"):
        print("[xp_engine.train] building the env; the first run on a machine compiles its CUDA kernels "
              "(about 2-3 min on an H100, cached afterwards)", flush=True)
    from xp_engine.learning.runner import ParkourRunner
    from xp_engine.task.env import ParkourEnv

    env = ParkourEnv(env_cfg)
    print(f"[xp_engine.train] env built in {time.perf_counter() - t0:.1f} s (map {env.terrain.heights_m.shape}, "
          f"{env.terrain.num_rows}x{env.terrain.num_cols} sub-terrains)")
    runner = ParkourRunner(env, ppo_cfg, log_dir=log_dir if rank == 0 else None, device=str(env.device), meta=meta)
    if args.resume:
        try:
            runner.load(args.resume)
        except (ValueError, RuntimeError, KeyError) as err:  # what the checks before the env build cannot see
            if made:
                remove_unstarted_run(log_dir)
            text = str(err).strip().splitlines()
            return _fail(f"--resume {args.resume!r}: {text[0] if text else type(err).__name__}")
        # the checkpoint holds iteration `iter` completed: continue with the next one (rsl-rl would redo it)
        runner.current_learning_iteration += 1
        print(f"[xp_engine.train] resumed from {args.resume}: continuing at iteration "
              f"{runner.current_learning_iteration} (mean terrain level {float(env.terrain_levels.float().mean()):.2f})")
    start_it = runner.current_learning_iteration
    t1 = time.perf_counter()
    # random episode lengths on a resume too: every env was just respawned, and episodes that all end together
    # would make the rollouts (and the logged reward) oscillate for hundreds of iterations
    runner.learn(num_learning_iterations=iters, init_at_random_ep_len=True, max_minutes=args.max_minutes)
    done = runner.current_learning_iteration - start_it + 1
    steps = done * ppo_cfg.num_steps_per_env * num_envs * world
    dt = time.perf_counter() - t1
    last = runner.curve[-1] if runner.curve else {}
    if device.startswith("cuda"):
        print(f"[xp_engine.train] peak GPU memory (torch allocator) {torch.cuda.max_memory_allocated() / 2**30:.2f} GiB")
    print(f"[xp_engine.train] {done} iterations, {steps} env steps in {dt:.1f} s ({steps / dt:,.0f} env steps/s); "
          f"terrain level {last.get('terrain_level', float('nan')):.2f}, goals reached "
          f"{last.get('goals_reached_frac', float('nan')):.2f}, falls {last.get('fell_frac', float('nan')):.2f}")
    if not args.no_export and rank == 0:
        from xp_engine.learning.export import export_run_policy
        from xp_engine.learning.policy_io import policy_io_spec

        export_run_policy(runner.alg.get_policy(), log_dir, policy_io_spec(env, ppo_cfg, task), "xp_engine.train",
                          "policy")
    print(f"[xp_engine.train] done: checkpoints, curve and TensorBoard logs in {log_dir}")
    return 0, runner


if __name__ == "__main__":
    sys.exit(main())
