"""The depth camera on the real physics core: shapes from the Newton model, a raised leg shows in the image."""

import torch

from xp_engine.raycast.camera import DepthCamera
from xp_engine.raycast.config import DepthCameraCfg, ShapeKind
from xp_engine.raycast.from_sim import robot_shapes_from_core
from xp_engine.sim import SimCfg
from xp_engine.sim.physics import PhysicsCore
from xp_engine.terrain.map import flat_map


def test_raised_leg_occludes_only_its_own_camera(device):
    tm = flat_map(size_m=6.0, cell_m=0.05)
    core = PhysicsCore(SimCfg(num_envs=2, device=device), terrain=tm)
    shapes = robot_shapes_from_core(core)
    # the reference's collision set: trunk box, per leg thigh box, calf box, toe sphere -> 1 + 4 x 3
    assert shapes.count == 13
    assert int((shapes.kind == int(ShapeKind.SPHERE)).sum()) == 4 and int((shapes.kind == int(ShapeKind.BOX)).sum()) == 9
    # env 0 swings its FR leg forward and up (thigh at its -1.0 rad limit, calf nearly straight)
    core.reset_joint_pos[0, 1] = -1.0
    core.reset_joint_pos[0, 2] = -0.92
    core.reset_mask[:] = True
    core.reset()
    images = {}
    for self_hits in (True, False):
        cam = DepthCamera(DepthCameraCfg(self_hits=self_hits, pitch_range_deg=(0.0, 0.0)), tm, shapes, 2, device,
                           core.bodies_per_env)
        cam.render(core.state_0.body_q)
        images[self_hits] = cam.depth_m.clone()
    near = images[True] < 0.5
    assert int(near[0].sum()) > 50  # the leg covers part of env 0's image, closer than any ground pixel
    assert int(near[1].sum()) == 0  # env 1 stands normally: its legs are out of view
    assert torch.equal(images[True][1], images[False][1])
    assert torch.all(images[True][0] <= images[False][0] + 1e-6)  # self hits only ever occlude
