"""USD export: terrain mesh vs the height grid, a 3-robot 20-step rollout read back, validation, bad input."""

import ast
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import torch

pytest.importorskip("pxr", reason="usd-core is not installed (the GPU machine's bundle has no pxr)")
from pxr import Gf, Usd, UsdGeom  # noqa: E402

from xp_engine.export_usd import main as export_main
from xp_engine.terrain import TerrainCfg, generate_terrain
from xp_engine.usd import stage as stage_mod
from xp_engine.usd.rollout_usd import ACTION_SCALE, ROBOTS_PATH, export_rollout
from xp_engine.usd.sources import ACTION_SOURCES, make_action_source
from xp_engine.usd.stage import validate_stage
from xp_engine.usd.terrain_usd import GROUND_PATH, SUBTERRAINS_PATH, export_terrain

A1_LINKS = ("trunk", *(f"{leg}_{part}" for leg in ("FR", "FL", "RR", "RL") for part in ("hip", "upper", "lower", "toe")))
A1_SHAPES_PER_ENV = 13  # the reference's collision set: trunk box, per leg thigh box, calf box, toe sphere
NUM_ENVS, NUM_STEPS = 3, 20
POLICY_RATE_HZ = 50.0  # 1 / (0.005 s x 4 substeps)

# Stored values are the float32 poses written as float64 translate / float32 quaternion, so they round-trip
# exactly; the tolerance only covers the quaternion -> matrix arithmetic in float64.
POSE_TOL = 1e-5


@pytest.fixture(scope="module")
def tiny_map():
    """1 row x 2 columns (step, gap) at 10 cm cells: 190 x 90 cells, vertical faces at the step and gap edges."""
    return generate_terrain(TerrainCfg(num_rows=1, num_cols=2, cell_m=0.1, border_m=0.5,
                                       proportions={"step": 1.0, "gap": 1.0}, seed=3))


@pytest.fixture(scope="module")
def rollout(tiny_map, tmp_path_factory):
    """Export a 3-robot, 20-step trot; a wrapping source records every link pose the rollout sees."""
    recorded = []

    def recording_factory(ctx):
        trot = make_action_source("trot", ctx)

        def source(step, core):
            assert step == len(recorded)
            recorded.append(core.body_pose_w.detach().cpu().numpy().copy())  # pose at time code `step`
            return trot(step, core)

        return source

    ACTION_SOURCES["_test_recording"] = recording_factory
    try:
        path = tmp_path_factory.mktemp("rollout") / "run.usda"
        result = export_rollout(path, terrain_map=tiny_map, num_envs=NUM_ENVS, seconds=NUM_STEPS / POLICY_RATE_HZ,
                                actions="_test_recording", device="cpu")
    finally:
        del ACTION_SOURCES["_test_recording"]
    return result, np.stack(recorded)


def test_terrain_mesh_matches_height_grid(tiny_map, tmp_path):
    path = export_terrain(tiny_map, tmp_path / "terrain.usda")
    stage = Usd.Stage.Open(str(path))
    mesh = UsdGeom.Mesh.Get(stage, GROUND_PATH)
    points = np.array(mesh.GetPointsAttr().Get())
    nx, ny = tiny_map.heights_m.shape
    assert points.shape == (nx * ny, 3)
    assert len(mesh.GetFaceVertexCountsAttr().Get()) == 2 * (nx - 1) * (ny - 1)
    x0, y0 = tiny_map.origin_xy_m
    expected_lo = [x0, y0, tiny_map.heights_m.min()]
    expected_hi = [x0 + (nx - 1) * tiny_map.cell_m, y0 + (ny - 1) * tiny_map.cell_m, tiny_map.heights_m.max()]
    np.testing.assert_allclose(points.min(axis=0), expected_lo, atol=1e-5)
    np.testing.assert_allclose(points.max(axis=0), expected_hi, atol=1e-5)
    np.testing.assert_allclose(np.array(mesh.GetExtentAttr().Get()), [expected_lo, expected_hi], atol=1e-5)
    # vertex i * ny + j carries the height of cell (i, j); steps and gaps moved some vertices (vertical faces)
    np.testing.assert_array_equal(points[:, 2].reshape(nx, ny), tiny_map.heights_m)
    grid_x = x0 + np.arange(nx)[:, None] * tiny_map.cell_m + np.zeros((1, ny))
    assert np.any(np.abs(points[:, 0].reshape(nx, ny) - grid_x) > 0.5 * tiny_map.cell_m)
    subs = {p.GetName(): p for p in stage.GetPrimAtPath(SUBTERRAINS_PATH).GetChildren()}
    assert sorted(subs) == ["r0_c0_step", "r0_c1_gap"]
    assert subs["r0_c1_gap"].GetAttribute("xp:difficulty").Get() == pytest.approx(float(tiny_map.difficulty[0, 1]))
    goals = np.array(UsdGeom.Points(subs["r0_c1_gap"].GetChild("Waypoints")).GetPointsAttr().Get())
    np.testing.assert_allclose(goals, tiny_map.goals_xyz_m[0, 1], atol=1e-6)
    assert len(mesh.GetDisplayColorPrimvar().Get()) == nx * ny
    assert validate_stage(stage) == []
    by_type = Usd.Stage.Open(str(export_terrain(tiny_map, tmp_path / "by_type.usdc", color_by="type")))
    assert len(UsdGeom.Mesh.Get(by_type, GROUND_PATH).GetDisplayColorPrimvar().Get()) == nx * ny
    assert validate_stage(by_type) == []


def test_rollout_stage_robots_links_and_timing(rollout):
    result, _ = rollout
    stage = Usd.Stage.Open(str(result.path))
    assert result.num_steps == NUM_STEPS
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0.0, float(NUM_STEPS))
    assert stage.GetTimeCodesPerSecond() == POLICY_RATE_HZ and stage.GetFramesPerSecond() == POLICY_RATE_HZ
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetPrimAtPath(GROUND_PATH).IsA(UsdGeom.Mesh)
    envs = stage.GetPrimAtPath(ROBOTS_PATH).GetChildren()
    assert [p.GetName() for p in envs] == [f"env_{i}" for i in range(NUM_ENVS)]
    for env in envs:
        assert tuple(p.GetName() for p in env.GetChildren()) == A1_LINKS
        assert sum(p.IsA(UsdGeom.Gprim) for p in Usd.PrimRange(env)) == A1_SHAPES_PER_ENV
    # trunk box: half extents of the URDF's 0.38 x 0.194 x 0.114 m box on a size-2 cube; toe spheres r = 2 cm
    trunk_box = stage.GetPrimAtPath(f"{ROBOTS_PATH}/env_0/trunk/box_0")
    assert trunk_box.IsA(UsdGeom.Cube) and UsdGeom.Cube(trunk_box).GetSizeAttr().Get() == 2.0
    np.testing.assert_allclose(trunk_box.GetAttribute("xformOp:scale").Get(), (0.19, 0.097, 0.057), atol=1e-6)
    assert UsdGeom.Sphere(stage.GetPrimAtPath(f"{ROBOTS_PATH}/env_0/FR_toe/sphere_3")).GetRadiusAttr().Get() \
        == pytest.approx(0.02)
    assert validate_stage(stage) == []


def test_link_transform_at_time_t_equals_simulated_pose(rollout):
    result, recorded = rollout
    assert recorded.shape == (NUM_STEPS, NUM_ENVS, len(A1_LINKS), 7)
    np.testing.assert_array_equal(result.poses[:NUM_STEPS], recorded)
    stage = Usd.Stage.Open(str(result.path))
    moved = np.abs(recorded[NUM_STEPS - 1, :, :, :3] - recorded[0, :, :, :3]).max()
    assert moved > 0.01  # the robots settle and trot, so matching at several times is a real check
    for t in (0, 7, NUM_STEPS - 1):
        cache = UsdGeom.XformCache(Usd.TimeCode(t))
        for i in range(NUM_ENVS):
            for j, name in enumerate(A1_LINKS):
                m = cache.GetLocalToWorldTransform(stage.GetPrimAtPath(f"{ROBOTS_PATH}/env_{i}/{name}"))
                x, y, z, qx, qy, qz, qw = recorded[t, i, j].astype(np.float64)
                expected = Gf.Matrix4d(Gf.Rotation(Gf.Quatd(qw, qx, qy, qz)), Gf.Vec3d(x, y, z))
                np.testing.assert_allclose(np.array(m), np.array(expected), atol=POSE_TOL)
    # the depth camera sits at the mount and looks along trunk +x (USD cameras look down their -z)
    t = NUM_STEPS - 1
    cache = UsdGeom.XformCache(Usd.TimeCode(t))
    cam = cache.GetLocalToWorldTransform(stage.GetPrimAtPath(f"{ROBOTS_PATH}/env_0/trunk/depth_camera"))
    trunk = cache.GetLocalToWorldTransform(stage.GetPrimAtPath(f"{ROBOTS_PATH}/env_0/trunk"))
    np.testing.assert_allclose(cam.Transform(Gf.Vec3d(0, 0, 0)), trunk.Transform(Gf.Vec3d(0.27, 0.0, 0.03)), atol=1e-6)
    np.testing.assert_allclose(cam.TransformDir(Gf.Vec3d(0, 0, -1)), trunk.TransformDir(Gf.Vec3d(1, 0, 0)), atol=1e-6)
    np.testing.assert_allclose(cam.TransformDir(Gf.Vec3d(0, 1, 0)), trunk.TransformDir(Gf.Vec3d(0, 0, 1)), atol=1e-6)
    camera = UsdGeom.Camera(stage.GetPrimAtPath(f"{ROBOTS_PATH}/env_0/trunk/depth_camera"))
    h_aperture, focal = camera.GetHorizontalApertureAttr().Get(), camera.GetFocalLengthAttr().Get()
    assert 2 * math.degrees(math.atan(0.5 * h_aperture / focal)) == pytest.approx(87.0, abs=1e-4)
    assert camera.GetVerticalApertureAttr().Get() / h_aperture == pytest.approx(60 / 106)  # 106 x 60 px, square
    assert tuple(camera.GetClippingRangeAttr().Get()) == pytest.approx((0.01, 2.0))


def test_render_writes_png(rollout, tmp_path):
    from xp_engine.usd.render import render_stage

    result, recorded = rollout
    x, y = recorded[0, 0, 0, :2]
    out = render_stage(str(result.path), str(tmp_path / "scene.png"), region=(x - 1.0, x + 1.0, y - 1.0, y + 1.0))
    assert out.stat().st_size > 10_000 and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("kwargs, match", [
    ({"num_envs": 0}, "num_envs must be an integer >= 1"),
    ({"seconds": 0.0}, "seconds must be a finite number > 0"),
    ({"seconds": 0.001}, "shorter than one policy step"),
    ({"actions": "fly"}, "unknown action source 'fly'"),
    ({"actions": "checkpoint"}, "needs a policy file"),
    ({"actions": "checkpoint", "checkpoint": "/nonexistent/model.pt"}, "does not exist"),
])
def test_rollout_bad_input_fails_before_simulating(tiny_map, tmp_path, kwargs, match):
    args = {"terrain_map": tiny_map, "num_envs": 2, "seconds": 0.1, "device": "cpu"} | kwargs
    with pytest.raises(ValueError, match=match):
        export_rollout(tmp_path / "run.usda", **args)
    assert list(tmp_path.iterdir()) == []


def test_checkpoint_source_says_no_policy_loader(tiny_map, tmp_path):
    ckpt = tmp_path / "model.pt"
    ckpt.write_bytes(b"")
    with pytest.raises(ValueError, match="xp_engine.play --checkpoint"):
        export_rollout(tmp_path / "run.usda", terrain_map=tiny_map, num_envs=2, seconds=0.1, actions="checkpoint",
                       checkpoint=str(ckpt))


def test_out_path_errors(tiny_map, tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        export_terrain(tiny_map, tmp_path / "missing" / "terrain.usda")
    with pytest.raises(ValueError, match="must end in one of"):
        export_terrain(tiny_map, tmp_path / "terrain.obj")
    (tmp_path / "dir.usda").mkdir()
    with pytest.raises(ValueError, match="is a folder"):
        export_terrain(tiny_map, tmp_path / "dir.usda")


@pytest.mark.parametrize("argv, match", [
    (["--rollout", "--num-envs", "0"], "--num-envs must be >= 1"),
    (["--rollout", "--seconds", "0"], "seconds must be a finite number > 0"),
    (["--rollout", "--actions", "fly"], "invalid choice: 'fly'"),
    (["--rollout", "--actions", "zero", "--checkpoint", "x.pt"], "--checkpoint is only used with --actions checkpoint"),
    (["--terrain", "--num-envs", "4"], "--num-envs only apply with --rollout"),
])
def test_cli_bad_input(tmp_path, capsys, argv, match):
    with pytest.raises(SystemExit) as exc:
        export_main(argv + ["--out", str(tmp_path / "run.usda")])
    assert exc.value.code == 2 and match in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_cli_missing_out_folder(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        export_main(["--terrain", "--small", "--out", str(tmp_path / "missing" / "terrain.usda")])
    assert exc.value.code == 2 and "does not exist" in capsys.readouterr().err


def test_failed_write_leaves_no_file(tiny_map, tmp_path, monkeypatch):
    final = tmp_path / "terrain.usda"
    final.write_text("old")

    def failing_write(layer, path):
        Path(path).write_text("#usda 1.0\n(half")  # a partial file under the temp name, then the failure
        raise OSError("disk full")

    monkeypatch.setattr(stage_mod, "_write_layer", failing_write)
    with pytest.raises(OSError, match="disk full"):
        export_terrain(tiny_map, final)
    assert final.read_text() == "old"  # the earlier file is untouched
    assert [p.name for p in tmp_path.iterdir()] == ["terrain.usda"]  # and no temp file is left


def test_failed_rollout_leaves_no_file(tiny_map, tmp_path, monkeypatch):
    def failing_factory(ctx):
        def source(step, core):
            if step == 5:
                raise RuntimeError("policy crashed at step 5")
            return torch.zeros_like(core.reset_joint_pos)

        return source

    monkeypatch.setitem(ACTION_SOURCES, "_test_failing", failing_factory)
    with pytest.raises(RuntimeError, match="policy crashed"):
        export_rollout(tmp_path / "run.usdc", terrain_map=tiny_map, num_envs=1, seconds=0.2, actions="_test_failing",
                       device="cpu")
    assert list(tmp_path.iterdir()) == []


def test_pxr_is_imported_only_by_the_export_code():
    root = Path(__file__).resolve().parents[1] / "xp_engine"
    allowed = {"usd/stage.py", "usd/terrain_usd.py", "usd/rollout_usd.py", "usd/render.py"}
    importers = set()
    for path in root.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            if any(n == "pxr" or n.startswith("pxr.") for n in names):
                importers.add(path.relative_to(root).as_posix())
    assert importers <= allowed, importers - allowed


def test_action_scale_matches_task_config():
    from xp_engine.task.config import TaskCfg

    default = {f.name: f.default for f in dataclasses.fields(TaskCfg)}["action_scale"]
    assert ACTION_SCALE == default
