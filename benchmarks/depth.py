"""Depth-camera throughput: Warp DDA raycaster (terrain-only and with self hits) vs a naive torch ray march.

    python benchmarks/depth.py --device cuda:0 --num-envs 1024 4096 8192 --out depth.json [--mesh]

For each env count, A1s stand on random sub-terrains of the map (default: the full default training map of
``generate_terrain``, 3800 x 3400 cells), heading forward, a quarter of them with a front leg raised into view.
Timed, each as a CUDA-graph replay on CUDA (eager on CPU):
- ``DepthCamera.render`` (raycast + crop/clip/resize/normalise) and the raycast alone, terrain-only and with self
  hits (the two-level DDA, the default);
- the cell DDA without block skipping (terrain-only), for comparison;
- a full ``step`` cycle of k steps (one render, k - 1 idle steps);
- with ``--mesh``: ``wp.mesh_query_ray`` over a BVH of the column mesh (the alternative representation);
- a batched torch fixed-step ray march over the height grid with the same rays (the baseline).
Warm-up and JIT are excluded (JIT reported apart). Workload check: the terrain must be hit by a fair share of the
rays, and the torch march must agree with the DDA on most pixels. Prints one JSON line per metric and writes
everything to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time

import numpy as np
import torch
import warp as wp
import depth_mesh
from depth_mesh import render_depth_mesh_kernel, terrain_column_mesh

from xp_engine.kernels.height_grid import shared_height_grid
from xp_engine.raycast import dda, postprocess, render, schedule, shapes
from xp_engine.raycast.camera import DepthCamera
from xp_engine.raycast.config import DepthCameraCfg
from xp_engine.raycast.demo_robot import A1_BODIES_PER_ENV, STAND_HEIGHT_M, a1_body_q, a1_demo_shapes
from xp_engine.raycast.demo_robot import raised_front_leg_joints
from xp_engine.terrain.map import TerrainMap

MARCH_STEP_M = 0.025
"""Step of the torch ray march along the z-depth [m] (half a 5 cm cell)."""
AGREE_TOL_M = 0.05
"""DDA and march count as agreeing on a pixel within this depth difference [m] (march step x ~1.4 + margin)."""
MIN_AGREE_FRAC = 0.95
MIN_HIT_FRAC = 0.2


def load_terrain(preset: str) -> TerrainMap:
    """The map named by a ``xp_engine.terrain.config.PRESETS`` key."""
    from xp_engine.terrain.config import PRESETS
    from xp_engine.terrain.generate import generate_terrain

    return generate_terrain(PRESETS[preset]())


def place_robots(terrain: TerrainMap, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """N standing A1s on random sub-terrains: body_q [N * 13, 7] float32 and pitch [N] [rad] ~ U(-5, 5) deg."""
    rng = np.random.default_rng(seed)
    rows = rng.integers(0, terrain.num_rows, n)
    cols = rng.integers(0, terrain.num_cols, n)
    spawn = terrain.spawn_xyz_m[rows, cols].astype(np.float64)
    xy = spawn[:, :2] + np.stack([rng.uniform(0.0, 0.8 * terrain.sub_size_m[0], n), rng.uniform(-0.3, 0.3, n)], -1)
    offsets = np.array([(dx, dy) for dx in (-0.25, 0.0, 0.25) for dy in (-0.15, 0.0, 0.15)])
    ground = terrain.height_at(xy[:, None, :] + offsets[None]).max(axis=1)
    trunk = np.column_stack([xy, ground + STAND_HEIGHT_M])
    yaw = rng.uniform(-0.3, 0.3, n)
    joints = raised_front_leg_joints(n)
    stand = rng.random(n) >= 0.25
    joints[stand, 0] = (-0.1, 0.8, -1.5)
    pitch = np.radians(rng.uniform(-5.0, 5.0, n))
    return a1_body_q(trunk, yaw, joints), pitch


def torch_march_depth(
    body_q: torch.Tensor, pitch: torch.Tensor, heights: torch.Tensor, terrain: TerrainMap, cfg: DepthCameraCfg,
    chunk_envs: int = 1024,
) -> torch.Tensor:
    """Naive baseline: same pixel rays, fixed-step march in z-depth, nearest-cell height lookup -> [N, H, W] [m]."""
    n = pitch.shape[0]
    dev = body_q.device
    f = cfg.focal_px
    cols = torch.arange(cfg.width, device=dev, dtype=torch.float32) + 0.5
    rows = torch.arange(cfg.height, device=dev, dtype=torch.float32) + 0.5
    a = ((0.5 * cfg.width - cols) / f)[None, None, :].expand(1, cfg.height, cfg.width)
    b = ((0.5 * cfg.height - rows) / f)[None, :, None].expand(1, cfg.height, cfg.width)
    mount = torch.tensor(cfg.mount_pos_b, device=dev, dtype=torch.float32)
    steps = torch.arange(1, math.ceil(cfg.far_m / MARCH_STEP_M) + 1, device=dev, dtype=torch.float32)
    steps = steps * MARCH_STEP_M
    nx, ny = heights.shape
    out = torch.empty(n, cfg.height, cfg.width, device=dev)
    trunk = body_q.view(n, A1_BODIES_PER_ENV, 7)[:, 0]
    for lo in range(0, n, chunk_envs):
        hi = min(n, lo + chunk_envs)
        p, q = trunk[lo:hi, :3], trunk[lo:hi, 3:]
        cp, sp = torch.cos(pitch[lo:hi])[:, None, None], torch.sin(pitch[lo:hi])[:, None, None]
        d_b = torch.stack([cp + sp * b, a.expand(hi - lo, -1, -1), -sp + cp * b], -1)  # [n, H, W, 3]
        u, w = q[:, None, None, :3], q[:, None, None, 3:]
        t = 2.0 * torch.cross(u.expand_as(d_b), d_b, dim=-1)
        d_w = d_b + w * t + torch.cross(u.expand_as(d_b), t, dim=-1)
        m = mount.expand(hi - lo, 3)
        tm = 2.0 * torch.cross(q[:, :3], m, dim=-1)
        o_w = (p + m + q[:, 3:] * tm + torch.cross(q[:, :3], tm, dim=-1))[:, None, None, :]
        depth = torch.full(d_w.shape[:3], cfg.far_m, device=dev)
        found = torch.zeros(d_w.shape[:3], dtype=torch.bool, device=dev)
        for s in steps:
            pos = o_w + s * d_w
            i = torch.round((pos[..., 0] - terrain.origin_xy_m[0]) / terrain.cell_m).long()
            j = torch.round((pos[..., 1] - terrain.origin_xy_m[1]) / terrain.cell_m).long()
            inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
            h = heights[i.clamp(0, nx - 1), j.clamp(0, ny - 1)]
            hit = inside & (pos[..., 2] <= h) & ~found
            depth = torch.where(hit, s, depth)
            found |= hit
        out[lo:hi] = depth
    return out


class Timer:
    """Wall time of ``repeat`` calls of ``fn`` after ``warmup`` calls, with device syncs around the timed block."""

    def __init__(self, device: wp.context.Device, warmup: int, repeat: int) -> None:
        self.device, self.warmup, self.repeat = device, warmup, repeat

    def __call__(self, fn) -> float:
        for _ in range(self.warmup):
            fn()
        wp.synchronize_device(self.device)
        start = time.perf_counter()
        for _ in range(self.repeat):
            fn()
        wp.synchronize_device(self.device)
        return (time.perf_counter() - start) / self.repeat


def captured(device: wp.context.Device, fn):
    """``fn`` as a CUDA-graph replay on CUDA (after one eager warm-up call), else ``fn`` itself."""
    fn()
    if not device.is_cuda:
        return fn
    with wp.ScopedCapture(device=device) as capture:
        fn()
    graph = capture.graph
    return lambda: wp.capture_launch(graph)


def bench_envs(n: int, terrain: TerrainMap, args, device: wp.context.Device, results: list, checks: list) -> None:
    """All variants at one env count."""
    body_np, pitch_np = place_robots(terrain, n, seed=n)
    body_q = wp.array(body_np, dtype=wp.transform, device=device)
    shapes = a1_demo_shapes()
    timer = Timer(device, args.warmup, args.repeat)
    rays = DepthCameraCfg().width * DepthCameraCfg().height

    def record(variant: str, seconds: float, **extra) -> None:
        row = {"envs": n, "variant": variant, "ms": 1e3 * seconds, "frames_per_s": n / seconds,
               "rays_per_s": n * rays / seconds, **extra}
        results.append(row)
        print(json.dumps(row), flush=True)

    def camera(self_hits: bool, two_level: bool = True) -> DepthCamera:
        cam = DepthCamera(DepthCameraCfg(self_hits=self_hits), terrain, shapes, n, device, A1_BODIES_PER_ENV,
                          block_cells=args.block_cells, two_level_dda=two_level)
        cam.set_pitch(pitch_np)
        return cam

    cams = {}
    for self_hits in (False, True):
        cam = cams[self_hits] = camera(self_hits)
        name = "self_hits" if self_hits else "terrain_only"
        record(f"warp_dda_{name}_render+process", timer(captured(device, lambda c=cam: c.render(body_q))))
        seconds = timer(captured(device, lambda c=cam: c.render(body_q, post_process=False)))
        record(f"warp_dda_{name}_raycast_only", seconds)
    flat = camera(False, two_level=False)
    seconds = timer(captured(device, lambda: flat.render(body_q, post_process=False)))
    record("warp_flat_dda_terrain_only_raycast_only", seconds,
           note="cell DDA without block skipping (per-env height bound only)")

    step_cam = DepthCamera(DepthCameraCfg(), terrain, shapes, n, device, A1_BODIES_PER_ENV,
                           block_cells=args.block_cells)
    step_cam.set_pitch(pitch_np)
    step_cam.reset(wp.ones(n, dtype=wp.bool, device=device), body_q)
    cycle = step_cam.cfg.update_every

    def step_cycle() -> None:
        for _ in range(cycle):
            step_cam.step(body_q)

    seconds = timer(captured(device, step_cycle))
    record("warp_dda_self_hits_step_cycle", seconds, ms_per_step=1e3 * seconds / cycle,
           note=f"{cycle} DepthCamera.step calls (one render, {cycle - 1} idle) in one graph; frames = one per env")

    depth_dda = cams[False].depth_m.clone()
    hit_frac = float((depth_dda < DepthCameraCfg().far_m - 1e-6).float().mean())
    self_frac = float((cams[True].depth_m < depth_dda - 1e-4).float().mean())

    if args.mesh:
        verts, tris = terrain_column_mesh(terrain.heights_m, terrain.origin_xy_m, terrain.cell_m)
        t0 = time.perf_counter()
        mesh = wp.Mesh(points=wp.array(verts, dtype=wp.vec3, device=device),
                       indices=wp.array(tris.ravel(), dtype=wp.int32, device=device))
        wp.synchronize_device(device)
        build_s = time.perf_counter() - t0
        cfg = DepthCameraCfg()
        out = wp.zeros((n, cfg.height, cfg.width), dtype=float, device=device)
        pitch_wp = wp.array(pitch_np.astype(np.float32), dtype=float, device=device)

        def mesh_render() -> None:
            wp.launch(render_depth_mesh_kernel, dim=out.shape,
                      inputs=[body_q, A1_BODIES_PER_ENV, pitch_wp, wp.vec3(*cfg.mount_pos_b), cfg.focal_px, cfg.far_m,
                              mesh.id], outputs=[out], device=device)

        record("warp_mesh_bvh_terrain_only_raycast_only", timer(captured(device, mesh_render)),
               triangles=int(tris.shape[0]), bvh_build_s=build_s)
        diff = np.abs(out.numpy() - depth_dda.cpu().numpy())
        checks.append({"envs": n, "check": "mesh_matches_dda_frac_1mm", "value": float((diff < 1e-3).mean())})
        del mesh

    if not args.skip_torch:
        tdev = wp.device_to_torch(device)
        body_t = torch.as_tensor(body_np, device=tdev)
        pitch_t = torch.as_tensor(pitch_np, dtype=torch.float32, device=tdev)
        heights_t = wp.to_torch(shared_height_grid(terrain, device).heights_m)  # the cameras' device copy
        march = {}

        def torch_render() -> None:
            march["depth"] = torch_march_depth(body_t, pitch_t, heights_t, terrain, DepthCameraCfg())

        torch_timer = Timer(device, 1, max(1, args.repeat // 10))
        if tdev.startswith("cuda"):
            torch.cuda.synchronize()
        record("torch_fixed_step_march_terrain_only", torch_timer(torch_render), march_step_m=MARCH_STEP_M)
        if tdev.startswith("cuda"):
            torch.cuda.synchronize()
        agree = float(((march["depth"] - depth_dda.to(tdev)).abs() <= AGREE_TOL_M).float().mean())
        checks.append({"envs": n, "check": "torch_march_agrees_frac", "value": agree, "min": MIN_AGREE_FRAC})
        if agree < MIN_AGREE_FRAC:
            raise RuntimeError(f"workload check failed: DDA and torch march agree on only {agree:.3f} of pixels")
    checks.append({"envs": n, "check": "terrain_hit_frac", "value": hit_frac, "min": MIN_HIT_FRAC})
    checks.append({"envs": n, "check": "self_hit_pixel_frac", "value": self_frac})
    if hit_frac < MIN_HIT_FRAC:
        raise RuntimeError(f"workload check failed: only {hit_frac:.3f} of the rays hit the terrain")
    for row in checks[-3:]:
        print(json.dumps(row), flush=True)


def main(argv: list[str] | None = None) -> None:
    """CLI entry point."""
    parser = argparse.ArgumentParser(description="Depth camera throughput (Warp DDA vs torch ray march)")
    parser.add_argument("--device", default="cuda:0" if wp.is_cuda_available() else "cpu")
    parser.add_argument("--num-envs", type=int, nargs="+", default=[1024, 4096, 8192])
    parser.add_argument("--terrain", default="default", help="xp_engine.terrain.config.PRESETS key")
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--repeat", type=int, default=50)
    parser.add_argument("--block-cells", type=int, default=8, help="height-block side [cells] of the two-level DDA")
    parser.add_argument("--mesh", action="store_true", help="also time wp.mesh_query_ray over the column mesh")
    parser.add_argument("--skip-torch", action="store_true", help="skip the torch baseline and its agreement check")
    parser.add_argument("--out", default="depth.json")
    args = parser.parse_args(argv)
    wp.config.quiet = True
    wp.config.log_level = wp.LOG_WARNING
    wp.init()
    device = wp.get_device(args.device)

    t0 = time.perf_counter()
    terrain = load_terrain(args.terrain)
    terrain_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    for module in (dda, shapes, render, postprocess, schedule, depth_mesh):
        wp.load_module(module, device=device)
    jit_s = time.perf_counter() - t0

    results: list = []
    checks: list = []
    for n in args.num_envs:
        bench_envs(n, terrain, args, device, results, checks)

    report = {
        "benchmark": "depth",
        "device": device.name if device.is_cuda else platform.processor() or "cpu",
        "device_alias": device.alias,
        "versions": {"warp": wp.__version__, "torch": torch.__version__, "numpy": np.__version__,
                     "python": sys.version.split()[0]},
        "terrain": {"preset": args.terrain, "cells": list(terrain.heights_m.shape), "cell_m": terrain.cell_m,
                    "generate_s": terrain_s},
        "camera": {"width": DepthCameraCfg().width, "height": DepthCameraCfg().height,
                   "out_size": list(DepthCameraCfg().out_size), "far_m": DepthCameraCfg().far_m},
        "jit_s": jit_s,
        "timing": "CUDA graph replay, warm-up excluded" if device.is_cuda else "eager launches, warm-up excluded",
        "block_cells": args.block_cells,
        "results": results,
        "checks": checks,
    }
    with open(args.out, "w") as f:
        json.dump(report, f, indent=2)
    print(json.dumps({"wrote": args.out}))


if __name__ == "__main__":
    main()
