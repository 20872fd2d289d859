"""Ahead-of-time CUDA kernel cache: compile, on any machine (no GPU needed), every Warp module that xp_engine's
GPU paths load, for one GPU architecture, into a Warp kernel cache folder that a GPU machine then uses as its
``WARP_CACHE_PATH`` (cold start without the NVRTC compile of each module).

    python tools/prebuild_cuda_cache.py --out /tmp/cuda_cache --arch 90       # sm_90: H100 / H200
    tar -cJf cuda_cache.tar.xz --exclude='*.cu' --exclude='*.cpp' --exclude='*.o' -C /tmp/cuda_cache .

On the GPU machine: extract it into ``$WARP_CACHE_PATH`` and set ``XP_ENGINE_WARP_CUDA_OUTPUT=cubin`` (Warp
otherwise prefers PTX for sm_75 when the driver is newer than its bundled NVRTC, and would not look for these
files); ``XP_ENGINE_WARP_CACHE_TARBALL=cuda_cache.tar.xz bash benchmarks/gpu_run.sh ...`` does both. On 2 CPU
cores the prebuild takes about an hour (205 modules, 60 MiB of CUBIN, 13 MiB as .tar.xz without the
CUDA sources and CPU objects; run it in the background). Measured on an H100 (benchmarks/RESULTS.md,
cold start): the CUDA-only specializations of Newton and mujoco_warp miss this cache, so most of the cold start is
still compilation; the ``cachepack`` stage of ``benchmarks/gpu_run.sh`` packs a cache compiled on the GPU instead.

The modules are found by running the CPU paths once with the GPU configuration (the full parkour map, the
default contact path, the depth camera, the terrain kernels), so closure-generated kernels (Newton, mujoco_warp)
are registered with the same specializations; each is then compiled for ``sm_<arch>`` as CUBIN. A module's cache
folder also depends on the block size it is launched with, and Warp launches every CPU kernel with block_dim 1:
the explicit ``block_dim`` of each launch (mujoco_warp's tiled kernels) is recorded during the CPU run and the
module is compiled for each of them as well as for its default. Modules that only a CUDA run creates (code paths
taken on ``device.is_cuda`` only, such as mujoco_warp's graph-conditional solver loop) still compile there.
"""

from __future__ import annotations

import argparse
import contextlib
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


@contextlib.contextmanager
def recorded_launch_block_dims():
    """Within this context Warp's launch entry points record each launch's requested ``block_dim`` per module,
    before Warp resolves it to 1 on the CPU. Yields ``{module name: set of block_dims > 1}``, filled as launches
    happen; the entry points are restored on exit."""
    import warp as wp
    from warp._src import context

    seen: dict = {}

    def recording(original):
        def launch(kernel, *args, block_dim=None, **kwargs):
            module = getattr(kernel, "module", None)
            if module is not None and block_dim is not None and int(block_dim) > 1:  # 1: the CPU's own resolution
                seen.setdefault(module.name, set()).add(int(block_dim))
            return original(kernel, *args, block_dim=block_dim, **kwargs)

        return launch

    saved = context.launch, wp.launch, wp.launch_tiled
    context.launch = wp.launch = recording(context.launch)  # launch_tiled calls the module-level name
    wp.launch_tiled = recording(wp.launch_tiled)
    try:
        yield seen
    finally:
        context.launch, wp.launch, wp.launch_tiled = saved


def compile_module(module, arch: list[int], block_dims: set, ptx: bool) -> None:
    """Compile ``module`` for each architecture at its default block size and at every recorded one."""
    import warp as wp

    wp.compile_aot_module(module, arch=arch, use_ptx=False)
    if ptx:
        wp.compile_aot_module(module, arch=75, use_ptx=True)
    for block_dim in sorted(block_dims - {module.options["block_dim"]}):
        options = module.resolve_options(wp.config, block_dim=block_dim)
        for a in arch:
            module._compile(None, output_arch=a, use_ptx=False, options=options)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", required=True, help="kernel cache folder to fill (becomes WARP_CACHE_PATH on the GPU)")
    p.add_argument("--arch", type=int, nargs="+", default=[90], help="CUDA SM architectures (90 = H100/H200)")
    p.add_argument("--num-envs", type=int, default=4)
    p.add_argument("--ptx", action="store_true", help="also write PTX (sm_75, Warp's PTX target) for new drivers")
    args = p.parse_args()
    os.environ["WARP_CACHE_PATH"] = os.path.abspath(args.out)
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING
    wp.init()
    t0 = time.perf_counter()
    with recorded_launch_block_dims() as block_dims:
        register_modules(args.num_envs)
    from warp._src.context import user_modules

    modules = list(user_modules.values())
    ok, failed = 0, []
    for k, m in enumerate(modules):
        if not m.kernels:
            continue
        try:
            compile_module(m, args.arch, block_dims.get(m.name, set()), args.ptx)
            ok += 1
            print(f"[prebuild] {k + 1}/{len(modules)} {m.name}", flush=True)
        except Exception as err:  # a module that cannot be compiled ahead of time compiles on the GPU instead
            failed.append(f"{m.name}: {type(err).__name__}: {err}"[:200])
    size = sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(args.out) for f in fs)
    variants = sum(len(v) for v in block_dims.values())
    print(f"[prebuild] {variants} explicit launch block sizes over {len(block_dims)} modules")
    print(f"[prebuild] {ok} modules compiled for sm_{args.arch} in {time.perf_counter() - t0:.0f} s; "
          f"{len(failed)} failed; cache {size / 2**20:.1f} MiB at {args.out}")
    for line in failed:
        print("  failed:", line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
