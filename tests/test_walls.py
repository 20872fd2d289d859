"""Vertical walls in the probe contacts: the reference mesh's faces at hurdles, step edges and gap edges, where the
plain heightfield has a one-cell ramp (kernel vs numpy reference, vs the reference mesh, and the contact cases)."""

import newton
import numpy as np
import pytest
import warp as wp

from xp_engine.kernels.height_grid import make_height_grid
from xp_engine.kernels.hfield_contacts import (
    _closest_on_triangle_np,
    hfield_probe_contacts,
    dilate_max_numpy,
    hfield_probe_contacts_numpy,
    make_terrain_walls,
    wall_moves,
    wall_tables_numpy,
)
from xp_engine.terrain.mesh import grid_triangles, vertex_moves
from walls_course import CELL, VS, course_heights

ORIGIN = (0.0, 0.0)
GAP = 0.01
TOE_R = 0.02  # the A1 foot sphere
SHIN_R = 0.02


_course = course_heights


def _contacts(device, pts, radius, heights, walls: bool):
    """Probe contacts of world points (one body at the identity pose): {probe: (separation, normal, point0)}."""
    n = len(pts)
    probes = {"shape": wp.array(np.arange(n, dtype=np.int32), device=device),
              "body": wp.zeros(n, dtype=wp.int32, device=device),
              "local": wp.array(np.asarray(pts, np.float32), dtype=wp.vec3, device=device),
              "radius": wp.array(np.asarray(radius, np.float32), device=device)}
    body_q = wp.array([np.array([0, 0, 0, 0, 0, 0, 1], np.float32)], dtype=wp.transform, device=device)
    contacts = newton.Contacts(2 * n, 0, device=device)
    probe_of = wp.full(2 * n, -1, dtype=wp.int32, device=device)
    hfield_probe_contacts(body_q, probes, make_height_grid(heights, ORIGIN, CELL, device=device), GAP, 0, 0.0,
                          wp.zeros(n, dtype=wp.float32, device=device), contacts, probe_of,
                          wp.zeros(1, dtype=wp.int32, device=device), device,
                          walls=make_terrain_walls(heights, CELL, VS, device=device, enabled=walls))
    k = int(contacts.rigid_contact_count.numpy()[0])
    normal, point0 = contacts.rigid_contact_normal.numpy()[:k], contacts.rigid_contact_point0.numpy()[:k]
    out = {}
    for slot, probe in enumerate(probe_of.numpy()[:k]):
        sep = float(normal[slot] @ (np.asarray(pts[probe], np.float64) - point0[slot])) - float(radius[probe])
        out[int(probe)] = (sep, normal[slot].astype(np.float64), point0[slot].astype(np.float64))
    return out


def _reference_mesh(heights):
    """The reference's terrain mesh (terrain.mesh's rule, jumps compared in whole 5 mm units): vertices [V, 3],
    triangles [T, 3]."""
    nx, ny = heights.shape
    sx, sy = vertex_moves(np.round(heights.astype(np.float64) / VS), 1.5 * CELL / VS)
    gx, gy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    verts = np.stack([ORIGIN[0] + (gx + sx) * CELL, ORIGIN[1] + (gy + sy) * CELL, heights], axis=-1)
    return verts.reshape(-1, 3).astype(np.float64), grid_triangles(nx, ny)


def _mesh_distance_and_inside(p, verts, tris):
    """Brute force over the whole mesh: distance from p to it, and whether p is under its highest face over p."""
    d = min(np.linalg.norm(p - _closest_on_triangle_np(p, *verts[t])) for t in tris)
    tops = []
    for t in tris:
        a, b, c = verts[t]
        det = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])
        if abs(det) < 1e-12:
            continue  # a vertical face covers no area
        l1 = ((p[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (p[1] - a[1])) / det
        l2 = ((b[0] - a[0]) * (p[1] - a[1]) - (p[0] - a[0]) * (b[1] - a[1])) / det
        if min(1 - l1 - l2, l1, l2) >= -1e-9:
            tops.append((1 - l1 - l2) * a[2] + l1 * b[2] + l2 * c[2])
    return d, p[2] < max(tops)


def test_wall_moves_follow_the_reference_rule_in_height_units():
    h = np.zeros((6, 3), np.float32)
    h[2:] = 15 * VS  # exactly the threshold (1.5 cells' height = 15 units): no wall
    mx, my = wall_moves(h, CELL, VS)
    assert not mx.any() and not my.any()
    h[2:] = 16 * VS
    mx, my = wall_moves(h, CELL, VS)
    assert mx[1].tolist() == [1, 1, 1] and np.count_nonzero(mx) == 3  # the low vertex moves onto the high one
    # the diagonal rise moves it along y too (the reference's move_corners, used where the axis has no move)
    assert my[1].tolist() == [1, 1, 0] and np.count_nonzero(my) == 2
    h = _course()
    mx, _ = wall_moves(h, CELL, VS)
    # step up: vertex 9 -> x of 10; hurdle: 15 -> 16 and 20 -> 19; gap: 26 -> 25 and 31 -> 32; roughness: none
    assert sorted(np.flatnonzero(mx[:, 5])) == [9, 15, 20, 26, 31]
    assert mx[9, 5] == 1 and mx[15, 5] == 1 and mx[20, 5] == -1 and mx[26, 5] == -1 and mx[31, 5] == 1


def test_kernel_matches_numpy_reference_with_walls(device):
    rng = np.random.default_rng(5)
    h = _course()
    n = 500
    pts = np.stack([rng.uniform(0.3, 1.9, n), rng.uniform(0.1, 0.45, n), rng.uniform(-0.25, 0.35, n)], axis=1)
    radius = rng.choice([0.0, TOE_R, 0.046], n)
    got = _contacts(device, pts, radius, h, walls=True)
    mx, my = wall_moves(h, CELL, VS)
    ref = hfield_probe_contacts_numpy(pts, radius, h, ORIGIN, CELL, GAP, mx, my)
    active = [i for i, r in enumerate(ref) if r is not None]
    assert 80 < len(active) < n
    assert sorted(got) == active
    for i in active:
        sep, normal, point0 = got[i]
        np.testing.assert_allclose(sep, ref[i]["separation"], atol=3e-5)
        np.testing.assert_allclose(point0, ref[i]["point0"], atol=3e-5)
        np.testing.assert_allclose(normal, ref[i]["normal"], atol=2e-3)
    # the plain grid is the same kernel with zero moves
    plain = hfield_probe_contacts_numpy(pts, radius, h, ORIGIN, CELL, GAP)
    assert any((a is None) != (b is None) for a, b in zip(plain, ref))  # the walls change the contact set


def test_contacts_match_the_reference_mesh_near_walls(device):
    """Separation and side (above / below) of every contact near the hurdle, step and gap edges equal the brute
    force over the whole reference mesh."""
    rng = np.random.default_rng(11)
    h = _course()
    edges_x = np.array([0.5, 0.8, 0.95, 1.25, 1.6])
    n = 240
    pts = np.stack([rng.choice(edges_x, n) + rng.uniform(-0.04, 0.04, n), rng.uniform(0.1, 0.45, n),
                    rng.uniform(-0.2, 0.33, n)], axis=1)
    radius = np.full(n, TOE_R)
    got = _contacts(device, pts, radius, h, walls=True)
    verts, tris = _reference_mesh(h)
    near = {i: c for i, c in got.items() if abs(c[0]) < 0.03}  # touching or up to 3 cm in (a body, not a probe, deep)
    assert len(near) > 40
    for i, (sep, _, _) in near.items():
        d, inside = _mesh_distance_and_inside(pts[i], verts, tris)
        np.testing.assert_allclose(sep, (-d if inside else d) - TOE_R, atol=5e-5)


def _one(device, p, r, walls):
    out = _contacts(device, np.array([p]), np.array([r]), _course(), walls)
    assert 0 in out, f"no contact for the probe at {p} (walls={walls})"
    return out[0]


def test_shin_against_a_hurdle_meets_a_vertical_wall(device):
    # the hurdle's front face is at x = 0.8 m (vertex 16), 0.3 m high over the 0.2 m step top; a shin sphere 1.5 cm
    # short of it at mid height
    p = (0.8 - SHIN_R + 0.005, 0.25, 0.25)
    sep, n, _ = _one(device, p, SHIN_R, walls=True)
    np.testing.assert_allclose(n, [-1.0, 0.0, 0.0], atol=1e-5)
    np.testing.assert_allclose(sep, -0.005, atol=1e-5)
    sep_r, n_r, _ = _one(device, p, SHIN_R, walls=False)
    assert n_r[2] > 0.4  # the ramp (x 0.75-0.8 m) lifts the leg along its slope
    assert sep_r < -0.02  # from deeper inside it


def test_toe_at_a_step_lip_is_pushed_back_by_the_wall(device):
    # the toe's centre 5 mm short of the step's face (x = 0.5 m) at the height of its top edge: the wall pushes it
    # straight back, where the ramp on the low cell (x 0.45-0.5 m) lifts it onto the step
    p = (0.5 - 0.005, 0.25, 0.2)
    sep, n, _ = _one(device, p, TOE_R, walls=True)
    np.testing.assert_allclose(n, [-1.0, 0.0, 0.0], atol=1e-5)
    np.testing.assert_allclose(sep, 0.005 - TOE_R, atol=1e-5)
    _, n_r, _ = _one(device, p, TOE_R, walls=False)
    assert n_r[0] < -0.9 and n_r[2] > 0.2


def test_toe_at_the_foot_of_a_step_stands_on_flat_ground(device):
    # 3 cm in front of the face, resting on the ground: flat ground up to the wall, where the ramp starts 5 cm early
    p = (0.5 - 0.03, 0.25, TOE_R)
    sep, n, _ = _one(device, p, TOE_R, walls=True)
    np.testing.assert_allclose(n, [0.0, 0.0, 1.0], atol=1e-5)
    np.testing.assert_allclose(sep, 0.0, atol=1e-5)
    sep_r, n_r, _ = _one(device, p, TOE_R, walls=False)
    assert n_r[0] < -0.9 and sep_r < -0.02


def test_toe_over_a_gap_edge_meets_the_pit_wall(device):
    # the platform ends at x = 1.25 m (vertex 25): the pit's wall is vertical there; a toe 1.5 cm past the edge, just
    # below the platform top
    p = (1.25 + 0.015, 0.25, 0.15)
    sep, n, _ = _one(device, p, TOE_R, walls=True)
    np.testing.assert_allclose(n, [1.0, 0.0, 0.0], atol=1e-5)
    np.testing.assert_allclose(sep, -0.005, atol=1e-5)
    _, n_r, _ = _one(device, p, TOE_R, walls=False)
    assert n_r[2] > 0.1  # the ramp into the pit (x 1.25-1.3 m) holds it up


def test_walls_leave_flat_ground_and_roughness_unchanged(device):
    rng = np.random.default_rng(2)
    n = 120
    pts = np.stack([rng.uniform(1.72, 1.9, n), rng.uniform(0.1, 0.45, n), rng.uniform(0.19, 0.26, n)], axis=1)
    radius = np.full(n, TOE_R)
    a = _contacts(device, pts, radius, _course(), walls=True)
    b = _contacts(device, pts, radius, _course(), walls=False)
    assert len(a) > 20 and sorted(a) == sorted(b)
    for k in a:
        np.testing.assert_allclose(a[k][0], b[k][0], atol=1e-6)
        np.testing.assert_allclose(a[k][1], b[k][1], atol=1e-6)


@pytest.mark.parametrize("walls", [True, False])
def test_the_physics_core_collides_with_the_mesh_its_config_names(walls):
    import dataclasses

    from xp_engine.sim.config import SimCfg
    from xp_engine.sim.physics import PhysicsCore
    from xp_engine.terrain.map import flat_map

    tm = flat_map(size_m=3.0, cell_m=CELL)
    h = tm.heights_m.copy()
    h[h.shape[0] // 2:, :] = 0.2  # a 0.2 m step across the map
    tm = dataclasses.replace(tm, heights_m=h, vertical_step_m=VS)
    assert SimCfg().terrain_walls is True  # the reference's mesh by default
    core = PhysicsCore(SimCfg(num_envs=1, device="cpu", terrain_walls=walls), terrain=tm)
    pc = core.probe_contacts
    mx, my = wall_moves(h, CELL, VS)
    assert pc.walls.enabled == int(walls) and mx.any()
    if walls:
        np.testing.assert_array_equal(pc.walls.move_x.numpy(), mx)
        np.testing.assert_array_equal(pc.walls.move_y.numpy(), my)
    assert pc.grid.heights_m.shape == h.shape


def test_neighbourhood_tables_bound_every_vertex_within_two_cells():
    rng = np.random.default_rng(4)
    h = (np.round(rng.uniform(-0.3, 0.3, (17, 13)) / VS) * VS).astype(np.float32)
    t = wall_tables_numpy(h, CELL, VS)
    moved = (t["move_x"] != 0) | (t["move_y"] != 0)
    assert moved.any() and not moved.all()
    for i in range(17):
        for j in range(13):
            win = (slice(max(i - 2, 0), i + 3), slice(max(j - 2, 0), j + 3))
            assert t["top_near_m"][i, j] == h[win].max()
            assert t["moved_near"][i, j] == int(moved[win].any())
    np.testing.assert_array_equal(dilate_max_numpy(np.eye(3, dtype=np.int8), 1), np.ones((3, 3), np.int8))


def test_a_walls_setting_that_is_not_a_bool_is_refused():
    from xp_engine.sim.config import SimCfg

    for bad in ("False", 0, None):
        with pytest.raises(ValueError, match="SimCfg.terrain_walls must be True or False"):
            SimCfg(terrain_walls=bad)


def test_probe_spacing_sets_the_box_lattice_of_the_physics_core():
    """SimCfg.probe_spacing_m: the robot boxes' probe points lie at most that far apart (default: one terrain cell);
    a spacing that is not a positive distance is refused naming the field."""
    from xp_engine.sim.config import SimCfg
    from xp_engine.sim.physics import PhysicsCore
    from xp_engine.terrain.map import flat_map

    tm = flat_map(size_m=2.0, cell_m=CELL)
    counts = {}
    for spacing in (None, 0.02):
        pc = PhysicsCore(SimCfg(num_envs=1, device="cpu", probe_spacing_m=spacing), terrain=tm).probe_contacts
        shape, local = pc.probes["shape"].numpy(), pc.probes["local"].numpy()
        counts[spacing] = len(shape)
        limit = CELL if spacing is None else spacing
        for s in np.unique(shape):
            pts = local[shape == s].astype(np.float64)
            if len(pts) < 2:
                continue  # a sphere: one probe
            d = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(len(pts)) * 1e9
            assert d.min(axis=1).max() <= limit + 1e-6, (s, spacing)  # every probe has a neighbour within the limit
    assert counts[0.02] > 2 * counts[None]
    for bad in (0.0, -0.01, float("nan"), "1cm"):
        with pytest.raises(ValueError, match="SimCfg.probe_spacing_m must be None or a distance > 0"):
            SimCfg(probe_spacing_m=bad)
