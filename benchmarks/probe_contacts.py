"""The probe-contact kernel alone: microseconds per detection with the reference mesh's walls and with ramps.

    python benchmarks/probe_contacts.py --device cuda:0 --num-envs 4096 --out probe_contacts.json
    python benchmarks/probe_contacts.py --device cpu --num-envs 16 --reps 3

A ``PhysicsCore`` of A1s on the default parkour map (spawned as ``physics.py`` spawns them: clear of obstacles and
lifted) trots for ``--steps`` policy steps, so the probes sit where walking robots put them; then one detection
(``ProbeContacts.collide`` of the current state: begin, probe kernel, count clamp) is timed for the core's own
probe contacts (``SimCfg.terrain_walls``, on by default) and for a second ``ProbeContacts`` of the same model
without walls (ramps), through a captured graph on CUDA, warm-up excluded. Workload check: both find contacts
(feet on the ground), and on flat ground they agree, so the two contact counts are close.
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import numpy as np  # noqa: E402

from _common import device_info, time_warp, write_json  # noqa: E402


def time_collide(pc, state, device: str, reps: int) -> float:
    """Microseconds per ``pc.collide(state)``, through a captured graph on CUDA (module load excluded)."""
    pc.collide(state)
    return time_warp(lambda: pc.collide(state), device, reps, graph=device.startswith("cuda"))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default=None, help="warp device (default: cuda:0 if present, else cpu)")
    p.add_argument("--num-envs", type=int, default=4096)
    p.add_argument("--steps", type=int, default=25, help="policy steps of scripted trot before the timing")
    p.add_argument("--reps", type=int, default=None, help="timed detections (default 1000 on CUDA, 5 on a CPU)")
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)

    import torch
    import warp as wp

    from physics import spawn_on_map
    from xp_engine.sim import SimCfg
    from xp_engine.sim.gaits import trot_targets
    from xp_engine.sim.physics import PhysicsCore
    from xp_engine.sim.probe_contacts import ProbeContacts
    from xp_engine.terrain import generate_terrain
    from xp_engine.terrain.config import default_terrain_cfg

    device = args.device or ("cuda:0" if wp.is_cuda_available() else "cpu")
    reps = args.reps or (1000 if device.startswith("cuda") else 5)
    n = int(args.num_envs)
    if n < 1:
        p.error(f"--num-envs must be >= 1, got {n}")
    terrain = generate_terrain(default_terrain_cfg())
    cfg = SimCfg(num_envs=n, device=device, contact_path="probes")
    core = PhysicsCore(cfg, terrain=terrain,
                       spawn_xyz_m=spawn_on_map(terrain, n, np.random.default_rng(0), cfg.init_height_m))
    default = core.reset_joint_pos.clone()
    for k in range(args.steps):
        trot_targets(k * cfg.policy_dt_s, default, out=core.joint_pos_target)
        core.step()
    walls = core.probe_contacts
    ramps = ProbeContacts(core.model, terrain, walls.contacts.rigid_contact_max, cfg.contact_gap_m, n, device,
                          max_per_world=walls.max_per_world, walls=False)
    records = []
    for name, pc in (("walls", walls), ("ramps", ramps)):
        us = time_collide(pc, core.state_0, device, reps)
        contacts = int(pc.contacts.rigid_contact_count.numpy()[0])
        records.append({"bench": "probe_contacts", "terrain_contacts": name, "num_envs": n,
                        "probes": int(pc.probes["shape"].shape[0]), "reps": reps, "us_per_detection": us,
                        "contacts_per_env": contacts / n})
    standing = float((core.root_pos_w[:, 2] - torch.as_tensor(terrain.height_at(core.root_pos_w[:, :2].cpu().numpy()),
                                                               device=core.torch_device) > 0.15).float().mean())
    c_walls, c_ramps = (r["contacts_per_env"] for r in records)
    ok = c_walls > 1.0 and c_ramps > 1.0 and abs(c_walls - c_ramps) <= 0.25 * max(c_walls, c_ramps)
    for r in records:
        r["check"] = {"ok": ok, "standing_fraction": standing, "walls_over_ramps": records[0]["us_per_detection"] /
                      records[1]["us_per_detection"]}
    write_json(records, {**device_info(device), "command": " ".join(sys.argv)}, args.out)
    if not ok:
        print(f"workload check failed: contacts per env {c_walls:.2f} (walls) vs {c_ramps:.2f} (ramps)")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
