"""The physics core's public surface: no module outside ``xp_engine/sim/`` reads a private attribute of the core,
and none needs Newton's geometry type numbers or shape arrays (``PhysicsCore.collision_shapes`` gives them)."""

import pathlib
import re

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUTSIDE_SIM = [p for p in sorted((ROOT / "xp_engine").rglob("*.py")) if "sim" not in p.relative_to(ROOT).parts[1:2]]
CORE_NAMES = r"(?:sim|core|physics|self\.sim|env\.sim)"


def _hits(pattern: str) -> list[str]:
    rx = re.compile(pattern)
    return [f"{p.relative_to(ROOT)}:{i}: {line.strip()}" for p in OUTSIDE_SIM
            for i, line in enumerate(p.read_text().splitlines(), 1) if rx.search(line)]


def test_no_private_core_attribute_outside_sim():
    assert OUTSIDE_SIM and all("xp_engine/sim/" not in str(p) for p in OUTSIDE_SIM)
    assert _hits(rf"\b{CORE_NAMES}\._[a-z]\w*") == []


def test_no_newton_geometry_numbers_or_shape_arrays_outside_sim():
    assert _hits(r"GeoType|\.shape_type\b|\bshape_transform\b|GEO_[A-Z]+\s*=") == []


def test_collision_shapes_name_the_reference_a1_set():
    from xp_engine.sim import SimCfg
    from xp_engine.sim.physics import PhysicsCore
    from xp_engine.terrain.map import flat_map

    core = PhysicsCore(SimCfg(num_envs=1, device="cpu"), terrain=flat_map(size_m=4.0, cell_m=0.05))
    sh = core.collision_shapes()
    colliding = [k for k, c in zip(sh.kind, sh.collides) if c]
    assert colliding.count("box") == 9 and colliding.count("sphere") == 4  # trunk + 4 thighs + 4 calves, 4 toes
    trunk = [i for i in range(sh.count) if sh.collides[i] and sh.kind[i] == "box" and core.body_names[sh.body[i]]
             .endswith("trunk")]
    assert len(trunk) == 1 and np.allclose(sh.scale[trunk[0]], (0.19, 0.097, 0.057), atol=1e-6)
