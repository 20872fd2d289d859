"""Contact census of a policy on an evaluation course: the solver's active contacts by robot link and terrain shape.

    python benchmarks/contact_census.py --checkpoint pretrained:teacher@deploy --terrain step --difficulties 0.25 0.5 \
        --contact-path mujoco --num-envs 16 --seconds 10 --device cpu --out census.json

The policy drives the course as ``xp_engine.evaluate`` runs it; before every policy step the MuJoCo contacts the
solver used (``mjw_data.contact``: the probes' contacts as converted for it, or MuJoCo Warp's own) are read and
each penetrating one (distance < 0) is filed under its robot link class (toe, calf, thigh, trunk) and its terrain
shape (heightfield or wall box). Per class: contacts per policy step over all robots, the share of steps with
any, the penetration depth (mean, p95, max), and for the contacts deeper than ``--deep-m`` the share whose normal
points down (pushing the link into the ground) and the share whose contact point lies above the heightfield's
surface at its xy. Host-side reads every step: a diagnostic, not a speed benchmark.
"""

from __future__ import annotations

import argparse
import collections
import json

import numpy as np

LINK_CLASSES = (("toe", "toe"), ("foot", "toe"), ("lower", "calf"), ("calf", "calf"), ("upper", "thigh"),
                ("thigh", "thigh"), ("hip", "hip"), ("trunk", "trunk"), ("base", "trunk"))


def link_class(body_label: str) -> str:
    """The class of a robot body label (``a1/FR_lower`` -> ``calf``), or the label itself when none matches."""
    name = body_label.lower().rsplit("/", 1)[-1]
    for key, cls in LINK_CLASSES:
        if key in name:
            return cls
    return name


def summarize(per_step: dict, contacts: dict, deep_m: float) -> dict:
    """The census from ``per_step`` {class: [contacts per policy step]} and ``contacts`` {(class, terrain):
    [(depth m, normal z, height above the heightfield m)]} (module doc)."""
    out = {"per_step": {}, "contacts": {}}
    for cls, counts in sorted(per_step.items()):
        c = np.asarray(counts, float)
        out["per_step"][cls] = {"mean": float(c.mean()), "steps_with_any": float((c > 0).mean())}
    for (cls, terrain), rows in sorted(contacts.items()):
        a = np.asarray(rows, float).reshape(-1, 3)
        deep = a[a[:, 0] > deep_m]
        out["contacts"][f"{cls}/{terrain}"] = {
            "n": int(len(a)), "depth_mean_m": float(a[:, 0].mean()), "depth_p95_m": float(np.percentile(a[:, 0], 95)),
            "depth_max_m": float(a[:, 0].max()), "deep_n": int(len(deep)),
            "deep_normal_down_frac": float((deep[:, 1] < 0).mean()) if len(deep) else None,
            "deep_above_surface_frac": float((deep[:, 2] > 0).mean()) if len(deep) else None}
    return out


def census_policy(per_step: dict, contacts: dict):
    """A ``make_policy`` for ``xp_engine.evaluate.main`` that files the solver's contacts before each step."""
    from xp_engine.evaluate import load_eval_policy

    def make_policy(path, env, run):
        import newton

        policy = load_eval_policy(path, env, run)
        model, solver = env.sim.model, env.sim.solver
        labels = list(model.body_label) if hasattr(model, "body_label") else list(model.body_key)
        body, kind = model.shape_body.numpy(), model.shape_type.numpy()
        geom_shape = solver.mjc_geom_to_newton_shape.numpy()
        classes = sorted({cls for _, cls in LINK_CLASSES})

        def step(obs):
            d = solver.mjw_data
            n = int(d.nacon.numpy()[0])
            geom, dist = d.contact.geom.numpy()[:n], d.contact.dist.numpy()[:n]
            pos, frame, world = d.contact.pos.numpy()[:n], d.contact.frame.numpy()[:n], d.contact.worldid.numpy()[:n]
            count = collections.Counter()
            for (g1, g2), depth, p, f, w in zip(geom, -dist, pos, frame, world):
                s1, s2 = geom_shape[w, g1], geom_shape[w, g2]
                robot1, robot2 = s1 >= 0 and body[s1] >= 0, s2 >= 0 and body[s2] >= 0
                if depth <= 0 or robot1 == robot2:
                    continue  # separated, or no robot-terrain pair
                rob, ter = (s1, s2) if robot1 else (s2, s1)
                normal_z = float(f[0][2]) if robot2 else -float(f[0][2])  # from the terrain towards the link
                cls = link_class(labels[body[rob]])
                terrain = "hfield" if int(kind[ter]) == int(newton.GeoType.HFIELD) else "box"
                surface = float(np.asarray(env.terrain.height_at(np.array([[p[0], p[1]]], np.float64))).ravel()[0])
                count[cls] += 1
                contacts[(cls, terrain)].append((float(depth), normal_z, float(p[2]) - surface))
            for cls in classes:
                per_step[cls].append(count[cls])
            return policy(obs)

        if hasattr(policy, "reset"):
            step.reset = policy.reset
        return step

    return make_policy


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", default="pretrained:teacher@deploy")
    p.add_argument("--terrain", default="step")
    p.add_argument("--difficulties", type=float, nargs="+", default=[0.25, 0.5])
    p.add_argument("--contact-path", default="mujoco")
    p.add_argument("--sim-arg", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--device", default="cpu")
    p.add_argument("--deep-m", type=float, default=0.03, help="depth [m] past which a contact counts as deep")
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    import time

    from xp_engine import evaluate
    from xp_engine.evaluate import run_record

    t0 = time.perf_counter()
    per_step, contacts = collections.defaultdict(list), collections.defaultdict(list)
    eval_out = (args.out or "census.json").rsplit(".", 1)[0] + "_eval"
    argv_eval = ["--checkpoint", args.checkpoint, "--num-envs", str(args.num_envs), "--seconds", str(args.seconds),
                 "--device", args.device, "--terrains", args.terrain, "--difficulties",
                 *[str(d) for d in args.difficulties], "--contact-path", args.contact_path, "--out", eval_out,
                 "--quiet", *[a for kv in args.sim_arg for a in ("--sim-arg", kv)]]
    if evaluate.main(argv_eval, make_policy=census_policy(per_step, contacts)) != 0:
        return 2
    steps = len(next(iter(per_step.values()), []))
    if steps == 0:
        raise SystemExit("contact_census: no policy step was recorded")
    record = {"bench": "contact_census", "argv": vars(args), "policy_steps": steps,
              **run_record(args.device, time.perf_counter() - t0), **summarize(per_step, contacts, args.deep_m)}
    text = json.dumps(record, indent=1)
    print(text)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
