"""Distillation recipes compared on one fixed set of windows: what each update rule learns per replay.

    python benchmarks/distill_recipes.py --device cpu --num-envs 16 --windows 5 --epochs 10 --out recipes.json

Windows of ``--steps`` env steps are collected once on ``parkour_student`` with the shipped teacher driving the
robots (``pretrained:teacher``, or ``--teacher CKPT``) and labelling every step, as DAgger stores them. The last
window is held out. Each recipe starts from the same student (the teacher's actor copied, the depth encoder at the
same random init) and replays the training windows ``--epochs`` times (the same replay work for every recipe: a
window's replay costs the same whether it ends in one gradient step or in several), each window from a zero
hidden state. After every epoch the held-out window is replayed without gradients: mean action error ||a_t -
a_s||, heading error ||yaw_oracle - yaw_pred|| on the frame steps, and the depth latent's distance to the
teacher's scan latent; and on the frame steps how the predicted delta_yaw goes with the waypoints' delta_yaw and
with the body yaw rate (correlations, and the least-squares slope on the yaw rate, ``heading_probe.py``'s
``fit_prediction``). Recipes: ``reference`` (one step per window, actions and heading), ``chunks`` (5 steps per
window), ``latent`` (+ the latent loss), ``chunks+latent``, ``chunks+blind`` (5 steps, the depth encoder blind to
the yaw rate: ``StudentCfg.encoder_proprio="no_yaw_rate"``), ``chunks+attitude`` (its encoder sees roll and pitch
only), ``chunks+heading5`` (5 steps, the heading term weighted 5). Prints and writes one JSON object.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

FROZEN = 10 ** 9
RECIPES = {"reference": (1, 0.0, "all", 1.0, 0), "chunks": (5, 0.0, "all", 1.0, 0), "latent": (1, 1.0, "all", 1.0, 0),
           "chunks+latent": (5, 1.0, "all", 1.0, 0), "chunks+blind": (5, 0.0, "no_yaw_rate", 1.0, 0),
           "chunks+attitude": (5, 0.0, "attitude", 1.0, 0), "chunks+heading5": (5, 0.0, "all", 5.0, 0),
           "chunks+frozen": (5, 0.0, "all", 1.0, FROZEN), "chunks+frozen+latent": (5, 1.0, "all", 1.0, FROZEN)}
"""name: (updates_per_window, latent_loss_coef, encoder_proprio, yaw_loss_coef, freeze_actor_updates)."""


def action_floors(teacher, train_windows: list[dict], held: dict) -> dict:
    """Reference levels of the held-out action error ||a_teacher - a||, the teacher's actions recomputed on the
    held-out window with one input replaced: its scan latent by the mean scan latent over the training windows
    (``blind_mean_latent``: what a depth latent that reads nothing of the frame can reach), by zeros
    (``zero_latent``), or its true priv_explicit by its estimator's (``estimated_velocity``: what remains with a
    perfect depth latent, the student's velocity slots being the estimator's). ``label_check``: unchanged (0)."""
    import torch

    from xp_engine.learning.distill import teacher_actions

    with torch.no_grad():
        scans = [teacher.scan_encoder(teacher.split(w["obs"][t])["scandots"])
                 for w in train_windows for t in range(w["labels"].shape[0])]
        mean_scan = torch.cat(scans).mean(0, keepdim=True)
        sums = {"label_check": 0.0, "blind_mean_latent": 0.0, "zero_latent": 0.0, "estimated_velocity": 0.0}
        steps = held["labels"].shape[0]
        for t in range(steps):
            obs, label = held["obs"][t], held["labels"][t]
            scan = teacher.scan_encoder(teacher.split(obs)["scandots"])
            for key, a in (("label_check", teacher_actions(teacher, obs)),
                           ("blind_mean_latent", teacher_actions(teacher, obs, mean_scan.expand_as(scan))),
                           ("zero_latent", teacher_actions(teacher, obs, torch.zeros_like(scan))),
                           ("estimated_velocity", teacher_actions(teacher, obs, use_estimator=True))):
                sums[key] += float(torch.linalg.vector_norm(a - label, dim=-1).mean())
    return {k: v / steps for k, v in sums.items()}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default="cpu")
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--steps", type=int, default=120)
    p.add_argument("--windows", type=int, default=5, help="windows collected; the last is held out")
    p.add_argument("--epochs", type=int, default=10)
    p.add_argument("--teacher", default="pretrained")
    p.add_argument("--recipes", nargs="+", default=list(RECIPES), choices=list(RECIPES))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    if args.windows < 2:
        p.error("--windows must be >= 2 (one is held out)")

    import torch

    from xp_engine import train
    from xp_engine.learning.distill import StudentCfg, StudentRunner, student_meta
    from xp_engine.learning.runner import read_checkpoint
    from xp_engine.pretrained import resolve
    from xp_engine.task.env import ParkourEnv
    from xp_engine.task.env_cfg import ENV_PRESETS
    from xp_engine.train_student import depth_layout

    torch.manual_seed(args.seed)
    task = "parkour_student"
    env_cfg = ENV_PRESETS[task](num_envs=args.num_envs, device=args.device)
    teacher_ckpt = read_checkpoint(resolve(args.teacher))
    env = ParkourEnv(env_cfg)
    layout = {**train.expected_obs_layout(env_cfg), **depth_layout(env_cfg)}

    def make_runner(updates: int, latent: float, encoder: str = "all", yaw_coef: float = 1.0,
                    freeze: int = 0) -> StudentRunner:
        cfg = StudentCfg(num_steps_per_env=args.steps, updates_per_window=updates, latent_loss_coef=latent,
                         encoder_proprio=encoder, yaw_loss_coef=yaw_coef, freeze_actor_updates=freeze)
        runner = StudentRunner(env, cfg, log_dir=None, device=str(env.device),
                               meta=student_meta(layout, cfg, task, "parkour_teacher"))
        runner.load_teacher(teacher_ckpt)
        runner.alg.train_mode()
        return runner

    # ---- collect: the teacher drives, the storage holds what DAgger stores
    torch.manual_seed(args.seed)
    collector = make_runner(1, 0.0)
    alg = collector.alg
    windows = []
    obs = env.get_observations()
    t0 = time.perf_counter()
    with torch.inference_mode():
        for _ in range(args.windows):
            for _ in range(args.steps):
                alg.act(obs)
                obs, rew, dones, extras = env.step(alg.transition.privileged_actions)
                alg.process_env_step(obs, rew, dones, extras)
            st = alg.storage
            windows.append({"obs": st.observations.clone(), "labels": st.privileged_actions.clone(),
                            "dones": st.dones.clone(), "fresh": list(alg._fresh_log)})
            st.clear()
    collect_s = time.perf_counter() - t0
    train_w, held = windows[:-1], windows[-1]
    init_state = {k: v.clone() for k, v in collector.alg._raw_student.state_dict().items()}

    def load_window(a, w) -> None:
        st = a.storage
        st.observations.copy_(w["obs"])
        st.privileged_actions.copy_(w["labels"])
        st.dones.copy_(w["dones"])
        st.step = args.steps
        a._fresh_log = list(w["fresh"])
        a._h0 = None

    def heading_stats(a) -> dict:
        """The held-out window replayed without gradients: the prediction against the oracle and the yaw rate."""
        from heading_probe import YAW_RATE_COL, corr, fit

        from xp_engine.contract import ANG_VEL_SCALE, DELTA_YAW

        s = a._raw_student
        s.reset()
        preds, oracles, rates = [], [], []
        with torch.no_grad():
            for t in range(args.steps):
                o = held["obs"][t]
                s.frame_hint = held["fresh"][t]
                s(o)
                s.frame_hint = None
                if held["fresh"][t]:
                    preds.append(s.yaw_pred[:, 0].clone())
                    oracles.append(o["policy"][:, DELTA_YAW].clone())
                    rates.append(o["policy"][:, YAW_RATE_COL] / ANG_VEL_SCALE)
                s.reset(held["dones"][t].view(-1))
        pred, oracle, rate = torch.cat(preds), torch.cat(oracles), torch.cat(rates)
        (w_oracle, w_rate, _), r2 = fit(pred, [oracle, rate])
        s.reset()
        return {"pred_corr_oracle": corr(pred, oracle), "pred_corr_yaw_rate": corr(pred, rate),
                "pred_slope_yaw_rate_s": w_rate, "pred_slope_oracle": w_oracle, "fit_r2": r2,
                "oracle_corr_yaw_rate": corr(oracle, rate)}

    def held_out(a) -> dict:
        load_window(a, held)
        a._raw_student.reset()
        with torch.no_grad():
            _, act, yaw, lat = a.replay_loss(0, args.steps)
        a.storage.clear()
        return {"action_error": float(act), "heading_error_rad": float(yaw), "latent_error": float(lat),
                **heading_stats(a)}

    floors = action_floors(collector.alg._raw_teacher, train_w, held)
    print(json.dumps({"floors": floors}), flush=True)
    results = {}
    for name in args.recipes:
        updates, latent, encoder, yaw_coef, freeze = RECIPES[name]
        runner = make_runner(updates, latent, encoder, yaw_coef, freeze)
        a = runner.alg
        a._raw_student.load_state_dict(init_state)
        curve = []
        t1 = time.perf_counter()
        for epoch in range(args.epochs + 1):
            a.latent_loss_coef = 1.0  # held-out: always measured
            curve.append({"epoch": epoch, "gradient_steps": epoch * len(train_w) * updates, **held_out(a)})
            if epoch == args.epochs:
                break
            a.latent_loss_coef = latent
            for w in train_w:
                load_window(a, w)
                a._raw_student.reset()
                a.update()
        results[name] = {"updates_per_window": updates, "latent_loss_coef": latent, "encoder_proprio": encoder,
                         "yaw_loss_coef": yaw_coef, "actor_frozen": freeze > 0,
                         "curve": curve,
                         "train_s": time.perf_counter() - t1}
        print(json.dumps({"recipe": name, **curve[-1]}), flush=True)
    out = {"bench": "distill_recipes", "device": args.device, "host": platform.node(), "task": task,
           "teacher": args.teacher, "num_envs": args.num_envs, "steps": args.steps, "train_windows": len(train_w),
           "epochs": args.epochs, "seed": args.seed, "collect_s": collect_s,
           "check": {"labels_finite": bool(all(torch.isfinite(w["labels"]).all() for w in windows)),
                     "frames_per_window": [sum(w["fresh"]) for w in windows]},
           "floors": floors, "recipes": results, "date": time.strftime("%Y-%m-%d")}
    from _common import emit_json

    emit_json(out, args.out, printed={k: v for k, v in out.items() if k != "recipes"})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
