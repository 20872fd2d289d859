"""Vertical walls in the contact models without probes: the box builder (``terrain/walls.py``), plain MuJoCo
(``sim2sim``), the batched ``mujoco`` path's MuJoCo contacts (boxes over a floor heightfield) and the Newton
pipeline on the reference mesh (``sim/terrain_shapes.py``). A foot or shin pressed against a hurdle's face must be
pushed straight back and a toe on a step's lip straight up, as on the reference mesh (``tests/test_walls.py``)."""

import dataclasses

import mujoco
import numpy as np
import pytest

from xp_engine.terrain.map import TerrainMap, flat_map
from xp_engine.terrain.mesh import heightfield_to_mesh
from xp_engine.terrain.walls import HFIELD_BASE_M, merge_rectangles, wall_boxes, wall_squares
from walls_course import CELL, VS, course_heights

TOE_R = 0.02  # the A1 foot sphere
SHIN_HALF = (0.008, 0.008, 0.1)  # the A1 calf box (0.2 x 0.016 x 0.016 m), standing upright
Y_SLOTS = (0.1, 0.2, 0.3, 0.4)  # one probe per y (the course is the same along y), clear of each other


_heights = course_heights


def _map(h: np.ndarray) -> TerrainMap:
    return dataclasses.replace(flat_map(size_m=1.0, cell_m=CELL), heights_m=h, origin_xy_m=(0.0, 0.0),
                               vertical_step_m=VS)


# ------------------------------------------------------------------------------------------------ the builder
def _mesh_height(tm: TerrainMap, xy: np.ndarray) -> np.ndarray:
    """Height of the reference mesh's highest face over each point (brute force over every triangle), [P]; NaN where
    no face covers it (the corner rule's moves leave holes at the grid's outer rows)."""
    v, t = heightfield_to_mesh(tm, in_height_units=True)
    a, b, c = (v[t[:, k]].astype(np.float64) for k in range(3))
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    keep = np.abs(det) > 1e-9  # vertical faces cover no area
    a, b, c, det = a[keep], b[keep], c[keep], det[keep]
    out = np.full(len(xy), np.nan)
    for p, (x, y) in enumerate(xy):
        l1 = ((x - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (y - a[:, 1])) / det
        l2 = ((b[:, 0] - a[:, 0]) * (y - a[:, 1]) - (x - a[:, 0]) * (b[:, 1] - a[:, 1])) / det
        inside = (l1 >= -1e-9) & (l2 >= -1e-9) & (1 - l1 - l2 >= -1e-9)
        z = (1 - l1 - l2) * a[:, 2] + l1 * b[:, 2] + l2 * c[:, 2]
        if inside.any():
            out[p] = z[inside].max()
    return out


def _grid_height(tm: TerrainMap, heights: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """The plain grid of ``heights`` (the reference's triangulation: diagonal (i, j)-(i+1, j+1)) at points, [P]."""
    u = (xy - np.asarray(tm.origin_xy_m)) / tm.cell_m
    nx, ny = heights.shape
    i = np.clip(np.floor(u[:, 0]).astype(int), 0, nx - 2)
    j = np.clip(np.floor(u[:, 1]).astype(int), 0, ny - 2)
    fx, fy = u[:, 0] - i, u[:, 1] - j
    h = heights.astype(np.float64)
    h00, h10, h01, h11 = h[i, j], h[i + 1, j], h[i, j + 1], h[i + 1, j + 1]
    return np.where(fx >= fy, h00 + fx * (h10 - h00) + fy * (h11 - h10), h00 + fy * (h01 - h00) + fx * (h11 - h01))


def test_merge_rectangles_cover_the_mask_exactly_once():
    rng = np.random.default_rng(3)
    mask = rng.random((30, 25)) < 0.6
    values = np.round(rng.uniform(0.0, 0.05, mask.shape) / VS) * VS
    for tol in (0.0, 0.01, 1.0):
        rects = merge_rectangles(mask, values, tol)
        cover = np.zeros(mask.shape, np.int64)
        for i0, i1, j0, j1 in rects:
            assert i1 > i0 and j1 > j0
            cover[i0:i1, j0:j1] += 1
            v = values[i0:i1, j0:j1]
            assert v.max() - v.min() <= tol + 1e-12
        np.testing.assert_array_equal(cover, mask.astype(np.int64))  # the union is the mask, no overlaps
    assert len(merge_rectangles(mask, values, 1.0)) < len(merge_rectangles(mask, values, 0.0))
    assert len(merge_rectangles(np.ones((7, 5), bool), np.zeros((7, 5)))) == 1


def test_wall_squares_of_the_course():
    h = _heights()
    ws = wall_squares(h, CELL, VS)
    rows = sorted(set(np.nonzero(ws.mask)[0]))
    # boxes on the high side of each wall: the step top's first square (10), both squares of the hurdle's ring (16,
    # 18; its middle square 17 keeps the floor's true heights), the platform edges at the gap (24, 32)
    assert rows == [10, 16, 18, 24, 32]
    np.testing.assert_allclose(ws.top_m[16][ws.mask[16]], 0.3)
    np.testing.assert_allclose(ws.top_m[24][ws.mask[24]], 0.2)
    # the walls' top edges are lowered to the ground in front of them; everything else keeps its height
    lowered = ~np.isclose(ws.floor_m, h)
    assert sorted(set(np.nonzero(lowered)[0])) == [10, 16, 19, 25, 32]
    np.testing.assert_allclose(ws.floor_m[16], 0.2)
    np.testing.assert_allclose(ws.floor_m[25], -0.2)
    np.testing.assert_allclose(ws.floor_m[:, 0][np.isclose(ws.floor_m[:, 0], h[:, 0])], h[:, 0][~lowered[:, 0]])


def test_floor_and_boxes_are_the_reference_mesh():
    """max(floor, boxes) equals the reference mesh's top everywhere on the course (its obstacles have flat tops),
    where the plain grid is off by up to a whole obstacle's height next to every wall."""
    tm = _map(_heights())
    boxes = wall_boxes(tm)
    rng = np.random.default_rng(7)
    xy = np.stack([rng.uniform(0.0, 39 * CELL, 3000), rng.uniform(CELL, 10 * CELL, 3000)], axis=1)
    u = xy[:, 0] / CELL
    xy = xy[np.abs(u - np.round(u)) > 1e-3]  # not on a wall's plane (x on a grid line)
    ref = _mesh_height(tm, xy)
    assert np.mean(np.isfinite(ref)) > 0.99
    xy, ref = xy[np.isfinite(ref)], ref[np.isfinite(ref)]
    ours = boxes.surface_at(xy, lambda p: _grid_height(tm, boxes.floor_m, p))
    np.testing.assert_allclose(ours, ref, atol=1e-6)
    plain = _grid_height(tm, tm.heights_m, xy)
    assert np.abs(plain - ref).max() > 0.35 and np.mean(np.abs(plain - ref) > 0.01) > 0.1


def test_few_boxes_on_a_hurdle_course():
    from xp_engine.evaluation.courses import build_course
    from xp_engine.terrain.config import small_terrain_cfg

    course = build_course("hurdle", small_terrain_cfg(), difficulties=[0.5], lanes_per_difficulty=1,
                          roughness_m=(0.0, 0.0))
    tm = course.terrain
    ws = wall_squares(tm.heights_m, tm.cell_m, tm.vertical_step_m)
    boxes = wall_boxes(tm)
    cover = np.zeros(ws.mask.shape, np.int64)
    for i0, i1, j0, j1 in boxes.rects:
        cover[i0:i1, j0:j1] += 1
    np.testing.assert_array_equal(cover, ws.mask.astype(np.int64))  # exactly the wall squares, no overlaps
    hurdles = tm.num_goals - 2
    assert 1 <= boxes.count <= 4 * hurdles, boxes.count  # each hurdle's ring: front, back and two sides at most
    assert np.all(boxes.half_m > 0)
    rough = wall_boxes(build_course("hurdle", small_terrain_cfg(), difficulties=[0.5], lanes_per_difficulty=1).terrain)
    assert rough.count <= 8 * hurdles, rough.count  # 2 cm roughness on the lips: tops within 2 cm merge


# ------------------------------------------------------------------------------------------ contacts per path
# (name, geom, centre, expected normal from the terrain into the robot geom); the same cases as the probes'
CASES = (
    ("foot at the hurdle's face", "sphere", (0.8 - TOE_R + 0.004, 0.25), 0.25, (-1.0, 0.0, 0.0)),
    ("shin at the hurdle's face", "box", (0.8 - SHIN_HALF[0] + 0.003, 0.25), 0.215 + SHIN_HALF[2], (-1.0, 0.0, 0.0)),
    ("toe on the step's lip", "sphere", (0.5 + 0.01, 0.25), 0.2 + TOE_R - 0.002, (0.0, 0.0, 1.0)),
    ("toe past the gap's edge", "sphere", (1.25 + TOE_R - 0.004, 0.25), 0.15, (1.0, 0.0, 0.0)),
)


def _probe_poses():
    """(geom kind, world centre) per case, each at its own y."""
    return [(kind, (x, y, z)) for (_, kind, (x, _), z, _), y in zip(CASES, Y_SLOTS)]


def _plain_mujoco_contacts(walls: bool) -> list[list[tuple[np.ndarray, float]]]:
    """Per case: (normal terrain -> robot geom, depth [m]) of each penetrating contact, plain MuJoCo C."""
    from xp_engine.sim2sim.model import add_terrain

    spec = mujoco.MjSpec()
    hfield = add_terrain(spec, _map(_heights()), 1.0, walls=walls)
    for k, (kind, pos) in enumerate(_probe_poses()):
        body = spec.worldbody.add_body(name=f"probe{k}", pos=pos)
        body.add_freejoint()
        gtype, size = ((mujoco.mjtGeom.mjGEOM_SPHERE, [TOE_R, 0, 0]) if kind == "sphere"
                       else (mujoco.mjtGeom.mjGEOM_BOX, list(SHIN_HALF)))
        body.add_geom(type=gtype, size=size, contype=1, conaffinity=0)
    model = spec.compile()
    model.hfield_data[:] = hfield[0].ravel().astype(np.float32)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    out = [[] for _ in CASES]
    for c in data.contact[: data.ncon]:
        for geom, sign in ((c.geom1, -1.0), (c.geom2, 1.0)):  # frame[0] points from geom1 to geom2
            body = model.geom_bodyid[geom]
            if body > 0 and c.dist < 0:
                out[body - 1].append((sign * np.asarray(c.frame[:3]), -float(c.dist)))
    return out


def _newton_model(path: str, walls: bool):
    import newton
    import warp as wp

    from xp_engine.sim.terrain_shapes import add_terrain_shapes

    builder = newton.ModelBuilder()
    builder.rigid_gap = 0.005
    for k, (kind, pos) in enumerate(_probe_poses()):
        body = builder.add_body(xform=wp.transform(pos, wp.quat_identity()), mass=0.1, label=f"probe{k}")
        if kind == "sphere":
            builder.add_shape_sphere(body, radius=TOE_R, label=f"probe{k}")
        else:
            builder.add_shape_box(body, hx=SHIN_HALF[0], hy=SHIN_HALF[1], hz=SHIN_HALF[2], label=f"probe{k}")
    shapes = add_terrain_shapes(builder, _map(_heights()), path, walls, 1.0)
    model = builder.finalize(device="cpu")
    state = model.state()
    newton.eval_fk(model, model.joint_q, model.joint_qd, state)
    return model, state, shapes


def _batched_mujoco_contacts(walls: bool):
    """As ``_plain_mujoco_contacts``, from MuJoCo Warp's own collision in Newton's SolverMuJoCo (the ``mujoco``
    contact path's terrain shapes)."""
    import newton

    model, state, _ = _newton_model("mujoco", walls)
    solver = newton.solvers.SolverMuJoCo(model, use_mujoco_contacts=True, nconmax=64, njmax=256)
    solver.step(state, model.state(), model.control(), None, 1e-4)  # collides the initial state
    d, m = solver.mjw_data, solver.mj_model
    n = int(d.nacon.numpy()[0])
    geoms, frames, dists = d.contact.geom.numpy()[:n], d.contact.frame.numpy()[:n], d.contact.dist.numpy()[:n]
    out = [[] for _ in CASES]
    for (g1, g2), frame, dist in zip(geoms, frames, dists):
        for geom, sign in ((g1, -1.0), (g2, 1.0)):
            name = m.geom(int(geom)).name
            if name.startswith("probe") and dist < 0:
                out[int(name[5:].split("_")[0])].append((sign * frame[0].astype(np.float64), -float(dist)))
    return out


def _newton_pipeline_contacts(walls: bool):
    """As ``_plain_mujoco_contacts``, from Newton's CollisionPipeline (the ``newton`` contact path's terrain)."""
    import newton

    model, state, shapes = _newton_model("newton", walls)
    pipeline = newton.CollisionPipeline(model, soft_contact_max=0)
    contacts = pipeline.contacts()
    pipeline.collide(state, contacts)
    n = int(contacts.rigid_contact_count.numpy()[0])
    s0, s1 = contacts.rigid_contact_shape0.numpy()[:n], contacts.rigid_contact_shape1.numpy()[:n]
    p0, p1 = contacts.rigid_contact_point0.numpy()[:n], contacts.rigid_contact_point1.numpy()[:n]
    m0, m1 = contacts.rigid_contact_margin0.numpy()[:n], contacts.rigid_contact_margin1.numpy()[:n]
    normal = contacts.rigid_contact_normal.numpy()[:n].astype(np.float64)
    body_q = state.body_q.numpy()
    shape_body = model.shape_body.numpy()
    out = [[] for _ in CASES]
    for k in range(n):
        a, b = int(s0[k]), int(s1[k])
        world = [p if shape_body[s] < 0 else p + body_q[shape_body[s], :3] for s, p in ((a, p0[k]), (b, p1[k]))]
        depth = -(float(normal[k] @ (world[1] - world[0])) - float(m0[k] + m1[k]))  # identity body rotations
        robot, sign = (b, 1.0) if a in shapes else (a, -1.0)  # the normal points from shape0 to shape1
        if depth > 0:
            out[int(shape_body[robot])].append((sign * normal[k], depth))
    return out


PATHS = {"plain MuJoCo (sim2sim)": _plain_mujoco_contacts, "mujoco path (MuJoCo Warp)": _batched_mujoco_contacts,
         "newton path (CollisionPipeline)": _newton_pipeline_contacts}


def _mean_normal(contacts) -> np.ndarray:
    """Depth-weighted mean of the contact normals, unit length."""
    n = sum(depth * normal for normal, depth in contacts)
    return n / np.linalg.norm(n)


@pytest.mark.parametrize("path", list(PATHS))
def test_walls_give_horizontal_normals_at_faces_and_vertical_on_lips(path):
    got = PATHS[path](walls=True)
    for (name, _, _, _, expected), contacts in zip(CASES, got):
        assert contacts, f"{path}: no contact for the {name}"
        deepest = max(contacts, key=lambda c: c[1])
        np.testing.assert_allclose(deepest[0], expected, atol=0.02, err_msg=f"{path}: deepest, {name}")
        # the Newton pipeline adds shallow contacts on the mesh triangles' inner edges (a sphere 4 mm into a wall:
        # normal (0.93, 0.36, -0.05) at 2.8 mm beside (1, 0, 0) at 4 mm); the depth-weighted normal still points out
        mean = _mean_normal(contacts)
        assert mean @ np.asarray(expected) > 0.95, f"{path}: {name}: mean normal {mean}"
        assert (abs(mean[2]) < 0.1) if expected[2] == 0 else (mean[2] > 0.95), f"{path}: {name}: mean normal {mean}"
        assert deepest[1] < 0.006, f"{path}: {name} sinks {deepest[1]:.4f} m into the terrain"


@pytest.mark.parametrize("path", list(PATHS))
def test_ramps_do_not(path):
    """The same probes on the plain heightfield (``walls=False``): a foot or shin at a face meets the ramp over the
    cell in front of it, deeper than the wall (or pushed sideways or up by it)."""
    got = PATHS[path](walls=False)
    for case in (0, 1):
        deepest = max(got[case], key=lambda c: c[1])
        assert deepest[1] > 0.006 or abs(deepest[0][0]) < 0.98, (path, CASES[case][0], deepest)


def test_sim2sim_model_has_the_wall_boxes_by_default():
    from xp_engine.sim2sim.model import MujocoA1, MujocoCfg

    tm = _map(_heights())
    n_boxes = wall_boxes(tm).count
    assert MujocoCfg().terrain_walls is True
    walls = MujocoA1(tm)
    ramps = MujocoA1(tm, MujocoCfg(terrain_walls=False))
    box = int(mujoco.mjtGeom.mjGEOM_BOX)
    terrain_boxes = [g for g in range(walls.model.ngeom) if walls.model.geom(g).name.startswith("terrain_wall_")]
    assert len(terrain_boxes) == n_boxes > 0 and all(walls.model.geom_type[g] == box for g in terrain_boxes)
    assert ramps.model.ngeom == walls.model.ngeom - n_boxes
    with pytest.raises(ValueError, match="terrain_walls must be True or False"):
        MujocoCfg(terrain_walls="no")


@pytest.mark.parametrize("path", ["mujoco", "newton"])
@pytest.mark.parametrize("walls", [True, False])
def test_the_physics_core_builds_the_terrain_its_path_needs(path, walls):
    import newton

    from xp_engine.sim.config import SimCfg
    from xp_engine.sim.physics import PhysicsCore

    tm = flat_map(size_m=3.0, cell_m=CELL)
    h = tm.heights_m.copy()
    h[h.shape[0] // 2:, :] = 0.2  # a 0.2 m step across the map
    tm = dataclasses.replace(tm, heights_m=h, vertical_step_m=VS)
    core = PhysicsCore(SimCfg(num_envs=1, device="cpu", contact_path=path, terrain_walls=walls), terrain=tm)
    kinds = core.model.shape_type.numpy()[core.terrain_shapes]
    labels = [core.model.shape_label[s] for s in core.terrain_shapes]
    if walls and path == "mujoco":
        boxes = wall_boxes(tm)
        assert kinds[0] == int(newton.GeoType.HFIELD) and np.all(kinds[1:] == int(newton.GeoType.BOX))
        assert len(kinds) == 1 + boxes.count and labels[1] == "terrain_wall_0"
        assert 1 <= boxes.count <= 2  # the step's lip: one strip across the map (two where the grid edge cuts it)
    elif walls:
        assert list(kinds) == [int(newton.GeoType.MESH)]
    else:
        assert list(kinds) == [int(newton.GeoType.HFIELD)]
    assert labels[0] == "terrain"
    if kinds[0] == int(newton.GeoType.HFIELD):  # MuJoCo's heightfield stands on a solid base, as in plain MuJoCo
        assert core.solver.mj_model.hfield_size[0][3] == pytest.approx(HFIELD_BASE_M)
    core.step()  # builds, steps
    assert torch_finite(core.root_pos_w)


def torch_finite(t) -> bool:
    import torch

    return bool(torch.isfinite(t).all())


def test_the_mujoco_path_refuses_more_wall_boxes_than_mujoco_warp_takes(monkeypatch):
    import newton

    from xp_engine.sim import terrain_shapes

    tm = _map(_heights())
    count = wall_boxes(tm).count
    monkeypatch.setattr(terrain_shapes, "MAX_WALL_BOXES", count - 1)
    with pytest.raises(ValueError, match=f"needs {count} wall boxes on the mujoco contact path"):
        terrain_shapes.add_terrain_shapes(newton.ModelBuilder(), tm, "mujoco", True, 1.0)
    for path, walls in (("mujoco", False), ("newton", True), ("probes", True)):
        assert terrain_shapes.add_terrain_shapes(newton.ModelBuilder(), tm, path, walls, 1.0)


def test_leg_boxes_become_capsules_along_their_long_axis():
    """SimCfg.leg_boxes_as_capsules: a box becomes the capsule of its length along its longest axis, radius its
    larger cross-section half extent (the A1's calf box 0.2 x 0.016 x 0.016: r 8 mm, segment half 92 mm)."""
    import warp as wp

    from xp_engine.sim.config import SimCfg
    from xp_engine.sim.physics import box_as_capsule

    for half, axis in (((0.1, 0.008, 0.008), 0), ((0.008, 0.1, 0.012), 1), ((0.0123, 0.017, 0.1), 2)):
        kind, (r, hh, _), rot = box_as_capsule(half)
        others = [h for i, h in enumerate(half) if i != axis]
        assert kind == "capsule" and r == pytest.approx(max(others)) and hh + r == pytest.approx(half[axis])
        z = np.array(wp.quat_rotate(wp.quat(*rot), wp.vec3(0.0, 0.0, 1.0)))
        np.testing.assert_allclose(np.abs(z), np.eye(3)[axis], atol=1e-6)
    assert SimCfg().leg_boxes_as_capsules is False
    with pytest.raises(ValueError, match="SimCfg.leg_boxes_as_capsules must be True or False"):
        SimCfg(leg_boxes_as_capsules="yes")


def test_legs_off_the_heightfield_keep_the_wall_boxes():
    """SimCfg.legs_on_heightfield=False (mujoco path): MuJoCo's masks let the thighs and calves meet the wall boxes
    but not the floor heightfield; the feet and the trunk meet both; robot shapes never meet each other."""
    import mujoco

    from xp_engine.sim.config import SimCfg
    from xp_engine.sim.physics import PhysicsCore

    tm = flat_map(size_m=3.0, cell_m=CELL)
    h = tm.heights_m.copy()
    h[h.shape[0] // 2:, :] = 0.2
    tm = dataclasses.replace(tm, heights_m=h, vertical_step_m=VS)
    core = PhysicsCore(SimCfg(num_envs=1, device="cpu", contact_path="mujoco", legs_on_heightfield=False), terrain=tm)
    m = core.solver.mj_model

    def meets(g1, g2):
        return bool((m.geom_contype[g1] & m.geom_conaffinity[g2]) | (m.geom_contype[g2] & m.geom_conaffinity[g1]))

    hfield = [g for g in range(m.ngeom) if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_HFIELD]
    boxes = [g for g in range(m.ngeom) if m.geom_bodyid[g] == 0 and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]
    robot = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[g]): g for g in range(m.ngeom)
             if m.geom_bodyid[g] != 0}
    assert len(hfield) == 1 and boxes
    legs = [g for name, g in robot.items() if name.endswith(("_upper", "_lower"))]
    full = [g for name, g in robot.items() if name.endswith(("_toe", "trunk"))]
    assert len(legs) == 8 and len(full) == 5
    assert not any(meets(g, hfield[0]) for g in legs) and all(meets(g, b) for g in legs for b in boxes)
    assert all(meets(g, hfield[0]) and meets(g, boxes[0]) for g in full)
    assert not any(meets(a, b) for a in robot.values() for b in robot.values())
    assert SimCfg().legs_on_heightfield is True


def _block_map(height_m: float = 0.3):
    """A flat 3 m map with a 1 m x 1 m block of ``height_m`` in its middle."""
    tm = flat_map(size_m=3.0, cell_m=CELL)
    h = tm.heights_m.copy()
    n = h.shape[0]
    lo, hi = n // 2 - int(0.5 / CELL), n // 2 + int(0.5 / CELL)
    h[lo:hi, lo:hi] = height_m
    return dataclasses.replace(tm, heights_m=h, vertical_step_m=VS)


def test_top_boxes_cover_the_obstacle_top_inside_its_ring_of_walls():
    """terrain.walls.top_boxes: the block's top squares inside its wall ring, no ground square, no wall square,
    each once, at the block's height; a flat map gets none."""
    from xp_engine.terrain.walls import top_boxes

    tm = _block_map(0.3)
    ws = wall_squares(tm.heights_m, tm.cell_m, tm.vertical_step_m)
    tops = top_boxes(tm)
    assert 1 <= tops.count <= 4
    covered = np.zeros(ws.mask.shape, dtype=int)
    for i0, i1, j0, j1 in tops.rects:
        covered[i0:i1, j0:j1] += 1
    assert covered.max() == 1 and not (covered.astype(bool) & ws.mask).any()
    floor = ws.floor_m
    raised = np.stack([floor[:-1, :-1], floor[1:, :-1], floor[:-1, 1:], floor[1:, 1:]]).min(axis=0) >= 0.05
    np.testing.assert_array_equal(covered.astype(bool), raised & ~ws.mask)
    np.testing.assert_allclose(tops.center_m[:, 2] + tops.half_m[:, 2], 0.3, atol=1e-6)
    assert top_boxes(flat_map(size_m=3.0, cell_m=CELL)).count == 0


def test_leg_top_boxes_meet_the_legs_only():
    """SimCfg.leg_top_boxes: the legs (off the heightfield) meet the top boxes and the wall boxes; the feet and the
    trunk meet the heightfield and the wall boxes but not the top boxes; the option refuses other settings."""
    import mujoco

    from xp_engine.sim.config import SimCfg
    from xp_engine.sim.physics import PhysicsCore

    core = PhysicsCore(SimCfg(num_envs=1, device="cpu", contact_path="mujoco", legs_on_heightfield=False,
                              leg_top_boxes=True), terrain=_block_map(0.3))
    m = core.solver.mj_model

    def meets(g1, g2):
        return bool((m.geom_contype[g1] & m.geom_conaffinity[g2]) | (m.geom_contype[g2] & m.geom_conaffinity[g1]))

    hfield = [g for g in range(m.ngeom) if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_HFIELD]
    boxes = [g for g in range(m.ngeom) if m.geom_bodyid[g] == 0 and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]
    tops = [g for g in boxes if m.geom_contype[g] == 4]
    walls = [g for g in boxes if m.geom_contype[g] == 2]
    assert tops and walls and len(tops) + len(walls) == len(boxes) == len(core.terrain_shapes) - 1
    assert len(core.terrain_top_shapes) == len(tops)
    robot = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[g]): g for g in range(m.ngeom)
             if m.geom_bodyid[g] != 0}
    legs = [g for name, g in robot.items() if name.endswith(("_upper", "_lower"))]
    full = [g for name, g in robot.items() if name.endswith(("_toe", "trunk"))]
    assert all(meets(g, b) for g in legs for b in tops + walls) and not any(meets(g, hfield[0]) for g in legs)
    assert all(meets(g, hfield[0]) and meets(g, walls[0]) for g in full)
    assert not any(meets(g, t) for g in full for t in tops)
    for bad in ({"legs_on_heightfield": True}, {"contact_path": "probes", "legs_on_heightfield": False},
                {"terrain_walls": False, "legs_on_heightfield": False}):
        with pytest.raises(ValueError, match="SimCfg.leg_top_boxes .* needs it|SimCfg.leg_top_boxes"):
            SimCfg(leg_top_boxes=True, **({"contact_path": "mujoco"} | bad))
