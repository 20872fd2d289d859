"""Shared pytest fixtures: every Warp test runs on the CPU device and, when a GPU is present, on CUDA."""





import pytest
import warp as wp

wp.config.quiet = True
wp.init()

DEVICES = ["cpu"] + (["cuda:0"] if wp.is_cuda_available() else [])


@pytest.fixture(params=DEVICES)
def device(request) -> str:
    """Warp device name: 'cpu', and 'cuda:0' when a GPU exists (never preferred over the CPU)."""
    return request.param
