"""HeightGrid: one device copy of a terrain map per process, shared by the env's kernels, the probe contacts and the
depth camera."""

import dataclasses

import numpy as np
import pytest

from xp_engine.kernels.height_grid import HeightGrid, check_height_grid, make_height_grid, shared_height_grid
from xp_engine.task.env import ParkourEnv
from xp_engine.task.env_cfg import smoke_student
from xp_engine.terrain.map import flat_map


def test_env_and_depth_camera_share_one_device_copy():
    env = ParkourEnv(smoke_student(num_envs=2, device="cpu"))
    camera = env._depth.camera
    grid = shared_height_grid(env.terrain, "cpu")
    assert env.height_grid is grid
    assert camera.height_grid is grid
    assert camera.height_grid.heights_m.ptr == env.height_grid.heights_m.ptr
    assert env.sim.probe_contacts.grid is grid  # the physics' terrain contacts read the same copy
    assert shared_height_grid(env.terrain, "cpu") is grid  # a second call: the same struct, no new upload
    np.testing.assert_array_equal(grid.heights_m.numpy(), env.terrain.heights_m)


def test_struct_fields_match_the_terrain_map():
    tm = flat_map(size_m=2.0, cell_m=0.05, height_m=0.25)
    grid = shared_height_grid(tm, "cpu")
    nx, ny = tm.heights_m.shape
    assert (grid.nx, grid.ny) == (nx, ny) == tuple(grid.heights_m.shape)
    assert (grid.origin_x_m, grid.origin_y_m) == tuple(float(v) for v in tm.origin_xy_m)
    assert grid.cell_m == tm.cell_m
    assert grid.cells_per_m == pytest.approx(1.0 / tm.cell_m, rel=1e-15)
    assert str(grid.heights_m.dtype.__name__) == "float32" and grid.heights_m.device.alias == "cpu"
    np.testing.assert_array_equal(grid.heights_m.numpy(), tm.heights_m)
    check_height_grid(grid)
    other = dataclasses.replace(tm)  # another map object: its own copy
    assert shared_height_grid(other, "cpu").heights_m.ptr != grid.heights_m.ptr


def test_bad_input_names_the_field():
    h = np.zeros((4, 5), dtype=np.float32)
    h[1, 2] = np.nan
    with pytest.raises(ValueError, match="heights_m"):
        make_height_grid(h, (0.0, 0.0), 0.05)
    for cell in (0.0, -0.05, float("nan")):
        with pytest.raises(ValueError, match="cell_m"):
            make_height_grid(np.zeros((4, 5), dtype=np.float32), (0.0, 0.0), cell)
    with pytest.raises(ValueError, match="origin_xy_m"):
        make_height_grid(np.zeros((4, 5), dtype=np.float32), (0.0, float("inf")), 0.05)
    with pytest.raises(ValueError, match="heights_m"):
        make_height_grid(np.zeros((1, 5), dtype=np.float32), (0.0, 0.0), 0.05)
    tm = flat_map(size_m=1.0, cell_m=0.1)
    tm.heights_m[3, 3] = np.nan  # edited in place after the map's own validation
    with pytest.raises(ValueError, match="heights_m"):
        shared_height_grid(tm, "cpu")
    grid = make_height_grid(np.zeros((4, 5), dtype=np.float32), (0.0, 0.0), 0.05)
    grid.cell_m = 0.0
    with pytest.raises(ValueError, match="cell_m"):
        check_height_grid(grid)
    with pytest.raises(ValueError, match="HeightGrid"):
        check_height_grid(grid.heights_m)
    assert isinstance(grid, HeightGrid.cls)
