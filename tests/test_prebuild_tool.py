"""tools/prebuild_cuda_cache.py: the launch block sizes a CUDA run will ask for are recorded from a CPU run."""

import os
import sys

import warp as wp

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tools"))
import prebuild_cuda_cache as P  # noqa: E402


@wp.kernel
def _fill_kernel(out: wp.array(dtype=wp.float32)):
    out[wp.tid()] = 1.0


@wp.kernel
def _tile_kernel(out: wp.array(dtype=wp.float32)):
    i, _lane = wp.tid()
    out[i] = 2.0


def test_requested_block_dims_are_recorded_per_module_and_launch_is_restored():
    out = wp.zeros(4, dtype=wp.float32, device="cpu")
    saved = (wp.launch, wp.launch_tiled)
    with P.recorded_launch_block_dims() as seen:
        wp.launch(_fill_kernel, dim=4, outputs=[out], device="cpu", block_dim=64)
        wp.launch(_fill_kernel, dim=4, outputs=[out], device="cpu")  # default: nothing to record
        wp.launch_tiled(_tile_kernel, dim=[4], outputs=[out], device="cpu", block_dim=32)
    assert (wp.launch, wp.launch_tiled) == saved
    assert seen[_fill_kernel.module.name] == {64, 32}  # both kernels live in this test module's Warp module
    assert out.numpy().tolist() == [2.0] * 4  # the wrapped launches still ran
