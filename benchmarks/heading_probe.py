"""What a depth student's heading prediction is read from: its camera, its own turning, or its memory.

    python benchmarks/heading_probe.py --student RUN_S/exported/policy.pt --terrains hurdle step --num-envs 16 \
        --seconds 10 --device cpu --out heading_probe.json

The student's export drives the evaluation courses (``xp_engine.evaluate``'s courses and env config) fed the
waypoints' heading (its ``step`` entry with ``oracle_heading``), so the robots stay on course. At every new frame the
inputs of that call are kept: the frame, the ``policy`` observation and the recurrent state. The prediction is then
recomputed on those same inputs with one thing changed at a time:

- ``yaw_rate_zero`` / ``yaw_rate_flip``: the body yaw rate of the current proprio (column 2) set to 0 / negated;
- ``joints_mean``, ``last_action_mean``, ``proprio_mean``: the joint positions and velocities, the last action, or
  the whole current proprio set to the student's normalizer mean (what the encoder reads as zero);
- ``depth_far``: the frame replaced by an empty view (everything at the far clip);
- ``depth_mirror``: the frame mirrored left-right (an image-driven heading turns its sign);
- ``memory_zero``: the GRU state zeroed.

Reported per change: the mean |change| of the predicted delta_yaw [rad] against the spread (std) of the prediction,
and the correlation with the waypoints' delta_yaw. A least-squares fit ``pred = a * oracle + b * yaw_rate + c``
(yaw rate in rad/s) over the same frames says how much of the prediction follows the robot's own turning; the same
fit of the oracle itself says how much the turning and the waypoint heading go together in these rollouts.
The frames are also split by whether the current waypoint is in the camera's view (within the far clip of the
robot and inside the horizontal field of view, by distance and by the waypoints' delta_yaw): out of view, the
heading can only come from memory and the body. Prints and writes one JSON object.
"""

from __future__ import annotations

import argparse
import math
import platform
import time

CHANGES = ("yaw_rate_zero", "yaw_rate_flip", "joints_mean", "last_action_mean", "proprio_mean", "depth_far",
           "depth_mirror", "memory_zero")
YAW_RATE_COL = 2
"""Proprio column of the body yaw rate (times ``ANG_VEL_SCALE``)."""


def changed_inputs(change: str, depth, policy, hidden, gru_hidden: int, policy_mean):
    """The inputs of one recorded call with ``change`` applied (new tensors; the recorded ones stay as they are);
    ``policy_mean`` [583]: the student's normalizer mean (a column "at the mean" is a zero input after it)."""
    from xp_engine.contract import DOF_POS, DOF_VEL, LAST_ACTION, PROPRIO_DIM

    depth, policy, hidden = depth.clone(), policy.clone(), hidden.clone()
    if change == "joints_mean":
        policy[:, DOF_POS.start:DOF_VEL.stop] = policy_mean[DOF_POS.start:DOF_VEL.stop]
    elif change == "last_action_mean":
        policy[:, LAST_ACTION] = policy_mean[LAST_ACTION]
    elif change == "proprio_mean":
        policy[:, :PROPRIO_DIM] = policy_mean[:PROPRIO_DIM]
    elif change == "yaw_rate_zero":
        policy[:, YAW_RATE_COL] = 0.0
    elif change == "yaw_rate_flip":
        policy[:, YAW_RATE_COL] = -policy[:, YAW_RATE_COL]
    elif change == "depth_far":
        depth.fill_(0.5)  # the normalized far clip
    elif change == "depth_mirror":
        depth = depth.flip(-1)
    elif change == "memory_zero":
        hidden[:, :gru_hidden] = 0.0
    else:
        raise ValueError(f"change must be one of {CHANGES}, got {change!r}")
    return depth, policy, hidden


def fit(y, columns):
    """Least squares ``y = X w`` with X = [columns..., 1]: (w, R^2)."""
    import torch

    x = torch.stack([*columns, torch.ones_like(y)], dim=-1).double()
    w = torch.linalg.lstsq(x, y.double().unsqueeze(-1)).solution.squeeze(-1)
    resid = y.double() - x @ w
    r2 = 1.0 - float(resid.var() / y.double().var().clamp(min=1e-12))
    return [float(v) for v in w], r2


def corr(a, b) -> float:
    import torch

    return float(torch.corrcoef(torch.stack([a.double(), b.double()]))[0, 1])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--student", required=True, help="a depth student's exported/policy.pt (or pretrained:student)")
    p.add_argument("--terrains", nargs="+", default=["hurdle", "step"])
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="cpu")
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)

    import torch

    from xp_engine import evaluate
    from xp_engine.contract import ANG_VEL_SCALE, DELTA_YAW
    from xp_engine.evaluation.courses import build_course
    from xp_engine.learning.student import GRU_HIDDEN, HIDDEN_DIM
    from xp_engine.pretrained import resolve
    from xp_engine.task.env import ParkourEnv
    from xp_engine.task.goals import gather_goals

    path = resolve(args.student)
    eargs = evaluate.parse_args(["--checkpoint", path, "--num-envs", str(args.num_envs), "--seconds",
                                 str(args.seconds), "--seed", str(args.seed), "--device", args.device,
                                 "--task", "parkour_student", "--quiet"])
    run = evaluate.read_policy_run(path, "parkour_student")
    net = torch.jit.load(path, map_location=args.device).eval()
    if not hasattr(net, "step"):
        p.error(f"--student {path!r}: not a depth student's export with the oracle-heading entry (step)")
    t0 = time.perf_counter()
    rec = {"depth": [], "policy": [], "hidden": [], "pred": [], "oracle": [], "yaw_rate": [], "goal_dist_m": []}
    per_terrain_frames = {}
    for terrain in args.terrains:
        cfg = evaluate.env_cfg_for("parkour_student", run, eargs, args.seconds)
        course = build_course(terrain, cfg.terrain, difficulties=eargs.difficulties,
                              lanes_per_difficulty=eargs.lanes, seed=args.seed)
        env = ParkourEnv(cfg, terrain=course.terrain)
        far_m, half_fov_rad = cfg.depth.far_m, 0.5 * math.radians(cfg.depth.fov_deg)
        n = env.num_envs
        hidden = torch.zeros(n, HIDDEN_DIM, device=env.device)
        obs = env.get_observations()
        frames = 0
        with torch.no_grad():
            for _ in range(max(1, round(args.seconds / env.step_dt))):
                fresh = obs["depth_fresh"]
                new = fresh.view(-1) > 0.5
                depth, policy = obs["depth"].clone(), obs["policy"].clone()
                h_in = hidden.clone()
                actions, h, yaw = net.step(depth, policy, h_in, fresh, True)
                if bool(new.any()):
                    goal, _ = gather_goals(env.task.goals_w, env.task.cur_goal_idx)
                    dist = torch.linalg.vector_norm(goal[:, :2] - env.sim.root_pos_w[:, :2], dim=-1)
                    for key, val in (("depth", depth), ("policy", policy), ("hidden", h_in), ("pred", yaw[:, 0]),
                                     ("oracle", policy[:, DELTA_YAW]),
                                     ("yaw_rate", policy[:, YAW_RATE_COL] / ANG_VEL_SCALE), ("goal_dist_m", dist)):
                        rec[key].append(val[new].cpu())
                    frames += int(new.sum())
                hidden.copy_(h)
                obs, _rew, _done, _extras = env.step(actions)
        per_terrain_frames[terrain] = frames
        del env
    data = {k: torch.cat(v) for k, v in rec.items()}
    pred, oracle, yaw_rate = data["pred"], data["oracle"], data["yaw_rate"]
    ones = torch.ones(len(pred), 1)
    with torch.no_grad():
        again = net.step(data["depth"], data["policy"], data["hidden"], ones, True)[2][:, 0]
        changes = {}
        for change in CHANGES:
            d, pol, hid = changed_inputs(change, data["depth"], data["policy"], data["hidden"], GRU_HIDDEN,
                                         net.policy_mean)
            out = net.step(d, pol, hid, ones, True)[2][:, 0]
            changes[change] = {"mean_abs_change_rad": float((out - pred).abs().mean()), "std_rad": float(out.std()),
                               "corr_with_oracle": corr(out, oracle),
                               "corr_with_unchanged": corr(out, pred)}
    in_view = (data["goal_dist_m"] <= far_m) & (oracle.abs() <= half_fov_rad)
    split = {}
    for name, m in (("in_view", in_view), ("out_of_view", ~in_view)):
        split[name] = {"frames": int(m.sum()), "mean_abs_error_rad": float((pred[m] - oracle[m]).abs().mean()),
                       "corr_with_oracle": corr(pred[m], oracle[m]) if int(m.sum()) > 2 else float("nan")}
    w_pred, r2_pred = fit(pred, [oracle, yaw_rate])
    w_orc, r2_orc = fit(oracle, [yaw_rate])
    out = {"bench": "heading_probe", "device": args.device, "hardware": evaluate.hardware_name(args.device),
           "commit": evaluate.source_commit(), "host": platform.node(), "student": str(path),
           "terrains": list(args.terrains), "num_envs": args.num_envs, "seconds": args.seconds, "seed": args.seed,
           "frames": per_terrain_frames, "wall_s": time.perf_counter() - t0, "date": time.strftime("%Y-%m-%d"),
           "check": {"recomputed_equals_recorded": float((again - pred).abs().max()) < 1e-4},
           "prediction": {"std_rad": float(pred.std()), "mean_abs_error_rad": float((pred - oracle).abs().mean()),
                          "corr_with_oracle": corr(pred, oracle), "corr_with_yaw_rate": corr(pred, yaw_rate)},
           "oracle": {"std_rad": float(oracle.std()), "corr_with_yaw_rate": corr(oracle, yaw_rate)},
           "fit_prediction": {"oracle": w_pred[0], "yaw_rate_s": w_pred[1], "offset_rad": w_pred[2], "r2": r2_pred},
           "fit_oracle": {"yaw_rate_s": w_orc[0], "offset_rad": w_orc[1], "r2": r2_orc},
           "view": {"far_m": far_m, "half_fov_rad": half_fov_rad, "in_view_frac": float(in_view.float().mean()),
                    **split},
           "changes": changes}
    from _common import emit_json

    emit_json(out, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
