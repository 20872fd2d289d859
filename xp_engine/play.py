"""Play a trained policy in the parkour env: episode statistics, and optionally the rollout as a USD stage or video.

    python -m xp_engine.play --checkpoint logs/xp_engine/<run>/model_1500.pt
    python -m xp_engine.play --checkpoint logs/xp_engine/<run>/exported/policy.pt --num-envs 16 --seconds 20
    python -m xp_engine.play --checkpoint CKPT --num-envs 4 --seconds 10 --usd play.usd   # needs usd-core
    python -m xp_engine.play --checkpoint CKPT --num-envs 4 --seconds 10 --video play.mp4 # or play.gif

The task (env preset) and the network settings come from the run folder ``xp_engine.train`` wrote (``config.json``
beside a checkpoint, ``policy_io.json`` beside an export); ``--task`` overrides. The policy acts
deterministically (the Gaussian's mean). Printed: episodes ended, falls, time-outs, goals reached per episode,
mean terrain level, mean reward per step. ``--video`` renders env ``--video-env`` (and the envs that start
within a few metres of it) with MuJoCo's offscreen renderer, headless (``xp_engine/video.py``).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from dataclasses import dataclass


@dataclass(frozen=True)
class PlayStats:
    """What a rollout measured."""

    num_envs: int
    steps: int
    episodes: int
    """Episodes that ended (falls + time-outs, incl. reaching the last goal)."""
    falls: int
    time_outs: int
    goals_reached_frac: float
    """Mean over ended episodes of the fraction of the course's goals reached (NaN when none ended)."""
    mean_terrain_level: float
    mean_reward_per_step: float


def play(env, policy, num_steps: int, *, record_poses: bool = False, depth_frames: list | None = None,
         max_depth_frames: int = 8):
    """Run ``num_steps`` policy steps of ``policy`` in ``env``; returns (PlayStats, poses or None).

    ``poses``: numpy [num_steps + 1, N, B, 7] link poses (row 0 before the first step), when ``record_poses``.
    ``depth_frames``: a list that receives env 0's new depth frames (numpy [58, 87], as the policy sees them), up
    to ``max_depth_frames``, when the task has the depth camera.
    """
    import numpy as np
    import torch

    n = env.num_envs
    poses = None
    if record_poses:
        poses = np.empty((num_steps + 1, n, env.sim.bodies_per_env, 7), dtype=np.float32)
        poses[0] = env.sim.body_pose_w.detach().cpu().numpy()
    episodes = torch.zeros((), dtype=torch.long, device=env.device)
    falls = torch.zeros_like(episodes)
    goals_sum = torch.zeros((), device=env.device)
    rew_sum = torch.zeros((), device=env.device)
    obs = env.get_observations()
    for k in range(num_steps):
        if depth_frames is not None and "depth" in obs.keys() and len(depth_frames) < max_depth_frames \
                and float(obs["depth_fresh"][0, 0]) > 0.5:
            depth_frames.append(obs["depth"][0, 0].detach().cpu().numpy().copy())
        obs, rew, done, extras = env.step(policy(obs))
        done = done.bool()
        fell = done & ~extras["time_outs"].bool()
        episodes += done.sum()
        falls += fell.sum()
        # the env records the goal fraction of every episode it ends (``last_goals_frac``)
        goals_sum += torch.where(done, env.last_goals_frac, 0.0).sum()
        rew_sum += rew.sum()
        if poses is not None:
            poses[k + 1] = env.sim.body_pose_w.detach().cpu().numpy()
    e = int(episodes)
    stats = PlayStats(num_envs=n, steps=num_steps, episodes=e, falls=int(falls), time_outs=e - int(falls),
                      goals_reached_frac=float(goals_sum) / e if e else math.nan,
                      mean_terrain_level=float(env.terrain_levels.float().mean()),
                      mean_reward_per_step=float(rew_sum) / (n * num_steps))
    return stats, poses


def write_usd(path: str, env, poses, tiles) -> str:
    """Write the played rollout (terrain + robots, one time code per policy step) to ``path``."""
    from xp_engine.usd.rollout_usd import write_rollout_stage

    return str(write_rollout_stage(path, env.terrain, env.sim, poses, tiles, actions="policy",
                                   policy_dt_s=env.step_dt))


def write_depth_strip(path: str, frames: list, step_dt_s: float, update_every: int) -> str:
    """The depth frames side by side in one PNG (grey: near dark, far light)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from xp_engine.learning.ppo import atomic_write

    fig, axes = plt.subplots(1, len(frames), figsize=(1.6 * len(frames), 1.5), squeeze=False)
    for k, (ax, f) in enumerate(zip(axes[0], frames)):
        ax.imshow(f, cmap="gray", vmin=-0.5, vmax=0.5)
        ax.set_title(f"frame {k}", fontsize=7)
        ax.axis("off")
    fig.suptitle(f"env 0 depth as the student sees it (58 x 87, a frame every {update_every * step_dt_s:.2f} s)",
                 fontsize=8)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"), suffix=".png")
    plt.close(fig)
    return path


def parse_args(argv=None) -> argparse.Namespace:
    from xp_engine.sim.config import CONTACT_PATHS
    from xp_engine.task.env_cfg import ENV_PRESETS

    p = argparse.ArgumentParser(prog="python -m xp_engine.play", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", required=True, help="model_<it>.pt of a run, its exported/policy.pt, or a shipped "
                   "policy (pretrained:teacher, pretrained:student)")
    p.add_argument("--task", choices=sorted(ENV_PRESETS), default=None, help="env preset (default: the run's)")
    p.add_argument("--contact-path", choices=CONTACT_PATHS, default=None,
                   help="terrain contacts (default: the run's)")
    p.add_argument("--ramps", action="store_true", help="collide with the plain heightfield's one-cell ramps instead "
                   "of the reference mesh's vertical walls (SimCfg.terrain_walls=False)")
    p.add_argument("--course", default=None, metavar="NAME",
                   help="play on one evaluation course instead of the training map: stones, hurdle, step, gap, demo")
    p.add_argument("--difficulty", type=float, default=0.5, help="the --course's difficulty in [0, 1] (default 0.5)")
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--seconds", type=float, default=20.0, help="simulated time [s]")
    p.add_argument("--device", default=None, help="cpu | cuda | cuda:N (default: CUDA when available)")
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--usd", default=None, metavar="OUT", help="also write the rollout as a USD stage (usd-core)")
    p.add_argument("--depth-png", default=None, metavar="OUT",
                   help="a depth student's task: also write env 0's depth frames as a PNG strip (default: beside "
                        "--usd when both apply)")
    p.add_argument("--video", default=None, metavar="OUT",
                   help="also render the rollout to OUT (.mp4: needs imageio-ffmpeg; .gif: Pillow) with MuJoCo's "
                        "offscreen renderer, the camera following --video-env")
    p.add_argument("--video-fps", type=float, default=25.0, help="video frames per simulated second")
    p.add_argument("--video-size", default="640x360", metavar="WxH", help="video frame size [px]")
    p.add_argument("--video-env", type=int, default=0, help="env the video camera follows")
    return p.parse_args(argv)


VIDEO_NEIGHBOUR_M = 3.0
"""Envs whose trunks start within this distance [m] of the followed env's are drawn too ..."""
VIDEO_MAX_ROBOTS = 4
"""... up to this many robots in all."""


def video_envs(poses, follow: int) -> list[int]:
    """The followed env, then the nearest envs starting within ``VIDEO_NEIGHBOUR_M`` of it (``poses`` [T, N, B, 7],
    body 0 = trunk), at most ``VIDEO_MAX_ROBOTS`` in all."""
    import numpy as np

    start = poses[0, :, 0, :2]
    dist = np.linalg.norm(start - start[follow], axis=1)
    near = [int(e) for e in np.argsort(dist, kind="stable") if e != follow and dist[e] <= VIDEO_NEIGHBOUR_M]
    return [follow] + near[:VIDEO_MAX_ROBOTS - 1]


def write_video(path: str, env, poses, *, follow: int, fps: float, size: tuple[int, int]) -> str:
    """Render the played rollout (``video.render_frames``) and write it to ``path``; returns a summary line."""
    from xp_engine.video import render_frames
    from xp_engine.video import write_video as write_frames

    t0 = time.perf_counter()
    envs = video_envs(poses, follow)
    frames = render_frames(poses, env.terrain, env.sim.body_names, envs=envs, policy_dt_s=env.step_dt, fps=fps,
                           width=size[0], height=size[1])
    n = write_frames(path, frames, fps)
    return (f"{path} ({n} frames, {size[0]}x{size[1]}, {fps:g} fps, envs {envs}, rendered in "
            f"{time.perf_counter() - t0:.1f} s)")


def main(argv=None) -> int:
    args = parse_args(argv)
    from xp_engine.learning.policy_io import check_policy_file, load_policy, ppo_cfg_from_dict, run_config_for
    from xp_engine.devices import resolve_device

    try:
        device = resolve_device(args.device)
        if args.num_envs < 1:
            raise ValueError(f"--num-envs must be >= 1, got {args.num_envs}")
        if not (math.isfinite(args.seconds) and args.seconds > 0):
            raise ValueError(f"--seconds must be a finite time > 0 [s], got {args.seconds}")
        if args.course is not None:
            from xp_engine.evaluation.courses import EVAL_TERRAINS

            if args.course not in EVAL_TERRAINS:
                raise ValueError(f"--course must be one of {', '.join(EVAL_TERRAINS)}, got {args.course!r}")
            if not (math.isfinite(args.difficulty) and 0.0 <= args.difficulty <= 1.0):
                raise ValueError(f"--difficulty must be in [0, 1], got {args.difficulty}")
        if args.usd is not None:
            from xp_engine.usd.stage import check_out_path

            check_out_path(args.usd)
        video_size = None
        if args.video is not None:
            if not 0 <= args.video_env < args.num_envs:
                raise ValueError(f"--video-env must be an env index in [0, {args.num_envs}), got {args.video_env}")
            try:  # before anything imports mujoco: the renderer picks its OpenGL backend at mujoco's import
                from xp_engine import video
            except (ImportError, OSError, RuntimeError) as err:
                raise ValueError(f"--video: cannot load MuJoCo's renderer ({' '.join(str(err).split())})") from None
            video_size = video.parse_size(args.video_size)
            video.check_video_args(args.video, args.video_fps, video_size)
            try:
                video.check_gl()
            except RuntimeError as err:
                raise ValueError(f"--video: {err}") from None
        from xp_engine.pretrained import resolve

        args.checkpoint = resolve(args.checkpoint)
        jit = check_policy_file(args.checkpoint)
        run = run_config_for(args.checkpoint, jit, args.task)
        task = args.task or run.get("task")
        if task is None:
            raise ValueError(f"{run['path']} names no task: pass --task")
        ppo_cfg = None if jit else ppo_cfg_from_dict(run["ppo"]) if "ppo" in run else None
        if not jit and ppo_cfg is None:
            raise ValueError(f"{run['path']} has no 'ppo' settings for checkpoint {args.checkpoint!r}")
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2

    from xp_engine.task.env import ParkourEnv
    from xp_engine.task.env_cfg import ENV_PRESETS

    env_cfg = dataclasses.replace(ENV_PRESETS[task](num_envs=args.num_envs, device=device), seed=args.seed)
    contact_path = args.contact_path or run.get("env", {}).get("sim", {}).get("contact_path")
    from xp_engine.task.env_cfg import with_overrides

    if contact_path:
        env_cfg = with_overrides(env_cfg, contact_path=contact_path)
    if getattr(args, "ramps", False):
        env_cfg = with_overrides(env_cfg, terrain_walls=False)
    t0 = time.perf_counter()
    terrain = None
    if args.course is not None:  # one lane of the evaluation course, every robot at its spawn
        from xp_engine.evaluation.courses import build_course

        terrain = build_course(args.course, env_cfg.terrain, difficulties=[args.difficulty], lanes_per_difficulty=1,
                               seed=args.seed).terrain
    env = ParkourEnv(env_cfg, terrain=terrain)
    tiles = list(zip(env.terrain_levels.tolist(), env.terrain_cols.tolist()))
    try:
        policy = load_policy(args.checkpoint, env, ppo_cfg, input_groups=run.get("input_groups"))
    except (ValueError, RuntimeError, KeyError) as err:
        print(f"error: cannot load {args.checkpoint!r} for task {task!r}: {err}", file=sys.stderr)
        return 2
    num_steps = max(1, round(args.seconds / env.step_dt))
    print(f"[xp_engine.play] task={task} num_envs={args.num_envs} steps={num_steps} device={device} "
          f"policy={'TorchScript' if jit else 'checkpoint'} (env built in {time.perf_counter() - t0:.1f} s)")
    has_depth = "depth" in env.get_observations().keys()
    depth_png = args.depth_png or (str(args.usd).rsplit(".", 1)[0] + "_depth.png" if args.usd and has_depth else None)
    frames = [] if depth_png and has_depth else None
    stats, poses = play(env, policy, num_steps, record_poses=args.usd is not None or args.video is not None,
                        depth_frames=frames)
    for f in dataclasses.fields(stats):
        v = getattr(stats, f.name)
        shown = "- (no episode ended)" if isinstance(v, float) and math.isnan(v) else (
            f"{v:.3f}" if isinstance(v, float) else v)
        print(f"[xp_engine.play] {f.name:>22}: {shown}")
    if args.usd is not None:
        print(f"[xp_engine.play] wrote {write_usd(args.usd, env, poses, tiles)}")
    if args.video is not None:
        summary = write_video(args.video, env, poses, follow=args.video_env, fps=args.video_fps, size=video_size)
        print(f"[xp_engine.play] wrote {summary}")
    if depth_png and not has_depth:
        print(f"[xp_engine.play] task {task!r} has no depth camera: no depth strip written")
    elif frames:
        print(f"[xp_engine.play] wrote {write_depth_strip(depth_png, frames, env.step_dt, env.cfg.depth.update_every)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
