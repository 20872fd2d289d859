"""Height grid -> triangle mesh: grid layout, vertical faces at jumps (the reference's move rule), full-size run."""

import dataclasses

import numpy as np

from xp_engine.terrain.config import small_terrain_cfg
from xp_engine.terrain.generate import generate_terrain
from xp_engine.terrain.map import flat_map
from xp_engine.terrain.mesh import grid_triangles, heightfield_to_mesh, vertex_moves


def _with_heights(heights: np.ndarray, cell: float = 0.05):
    return dataclasses.replace(flat_map(size_m=1.0, cell_m=cell), heights_m=heights.astype(np.float32),
                               origin_xy_m=(-1.0, 2.0))


def _normals_z(v: np.ndarray, t: np.ndarray) -> np.ndarray:
    a, b = v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]]
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]


def test_flat_grid_layout():
    m = _with_heights(np.zeros((4, 3)))
    v, t = heightfield_to_mesh(m)
    assert v.dtype == np.float32 and t.dtype == np.int32
    assert v.shape == (12, 3) and t.shape == (2 * 3 * 2, 3)
    np.testing.assert_allclose(v[1 * 3 + 2], (-1.0 + 0.05, 2.0 + 0.1, 0.0), atol=1e-6)  # vertex id i * ny + j
    # Cell (0, 0): vertices 0 (0,0), 1 (0,1), 3 (1,0), 4 (1,1); counter-clockwise from above.
    np.testing.assert_array_equal(t[:2], [[0, 4, 1], [0, 3, 4]])
    np.testing.assert_allclose(_normals_z(v, t), 0.05 * 0.05, rtol=1e-4)  # all up, each half a cell in area
    assert set(np.unique(t)) == set(range(12))


def test_step_up_and_drop_get_vertical_faces():
    h = np.zeros((8, 3))
    h[3:5] = 0.2  # a 2-cell box along x: rise between rows 2 -> 3, drop between rows 4 -> 5
    v, _ = heightfield_to_mesh(_with_heights(h))
    x = v[:, 0].reshape(8, 3)
    expected_rows = -1.0 + 0.05 * np.array([0, 1, 3, 3, 4, 4, 6, 7])  # row 2 moves +1 cell, row 5 moves -1 cell
    np.testing.assert_allclose(x, np.repeat(expected_rows[:, None], 3, axis=1), atol=1e-6)
    # The reference's corner rule also fires on the diagonal across the step and, with move_y = 0 there, shifts
    # those vertices along y too: row 2 (j < ny - 1) moves +1 in y towards (3, j + 1); row 5 (j >= 1) moves -1.
    expected_y = np.repeat(np.arange(3.0)[None, :], 8, axis=0)
    expected_y[2, :2] += 1
    expected_y[5, 1:] -= 1
    np.testing.assert_allclose(v[:, 1].reshape(8, 3), 2.0 + 0.05 * expected_y, atol=1e-6)
    np.testing.assert_allclose(v[:, 2], h.ravel(), atol=1e-7)
    v_plain, _ = heightfield_to_mesh(_with_heights(h), max_slope=None)
    np.testing.assert_allclose(v_plain[:, 0].reshape(8, 3)[:, 0], -1.0 + 0.05 * np.arange(8), atol=1e-6)


def test_sub_threshold_slope_is_not_moved():
    h = np.zeros((8, 3))
    h[:, :] = (0.07 * np.arange(8))[:, None]  # 0.07 m per cell < 1.5 * 0.05
    sx, sy = vertex_moves(h, 0.075)
    assert not sx.any() and not sy.any()


def test_corner_rule_on_a_bump():
    h = np.zeros((5, 5))
    h[2, 2] = 0.3
    sx, sy = vertex_moves(h, 0.075)
    ex, ey = np.zeros((5, 5), np.int8), np.zeros((5, 5), np.int8)
    ex[1, 2], ex[3, 2] = 1, -1  # x neighbours move towards the bump
    ey[2, 1], ey[2, 3] = 1, -1
    ex[1, 1] = ey[1, 1] = 1  # (1, 1) and (3, 3) are on the main diagonal: moved diagonally (move_corners)
    ex[3, 3] = ey[3, 3] = -1
    np.testing.assert_array_equal(sx, ex)
    np.testing.assert_array_equal(sy, ey)


def test_generated_map_jumps_are_vertical():
    m = generate_terrain(small_terrain_cfg())
    v, t = heightfield_to_mesh(m)
    nx, ny = m.heights_m.shape
    assert v.shape == (nx * ny, 3) and t.shape == (2 * (nx - 1) * (ny - 1), 3)
    assert t.min() == 0 and t.max() == nx * ny - 1
    np.testing.assert_array_equal(v[:, 2], m.heights_m.ravel())
    x = v[:, 0].reshape(nx, ny)
    h = m.heights_m
    rise = np.diff(h, axis=0)  # [nx - 1, ny], between rows i and i + 1
    jump = np.abs(rise) > np.float32(0.075)
    # Every jump along x on a straight edge (same jump at the y neighbours, none at the x neighbours: no corner,
    # no one-cell step) becomes a vertical face: both vertices share one x. At corners and one-cell features the
    # reference's summed moves (x, y, diagonal) do not always line up, so those are left out.
    sign = np.sign(rise) * jump
    straight = jump.copy()
    straight[:, 1:-1] &= (sign[:, :-2] == sign[:, 1:-1]) & (sign[:, 2:] == sign[:, 1:-1])
    straight[:, [0, -1]] = False
    straight[1:] &= ~jump[:-1]
    straight[:-1] &= ~jump[1:]
    assert straight.sum() > 0.8 * jump.sum() > 1000
    np.testing.assert_allclose(x[:-1][straight], x[1:][straight], atol=1e-5)
    # Away from jumps the grid is untouched; moves are at most one cell.
    grid_x = m.origin_xy_m[0] + np.arange(nx)[:, None] * m.cell_m
    assert np.abs(x - grid_x).max() <= m.cell_m + 1e-5
    flat = ~np.pad(jump, ((0, 1), (0, 0))) & ~np.pad(jump, ((1, 0), (0, 0)))
    assert np.mean(np.abs(x - grid_x)[flat] < 1e-5) > 0.99


def test_full_default_size_grid_runs():
    # 3800 x 3400 cells (the default map's shape) with a few obstacles: 12.9 M vertices, 25.8 M triangles.
    h = np.zeros((3800, 3400), dtype=np.float32)
    h[1000:1010, :] = 0.5
    v, t = heightfield_to_mesh(_with_heights(h))
    assert v.shape == (3800 * 3400, 3) and t.shape == (2 * 3799 * 3399, 3)
    np.testing.assert_array_equal(t[-2:], grid_triangles(3800, 3400)[-2:])
    assert v[999 * 3400, 0] == v[1000 * 3400, 0]
