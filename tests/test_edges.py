"""Edge-mask and foot-on-edge kernels against hand-made grids and their numpy references (cpu and cuda)."""

import dataclasses

import numpy as np
import pytest
import warp as wp

from xp_engine.kernels.common import upload_heights
from xp_engine.kernels.edges import compute_edge_mask, edge_mask_reference, feet_on_edge, feet_on_edge_reference
from xp_engine.kernels.height_grid import HeightGrid, make_height_grid, shared_height_grid
from xp_engine.terrain.config import small_terrain_cfg
from xp_engine.terrain.generate import generate_terrain

CELL = 0.05  # reference grid: threshold 1.5 * 0.05 = 0.075 m, dilation radius 0.05 m = 1 cell


def _grid(nx: int, ny: int) -> np.ndarray:
    return np.zeros((nx, ny), dtype=np.float32)


def _mask(shape, cells) -> np.ndarray:
    m = np.zeros(shape, dtype=bool)
    for i, j in cells:
        m[i, j] = True
    return m


def _rows(shape, rows) -> np.ndarray:
    return _mask(shape, [(i, j) for i in rows for j in range(shape[1])])


def _cols(shape, cols) -> np.ndarray:
    return _mask(shape, [(i, j) for i in range(shape[0]) for j in cols])


def _step_x(rise: float) -> np.ndarray:
    h = _grid(8, 3)
    h[4:] = rise
    return h


def _gap() -> np.ndarray:
    h = _grid(10, 3)
    h[4:6] = -0.5  # a 2-cell (0.1 m) gap
    return h


def _trench() -> np.ndarray:
    h = _grid(9, 3)
    h[4] = -0.5
    return h


def _sloped_stone() -> np.ndarray:
    # Along x: a ramp up of 0.05 m per cell (below 0.075: no edge), a flat top, then a vertical 0.15 m drop.
    h = _grid(9, 3)
    h[:, :] = np.array([0.0, 0.0, 0.05, 0.10, 0.15, 0.15, 0.0, 0.0, 0.0], dtype=np.float32)[:, None]
    return h


def _band_side() -> np.ndarray:
    h = _grid(5, 6)
    h[:, 3:] = 0.2  # a side of a band: the jump is along y
    return h


def _map_edges() -> np.ndarray:
    h = _grid(8, 3)
    h[0] = 0.3  # the first row of the grid is high: its low neighbour is row 1
    h[7] = -0.3  # the last row is low: it is itself the low side
    return h


def _bump() -> np.ndarray:
    h = _grid(7, 7)
    h[3, 3] = 0.2
    return h


# (name, heights, mode, kwargs, expected mask). Expected masks are written out by hand from the rule: raw edge =
# low-side cell of a rise > threshold (diagonals: sqrt(2) * threshold), then dilation by one cell (x: along x;
# xy: the plus-shaped disk of radius 1 cell).
CASES = [
    ("step x", _step_x(0.2), "x", {}, _rows((8, 3), [2, 3, 4])),
    ("step xy", _step_x(0.2), "xy", {}, _rows((8, 3), [2, 3, 4])),
    ("step below threshold", _step_x(0.07), "xy", {}, _rows((8, 3), [])),
    ("step under a raised threshold", _step_x(0.2), "xy", {"threshold_m": 0.25}, _rows((8, 3), [])),
    ("step, no dilation", _step_x(0.2), "x", {"radius_m": 0.0}, _rows((8, 3), [3])),
    ("gap", _gap(), "x", {}, _rows((10, 3), [3, 4, 5, 6])),
    # A one-cell trench is not an edge in the reference (its move_x adds +1 and -1 there); trenches=True marks it.
    ("one-cell trench", _trench(), "x", {}, _rows((9, 3), [])),
    ("one-cell trench, trenches option", _trench(), "x", {"trenches": True}, _rows((9, 3), [3, 4, 5])),
    ("one-cell trench xy", _trench(), "xy", {}, _rows((9, 3), [3, 4, 5])),
    ("one-cell spike", -_trench(), "x", {}, _rows((9, 3), [2, 3, 4, 5, 6])),
    # in 5 mm height units: a jump of exactly 15 units (0.075 m) is not an edge, 16 units is
    ("step of exactly the threshold, units", _step_x(0.075), "x", {"vertical_step_m": 0.005}, _rows((8, 3), [])),
    ("step just above the threshold, units", _step_x(0.08), "x", {"vertical_step_m": 0.005}, _rows((8, 3), [2, 3, 4])),
    ("stone with a sloped and a vertical side", _sloped_stone(), "x", {}, _rows((9, 3), [5, 6, 7])),
    ("band side, x mode ignores y jumps", _band_side(), "x", {}, _rows((5, 6), [])),
    ("band side, xy mode", _band_side(), "xy", {}, _cols((5, 6), [1, 2, 3])),
    ("map edges", _map_edges(), "x", {}, _rows((8, 3), [0, 1, 2, 6, 7])),
    ("bump x", _bump(), "x", {}, _mask((7, 7), [(1, 3), (2, 3), (3, 3), (4, 3), (5, 3)])),
    (
        "bump xy",
        _bump(),
        "xy",
        {},
        _mask((7, 7), [(i, j) for i in range(2, 5) for j in range(2, 5)]
              + [(1, j) for j in range(2, 5)] + [(5, j) for j in range(2, 5)]
              + [(i, 1) for i in range(2, 5)] + [(i, 5) for i in range(2, 5)]),
    ),
    (
        "bump xy, radius 2 cells",
        _bump(),
        "xy",
        {"radius_m": 0.1},
        # ring of 8 raw cells dilated by the disk di^2 + dj^2 <= 4: every cell within distance 2 of the ring
        _mask((7, 7), [(i, j) for i in range(7) for j in range(7)
                       if min((i - a) ** 2 + (j - b) ** 2 for a in range(2, 5) for b in range(2, 5)
                              if (a, b) != (3, 3)) <= 4]),
    ),
]


def _run(heights: np.ndarray, device: str, cell: float = CELL, **kwargs) -> np.ndarray:
    grid = make_height_grid(heights, (0.0, 0.0), cell, device)
    out = wp.empty(heights.shape, dtype=wp.bool, device=device)
    compute_edge_mask(grid, out, **kwargs)
    return out.numpy()


@pytest.mark.parametrize("name, heights, mode, kwargs, expected", CASES, ids=[c[0] for c in CASES])
def test_edge_mask_hand_cases(device, name, heights, mode, kwargs, expected):
    np.testing.assert_array_equal(edge_mask_reference(heights, CELL, mode=mode, **kwargs), expected)
    np.testing.assert_array_equal(_run(heights, device, mode=mode, **kwargs), expected)


def test_edge_mask_camera_grid(device):
    # 10 cm cells (camera preset): threshold 1.5 * 0.1 = 0.15 m and int(0.05 / 0.1) = 0 cells of dilation.
    h = _step_x(0.2)
    np.testing.assert_array_equal(_run(h, device, cell=0.1, mode="x"), _rows((8, 3), [3]))
    np.testing.assert_array_equal(_run(_step_x(0.12), device, cell=0.1, mode="x"), _rows((8, 3), []))


@pytest.mark.parametrize("seed", [0, 7])
@pytest.mark.parametrize("mode", ["x", "xy"])
def test_edge_mask_matches_reference_on_generated_maps(device, seed, mode):
    terrain = generate_terrain(dataclasses.replace(small_terrain_cfg(), seed=seed))
    expected = edge_mask_reference(terrain.heights_m, terrain.cell_m, mode=mode)
    assert 1000 < expected.sum() < expected.size // 4  # the map has obstacles, and the mask is not everything
    np.testing.assert_array_equal(_run(terrain.heights_m, device, cell=terrain.cell_m, mode=mode), expected)


@pytest.mark.parametrize("seed", [0, 3])
def test_x_mode_is_the_reference_procedure(seed):
    # The reference (extreme-parkour legged_gym/utils/terrain.py): on the int16 height field (5 mm units),
    # move_x from convert_heightfield_to_trimesh with slope_threshold 1.5 * hs / vs, x_edge_mask = move_x != 0,
    # then binary_dilation(structure=ones((2 * int(0.05 / hs) + 1, 1))).
    ndimage = pytest.importorskip("scipy.ndimage")
    cfg = dataclasses.replace(small_terrain_cfg(), seed=seed)
    terrain = generate_terrain(cfg)
    hf = np.round(terrain.heights_m.astype(np.float64) / cfg.vertical_step_m).astype(np.int16)
    slope_threshold = 1.5 * (cfg.cell_m / cfg.vertical_step_m)
    move_x = np.zeros(hf.shape)
    move_x[:-1] += hf[1:] - hf[:-1] > slope_threshold
    move_x[1:] -= hf[:-1] - hf[1:] > slope_threshold
    half = int(0.05 / cfg.cell_m)
    expected = ndimage.binary_dilation(move_x != 0, structure=np.ones((2 * half + 1, 1)))
    got = edge_mask_reference(terrain.heights_m, terrain.cell_m, mode="x", vertical_step_m=cfg.vertical_step_m)
    np.testing.assert_array_equal(got, expected)
    assert terrain.vertical_step_m == cfg.vertical_step_m
    grid = shared_height_grid(terrain, "cpu")
    out = wp.empty(terrain.heights_m.shape, dtype=wp.bool, device="cpu")
    compute_edge_mask(grid, out, vertical_step_m=terrain.vertical_step_m)  # mode "x" is the default
    np.testing.assert_array_equal(out.numpy(), expected)


def test_threshold_jumps_in_float32_metres_vs_height_units(device):
    # -0.98 m and -0.905 m are 15 units (exactly the threshold) apart, but their float32 difference exceeds
    # float32(0.075): comparing metres flags the jump, comparing height units (the reference) does not.
    h = _grid(8, 3)
    h[:4], h[4:] = np.float32(-0.98), np.float32(-0.905)
    assert h[4, 0] - h[3, 0] > np.float32(0.075)
    assert edge_mask_reference(h, CELL, mode="x").any()
    assert not edge_mask_reference(h, CELL, mode="x", vertical_step_m=0.005).any()
    assert not _run(h, device, mode="x", vertical_step_m=0.005).any()
    assert _run(h, device, mode="x").any()


@pytest.mark.parametrize("seed", [0, 7])
@pytest.mark.parametrize("mode, trenches", [("x", False), ("x", True), ("xy", False)])
def test_edge_mask_units_match_reference_on_generated_maps(device, seed, mode, trenches):
    terrain = generate_terrain(dataclasses.replace(small_terrain_cfg(), seed=seed))
    kw = dict(mode=mode, trenches=trenches, vertical_step_m=terrain.vertical_step_m)
    expected = edge_mask_reference(terrain.heights_m, terrain.cell_m, **kw)
    assert 1000 < expected.sum() < expected.size // 4
    np.testing.assert_array_equal(_run(terrain.heights_m, device, cell=terrain.cell_m, **kw), expected)


def test_feet_on_edge_hand_cases(device):
    h = _step_x(0.2)  # edge rows 2, 3, 4 (x = 0.10 .. 0.20 m with origin 0)
    origin = (0.0, 0.0)
    mask = wp.array(edge_mask_reference(h, CELL, mode="x"), dtype=wp.bool, device=device)
    feet = np.array(
        [[[0.10, 0.05, 0.3], [0.2, 0.0, 0.0], [0.124, 0.1, 0.0], [0.126 + 0.1, 0.05, 0.0]],  # rows 2, 4, 2, 5
         [[0.05, 0.05, 0.0], [-3.0, 0.05, 0.0], [9.0, 0.05, 0.0], [0.15, 40.0, 0.0]]],  # row 1, off map (0, 7), 3
        dtype=np.float32,
    )
    expected = np.array([[True, True, True, False], [False, False, False, True]])
    np.testing.assert_array_equal(feet_on_edge_reference(mask.numpy(), origin, CELL, feet), expected)
    out = wp.empty((2, 4), dtype=wp.bool, device=device)
    feet_on_edge(mask, make_height_grid(h, origin, CELL, device), wp.array(feet, dtype=wp.vec3, device=device), out)
    np.testing.assert_array_equal(out.numpy(), expected)


def test_feet_on_edge_matches_reference_on_generated_map(device):
    terrain = generate_terrain(small_terrain_cfg())
    mask_np = edge_mask_reference(terrain.heights_m, terrain.cell_m)
    rng = np.random.default_rng(3)
    feet = np.zeros((256, 4, 3), dtype=np.float32)
    feet[..., 0] = rng.uniform(-2.0, 38.0, (256, 4))  # a little beyond the map on both sides
    feet[..., 1] = rng.uniform(-2.0, 26.0, (256, 4))
    expected = feet_on_edge_reference(mask_np, terrain.origin_xy_m, terrain.cell_m, feet)
    assert expected.any() and not expected.all()
    out = wp.empty((256, 4), dtype=wp.bool, device=device)
    mask = wp.array(mask_np, dtype=wp.bool, device=device)
    feet_on_edge(mask, shared_height_grid(terrain, device), wp.array(feet, dtype=wp.vec3, device=device), out)
    np.testing.assert_array_equal(out.numpy(), expected)


def test_edge_mask_bad_input(device):
    good = make_height_grid(_step_x(0.2), (0.0, 0.0), CELL, device)
    out = wp.empty(good.heights_m.shape, dtype=wp.bool, device=device)
    with pytest.raises(ValueError, match="HeightGrid"):
        compute_edge_mask(good.heights_m, out)
    empty = HeightGrid()  # no heights array
    with pytest.raises(ValueError, match="heights_m"):
        compute_edge_mask(empty, out)
    with pytest.raises(ValueError, match="heights_m"):
        upload_heights(np.zeros(8, dtype=np.float32), device=device)
    with pytest.raises(ValueError, match="heights_m"):
        make_height_grid(np.zeros(8, dtype=np.float32), (0.0, 0.0), CELL, device)
    nan = _step_x(0.2)
    nan[2, 1] = np.nan
    with pytest.raises(ValueError, match="heights_m"):
        upload_heights(nan, device=device)
    with pytest.raises(ValueError, match="heights_m"):
        edge_mask_reference(nan, CELL)
    for cell in (0.0, -0.05):
        with pytest.raises(ValueError, match="cell_m"):
            make_height_grid(_step_x(0.2), (0.0, 0.0), cell, device)
        with pytest.raises(ValueError, match="cell_m"):
            edge_mask_reference(_step_x(0.2), cell)
    with pytest.raises(ValueError, match="mode"):
        compute_edge_mask(good, out, mode="z")
    with pytest.raises(ValueError, match="out_mask"):
        compute_edge_mask(good, wp.empty((8, 4), dtype=wp.bool, device=device))
    with pytest.raises(ValueError, match="radius_m"):
        compute_edge_mask(good, out, radius_m=-1.0)
    for vs in (-0.005, float("nan")):
        with pytest.raises(ValueError, match="vertical_step_m"):
            compute_edge_mask(good, out, vertical_step_m=vs)
    feet = wp.zeros((1, 4), dtype=wp.vec3, device=device)
    with pytest.raises(ValueError, match="edge_mask"):
        feet_on_edge(wp.zeros((8, 4), dtype=wp.bool, device=device), good, feet, wp.zeros((1, 4), dtype=wp.bool,
                     device=device))
