"""Ahead-of-time CUDA kernel cache: compile, on any machine (no GPU needed), every Warp module that xp_engine's
GPU paths load, for one GPU architecture, into a Warp kernel cache folder that a GPU machine then uses as its
``WARP_CACHE_PATH`` (cold start without the NVRTC compile of each module).

    python tools/prebuild_cuda_cache.py --out .devw/cuda_cache --arch 90      # H100 / H200
    tar -cJf .devw/cuda_cache.tar.xz -C .devw/cuda_cache .                    # ~5 MiB of CUBIN

On the GPU machine: extract it into ``$WARP_CACHE_PATH`` and set ``XP_ENGINE_WARP_CUDA_OUTPUT=cubin`` (Warp
otherwise prefers PTX for sm_75 when the driver is newer than its bundled NVRTC, and would not look for these
files); ``benchmarks/gpu_run.sh`` does both when ``.devw/cuda_cache.tar.xz`` is carried. On 2 CPU cores the
prebuild takes tens of minutes (run it in the background). Not yet measured on a GPU: whether every
cached module is found there.

The modules are found by running the CPU paths once with the GPU configuration (the full parkour map, the
default contact path, the depth camera, the terrain kernels), so closure-generated kernels (Newton, mujoco_warp)
are registered with the same specializations; each is then compiled for ``sm_<arch>`` as CUBIN. Modules that
only a CUDA run creates still compile there.
"""

from __future__ import annotations

import argparse
import os
import sys
import time


def register_modules(num_envs: int) -> None:
    """Run the CPU code paths once so that their Warp modules exist (with the GPU run's specializations)."""
    import torch

    from xp_engine.raycast import DepthCamera, DepthCameraCfg
    from xp_engine.raycast.from_sim import robot_shapes_from_core
    from xp_engine.sim import SimCfg
    from xp_engine.sim.physics import PhysicsCore
    from xp_engine.task.env import ParkourEnv
    from xp_engine.task.env_cfg import ENV_PRESETS

    env = ParkourEnv(ENV_PRESETS["parkour_teacher"](num_envs=num_envs, device="cpu"))
    for _ in range(6):
        env.step(torch.zeros(num_envs, 12))
    flat = PhysicsCore(SimCfg(num_envs=num_envs, device="cpu"))
    flat.step()
    probes = PhysicsCore(SimCfg(num_envs=num_envs, device="cpu", contact_path="probes"), terrain=env.terrain)
    probes.step()
    for self_hits in (True, False):
        cam = DepthCamera(DepthCameraCfg(self_hits=self_hits), env.terrain, robot_shapes_from_core(env.sim), num_envs,
                          "cpu", env.sim.bodies_per_env)
        cam.render(env.sim.state_0.body_q)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", required=True, help="kernel cache folder to fill (becomes WARP_CACHE_PATH on the GPU)")
    p.add_argument("--arch", type=int, nargs="+", default=[90], help="CUDA SM architectures (90 = H100/H200)")
    p.add_argument("--envs", type=int, default=4)
    p.add_argument("--ptx", action="store_true", help="also write PTX (sm_75, Warp's PTX target) for new drivers")
    args = p.parse_args()
    os.environ["WARP_CACHE_PATH"] = os.path.abspath(args.out)
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING
    wp.init()
    t0 = time.perf_counter()
    register_modules(args.envs)
    from warp._src.context import user_modules

    modules = list(user_modules.values())
    ok, failed = 0, []
    for k, m in enumerate(modules):
        if not m.kernels:
            continue
        try:
            wp.compile_aot_module(m, arch=args.arch, use_ptx=False)
            if args.ptx:
                wp.compile_aot_module(m, arch=75, use_ptx=True)
            ok += 1
            print(f"[prebuild] {k + 1}/{len(modules)} {m.name}", flush=True)
        except Exception as err:  # a module that cannot be compiled ahead of time compiles on the GPU instead
            failed.append(f"{m.name}: {type(err).__name__}: {err}"[:200])
    size = sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(args.out) for f in fs)
    print(f"[prebuild] {ok} modules compiled for sm_{args.arch} in {time.perf_counter() - t0:.0f} s; "
          f"{len(failed)} failed; cache {size / 2**20:.1f} MiB at {args.out}")
    for line in failed:
        print("  failed:", line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
