"""PD mode comparison: random joint targets (+-0.5 rad) switching every policy step, 4 envs, 2 s; JSON out.

    python benchmarks/pd_modes.py > pd_modes.json
"""
import json

import torch

from xp_engine.sim import SimCfg
from xp_engine.sim.gaits import random_targets
from xp_engine.sim.physics import PhysicsCore

out = {}
for mode in ("torque", "drive"):
    core = PhysicsCore(SimCfg(num_envs=4, device="cpu", pd_mode=mode))
    g = torch.Generator().manual_seed(0)
    default = core.reset_joint_pos.clone()
    qd_prev = core.joint_vel.clone()
    jerk, peak, track = 0.0, 0.0, 0.0
    for k in range(100):
        random_targets(default, g, scale_rad=0.5, out=core.joint_pos_target)
        tgt = core.joint_pos_target.clone()
        core.step()
        jerk += float((core.joint_vel - qd_prev).abs().mean())
        qd_prev = core.joint_vel.clone()
        peak = max(peak, float(core.joint_vel.abs().max()))
        track += float((core.joint_pos - tgt).abs().mean())
    out[mode] = {"mean_abs_dqd_per_step": jerk / 100, "peak_abs_qd": peak, "mean_tracking_err_rad": track / 100,
                 "trunk_z": [round(float(z), 3) for z in core.root_pos_w[:, 2]],
                 "finite": bool(torch.isfinite(core.joint_qd_all).all())}
print(json.dumps(out))
