"""Depth camera: analytic scenes, numpy references, the frame ring, artifacts, bad input (every Warp device).

Tolerances: analytic depths within 1e-3 m (the issue's bound; float32 ray maths over <= 3 m is ~1e-6 m off);
kernel vs float64 reference within 1e-4 m; post-processing within 1e-5 (float32 sums of 16 taps).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import warp as wp

from xp_engine.raycast import DepthCamera, DepthCameraCfg, RobotShapes, ShapeKind
from xp_engine.raycast.postprocess import bicubic_resize_reference, process_depth_kernel, process_depth_reference
from xp_engine.raycast.rays import quat_to_matrix
from xp_engine.raycast.render import render_depth_reference
from xp_engine.raycast.shapes import ray_shape_exact_reference, ray_shape_local, ray_shape_local_reference
from xp_engine.terrain.map import TerrainMap, TerrainType, flat_map

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from depth_mesh import render_depth_mesh_kernel, terrain_column_mesh  # noqa: E402

TOL_ANALYTIC_M = 1e-3
TOL_REFERENCE_M = 1e-4
SMALL = dict(width=20, height=12, crop=(0, 1, 2, 2), out_size=(6, 10))
"""A small camera for the tests that do not need the reference resolution."""


def make_map(heights_m: np.ndarray, cell_m: float, origin_xy_m: tuple[float, float]) -> TerrainMap:
    """A one-sub-terrain TerrainMap around a hand-made height grid."""
    return TerrainMap(
        heights_m=np.asarray(heights_m, np.float32),
        cell_m=cell_m,
        origin_xy_m=origin_xy_m,
        border_m=0.0,
        sub_size_m=(heights_m.shape[0] * cell_m, heights_m.shape[1] * cell_m),
        spawn_xyz_m=np.zeros((1, 1, 3), np.float32),
        goals_xyz_m=np.zeros((1, 1, 1, 3), np.float32),
        type_ids=np.full((1, 1), int(TerrainType.FLAT), np.int32),
        difficulty=np.zeros((1, 1), np.float32),
    )


def quat_axis(axis: int, angle_rad: float) -> np.ndarray:
    q = np.zeros(4)
    q[axis], q[3] = math.sin(0.5 * angle_rad), math.cos(0.5 * angle_rad)
    return q


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz])


def poses(rows: list[tuple]) -> np.ndarray:
    """[(pos xyz, quat xyzw), ...] -> body_q rows [K, 7] float32."""
    return np.array([np.concatenate([p, q]) for p, q in rows], np.float32)


def wp_body_q(body_np: np.ndarray, device: str) -> wp.array:
    return wp.array(body_np, dtype=wp.transform, device=device)


def trunk_rows(heights_m: list[float]) -> np.ndarray:
    """Upright trunks at x = WALL_TRUNK_X_M, y = 0 and the given heights [m], one body per env."""
    return poses([((WALL_TRUNK_X_M, 0.0, h), IDENTITY) for h in heights_m])


def pixel_b(cfg: DepthCameraCfg) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel lateral (a, left +) and vertical (b, up +) slopes of the pinhole, shapes [W] and [H]."""
    f = cfg.focal_px
    return (0.5 * cfg.width - (np.arange(cfg.width) + 0.5)) / f, (0.5 * cfg.height - (np.arange(cfg.height) + 0.5)) / f


IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


# ----------------------------------------------------------------------------------------------------------------
# Configuration and bad input
# ----------------------------------------------------------------------------------------------------------------

BAD_CFGS = [
    ("fov zero", dict(fov_deg=0.0), "fov_deg"),
    ("fov 180", dict(fov_deg=180.0), "fov_deg"),
    ("fov negative", dict(fov_deg=-10.0), "fov_deg"),
    ("fov nan", dict(fov_deg=float("nan")), "fov_deg"),
    ("zero width", dict(width=0), "width"),
    ("zero height", dict(height=0), "height"),
    ("far equals near", dict(near_m=0.5, far_m=0.5), "far_m"),
    ("far below near", dict(near_m=1.0, far_m=0.5), "far_m"),
    ("negative near", dict(near_m=-0.1), "near_m"),
    ("nan mount", dict(mount_pos_b=(0.27, float("nan"), 0.03)), "mount_pos_b"),
    ("nan pitch", dict(pitch_range_deg=(float("nan"), 5.0)), "pitch_range_deg"),
    ("inverted pitch", dict(pitch_range_deg=(5.0, -5.0)), "pitch_range_deg"),
    ("crop eats image", dict(crop=(30, 30, 0, 0)), "crop"),
    ("zero output", dict(out_size=(0, 87)), "out_size"),
    ("zero update", dict(update_every=0), "update_every"),
    ("negative latency", dict(latency_renders=-1), "latency_renders"),
    ("dropout above 1", dict(dropout_prob=1.5), "dropout_prob"),
    ("jitter too large", dict(update_every=5, frame_jitter_steps=5), "frame_jitter_steps"),
]


@pytest.mark.parametrize("name,kwargs,field", BAD_CFGS, ids=[c[0] for c in BAD_CFGS])
def test_cfg_rejects_bad_values(name, kwargs, field):
    with pytest.raises(ValueError, match=f"DepthCameraCfg.{field}"):
        DepthCameraCfg(**kwargs)


def test_cfg_defaults_match_reference():
    cfg = DepthCameraCfg()
    assert (cfg.width, cfg.height, cfg.fov_deg, cfg.mount_pos_b) == (106, 60, 87.0, (0.27, 0.0, 0.03))
    assert cfg.crop_size == (58, 98) and cfg.out_size == (58, 87)
    assert (cfg.near_m, cfg.far_m, cfg.update_every, cfg.latency_renders) == (0.0, 2.0, 5, 1)
    assert not cfg.artifacts_enabled and cfg.self_hits


def test_bad_runtime_input(device):
    terrain = flat_map(4.0, 0.1)
    cam = DepthCamera(DepthCameraCfg(**SMALL), terrain, None, 2, device, 1)
    with pytest.raises(ValueError, match="body_q"):
        cam.render(wp.zeros(3, dtype=wp.transform, device=device))
    with pytest.raises(ValueError, match="body_q"):
        cam.render(wp.zeros(2, dtype=wp.vec3, device=device))
    with pytest.raises(ValueError, match="pitch_rad"):
        cam.set_pitch(np.array([0.0, float("nan")]))
    with pytest.raises(ValueError, match="env_mask"):
        cam.reset(wp.ones(2, dtype=int, device=device), wp.zeros(2, dtype=wp.transform, device=device))
    with pytest.raises(ValueError, match="num_envs"):
        DepthCamera(DepthCameraCfg(**SMALL), terrain, None, 0, device, 1)
    shapes = RobotShapes(body_index=np.array([3], np.int32), kind=np.array([0], np.int32),
                         pos_b=np.zeros((1, 3), np.float32), quat_b=np.array([IDENTITY], np.float32),
                         size=np.array([[0.1, 0, 0]], np.float32))
    with pytest.raises(ValueError, match="bodies_per_env"):
        DepthCamera(DepthCameraCfg(**SMALL), terrain, shapes, 2, device, 2)
    with pytest.raises(ValueError, match="quat_b"):
        RobotShapes(body_index=np.array([0], np.int32), kind=np.array([0], np.int32), pos_b=np.zeros((1, 3)),
                    quat_b=np.zeros((1, 4)), size=np.array([[0.1, 0, 0]]))


# ----------------------------------------------------------------------------------------------------------------
# Analytic scenes
# ----------------------------------------------------------------------------------------------------------------


def test_flat_ground_closed_form(device):
    """Ground at g seen from camera height z_c at pitch p: depth(row) = (z_c - g) / (sin p - cos p * b_row)."""
    ground_m = 0.1
    terrain = flat_map(8.0, 0.05, height_m=ground_m)
    cfg = DepthCameraCfg()
    cases = [  # (trunk height [m], trunk yaw, trunk pitch, camera pitch) [rad]
        (0.30, 0.0, 0.0, 0.0), (0.45, 0.7, 0.0, math.radians(5.0)), (0.30, -2.0, 0.0, math.radians(-5.0)),
        (0.35, 0.3, math.radians(10.0), math.radians(20.0)),
    ]
    rows = [((0.2, -0.1, ground_m + z), quat_mul(quat_axis(2, yaw), quat_axis(1, tp))) for z, yaw, tp, _ in cases]
    cam = DepthCamera(cfg, terrain, None, len(cases), device, 1)
    cam.set_pitch(np.array([c[3] for c in cases]))
    cam.render(wp_body_q(poses(rows), device))
    depth = cam.depth_m.cpu().numpy()
    _, b = pixel_b(cfg)
    for k, (z, _, tp, p) in enumerate(cases):
        mx, _, mz = cfg.mount_pos_b
        height_cam = z + (-math.sin(tp) * mx + math.cos(tp) * mz)  # trunk pitch lifts/lowers the mount point
        pitch = tp + p
        denom = math.sin(pitch) - math.cos(pitch) * b
        with np.errstate(divide="ignore"):
            expected = np.where(denom > 0, height_cam / denom, np.inf)
        expected = np.minimum(expected, cfg.far_m)
        np.testing.assert_allclose(depth[k], np.broadcast_to(expected[:, None], depth[k].shape), atol=TOL_ANALYTIC_M)
        assert (depth[k] < cfg.far_m).mean() > 0.2  # the ground fills a good part of the image


WALL_TRUNK_X_M = 0.005
"""Trunk x in the wall scenes: puts the lens (x = 0.275) on a cell face of the 5 cm grid starting at -4 m."""


def wall_map(distance_m: float) -> TerrainMap:
    """Deep ground (-10 m) and a 10 m high wall whose face is ``distance_m`` ahead of the lens."""
    cell = 0.05
    heights = np.full((161, 161), -10.0)
    faces_x = -4.0 + cell * np.arange(161) - 0.5 * cell
    heights[faces_x >= WALL_TRUNK_X_M + 0.27 + distance_m - 1e-6] = 10.0
    return make_map(heights, cell, (-4.0, -4.0))


@pytest.mark.parametrize("distance_m", [0.5, 1.5])
def test_wall_fills_image(device, distance_m):
    cam = DepthCamera(DepthCameraCfg(), wall_map(distance_m), None, 1, device, 1)
    cam.set_pitch(np.zeros(1))
    cam.render(wp_body_q(trunk_rows([0.3]), device))
    np.testing.assert_allclose(cam.depth_m.cpu().numpy(), distance_m, atol=TOL_ANALYTIC_M)
    expected_norm = distance_m / 2.0 - 0.5
    np.testing.assert_allclose(cam.image.cpu().numpy(), expected_norm, atol=1e-5)


def test_gap_reads_far(device):
    """Ground until 0.8 m ahead of the camera, then a 5 m deep gap reaching past the camera's range."""
    cell = 0.05
    heights = np.zeros((161, 161))
    x_cells = -4.0 + cell * np.arange(161)
    cam_x, gap_start = 0.27, 0.27 + 0.8
    in_gap = (x_cells >= gap_start) & (x_cells < 3.9)
    heights[in_gap] = -5.0
    terrain = make_map(heights, cell, (-4.0, -4.0))
    cfg = DepthCameraCfg()
    cam = DepthCamera(cfg, terrain, None, 1, device, 1)
    cam.set_pitch(np.zeros(1))
    cam.render(wp_body_q(poses([((0.0, 0.0, 0.3), IDENTITY)]), device))
    depth = cam.depth_m.cpu().numpy()[0]
    _, b = pixel_b(cfg)
    with np.errstate(divide="ignore"):
        ground_t = np.where(b < 0, 0.33 / -b, np.inf)  # flat-ground hit distance per row
    gap_edge_x = x_cells[in_gap][0] - 0.5 * cell
    before = cam_x + ground_t < gap_edge_x - 0.01
    inside = (cam_x + ground_t > gap_edge_x + 0.01) & (ground_t < cfg.far_m)
    assert before.sum() >= 3 and inside.sum() >= 3
    np.testing.assert_allclose(depth[before], np.broadcast_to(ground_t[before, None], depth[before].shape),
                               atol=TOL_ANALYTIC_M)
    assert np.all(depth[inside] == cfg.far_m)


def calf_scene(device: str, **cfg_kwargs) -> DepthCamera:
    """Trunk at 0.3 m, one calf box (URDF calf: 0.2 x 0.016 x 0.016, long axis vertical) 0.3 m ahead of the lens."""
    shapes = RobotShapes(
        body_index=np.array([1], np.int32),
        kind=np.array([int(ShapeKind.BOX)], np.int32),
        pos_b=np.zeros((1, 3), np.float32),
        quat_b=np.array([quat_axis(1, 0.5 * math.pi)], np.float32),
        size=np.array([[0.1, 0.008, 0.008]], np.float32),
    )
    cam = DepthCamera(DepthCameraCfg(**cfg_kwargs), flat_map(8.0, 0.05), shapes, 1, device, 2)
    cam.set_pitch(np.zeros(1))
    lens = np.array([0.27, 0.0, 0.33])
    cam.render(wp_body_q(poses([((0.0, 0.0, 0.3), IDENTITY), (lens + (0.3, 0.0, -0.05), IDENTITY)]), device))
    return cam


def test_calf_occludes_terrain(device):
    cfg = DepthCameraCfg()
    a, b = pixel_b(cfg)
    with np.errstate(divide="ignore"):
        ground = np.broadcast_to(np.minimum(np.where(b < 0, 0.33 / -b, np.inf), cfg.far_m)[:, None], (60, 106))
    front = 0.3 - 0.008  # z-depth of the calf's front face
    aa, bb = np.meshgrid(a, b)
    on_face = (np.abs(aa * front) < 0.008 - 1e-4) & (np.abs(bb * front + 0.05) < 0.1 - 1e-4)
    along = np.linspace(0.29, 0.31, 41)[:, None, None]  # the box spans 0.292 .. 0.308 m ahead of the lens
    clear = ~np.any((np.abs(aa * along) <= 0.0082) & (np.abs(bb * along + 0.05) <= 0.102), axis=0)
    assert on_face.sum() >= 20
    depth = calf_scene(device, self_hits=True).depth_m.cpu().numpy()[0]
    np.testing.assert_allclose(depth[on_face], front, atol=TOL_ANALYTIC_M)
    assert np.all(ground[on_face] > front + 0.2)  # the calf really hides terrain farther behind it
    np.testing.assert_allclose(depth[clear], ground[clear], atol=TOL_ANALYTIC_M)
    depth_off = calf_scene(device, self_hits=False).depth_m.cpu().numpy()[0]
    np.testing.assert_allclose(depth_off, ground, atol=TOL_ANALYTIC_M)


# ----------------------------------------------------------------------------------------------------------------
# Kernels against references
# ----------------------------------------------------------------------------------------------------------------


@wp.kernel
def _shape_rays_kernel(kind: int, size: wp.vec3, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3),
                       t_out: wp.array(dtype=float)):
    i = wp.tid()
    t_out[i] = ray_shape_local(kind, o[i], d[i], size)


SHAPE_CASES = [(ShapeKind.SPHERE, (0.1, 0.0, 0.0)), (ShapeKind.BOX, (0.1, 0.05, 0.02)),
               (ShapeKind.CAPSULE, (0.03, 0.1, 0.0)), (ShapeKind.CYLINDER, (0.046, 0.02, 0.0))]


@pytest.mark.parametrize("kind,size", SHAPE_CASES, ids=[k.name for k, _ in SHAPE_CASES])
def test_shape_rays_match_reference(device, kind, size):
    rng = np.random.default_rng(int(kind))
    count = 64
    dirs_out = rng.normal(size=(count, 3))
    o = 0.4 * dirs_out / np.linalg.norm(dirs_out, axis=1, keepdims=True)
    target = rng.uniform(-1.3, 1.3, (count, 3)) * np.array([size[0], max(size[1], size[0]), max(size[1], size[0])])
    d = (target - o) * rng.uniform(0.5, 2.0, (count, 1))  # non-unit directions: t is in units of |d|
    o[0] = 0.0  # one ray from the shape's centre: inside, so ignored
    t_out = wp.zeros(count, dtype=float, device=device)
    wp.launch(_shape_rays_kernel, dim=count, inputs=[int(kind), wp.vec3(*size), wp.array(o, dtype=wp.vec3,
              device=device), wp.array(d, dtype=wp.vec3, device=device)], outputs=[t_out], device=device)
    got = t_out.numpy()
    exact = np.array([ray_shape_exact_reference(int(kind), o[i], d[i], np.array(size)) for i in range(count)])
    assert got[0] == -1.0 and 10 < (exact > 0).sum() < count - 5
    np.testing.assert_allclose(got, exact, atol=TOL_REFERENCE_M)
    for i in range(1, 9):  # the closed forms against plain sampling of the inside test
        sampled = ray_shape_local_reference(int(kind), o[i], d[i], size, t_max=3.0, samples=60001)
        assert (sampled < 0) == (exact[i] < 0)
        assert sampled < 0 or abs(sampled - exact[i]) < 1e-4


def random_scene(seed: int):
    """A stepped random terrain smaller than the camera's reach, 3 envs with tilted trunks and 4 shapes in view."""
    rng = np.random.default_rng(seed)
    cell = 0.1
    blocks = rng.choice([-0.3, 0.0, 0.0, 0.15, 0.4], size=(10, 10))
    heights = np.kron(blocks, np.ones((3, 3))) + rng.uniform(-0.02, 0.02, (30, 30))
    terrain = make_map(heights, cell, (-1.5, -1.5))
    kinds = [ShapeKind.SPHERE, ShapeKind.BOX, ShapeKind.CAPSULE, ShapeKind.CYLINDER]
    shapes = RobotShapes(
        body_index=np.array([1, 1, 2, 2], np.int32),
        kind=np.array([int(k) for k in kinds], np.int32),
        pos_b=np.array([[0.0, 0.05, 0.0], [0.0, -0.05, 0.0], [0.0, 0.0, 0.05], [0.0, 0.0, -0.05]], np.float32),
        quat_b=np.array([quat_axis(a, rng.uniform(-1, 1)) for a in (0, 1, 2, 0)], np.float32),
        size=np.array([[0.04, 0, 0], [0.05, 0.03, 0.02], [0.02, 0.06, 0], [0.03, 0.03, 0]], np.float32),
    )
    rows = []
    for _ in range(3):
        xy = rng.uniform(-0.4, 0.4, 2)
        q = quat_mul(quat_axis(2, rng.uniform(-math.pi, math.pi)),
                     quat_mul(quat_axis(1, rng.uniform(-0.2, 0.2)), quat_axis(0, rng.uniform(-0.2, 0.2))))
        trunk = np.array([*xy, heights.max() + rng.uniform(0.05, 0.3)])
        rows.append((trunk, q))
        for _ in range(2):  # two limb bodies in front of the lens
            local = np.array([0.27 + rng.uniform(0.15, 0.4), rng.uniform(-0.12, 0.12), rng.uniform(-0.15, 0.0)])
            rows.append((trunk + quat_to_matrix(q) @ local, quat_axis(1, rng.uniform(-1, 1))))
    pitch = rng.uniform(0.1, 0.5, 3)
    return terrain, shapes, poses(rows), pitch


@pytest.mark.parametrize("two_level,block_cells", [(True, 3), (True, 8), (False, 8)])
def test_render_matches_reference(device, two_level, block_cells):
    terrain, shapes, body_np, pitch = random_scene(seed=3)
    cfg = DepthCameraCfg(width=24, height=14)
    cam = DepthCamera(cfg, terrain, shapes, 3, device, 3, block_cells=block_cells, two_level_dda=two_level)
    cam.set_pitch(pitch)
    cam.render(wp_body_q(body_np, device))
    ref = render_depth_reference(
        body_np.astype(np.float64), 3, pitch, width=cfg.width, height=cfg.height, fov_deg=cfg.fov_deg,
        mount_pos_b=cfg.mount_pos_b, near_m=cfg.near_m, far_m=cfg.far_m, heights_m=terrain.heights_m.astype(np.float64),
        origin_xy_m=terrain.origin_xy_m, cell_m=terrain.cell_m, shapes=shapes,
    )
    got = cam.depth_m.cpu().numpy()
    terrain_only = render_depth_reference(
        body_np.astype(np.float64), 3, pitch, width=cfg.width, height=cfg.height, fov_deg=cfg.fov_deg,
        mount_pos_b=cfg.mount_pos_b, near_m=cfg.near_m, far_m=cfg.far_m, heights_m=terrain.heights_m.astype(np.float64),
        origin_xy_m=terrain.origin_xy_m, cell_m=terrain.cell_m,
    )
    assert (ref < terrain_only - 1e-3).sum() >= 10  # the shapes are in view
    assert 0.2 < (ref < cfg.far_m).mean() < 0.98  # hits and misses (rays leave the small grid)
    np.testing.assert_allclose(got, ref, atol=TOL_REFERENCE_M)


def test_dda_matches_mesh_raycast(device):
    """The column DDA equals ``wp.mesh_query_ray`` on the column mesh (vertical faces at steps)."""
    terrain, _, body_np, pitch = random_scene(seed=5)
    cfg = DepthCameraCfg(width=32, height=18)
    cam = DepthCamera(cfg, terrain, None, 3, device, 3)
    cam.set_pitch(pitch)
    body_q = wp_body_q(body_np, device)
    cam.render(body_q)
    verts, tris = terrain_column_mesh(terrain.heights_m, terrain.origin_xy_m, terrain.cell_m)
    mesh = wp.Mesh(points=wp.array(verts, dtype=wp.vec3, device=device),
                   indices=wp.array(tris.ravel(), dtype=wp.int32, device=device))
    out = wp.zeros((3, cfg.height, cfg.width), dtype=float, device=device)
    wp.launch(render_depth_mesh_kernel, dim=out.shape,
              inputs=[body_q, 3, cam._pitch_rad, wp.vec3(*cfg.mount_pos_b), cfg.focal_px, cfg.far_m, mesh.id],
              outputs=[out], device=device)
    dda = cam.depth_m.cpu().numpy()
    assert (dda < cfg.far_m).mean() > 0.2
    np.testing.assert_allclose(out.numpy(), dda, atol=TOL_REFERENCE_M)


def test_bicubic_reference_matches_torch():
    """The numpy reference is PyTorch's bicubic (what torchvision Resize calls), for the reference and a 2-D case."""
    rng = np.random.default_rng(0)
    image = rng.uniform(0.0, 2.0, (2, 58, 98))
    for out_size in [(58, 87), (29, 50)]:
        expected = torch.nn.functional.interpolate(torch.as_tensor(image)[:, None], size=out_size, mode="bicubic",
                                                   align_corners=False)[:, 0].numpy()
        np.testing.assert_allclose(bicubic_resize_reference(image, *out_size), expected, atol=1e-10)


@pytest.mark.parametrize("crop,out_size", [((0, 2, 4, 4), (58, 87)), ((3, 1, 2, 5), (20, 40))])
def test_process_matches_reference(device, crop, out_size):
    rng = np.random.default_rng(1)
    depth = rng.uniform(-0.5, 2.5, (2, 60, 106)).astype(np.float32)  # beyond [near, far] on purpose: clipped
    depth[0, 10:30, 20:60] = 0.7  # a flat patch with sharp edges, where bicubic overshoots and is clamped
    cfg = DepthCameraCfg(crop=crop, out_size=out_size)
    image = wp.zeros((2, *out_size), dtype=float, device=device)
    ring = wp.zeros((2, 2, *out_size), dtype=float, device=device)
    policy = wp.zeros((2, *out_size), dtype=float, device=device)
    wp.launch(process_depth_kernel, dim=image.shape,
              inputs=[wp.array(depth, dtype=float, device=device), wp.ones(2, dtype=int, device=device), crop[0],
                      crop[2], *cfg.crop_size, cfg.near_m, cfg.far_m, 0, 1, wp.zeros(2, dtype=int, device=device)],
              outputs=[image, ring, policy], device=device)
    expected = process_depth_reference(depth.astype(np.float64), crop, cfg.near_m, cfg.far_m, out_size)
    np.testing.assert_allclose(image.numpy(), expected, atol=1e-5)
    assert image.numpy().min() >= -0.5 and image.numpy().max() <= 0.5
    assert np.all(ring.numpy() == 0.0) and np.all(policy.numpy() == 0.0)  # push_mode 0 leaves the ring alone


# ----------------------------------------------------------------------------------------------------------------
# Timing: the ring and the policy frame
# ----------------------------------------------------------------------------------------------------------------




@pytest.mark.parametrize("latency", [0, 1, 2])
def test_policy_frame_is_latency_renders_old(device, latency):
    """Every step moves the trunk, so every render differs; check which render the policy sees after each step."""
    k = 3
    cfg = DepthCameraCfg(**SMALL, update_every=k, latency_renders=latency, pitch_range_deg=(10.0, 10.0))
    cam = DepthCamera(cfg, flat_map(6.0, 0.05), None, 2, device, 1)
    body_q = wp_body_q(trunk_rows([0.3, 0.3]), device)
    cam.reset(wp.ones(2, dtype=wp.bool, device=device), body_q)
    frames = {0: [cam.image.cpu().numpy().copy()]}  # render index -> frames; the episode starts with frame 0
    assert np.all(cam.policy_frame.cpu().numpy() == frames[0][0]) and cam.frame_updated.cpu().numpy().all()
    assert np.all(cam.ring.cpu().numpy() == frames[0][0][:, None])
    renders = [frames[0][0]]
    for step in range(1, 13):
        body_q.assign(trunk_rows([0.3 + 0.01 * step, 0.35 + 0.01 * step]))
        cam.step(body_q)
        due = step % k == 0
        assert np.all(cam.frame_updated.cpu().numpy() == due)
        if due:
            renders.append(cam.image.cpu().numpy().copy())
            assert not np.array_equal(renders[-1], renders[-2])
        expected = renders[max(len(renders) - 1 - latency, 0)]
        np.testing.assert_array_equal(cam.policy_frame.cpu().numpy(), expected)


def test_reset_restarts_one_env(device):
    """Resetting env 1 at step 7 fills its ring with a fresh frame and restarts its schedule; env 0 is untouched."""
    cfg = DepthCameraCfg(**SMALL, update_every=3, pitch_range_deg=(10.0, 10.0))
    cam = DepthCamera(cfg, flat_map(6.0, 0.05), None, 2, device, 1)
    body_q = wp_body_q(trunk_rows([0.3, 0.3]), device)
    cam.reset(wp.ones(2, dtype=wp.bool, device=device), body_q)
    renders_1 = []
    for step in range(1, 14):
        body_q.assign(trunk_rows([0.3 + 0.01 * step, 0.3 + 0.01 * step]))
        before = cam.policy_frame.cpu().numpy().copy()
        cam.step(body_q)
        updated = cam.frame_updated.cpu().numpy().copy()
        assert updated[0] == (step % 3 == 0)
        if step == 7:
            cam.reset(wp.array([False, True], dtype=wp.bool, device=device), body_q)
            fresh = cam.image.cpu().numpy()[1].copy()
            np.testing.assert_array_equal(cam.policy_frame.cpu().numpy()[1], fresh)
            np.testing.assert_array_equal(cam.policy_frame.cpu().numpy()[0], before[0])
            assert np.all(cam.ring.cpu().numpy()[1] == fresh)
            renders_1 = [fresh]
        elif step > 7:
            assert updated[1] == ((step - 7) % 3 == 0)
            if updated[1]:
                renders_1.append(cam.image.cpu().numpy()[1].copy())
                np.testing.assert_array_equal(cam.policy_frame.cpu().numpy()[1], renders_1[-2])


def test_step_is_graph_capturable(device):
    """``step`` replayed from a captured graph (CUDA graph, or Warp's CPU graph) matches eager calls."""
    cfg = DepthCameraCfg(**SMALL, update_every=2, noise_std_m=0.01)
    results = []
    for capture in (False, True):
        cam = DepthCamera(cfg, flat_map(6.0, 0.05), None, 2, device, 1)
        body_q = wp_body_q(trunk_rows([0.3, 0.4]), device)
        cam.reset(wp.ones(2, dtype=wp.bool, device=device), body_q)
        ptr = cam.policy_frame.data_ptr()
        if capture:
            with wp.ScopedCapture(device=device) as cap:
                cam.step(body_q)
            for _ in range(5):
                wp.capture_launch(cap.graph)
        else:
            for _ in range(5):
                cam.step(body_q)
        assert cam.policy_frame.data_ptr() == ptr
        results.append((cam.policy_frame.cpu().numpy().copy(), cam._render_count.numpy().copy()))
    np.testing.assert_array_equal(results[0][0], results[1][0])
    np.testing.assert_array_equal(results[0][1], [3, 3])
    np.testing.assert_array_equal(results[1][1], [3, 3])


# ----------------------------------------------------------------------------------------------------------------
# Diverged envs and artifacts
# ----------------------------------------------------------------------------------------------------------------


def test_nan_pose_reads_far_for_that_env_only(device):
    """Env 1's trunk is NaN (all far); env 2's limb is NaN (ignored); envs 0 and 2 render as without NaNs."""
    terrain, shapes, body_np, pitch = random_scene(seed=7)
    cfg = DepthCameraCfg(**SMALL)
    cam = DepthCamera(cfg, terrain, shapes, 3, device, 3)
    cam.set_pitch(pitch)
    clean_np = body_np.copy()
    clean_np[7, :3] = 100.0  # env 2's first limb (row 3 * 2 + 1) far out of view in the clean render
    cam.render(wp_body_q(clean_np, device))
    clean = cam.depth_m.cpu().numpy().copy()
    bad_np = clean_np.copy()
    bad_np[3] = np.nan
    bad_np[7] = np.nan
    cam.render(wp_body_q(bad_np, device))
    depth = cam.depth_m.cpu().numpy()
    assert np.all(depth[1] == cfg.far_m) and np.all(cam.image.cpu().numpy()[1] == 0.5)
    np.testing.assert_array_equal(depth[[0, 2]], clean[[0, 2]])
    assert (clean[1] < cfg.far_m).any()
    cam.step(wp_body_q(bad_np, device))  # the schedule path survives NaNs too
    assert np.all(np.isfinite(cam.policy_frame.cpu().numpy()))


def wall_camera(device: str, n: int = 4, **cfg_kwargs) -> tuple[DepthCamera, wp.array]:
    """Cameras facing a wall 1 m away (a constant 1 m image), with the given artifact settings."""
    cam = DepthCamera(DepthCameraCfg(**cfg_kwargs), wall_map(1.0), None, n, device, 1)
    cam.set_pitch(np.zeros(n))
    return cam, wp_body_q(trunk_rows([0.3] * n), device)


def test_artifacts_off_by_default(device):
    cam, body_q = wall_camera(device)
    cam.render(body_q)
    assert cam.depth_noisy_m is None
    np.testing.assert_allclose(cam.image.cpu().numpy(), 0.0, atol=1e-5)  # 1 m of a 2 m range -> 0


def test_gaussian_noise_statistics(device):
    sigma = 0.05
    cam, body_q = wall_camera(device, noise_std_m=sigma)
    cam.render(body_q)
    noise = (cam.depth_noisy_m - cam.depth_m).cpu().numpy()
    count = noise.size
    assert abs(noise.mean()) < 4.0 * sigma / math.sqrt(count)
    assert abs(noise.std() / sigma - 1.0) < 0.03
    assert abs(np.corrcoef(noise[0].ravel(), noise[1].ravel())[0, 1]) < 0.05  # envs get independent noise
    first = cam.depth_noisy_m.clone()
    cam.render(body_q)
    np.testing.assert_array_equal(cam.depth_noisy_m.cpu().numpy(), first.cpu().numpy())  # same render count: same
    cam.step(body_q)  # no render due yet
    cam.reset(wp.ones(4, dtype=wp.bool, device=device), body_q)  # a new render: new noise
    assert not np.array_equal(cam.depth_noisy_m.cpu().numpy(), first.cpu().numpy())


@pytest.mark.parametrize("reads_far", [False, True])
def test_dropouts(device, reads_far):
    p = 0.2
    cam, body_q = wall_camera(device, dropout_prob=p, dropout_reads_far=reads_far)
    cam.render(body_q)
    noisy = cam.depth_noisy_m.cpu().numpy()
    hole = 2.0 if reads_far else 0.0
    holes = noisy == hole
    assert abs(holes.mean() - p) < 4.0 * math.sqrt(p * (1 - p) / holes.size)
    np.testing.assert_allclose(noisy[~holes], 1.0, atol=TOL_ANALYTIC_M)


def test_edge_noise_only_at_edges(device):
    cam = calf_scene(device, edge_noise_prob=1.0, edge_threshold_m=0.1)
    clean = cam.depth_m.cpu().numpy()[0]
    noisy = cam.depth_noisy_m.cpu().numpy()[0]
    padded = np.pad(clean, 1, mode="edge")
    neighbours = np.stack([padded[:-2, 1:-1], padded[2:, 1:-1], padded[1:-1, :-2], padded[1:-1, 2:]])
    jump = np.abs(neighbours - clean).max(axis=0)
    on_edge = jump > 0.1
    assert on_edge.sum() >= 20
    np.testing.assert_array_equal(noisy[~on_edge], clean[~on_edge])
    lo = np.minimum(clean, neighbours.min(axis=0)) - 1e-6
    hi = np.maximum(clean, neighbours.max(axis=0)) + 1e-6
    assert np.all((noisy[on_edge] >= lo[on_edge]) & (noisy[on_edge] <= hi[on_edge]))
    assert (noisy[on_edge] != clean[on_edge]).mean() > 0.9


def test_frame_time_jitter(device):
    k, jitter, n = 4, 2, 16
    cam = DepthCamera(DepthCameraCfg(**SMALL, update_every=k, frame_jitter_steps=jitter), flat_map(4.0, 0.1), None, n,
                      device, 1)
    body_q = wp_body_q(trunk_rows([0.3] * n), device)
    cam.reset(wp.ones(n, dtype=wp.bool, device=device), body_q)
    last = np.zeros(n, int)
    intervals = []
    for step in range(1, 81):
        cam.step(body_q)
        updated = cam.frame_updated.cpu().numpy()
        intervals += list(step - last[updated])
        last[updated] = step
    intervals = np.array(intervals)
    assert intervals.min() >= k - jitter and intervals.max() <= k + jitter
    assert len(np.unique(intervals)) == 2 * jitter + 1
    assert abs(intervals.mean() - k) < 0.3
