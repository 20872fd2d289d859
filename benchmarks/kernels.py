"""Benchmark of the terrain kernels against vectorized torch implementations of the same computation.

    python benchmarks/kernels.py --device cuda:0 --out results.json
    python benchmarks/kernels.py --device cpu --out results_cpu.json     # small repetition counts

Metrics (one JSON line each on stdout, all of them in --out):
- ``scandots``: 132 points (reference 12 x 11 grid, min3 rule) for 4096 and 16384 envs on the full default map.
  Warp is timed through a captured CUDA graph (``wp.ScopedCapture`` + ``wp.capture_launch``) and, for reference,
  as a plain ``wp.launch``; torch is the legged_gym ``_get_heights`` formulation (yaw-only quaternion rotation,
  fancy indexing of three cells, min), run eagerly. ``ratio = torch_us / warp_us`` (graph time on CUDA).
- ``scandots_noisy``: the same with all four noise terms on (Warp only, graph on CUDA).
- ``edge_mask``: the full default map (3800 x 3400 cells), modes x and xy, in the map's 5 mm height units as the
  env computes it; torch = the same rule as shifted comparisons plus ``max_pool2d`` dilation.
Warm-up (JIT, first launches) is excluded and reported separately as ``jit_s``. Each metric checks its workload
(outputs agree with torch, the scan is not constant or all clipped, the mask is neither empty nor full).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time

import numpy as np
import torch
import warp as wp

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import time_warp  # noqa: E402
from xp_engine.kernels.edges import compute_edge_mask  # noqa: E402
from xp_engine.kernels.height_grid import shared_height_grid  # noqa: E402
from xp_engine.kernels.scandots import ScandotGrid, noisy_elevation_map_noise, sample_scandots  # noqa: E402
from xp_engine.terrain.config import default_terrain_cfg  # noqa: E402
from xp_engine.terrain.generate import generate_terrain  # noqa: E402

# --------------------------------------------------------------------------------------------------------------
# torch baselines (same computation, vectorized)


def quat_apply(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate v [..., 3] by quaternions q [..., 4] (x, y, z, w), as legged_gym's quat_apply."""
    xyz, w = q[..., :3], q[..., 3:]
    t = 2.0 * torch.cross(xyz, v, dim=-1)
    return v + w * t + torch.cross(xyz, t, dim=-1)


def scandots_torch(heights: torch.Tensor, origin: tuple[float, float], cell: float, pose: torch.Tensor,
                   points_b: torch.Tensor) -> torch.Tensor:
    """legged_gym ``_get_heights`` + the extreme-parkour scan: pose [N, 7], points_b [P, 3] -> [N, P]."""
    n, p = pose.shape[0], points_b.shape[0]
    quat_yaw = pose[:, 3:7].clone()
    quat_yaw[:, :2] = 0.0
    quat_yaw = quat_yaw / quat_yaw.norm(dim=1, keepdim=True)
    pts = quat_apply(quat_yaw.repeat(1, p).view(n, p, 4), points_b.expand(n, p, 3)) + pose[:, None, :3]
    px = ((pts[..., 0] - origin[0]) / cell).floor().long().clamp(0, heights.shape[0] - 2)
    py = ((pts[..., 1] - origin[1]) / cell).floor().long().clamp(0, heights.shape[1] - 2)
    h = torch.minimum(torch.minimum(heights[px, py], heights[px + 1, py]), heights[px, py + 1])
    return torch.clamp(pose[:, 2:3] - 0.3 - h, -1.0, 1.0)


def edge_mask_torch(heights: torch.Tensor, cell: float, mode: str, vertical_step_m: float) -> torch.Tensor:
    """The edge rule of ``kernels.edges`` with shifted comparisons and max_pool2d -> bool [nx, ny]: heights compared
    in whole height units ``round(h / vertical_step_m)`` against 1.5 cell / vertical_step_m (diagonals sqrt(2) x);
    x mode: exactly one x-neighbour rises (the reference's move_x != 0), dilated along x by one cell; xy: any of
    the 8 neighbours rises, dilated by the plus-shaped disk of one cell."""
    thr = 1.5 * cell / vertical_step_m
    h = torch.floor(heights.double() / vertical_step_m + 0.5)
    nx, ny = h.shape

    def rises(di: int, dj: int) -> torch.Tensor:
        t = thr * (math.sqrt(2.0) if di and dj else 1.0)
        out = torch.zeros_like(h, dtype=torch.bool)
        i0, i1, j0, j1 = max(0, -di), nx - max(0, di), max(0, -dj), ny - max(0, dj)
        out[i0:i1, j0:j1] = (h[i0 + di : i1 + di, j0 + dj : j1 + dj] - h[i0:i1, j0:j1]) > t
        return out

    nxt, prv = rises(1, 0), rises(-1, 0)
    if mode == "xy":
        raw = nxt | prv
        for di, dj in ((0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)):
            raw |= rises(di, dj)
    else:
        raw = nxt != prv
    f = raw[None, None].to(heights.dtype)
    out = torch.nn.functional.max_pool2d(f, (3, 1), stride=1, padding=(1, 0))
    if mode == "xy":  # plus-shaped disk of radius 1 cell = union of the (3, 1) and (1, 3) windows
        out = torch.maximum(out, torch.nn.functional.max_pool2d(f, (1, 3), stride=1, padding=(0, 1)))
    return out[0, 0] > 0


# --------------------------------------------------------------------------------------------------------------
# timing


def time_torch(fn, device: torch.device, reps: int) -> float:
    """Microseconds per call of ``fn`` (torch ops)."""
    if device.type == "cuda":
        torch.cuda.synchronize(device)
        start, end = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
        start.record()
        for _ in range(reps):
            fn()
        end.record()
        torch.cuda.synchronize(device)
        return start.elapsed_time(end) * 1e3 / reps
    t0 = time.perf_counter()
    for _ in range(reps):
        fn()
    return (time.perf_counter() - t0) * 1e6 / reps


def random_poses(terrain, n: int, rng: np.random.Generator) -> np.ndarray:
    """Base poses [n, 7] spread over the sub-terrains, 0.3 m above the ground under them, random yaw."""
    lx, ly = terrain.sub_size_m
    xy = np.stack([rng.uniform(0.0, terrain.num_rows * lx, n), rng.uniform(0.0, terrain.num_cols * ly, n)], axis=1)
    z = terrain.height_at(xy) + 0.3 + rng.uniform(-0.05, 0.05, n)
    yaw = rng.uniform(-math.pi, math.pi, n)
    pose = np.zeros((n, 7), dtype=np.float32)
    pose[:, :2], pose[:, 2] = xy, z
    pose[:, 5], pose[:, 6] = np.sin(yaw / 2), np.cos(yaw / 2)
    return pose


def main(argv: list[str] | None = None) -> dict:
    """Run all metrics and write the JSON report."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--device", default=None, help="warp device: cpu or cuda:0 (default: cuda:0 if present)")
    parser.add_argument("--out", default="results.json")
    parser.add_argument("--num-envs", type=int, nargs="+", default=[4096, 16384], help="env counts for scandots")
    parser.add_argument("--reps", type=int, default=None, help="timed repetitions (default 2000 cuda, 5 cpu)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    wp.config.quiet = True
    wp.config.log_level = wp.LOG_WARNING
    wp.init()
    device = wp.get_device(args.device or ("cuda:0" if wp.is_cuda_available() else "cpu"))
    is_cuda = device.is_cuda
    tdev = torch.device(str(device) if is_cuda else "cpu")
    if is_cuda and not torch.cuda.is_available():
        sys.exit("torch has no CUDA: the torch baseline cannot run on the same device")
    reps = args.reps or (2000 if is_cuda else 5)
    header = {
        "device": str(device),
        "device_name": device.name if is_cuda else (platform.processor() or platform.machine()),
        "warp": wp.__version__,
        "torch": torch.__version__,
        "numpy": np.__version__,
        "reps": reps,
    }
    results = []

    def emit(metric: dict) -> None:
        line = {**header, **metric}
        results.append(line)
        print(json.dumps(line), flush=True)

    t0 = time.perf_counter()
    terrain = generate_terrain(default_terrain_cfg())
    gen_s = time.perf_counter() - t0
    hgrid = shared_height_grid(terrain, device)
    heights_t = wp.to_torch(hgrid.heights_m)  # the torch baselines read the same device copy
    grid = ScandotGrid()
    points_t = torch.zeros((grid.num_points, 3), device=tdev)
    points_t[:, :2] = torch.from_numpy(grid.points_b()).to(tdev, torch.float32)
    rng = np.random.default_rng(args.seed)

    for num_envs in args.num_envs:
        pose_np = random_poses(terrain, num_envs, rng)
        pose = wp.array(pose_np, dtype=wp.transform, device=device)
        out = wp.zeros((num_envs, grid.num_points), dtype=wp.float32, device=device)
        out_t = wp.to_torch(out)  # zero-copy view, as the env holds it
        pose_t = torch.from_numpy(pose_np).to(tdev)

        def warp_clean(pose=pose, out=out):
            sample_scandots(hgrid, pose, out, grid=grid)

        t = time.perf_counter()
        warp_clean()
        wp.synchronize_device(device)
        jit_s = time.perf_counter() - t
        expected = scandots_torch(heights_t, terrain.origin_xy_m, terrain.cell_m, pose_t, points_t)
        # float32 torch vs float64 Warp cell coordinates: a point within ~1e-5 cells of a cell boundary may pick
        # the neighbouring cell, so count disagreements instead of demanding equality.
        diff = (out_t - expected).abs()
        mismatch = float((diff > 1e-4).float().mean())
        spread = float(out_t.std())
        clipped = float((out_t.abs() >= 1.0).float().mean())
        ok = mismatch < 1e-3 and spread > 0.02 and clipped < 0.5
        warp_launch_us = time_warp(warp_clean, device, reps, graph=False)
        warp_graph_us = time_warp(warp_clean, device, reps, graph=True) if is_cuda else None
        def torch_fn(pose_t=pose_t):
            return scandots_torch(heights_t, terrain.origin_xy_m, terrain.cell_m, pose_t, points_t)

        torch_fn()
        torch_us = time_torch(torch_fn, tdev, reps)
        warp_us = warp_graph_us if is_cuda else warp_launch_us
        emit({
            "metric": "scandots", "num_envs": num_envs, "num_points": grid.num_points, "interp": "min3",
            "warp_us": warp_us, "warp_graph_us": warp_graph_us, "warp_launch_us": warp_launch_us,
            "torch_us": torch_us, "ratio": torch_us / warp_us, "jit_s": jit_s,
            "check": {"ok": ok, "mismatch_fraction": mismatch, "scan_std_m": spread, "clipped_fraction": clipped},
        })

        counter = wp.zeros(1, dtype=wp.int32, device=device)
        noise = noisy_elevation_map_noise()

        def warp_noisy(pose=pose, out=out, noise=noise, counter=counter):
            sample_scandots(hgrid, pose, out, grid=grid, noise=noise, seed=args.seed, counter=counter)

        t = time.perf_counter()
        warp_noisy()
        wp.synchronize_device(device)
        jit_s = time.perf_counter() - t
        noisy_us = time_warp(warp_noisy, device, reps, graph=is_cuda)
        dropped = float((out_t == noise.dropout_fill).float().mean())
        emit({
            "metric": "scandots_noisy", "num_envs": num_envs, "num_points": grid.num_points, "warp_us": noisy_us,
            "graph": is_cuda, "jit_s": jit_s,
            "check": {"ok": abs(dropped - noise.dropout_prob) < 0.02 and int(counter.numpy()[0]) > reps,
                      "dropout_fraction": dropped, "counter": int(counter.numpy()[0])},
        })

    mask = wp.zeros(hgrid.heights_m.shape, dtype=wp.bool, device=device)
    mask_t = wp.to_torch(mask)
    edge_reps = max(1, reps // 20) if is_cuda else 1
    for mode in ("x", "xy"):
        def warp_edges(mode=mode):
            compute_edge_mask(hgrid, mask, mode=mode, vertical_step_m=terrain.vertical_step_m)

        t = time.perf_counter()
        warp_edges()
        wp.synchronize_device(device)
        jit_s = time.perf_counter() - t
        expected = edge_mask_torch(heights_t, terrain.cell_m, mode, terrain.vertical_step_m)
        equal = bool(torch.equal(mask_t, expected))
        frac = float(mask_t.float().mean())
        warp_us = time_warp(warp_edges, device, edge_reps, graph=is_cuda)
        torch_us = time_torch(lambda mode=mode: edge_mask_torch(heights_t, terrain.cell_m, mode, terrain.vertical_step_m),
                              tdev, edge_reps)
        emit({
            "metric": "edge_mask", "mode": mode, "cells": int(hgrid.heights_m.size), "warp_us": warp_us, "graph": is_cuda,
            "torch_us": torch_us, "ratio": torch_us / warp_us, "jit_s": jit_s,
            "check": {"ok": equal and 0.0 < frac < 0.5, "equal_to_torch": equal, "edge_fraction": frac},
        })

    report = {**header, "terrain_generation_s": gen_s, "map_cells": list(terrain.heights_m.shape), "results": results}
    with open(args.out, "w") as f:
        json.dump(report, f, indent=2)
    failed = [r["metric"] for r in results if not r["check"]["ok"]]
    if failed:
        sys.exit(f"workload check failed: {failed}")
    return report


if __name__ == "__main__":
    main()
