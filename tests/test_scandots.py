"""Scandot kernel against hand-checked values and its numpy reference; noise statistics (cpu and cuda)."""

import dataclasses
import math

import numpy as np
import pytest
import warp as wp

from xp_engine.kernels.common import upload_heights
from xp_engine.kernels.height_grid import make_height_grid
from xp_engine.kernels.scandots import ScandotGrid, ScandotNoise, sample_scandots, sample_scandots_reference
from xp_engine.terrain.config import small_terrain_cfg
from xp_engine.terrain.generate import generate_terrain

CELL = 0.05
ORIGIN = (0.0, 0.0)
P = 132
# Kernel vs reference: the geometry (rotation, cell coordinates) is float64 in both, so the only differences are
# float32 heights/outputs: |error| <= a few ulp of values <= 1 m, well under the 1e-5 the issue asks for.
TOL = 1e-5


def _pose(x, y, z, yaw=0.0, roll=0.0, pitch=0.0) -> np.ndarray:
    """[7] = position + quaternion (x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    q = (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
         cr * cp * cy + sr * sp * sy)
    return np.array([x, y, z, *q], dtype=np.float32)


def _scan(heights, poses, device, origin=ORIGIN, cell=CELL, **kwargs) -> np.ndarray:
    poses = np.atleast_2d(np.asarray(poses, dtype=np.float32))
    grid = kwargs.get("grid") or ScandotGrid()
    out = wp.empty((poses.shape[0], grid.num_points), dtype=wp.float32, device=device)
    sample_scandots(make_height_grid(heights, origin, cell, device), wp.array(poses, dtype=wp.transform, device=device),
                    out, **kwargs)
    return out.numpy()


def test_grid_defaults_are_the_reference():
    g = ScandotGrid()
    assert g.num_points == 132
    np.testing.assert_allclose(g.x_points_m, np.arange(-0.45, 1.2 + 1e-9, 0.15), atol=1e-12)
    np.testing.assert_allclose(g.y_points_m, np.arange(-0.75, 0.75 + 1e-9, 0.15), atol=1e-12)
    pts = g.points_b()
    np.testing.assert_allclose(pts[11 * 3 + 4], (g.x_points_m[3], g.y_points_m[4]))  # flat index ix * 11 + iy


@pytest.mark.parametrize("interp", ["min3", "bilinear"])
@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5])
def test_flat_ground_reads_zero_at_0p3m(device, interp, yaw):
    h = np.zeros((80, 80), dtype=np.float32)
    scan = _scan(h, _pose(2.0, 2.0, 0.3, yaw=yaw, roll=0.2), device, interp=interp)
    np.testing.assert_allclose(scan, 0.0, atol=1e-7)


def test_value_offset_and_clip(device):
    h = np.full((80, 80), 0.1, dtype=np.float32)
    poses = [_pose(2, 2, 0.5), _pose(2, 2, 2.0), _pose(2, 2, -1.5)]
    scan = _scan(h, poses, device)
    np.testing.assert_allclose(scan[0], 0.5 - 0.3 - 0.1, atol=1e-6)  # base_z - 0.3 - h
    np.testing.assert_allclose(scan[1], 1.0)  # clipped at +1
    np.testing.assert_allclose(scan[2], -1.0)  # clipped at -1
    scan = _scan(h, poses[:1], device, height_offset_m=0.0, clip_m=0.3)
    np.testing.assert_allclose(scan, 0.3)  # 0.5 - 0.1 = 0.4, clipped at 0.3


def _step_ahead(start_cell: int, along: str) -> np.ndarray:
    h = np.zeros((80, 80), dtype=np.float32)
    if along == "x":
        h[start_cell:, :] = 0.2
    else:
        h[:, start_cell:] = 0.2
    return h


@pytest.mark.parametrize("yaw, along", [(0.0, "x"), (math.pi / 2, "y")])
def test_step_0p6m_ahead_appears_in_the_expected_rows(device, yaw, along):
    # Robot at 1.025 m (mid-cell) facing the step; the step starts at 1.6 m = cell 32, i.e. 0.575 m ahead, so
    # the sample 0.6 m ahead (u = 32.5) reads cells 32 and 33, both on the step, and the one 0.45 m ahead
    # (u = 29.5) reads cells 29 and 30 on the ground. Expected: grid rows ix >= 7 (x >= 0.6) read 0.3 - 0.3 - 0.2.
    pose = _pose(1.025, 1.025, 0.3, yaw=yaw) if along == "x" else _pose(1.025 + 1.0, 1.025, 0.3, yaw=yaw)
    h = _step_ahead(32, along)
    scan = _scan(h, pose, device).reshape(12, 11)
    expected = np.zeros((12, 11))
    expected[7:] = -0.2
    np.testing.assert_allclose(scan, expected, atol=1e-6)
    ref = sample_scandots_reference(h, ORIGIN, CELL, pose[None]).reshape(12, 11)
    np.testing.assert_allclose(ref, expected, atol=1e-6)


def test_min3_takes_the_low_side_and_bilinear_interpolates(device):
    # Step at cell 33 (x = 1.65 m): the 0.6 m sample (u = 32.5) straddles it. min3 = min(h32, h33, h32') = 0;
    # bilinear = 0.5 * (0 + 0.2) = 0.1.
    h = _step_ahead(33, "x")
    pose = _pose(1.025, 1.025, 0.3)
    row7_min3 = _scan(h, pose, device).reshape(12, 11)[7]
    row7_bilinear = _scan(h, pose, device, interp="bilinear").reshape(12, 11)[7]
    np.testing.assert_allclose(row7_min3, 0.0, atol=1e-6)
    np.testing.assert_allclose(row7_bilinear, -0.1, atol=1e-6)


def test_lateral_band_appears_in_the_expected_columns(device):
    # A band at y >= 1.6 m (cell 32) next to a robot at y = 1.025 facing +x: grid columns with y >= 0.6 (iy >= 9).
    h = _step_ahead(32, "y")
    scan = _scan(h, _pose(1.025 + 1.0, 1.025, 0.3), device).reshape(12, 11)
    expected = np.zeros((12, 11))
    expected[:, 9:] = -0.2
    np.testing.assert_allclose(scan, expected, atol=1e-6)


def test_rotation_is_yaw_only(device):
    # The reference's quat_apply_yaw: zero the quaternion's x, y parts and renormalize, i.e. a rotation about z by
    # 2 atan2(qz, qw). That is exactly the yaw when only roll or only pitch is added; with both it is the yaw of
    # the (0, 0, qz, qw) quaternion, which the last pose checks.
    terrain = generate_terrain(small_terrain_cfg())
    tilted = _pose(20.0, 14.0, 0.5, yaw=0.4, roll=0.4, pitch=-0.3)
    poses = [_pose(20.0, 14.0, 0.5, yaw=0.4), _pose(20.0, 14.0, 0.5, yaw=0.4, roll=0.5),
             _pose(20.0, 14.0, 0.5, yaw=0.4, pitch=-0.5), tilted,
             _pose(20.0, 14.0, 0.5, yaw=2 * math.atan2(tilted[5], tilted[6]))]
    scans = _scan(terrain.heights_m, poses, device, origin=terrain.origin_xy_m, cell=terrain.cell_m)
    assert np.ptp(scans[0]) > 0.1  # the patch is not flat
    np.testing.assert_allclose(scans[1], scans[0], atol=1e-6)
    np.testing.assert_allclose(scans[2], scans[0], atol=1e-6)
    np.testing.assert_allclose(scans[3], scans[4], atol=1e-6)


def _random_poses(rng, n: int, terrain) -> np.ndarray:
    (nx, ny), c, (ox, oy) = terrain.heights_m.shape, terrain.cell_m, terrain.origin_xy_m
    poses = np.stack([
        _pose(rng.uniform(ox - 1.5, ox + nx * c + 1.5), rng.uniform(oy - 1.5, oy + ny * c + 1.5),
              rng.uniform(-0.5, 1.5), yaw=rng.uniform(-math.pi, math.pi), roll=rng.uniform(-0.4, 0.4),
              pitch=rng.uniform(-0.4, 0.4))
        for _ in range(n)
    ])
    return poses


@pytest.mark.parametrize("interp", ["min3", "bilinear"])
@pytest.mark.parametrize("seed", [0, 5])
def test_matches_reference_on_generated_maps(device, interp, seed):
    terrain = generate_terrain(dataclasses.replace(small_terrain_cfg(), seed=seed))
    poses = _random_poses(np.random.default_rng(seed), 48, terrain)  # some poses lie partly off the map
    expected = sample_scandots_reference(terrain.heights_m, terrain.origin_xy_m, terrain.cell_m, poses, interp=interp)
    assert np.std(expected) > 0.1
    scan = _scan(terrain.heights_m, poses, device, origin=terrain.origin_xy_m, cell=terrain.cell_m, interp=interp)
    np.testing.assert_allclose(scan, expected, atol=TOL, rtol=0)


def test_custom_grid(device):
    terrain = generate_terrain(small_terrain_cfg())
    grid = ScandotGrid(x_min_m=-0.2, x_step_m=0.1, x_count=5, y_min_m=0.0, y_step_m=1.0, y_count=1)
    poses = _random_poses(np.random.default_rng(1), 8, terrain)
    expected = sample_scandots_reference(terrain.heights_m, terrain.origin_xy_m, terrain.cell_m, poses, grid=grid)
    scan = _scan(terrain.heights_m, poses, device, origin=terrain.origin_xy_m, cell=terrain.cell_m, grid=grid)
    assert scan.shape == (8, 5)
    np.testing.assert_allclose(scan, expected, atol=TOL, rtol=0)


def test_strided_pose_view(device):
    # The env passes a strided view of the root coordinates (7 of 19 floats per env in joint_q); same result.
    terrain = generate_terrain(small_terrain_cfg())
    poses = _random_poses(np.random.default_rng(2), 16, terrain)
    coords = np.zeros((16, 19), dtype=np.float32)
    coords[:, :7] = poses
    buf = wp.array(coords.ravel(), dtype=wp.float32, device=device)
    view = wp.array(ptr=buf.ptr, shape=(16,), strides=(19 * 4,), dtype=wp.transform, device=device)
    out = wp.empty((16, P), dtype=wp.float32, device=device)
    sample_scandots(make_height_grid(terrain.heights_m, terrain.origin_xy_m, terrain.cell_m, device), view, out)
    contiguous = _scan(terrain.heights_m, poses, device, origin=terrain.origin_xy_m, cell=terrain.cell_m)
    np.testing.assert_array_equal(out.numpy(), contiguous)


def test_output_is_a_zero_copy_torch_view(device):
    torch = pytest.importorskip("torch")
    if device.startswith("cuda") and not torch.cuda.is_available():
        pytest.skip("torch has no CUDA")
    h = make_height_grid(np.zeros((80, 80), dtype=np.float32), ORIGIN, CELL, device)
    out = wp.zeros((2, P), dtype=wp.float32, device=device)
    view = wp.to_torch(out)
    pose = wp.array(np.stack([_pose(2, 2, 0.5), _pose(2, 2, 0.9)]), dtype=wp.transform, device=device)
    sample_scandots(h, pose, out)
    wp.synchronize_device(device)
    assert view.data_ptr() == out.ptr
    torch.testing.assert_close(view.cpu(), torch.tensor([[0.2] * P, [0.6] * P]), atol=1e-6, rtol=0)


# --- noise ---------------------------------------------------------------------------------------------------

N_NOISE = 512
Z_CLEAN = 0.5  # flat ground at 0: the clean value is 0.2 everywhere, far from the clip


def _noisy(device, noise, heights=None, poses=None, counter=None, epoch=None, seed=11, interp="min3"):
    heights = np.zeros((80, 80), dtype=np.float32) if heights is None else heights
    poses = np.stack([_pose(2.0, 2.0, Z_CLEAN)] * N_NOISE) if poses is None else poses
    counter = wp.zeros(1, dtype=wp.int32, device=device) if counter is None else counter
    return _scan(heights, poses, device, noise=noise, seed=seed, counter=counter, epoch=epoch, interp=interp)


def test_disabled_noise_is_clean_and_needs_no_counter(device):
    scan = _scan(np.zeros((80, 80), dtype=np.float32), _pose(2, 2, Z_CLEAN), device, noise=ScandotNoise())
    np.testing.assert_allclose(scan, 0.2, atol=1e-6)


def test_point_height_noise_statistics(device):
    sigma = 0.02
    err = Z_CLEAN - 0.3 - _noisy(device, ScandotNoise(height_std_m=sigma))  # = the drawn height noise
    n = err.size  # 67584 samples: the std estimate is within ~0.3 % (1 sigma) of the true std
    assert abs(err.mean()) < 5 * sigma / math.sqrt(n)
    assert abs(err.std() / sigma - 1) < 0.03
    assert np.abs(np.corrcoef(err[:, :-1].ravel(), err[:, 1:].ravel())[0, 1]) < 0.03  # independent points


def test_env_offset_is_constant_per_env(device):
    sigma = 0.05
    counter = wp.zeros(1, dtype=wp.int32, device=device)
    epoch = wp.zeros(N_NOISE, dtype=wp.int32, device=device)
    noise = ScandotNoise(env_offset_std_m=sigma)
    first = _noisy(device, noise, counter=counter, epoch=epoch)
    offset = Z_CLEAN - 0.3 - first
    np.testing.assert_allclose(offset, offset[:, :1].repeat(P, axis=1), atol=1e-6)  # one value per env
    assert abs(offset[:, 0].std() / sigma - 1) < 0.15  # 512 envs: ~3 % (1 sigma)
    second = _noisy(device, noise, counter=counter, epoch=epoch)  # next call, same epochs: same offsets
    assert counter.numpy()[0] == 2
    np.testing.assert_array_equal(second, first)
    bumped = epoch.numpy()
    bumped[3] += 1
    third = _noisy(device, noise, counter=counter, epoch=wp.array(bumped, dtype=wp.int32, device=device))
    changed = np.any(third != first, axis=1)
    assert changed[3] and changed.sum() == 1  # only env 3 redrew its offset


def test_xy_jitter_statistics(device):
    # On the ramp h = 0.5 x with bilinear sampling and yaw 0, the error is exactly -0.5 * (x jitter).
    sigma = 0.04
    x = np.arange(200, dtype=np.float32) * CELL
    ramp = np.repeat((0.5 * x)[:, None], 80, axis=1).astype(np.float32)
    poses = np.stack([_pose(4.0, 2.0, 2.3)] * N_NOISE)
    clean = _scan(ramp, poses, device, interp="bilinear")
    jitter_x = (_noisy(device, ScandotNoise(xy_std_m=sigma), heights=ramp, poses=poses, interp="bilinear")
                - clean) / -0.5
    assert np.abs(clean).max() < 0.9  # nothing clipped
    assert abs(jitter_x.std() / sigma - 1) < 0.03
    assert abs(jitter_x.mean()) < 5 * sigma / math.sqrt(jitter_x.size)


def test_dropout(device):
    fill = -0.77
    scan = _noisy(device, ScandotNoise(dropout_prob=0.25, dropout_fill=fill))
    dropped = scan == np.float32(fill)
    assert abs(dropped.mean() - 0.25) < 0.015  # 67584 samples: std 0.0017
    np.testing.assert_allclose(scan[~dropped], 0.2, atol=1e-6)


def test_noise_stream_is_seeded_and_advanced_by_the_counter(device):
    noise = ScandotNoise(height_std_m=0.02, xy_std_m=0.02, dropout_prob=0.1)
    counter = wp.zeros(1, dtype=wp.int32, device=device)
    a = _noisy(device, noise, counter=counter)
    b = _noisy(device, noise, counter=counter)
    assert counter.numpy()[0] == 2
    assert np.mean(a != b) > 0.5  # a new draw on each call
    counter.assign(np.array([0], dtype=np.int32))
    np.testing.assert_array_equal(_noisy(device, noise, counter=counter), a)  # same seed and counter: same draw
    counter.assign(np.array([0], dtype=np.int32))
    assert np.mean(_noisy(device, noise, counter=counter, seed=12) != a) > 0.5


def test_graph_capture_replays_fresh_noise(device):
    if not device.startswith("cuda"):
        pytest.skip("CUDA graphs need a GPU")
    heights = make_height_grid(np.zeros((80, 80), dtype=np.float32), ORIGIN, CELL, device)
    poses = wp.array(np.stack([_pose(2, 2, Z_CLEAN)] * 64), dtype=wp.transform, device=device)
    out = wp.zeros((64, P), dtype=wp.float32, device=device)
    counter = wp.zeros(1, dtype=wp.int32, device=device)
    noise = ScandotNoise(height_std_m=0.02)
    sample_scandots(heights, poses, out, noise=noise, counter=counter)  # warm-up (module load)
    with wp.ScopedCapture(device=device) as capture:
        sample_scandots(heights, poses, out, noise=noise, counter=counter)
    wp.capture_launch(capture.graph)
    first = out.numpy().copy()
    wp.capture_launch(capture.graph)
    assert counter.numpy()[0] == 3
    assert np.mean(out.numpy() != first) > 0.9


# --- bad input -----------------------------------------------------------------------------------------------


def test_bad_input(device):
    h = make_height_grid(np.zeros((80, 80), dtype=np.float32), ORIGIN, CELL, device)
    pose = wp.array(_pose(2, 2, 0.5)[None], dtype=wp.transform, device=device)
    out = wp.empty((1, P), dtype=wp.float32, device=device)
    for kwargs, field in [({"x_count": 0}, "x_count"), ({"y_count": 0}, "y_count"), ({"x_step_m": 0.0}, "x_step_m")]:
        with pytest.raises(ValueError, match=field):
            ScandotGrid(**kwargs)
    with pytest.raises(ValueError, match="HeightGrid"):
        sample_scandots(h.heights_m, pose, out)
    with pytest.raises(ValueError, match="heights_m"):
        make_height_grid(np.zeros(80, dtype=np.float32), ORIGIN, CELL, device)
    with pytest.raises(ValueError, match="heights_m"):
        sample_scandots_reference(np.zeros((2, 3, 4)), ORIGIN, CELL, _pose(2, 2, 0.5)[None])
    nan = np.zeros((80, 80), dtype=np.float32)
    nan[5, 5] = np.nan
    with pytest.raises(ValueError, match="heights_m"):
        upload_heights(nan, device=device)
    with pytest.raises(ValueError, match="heights_m"):
        sample_scandots_reference(nan, ORIGIN, CELL, _pose(2, 2, 0.5)[None])
    for cell in (0.0, -1.0):
        with pytest.raises(ValueError, match="cell_m"):
            make_height_grid(np.zeros((80, 80), dtype=np.float32), ORIGIN, cell, device)
    with pytest.raises(ValueError, match="out_scan"):
        sample_scandots(h, pose, wp.empty((1, 100), dtype=wp.float32, device=device))
    with pytest.raises(ValueError, match="interp"):
        sample_scandots(h, pose, out, interp="cubic")
    with pytest.raises(ValueError, match="counter"):
        sample_scandots(h, pose, out, noise=ScandotNoise(height_std_m=0.1))
    with pytest.raises(ValueError, match="dropout_prob"):
        ScandotNoise(dropout_prob=1.5)
    with pytest.raises(ValueError, match="height_std_m"):
        ScandotNoise(height_std_m=-0.1)


# --- held heights (10 Hz), values with the current base height (every step) -----------------------------------


def _held(heights, poses, device, origin=ORIGIN, cell=CELL, **kwargs) -> wp.array:
    from xp_engine.kernels.scandots import sample_scandot_heights

    poses = np.atleast_2d(np.asarray(poses, dtype=np.float32))
    out = wp.empty((poses.shape[0], P), dtype=wp.float32, device=device)
    sample_scandot_heights(make_height_grid(heights, origin, cell, device),
                           wp.array(poses, dtype=wp.transform, device=device), out, **kwargs)
    return out


def _values(held: wp.array, poses, device, **kwargs) -> np.ndarray:
    from xp_engine.kernels.scandots import scandots_from_heights

    poses = np.atleast_2d(np.asarray(poses, dtype=np.float32))
    out = wp.empty(held.shape, dtype=wp.float32, device=device)
    scandots_from_heights(held, wp.array(poses, dtype=wp.transform, device=device), out, **kwargs)
    return out.numpy()


@pytest.mark.parametrize("interp", ["min3", "bilinear"])
def test_held_heights_then_values_equal_the_fused_kernel_and_references(device, interp):
    from xp_engine.kernels.scandots import sample_scandot_heights_reference, scandots_from_heights_reference

    terrain = generate_terrain(dataclasses.replace(small_terrain_cfg(), seed=2))
    poses = _random_poses(np.random.default_rng(2), 32, terrain)
    kw = dict(origin=terrain.origin_xy_m, cell=terrain.cell_m, interp=interp)
    held = _held(terrain.heights_m, poses, device, **kw)
    expected_h = sample_scandot_heights_reference(terrain.heights_m, terrain.origin_xy_m, terrain.cell_m, poses,
                                                  interp=interp)
    np.testing.assert_allclose(held.numpy(), expected_h, atol=TOL, rtol=0)
    values = _values(held, poses, device)
    np.testing.assert_allclose(values, scandots_from_heights_reference(expected_h, poses), atol=TOL, rtol=0)
    np.testing.assert_allclose(values, _scan(terrain.heights_m, poses, device, **kw), atol=TOL, rtol=0)


def test_scandots_follow_the_base_up_between_two_10hz_updates(device):
    # A 0.1 m high floor; the heights are sampled (10 Hz update) with the base at z 0.3 m. Before the next update
    # the base rises by 0.25 m: the reference recomputes clip(z - 0.3 - h, -1, 1) with the new z at every step,
    # from the held heights, so every value goes up by 0.25 m, while the held heights do not change.
    h = np.full((80, 80), 0.1, dtype=np.float32)
    h[40:, :] = 1.2  # a 1.1 m block ahead: its values clip at -1 before the rise
    at_update = _pose(1.5, 2.0, 0.3, yaw=0.3)
    later = at_update.copy()
    later[2] += 0.25
    later[:2] += 0.5  # the base also moved forward: the held heights are still those of the update pose
    held = _held(h, at_update, device)
    held_before = held.numpy().copy()
    v0 = _values(held, at_update, device)
    v1 = _values(held, later, device)
    np.testing.assert_array_equal(held.numpy(), held_before)
    assert np.all(v1 > v0)  # every scandot changed
    unclipped = (v0 > -1.0 + 1e-6) & (v1 < 1.0 - 1e-6)
    assert unclipped.sum() > 50 and (~unclipped).sum() > 0
    np.testing.assert_allclose((v1 - v0)[unclipped], 0.25, atol=1e-6)
    np.testing.assert_allclose(v1, np.clip(0.55 - 0.3 - held_before, -1, 1), atol=1e-6)
    # ... and it is not what a fresh 10 Hz update at the new pose would read (the base moved 0.5 m forward)
    assert np.abs(_scan(h, later, device) - v1).max() > 0.5


def test_held_heights_mark_dropped_points_and_values_fill_them(device):
    fill = -0.77
    noise = ScandotNoise(dropout_prob=0.25, dropout_fill=fill)
    poses = np.stack([_pose(2.0, 2.0, Z_CLEAN)] * 64)
    held = _held(np.zeros((80, 80), dtype=np.float32), poses, device, noise=noise, seed=3,
                 counter=wp.zeros(1, dtype=wp.int32, device=device))
    dropped = np.isnan(held.numpy())
    assert 0.15 < dropped.mean() < 0.35
    v = _values(held, poses, device, dropout_fill=fill)
    np.testing.assert_array_equal(v[dropped], np.float32(fill))
    np.testing.assert_allclose(v[~dropped], Z_CLEAN - 0.3, atol=1e-6)


def test_values_from_heights_bad_input(device):
    from xp_engine.kernels.scandots import scandots_from_heights

    held = wp.zeros((2, P), dtype=wp.float32, device=device)
    pose = wp.array(np.stack([_pose(0, 0, 0.3)] * 2), dtype=wp.transform, device=device)
    out = wp.zeros((2, P), dtype=wp.float32, device=device)
    with pytest.raises(ValueError, match="held_heights"):
        scandots_from_heights(wp.zeros(P, dtype=wp.float32, device=device), pose, out)
    with pytest.raises(ValueError, match="base_pose_w"):
        scandots_from_heights(held, wp.array(np.stack([_pose(0, 0, 0.3)] * 3), dtype=wp.transform, device=device), out)
    with pytest.raises(ValueError, match="out_scan"):
        scandots_from_heights(held, pose, wp.zeros((2, P + 1), dtype=wp.float32, device=device))
    with pytest.raises(ValueError, match="dropout_fill"):
        scandots_from_heights(held, pose, out, dropout_fill=float("nan"))
