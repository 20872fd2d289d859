"""``python -m xp_engine.train --student --teacher CKPT [--task parkour_student] [--heading mts]``: DAgger
distillation of a teacher checkpoint into the depth student (``distill.py``, ``student.py``).

The task is a student preset (``parkour_student``, ``smoke_student``: a teacher task plus the depth camera) or a
teacher preset, which gets the camera added; the teacher checkpoint must come from that teacher task, with the
same observation layout and network. Everything a user can get wrong (a missing or unreadable file, a teacher of
another task or layout, a blind teacher, a depth frame the backbone is not built for, a student checkpoint of
another run) is checked before the env is built, with a one-line error and exit status 2.

Logs go to ``--log-dir/<run>`` as for the teacher: TensorBoard, ``model_<it>.pt`` (atomic, data only; ``--resume``
restores the student, teacher, optimizer, GRU state, iteration, env state (levels, step counter) and random
streams, and respawns the robots, as the teacher's resume does (``xp_engine.train``); a checkpoint that
is not the newest in its folder goes on in ``<run>_resume<it>`` beside it), ``config.json``, ``train.log``,
``curve.json`` / ``curve.png`` (action loss, heading error, goals reached, reward), and at the end the deployable
student in ``exported/`` (TorchScript ``policy.pt``, ``policy.onnx``, ``policy_io.json``).
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time

STUDENT_OF = {"parkour_teacher": "parkour_student", "smoke": "smoke_student"}
"""Teacher preset -> its student preset (the same task plus the depth camera)."""
TEACHER_OF = {v: k for k, v in STUDENT_OF.items()}


def _fail(msg: str) -> int:
    print(f"error: {msg}", file=sys.stderr)
    return 2


def resolve_tasks(task: str):
    """(student task name, teacher task name, EnvCfg factory) for ``--task``."""
    from xp_engine.raycast.config import DepthCameraCfg
    from xp_engine.task.env_cfg import ENV_PRESETS

    if task in TEACHER_OF:
        return task, TEACHER_OF[task], ENV_PRESETS[task]
    if task in STUDENT_OF:
        return STUDENT_OF[task], task, ENV_PRESETS[STUDENT_OF[task]]
    base = ENV_PRESETS[task]

    def with_depth(num_envs, device):
        cfg = base(num_envs=num_envs, device=device)
        return cfg if cfg.depth is not None else dataclasses.replace(cfg, depth=DepthCameraCfg())

    return task, task, with_depth


def depth_layout(env_cfg) -> dict:
    """The depth groups' shapes of ``env_cfg``'s env (``meta["obs_layout"]``), without building it."""
    from xp_engine.contract import DEPTH, DEPTH_FRESH
    from xp_engine.task.env_cfg import obs_contract

    return obs_contract(env_cfg).layout((DEPTH, DEPTH_FRESH))


def student_io_spec(env, cfg, task: str) -> dict:
    """The contract of the exported student (``student.DeployableStudent``)."""
    from xp_engine.contract import DEPTH, HEADING, POLICY, PROPRIO_DIM
    from xp_engine.learning.policy_io import action_contract
    from xp_engine.learning.student import GRU_HIDDEN, HIDDEN_DIM, LATENT_DIM

    pol = env.obs_contract[POLICY]
    hist = pol.part("history")
    h, (a, b) = (hist.stop - hist.start) // PROPRIO_DIM, (HEADING.start, HEADING.stop)
    dc = env.cfg.depth
    return {
        "task": task, "kind": "depth_student",
        "inputs": [
            {"name": "depth", "shape": ["batch", *env.obs_contract[DEPTH].shape],
             "layout": f"z-depth clipped to [{dc.near_m}, {dc.far_m}] m, normalised d / {dc.far_m} - 0.5 (far = +0.5); "
                       f"{dc.width} x {dc.height} px, {dc.fov_deg} deg horizontal FOV, crop {list(dc.crop)} "
                       f"(top, bottom, left, right), bicubic resize; camera at {list(dc.mount_pos_b)} m in the trunk "
                       f"frame; a new frame every {dc.update_every} policy steps, the previous one"},
            {"name": "policy", "shape": ["batch", pol.width],
             "layout": f"proprio ({PROPRIO_DIM}; its heading columns {a}:{b} are ignored) then history ({h} x "
                       f"{PROPRIO_DIM}, oldest first, columns {a}:{b} zeroed); as the teacher's policy_io.json"},
            {"name": "hidden", "shape": ["batch", HIDDEN_DIM],
             "layout": f"GRU state ({GRU_HIDDEN}) | held depth latent ({LATENT_DIM}) | held heading / 1.5 (2); zeros "
                       "at start, then the previous call's hidden_out"},
            {"name": "fresh", "shape": ["batch", 1],
             "layout": "1 where depth is a new frame (the rows whose GRU steps), else 0 (hidden kept)"},
        ],
        "outputs": [{"name": "actions", "shape": ["batch", int(env.num_actions)]},
                    {"name": "hidden_out", "shape": ["batch", HIDDEN_DIM]},
                    {"name": "heading", "shape": ["batch", 2],
                     "layout": "predicted (delta_yaw, delta_next_yaw) rad, fed to the actor"}],
        "input_groups": ["depth", "policy", "hidden", "fresh"],
        "runs_inside": ["depth encoder + GRU", "estimator (base velocity)", "history encoder (latent)"],
        **action_contract(env),
        "heading_mode_in_training": cfg.heading,
    }


def run_student(args) -> int:
    """The ``--student`` branch of ``xp_engine.train.main`` (its argparse Namespace)."""
    from xp_engine.devices import resolve_device
    from xp_engine.task.env_cfg import ENV_PRESETS

    try:
        device = resolve_device(args.device)
    except ValueError as err:
        return _fail(f"--device: {err}")
    cuda = device.startswith("cuda")
    task = args.task or ("parkour_student" if cuda else "smoke_student")
    if task not in ENV_PRESETS:
        return _fail(f"--task {task!r} is not a preset ({sorted(ENV_PRESETS)})")
    num_envs = args.num_envs if args.num_envs is not None else (2048 if cuda else 4)
    iters = args.max_iterations if args.max_iterations is not None else (5000 if cuda else 2)
    from xp_engine.runs import check_run_args

    bad = check_run_args(args, num_envs, iters)
    if bad:
        return _fail(bad)
    heading = getattr(args, "heading", None) or "mts"
    if not args.teacher and not args.resume:
        return _fail("--student needs --teacher CKPT (a teacher checkpoint of xp_engine.train), or --resume a "
                     "student checkpoint")

    from xp_engine.learning.distill import (
        StudentCfg,
        check_student_checkpoint,
        read_student_checkpoint,
        student_meta,
    )
    from xp_engine.learning.ppo import PPOCfg
    from xp_engine.learning.runner import (
        check_checkpoint,
        check_checkpoint_tensors,
        checkpoint_meta,
        read_checkpoint,
    )
    from xp_engine.learning.student import DEPTH_SHAPE
    from xp_engine.pretrained import resolve as resolve_pretrained
    from xp_engine.runs import _json_default, expected_obs_layout, remove_unstarted_run, run_folder, sweep_stale_files

    given_task = task
    task, teacher_task, make_cfg = resolve_tasks(task)
    env_cfg = dataclasses.replace(make_cfg(num_envs=num_envs, device=device), seed=args.seed)
    from xp_engine.task.env_cfg import with_overrides, with_run_curriculum

    if args.contact_path:
        env_cfg = with_overrides(env_cfg, contact_path=args.contact_path)
    env_cfg = with_run_curriculum(env_cfg, getattr(args, "curriculum", None), args.resume)
    if env_cfg.task.blind:
        return _fail(f"--task {task!r} is blind: the depth student replaces a teacher's scandots")
    if (1, *env_cfg.depth.out_size) != DEPTH_SHAPE:
        return _fail(f"--task {task!r}: the depth frame is {list(env_cfg.depth.out_size)} (H x W); the student's "
                     f"depth backbone is built for {list(DEPTH_SHAPE[1:])}")

    # the teacher checkpoint: readable, of the teacher task, same layout and network
    teacher_ckpt = None
    ppo_cfg = PPOCfg()
    if args.teacher and not args.resume:
        try:
            args.teacher = resolve_pretrained(args.teacher)
            teacher_ckpt = read_checkpoint(args.teacher)
        except ValueError as err:
            return _fail(f"--teacher: {err}")
        tmeta = teacher_ckpt["meta"]
        if tmeta.get("task") != teacher_task:
            named = f"--task {given_task!r}" + (f" (student task {task!r})" if given_task != task else "")
            return _fail(f"--teacher {args.teacher!r} is a teacher of task {tmeta.get('task')!r}; {named} "
                         f"distills a teacher of task {teacher_task!r}")
        ppo_cfg = ppo_cfg.replace(obs_normalization=bool(tmeta.get("obs_normalization", True)))
        try:
            check_checkpoint(teacher_ckpt, checkpoint_meta(expected_obs_layout(env_cfg), ppo_cfg, teacher_task),
                             args.teacher)
        except ValueError as err:
            return _fail(f"--teacher: {err}")
    layout = {**expected_obs_layout(env_cfg), **depth_layout(env_cfg)}
    cfg = StudentCfg(heading=heading, teacher=ppo_cfg)
    if args.save_interval:
        cfg = cfg.replace(save_interval=args.save_interval)
    if not cuda:
        cfg = cfg.replace(num_steps_per_env=10)  # 2 frames per iteration: CPU smoke runs
    window = args.num_steps_per_env
    if window:
        cfg = cfg.replace(num_steps_per_env=window)
    try:
        if getattr(args, "latent_loss", None) is not None:
            cfg = cfg.replace(latent_loss_coef=float(args.latent_loss))
        if getattr(args, "heading_loss", None) is not None:
            cfg = cfg.replace(yaw_loss_coef=float(args.heading_loss))
        if getattr(args, "updates_per_window", None) is not None:
            cfg = cfg.replace(updates_per_window=int(args.updates_per_window))
        if getattr(args, "encoder_proprio", None):
            cfg = cfg.replace(encoder_proprio=args.encoder_proprio)
        if getattr(args, "mts_threshold", None) is not None:
            cfg = cfg.replace(mts_threshold_rad=float(args.mts_threshold))
        if getattr(args, "freeze_actor", None) is not None:
            cfg = cfg.replace(freeze_actor_updates=int(args.freeze_actor))
    except ValueError as err:
        return _fail(f"--latent-loss / --heading-loss / --updates-per-window / --mts-threshold / --freeze-actor: {err}")
    resume_iter = None
    if args.resume:
        try:
            ck = read_student_checkpoint(args.resume)
            tnorm = bool(ck["meta"].get("teacher_obs_normalization", True))
            cfg = cfg.replace(teacher=ppo_cfg.replace(obs_normalization=tnorm))
            if "encoder_proprio" in ck["meta"] and not getattr(args, "encoder_proprio", None):
                cfg = cfg.replace(encoder_proprio=str(ck["meta"]["encoder_proprio"]))  # the run's own encoder inputs
            if not window and "num_steps_per_env" in ck["meta"]:
                cfg = cfg.replace(num_steps_per_env=int(ck["meta"]["num_steps_per_env"]))  # the run's own window
            check_student_checkpoint(ck, student_meta(layout, cfg, task, teacher_task), args.resume)
            check_checkpoint_tensors(ck, cfg.to_rsl_rl(), layout, args.resume, num_levels=env_cfg.terrain.num_rows,
                                     load_cfg={"student": True, "teacher": True, "optimizer": True})
        except ValueError as err:
            return _fail(f"--resume: {err}")
        resume_iter = int(ck["iter"])
        del ck
    elif teacher_ckpt is not None:
        def load_teacher(alg):
            alg._raw_teacher.load_state_dict(teacher_ckpt["actor_state_dict"], strict=True)
            alg.init_student_from_teacher()

        try:
            check_checkpoint_tensors(teacher_ckpt, cfg.to_rsl_rl(), layout, args.teacher, apply=load_teacher)
        except ValueError as err:
            return _fail(f"--teacher: {err}")
    meta = student_meta(layout, cfg, task, teacher_task)
    log_dir, bad, note = run_folder(args, f"{task}_{heading}", resume_iter=resume_iter)
    if bad:
        return _fail(bad)
    if note:
        print(f"[xp_engine.train --student] {note}")
    sweep_stale_files(args.log_dir)

    import torch

    from xp_engine.learning.distill import StudentRunner, curve_summary
    from xp_engine.learning.policy_io import RUN_CONFIG_FILE, write_json_atomic
    from xp_engine.task.env import ParkourEnv

    torch.manual_seed(args.seed)
    if cuda:
        torch.backends.cuda.matmul.allow_tf32 = True
        torch.backends.cudnn.allow_tf32 = True
    made = not os.path.isdir(log_dir)
    os.makedirs(log_dir, exist_ok=True)
    write_json_atomic({"task": task, "teacher_task": teacher_task, "kind": "depth_student", "env": env_cfg,
                       "student": cfg, "args": vars(args)}, os.path.join(log_dir, RUN_CONFIG_FILE),
                      default=_json_default)
    print(f"[xp_engine.train --student] task={task} teacher={args.teacher} heading={heading} num_envs={num_envs} "
          f"iterations={iters} steps/iteration={cfg.num_steps_per_env} updates/iteration={cfg.updates_per_window} "
          f"heading_loss={cfg.yaw_loss_coef:g} latent_loss={cfg.latent_loss_coef:g} "
          f"encoder_proprio={cfg.encoder_proprio} mts_threshold={cfg.mts_threshold_rad:g} "
          f"freeze_actor={cfg.freeze_actor_updates} "
          f"curriculum={env_cfg.task.curriculum} device={device} "
          f"log_dir={log_dir}", flush=True)
    t0 = time.perf_counter()
    env = ParkourEnv(env_cfg)
    print(f"[xp_engine.train --student] env built in {time.perf_counter() - t0:.1f} s")
    runner = StudentRunner(env, cfg, log_dir=log_dir, device=str(env.device), meta=meta)
    try:
        runner.load(args.resume) if args.resume else runner.load_teacher(teacher_ckpt)
    except (ValueError, RuntimeError, KeyError) as err:  # what the checks before the env build cannot see
        if made:
            remove_unstarted_run(log_dir)
        text = str(err).strip().splitlines()
        flag = f"--resume {args.resume!r}" if args.resume else f"--teacher {args.teacher!r}"
        return _fail(f"{flag}: {text[0] if text else type(err).__name__}")
    if args.resume:
        runner.current_learning_iteration += 1
        print(f"[xp_engine.train --student] resumed from {args.resume}: continuing at iteration "
              f"{runner.current_learning_iteration}")
    start_it = runner.current_learning_iteration
    frames0 = env._depth.frames_rendered
    if cuda:
        torch.cuda.reset_peak_memory_stats()
    t1 = time.perf_counter()
    runner.learn(num_learning_iterations=iters, init_at_random_ep_len=not args.resume, max_minutes=args.max_minutes)
    dt = time.perf_counter() - t1
    done = runner.current_learning_iteration - start_it + 1
    steps = done * cfg.num_steps_per_env * num_envs
    frames = (env._depth.frames_rendered - frames0) * num_envs
    if cuda:
        print(f"[xp_engine.train --student] peak GPU memory (torch allocator) "
              f"{torch.cuda.max_memory_allocated() / 2**30:.2f} GiB")
    print(f"[xp_engine.train --student] {done} iterations, {steps} env steps in {dt:.1f} s ({steps / dt:,.0f} env "
          f"steps/s, {frames / dt:,.0f} depth frames/s); {curve_summary(runner.curve)}")
    if not args.no_export:
        from xp_engine.learning.export import export_run_policy

        export_run_policy(runner.alg.get_policy(), log_dir, student_io_spec(env, cfg, task),
                          "xp_engine.train --student", "student")
    print(f"[xp_engine.train --student] done: checkpoints, curve and TensorBoard logs in {log_dir}")
    return 0
