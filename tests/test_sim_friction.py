"""Friction as the reference's simulator sees it: PhysX averages the robot's and the terrain's friction, MuJoCo
takes the maximum. With SimCfg.friction_combine="average" (default) each env's contacts get (mu_robot +
mu_terrain) / 2; measured here on the coefficient the solver uses and on a robot sliding down a slope."""

import math

import newton
import numpy as np
import pytest
import torch

from xp_engine.sim import SimCfg
from xp_engine.sim.physics import PhysicsCore
from xp_engine.terrain.map import flat_map

DRAWS = (0.6, 1.0, 1.4, 2.0)  # robot friction draws, U(0.6, 2.0) in the reference's randomization


def _solver_friction(core) -> list[set[float]]:
    """Per world, the set of tangential friction coefficients of MuJoCo's active contacts."""
    d = core.solver.mjw_data
    n = int(d.nacon.numpy()[0])
    fr, world = d.contact.friction.numpy()[:n, 0], d.contact.worldid.numpy()[:n]
    return [set(np.round(fr[world == e], 5).tolist()) for e in range(core.num_envs)]


@pytest.mark.parametrize("path", ["probes", "newton"])
@pytest.mark.parametrize("combine", ["average", "max"])
def test_solver_uses_the_combined_coefficient(path, combine):
    core = PhysicsCore(SimCfg(num_envs=4, device="cpu", contact_path=path, friction_combine=combine),
                       terrain=flat_map(size_m=6.0, cell_m=0.05))
    draws = torch.tensor(DRAWS)
    core.set_friction(draws)
    for _ in range(10):
        core.step()
    expected = [(m + 1.0) / 2 if combine == "average" else max(m, 1.0) for m in DRAWS]  # terrain friction 1.0
    torch.testing.assert_close(core.effective_friction(draws), torch.tensor(expected))
    got = _solver_friction(core)
    assert all(len(g) == 1 for g in got), got  # every contact of a world (feet and any other link) alike
    assert [g.pop() for g in got] == pytest.approx(expected, abs=1e-5)


@pytest.mark.parametrize("combine", ["average", "max"])
def test_robot_slides_down_a_slope_as_the_combined_friction_says(combine):
    # Terrain friction 0.3; robot draws 0.1 and 0.6; a 14 degree slope (tan = 0.25), made by tilting gravity.
    # Average: coefficients 0.2 (slides: tan > mu, with acceleration g (sin - mu cos)) and 0.45 (holds).
    # Max: 0.3 and 0.6, both hold.
    core = PhysicsCore(SimCfg(num_envs=2, device="cpu", friction=0.3, friction_combine=combine),
                       terrain=flat_map(size_m=12.0, cell_m=0.05))
    core.set_friction(torch.tensor([0.1, 0.6]))
    for _ in range(25):  # stand
        core.step()
    theta = math.atan(0.25)
    core.model.set_gravity((9.81 * math.sin(theta), 0.0, -9.81 * math.cos(theta)))
    core.solver.notify_model_changed(newton.ModelFlags.MODEL_PROPERTIES)
    xs = []
    for _ in range(50):
        core.step()
        xs.append(core.root_pos_w[:, 0].clone())
    x = torch.stack(xs).numpy().astype(np.float64)
    t = 0.02 * np.arange(1, 51)
    fit = np.stack([0.5 * t[20:] ** 2, t[20:], np.ones(30)], axis=1)
    acc = np.linalg.lstsq(fit, x[20:], rcond=None)[0][0]  # [2], along the slope
    mu_measured = math.tan(theta) - acc / (9.81 * math.cos(theta))
    assert np.all(core.root_pos_w[:, 2].numpy() > 0.2)  # standing, not tipped over
    if combine == "average":
        assert acc[0] > 0.3 and abs(mu_measured[0] - 0.2) < 0.02, (acc, mu_measured)  # slides with mu = 0.2
        assert acc[1] < 0.0  # holds (decelerates from the onset)
    else:
        assert np.all(acc < 0.0), acc  # max(0.1, 0.3) = 0.3 > 0.25: no env slides
