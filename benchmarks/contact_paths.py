"""Contact-path check: MuJoCo's heightfield contacts vs Newton's CollisionPipeline, on the two hard cases.

1. ``box``: A1s standing on a 0.5 m box top (5 cm heightfield) for 1.5 s: trunk clearance above the top, lowest
   toe centre relative to the top (a sinking toe reads below +0.02 m, its radius), overflowing substeps.
2. ``step``: A1s trotting in place while a 60 N forward force on the trunk drags them over a sharp 0.2 m step
   (3 s): forward progress, the lowest toe clearance over the terrain under it (sink), whether every robot got
   its trunk past the edge (snag), overflowing substeps.

    python benchmarks/contact_paths.py --device cpu --out contact_paths.json
    python benchmarks/contact_paths.py --paths newton newton:4:0.02   # PATH[:COLLIDE_EVERY[:GAP_M]]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import numpy as np  # noqa: E402
import torch  # noqa: E402
import warp as wp  # noqa: E402

from _common import device_info, write_json  # noqa: E402


def _map(kind: str, cell_m: float):
    from xp_engine.terrain.map import TerrainMap, flat_map

    tm = flat_map(size_m=8.0, cell_m=cell_m)
    h = tm.heights_m.copy()
    xs = tm.origin_xy_m[0] + np.arange(h.shape[0]) * cell_m
    ys = tm.origin_xy_m[1] + np.arange(h.shape[1]) * cell_m
    if kind == "box":
        h[np.ix_(np.abs(xs) <= 0.6, np.abs(ys) <= 0.6)] = 0.5
    else:
        h[xs >= 0.35, :] = 0.2
    del ys
    return TerrainMap(heights_m=h, cell_m=cell_m, origin_xy_m=tm.origin_xy_m, border_m=0.0, sub_size_m=tm.sub_size_m,
                      spawn_xyz_m=tm.spawn_xyz_m, goals_xyz_m=tm.goals_xyz_m, type_ids=tm.type_ids,
                      difficulty=tm.difficulty)


def run(variant: str, kind: str, n: int, device: str, cell_m: float) -> dict:
    from xp_engine.sim import SimCfg
    from xp_engine.sim.gaits import trot_targets
    from xp_engine.sim.physics import PhysicsCore

    path, every, gap = _variant(variant)
    tm = _map(kind, cell_m)
    y = (np.arange(n) - (n - 1) / 2) * 0.6
    spawn = np.stack([np.zeros(n) if kind == "box" else np.full(n, -0.3), y, np.full(n, 0.5 if kind == "box" else 0.0)],
                     axis=1)
    core = PhysicsCore(SimCfg(num_envs=n, device=device, contact_path=path, collide_every_substeps=every,
                              contact_gap_m=gap), terrain=tm, spawn_xyz_m=spawn)
    default = core.reset_joint_pos.clone()
    steps = 75 if kind == "box" else 150
    if kind == "step":  # forward drag: world force on the trunk COM through the free joint's generalized force
        jf = wp.to_torch(core.control.joint_f).view(n, core.dofs_per_env)
        jf[:, 0] = 60.0
    x0 = core.root_pos_w[:, 0].clone()
    min_toe = torch.full((n,), 1e9, device=core.torch_device)
    t0 = time.perf_counter()
    for k in range(steps):
        if kind == "step":
            trot_targets(k * core.cfg.policy_dt_s, default, thigh_amp_rad=0.7, calf_amp_rad=1.1,
                             out=core.joint_pos_target)
        core.step()
        feet = core.foot_pos_w
        xy = feet[..., :2].cpu().numpy()
        # conservative ground under a toe: the lowest of its cell and the 8 around it (a toe beside an edge is
        # not "sunk" into the higher side)
        ground = np.min([tm.height_at(xy + np.array([dx, dy]) * cell_m) for dx in (-1, 0, 1) for dy in (-1, 0, 1)],
                        axis=0)
        ground = torch.as_tensor(ground, device=feet.device)
        min_toe = torch.minimum(min_toe, (feet[..., 2] - ground).min(dim=1).values)
    wall = time.perf_counter() - t0
    rec = {"bench": "contact_paths", "contact_path": path, "collide_every_substeps": every, "contact_gap_m": gap,
           "case": kind, "cell_m": cell_m, "num_envs": n,
           "seconds_simulated": steps * core.cfg.policy_dt_s, "ms_per_policy_step": 1e3 * wall / steps,
           "min_toe_clearance_m": float(min_toe.min()), "overflow_substeps": int(core.overflow_count.sum())}
    if kind == "box":
        rec["trunk_above_top_m"] = [round(float(z) - 0.5, 4) for z in core.root_pos_w[:, 2]]
    else:
        rec["progress_m"] = [round(float(d), 3) for d in core.root_pos_w[:, 0] - x0]
        up = (core.root_pos_w[:, 0] > 0.35) & (core.root_pos_w[:, 2] > 0.2 + 0.15)
        rec["climbed_fraction"] = float(up.float().mean())
        rec["trunk_height_over_top_m"] = [round(float(z) - 0.2, 3) for z in core.root_pos_w[:, 2]]
    return rec


def _variant(text: str) -> tuple[str, int, float]:
    """``PATH[:COLLIDE_EVERY[:GAP_M]]``, e.g. ``newton:4:0.02``."""
    from xp_engine.sim import SimCfg

    parts = text.split(":")
    base = SimCfg()
    try:
        every = int(parts[1]) if len(parts) > 1 else base.collide_every_substeps
        gap = float(parts[2]) if len(parts) > 2 else base.contact_gap_m
    except ValueError:
        raise SystemExit(f"--paths {text!r}: expected PATH[:COLLIDE_EVERY[:GAP_M]], e.g. newton:4:0.02") from None
    return parts[0], every, gap


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--device", default="cpu")
    p.add_argument("--num-envs", type=int, default=2)
    p.add_argument("--cell", type=float, default=0.05)
    p.add_argument("--paths", nargs="+", default=["mujoco", "newton"])
    p.add_argument("--out", default=None)
    a = p.parse_args()
    recs = [run(path, kind, a.num_envs, a.device, a.cell) for path in a.paths for kind in ("box", "step")]
    write_json(recs, device_info(a.device), a.out)


if __name__ == "__main__":
    main()
