"""Domain randomization draws: shapes, ranges, buckets, seeding, switches."""

import dataclasses

import torch

from xp_engine.task.config import parkour_teacher
from xp_engine.task.randomization import push_velocities, sample_domain_params


def test_ranges_and_buckets():
    cfg = parkour_teacher()
    p = sample_domain_params(4096, cfg, torch.Generator().manual_seed(0))
    assert p.friction.shape == (4096,) and p.com_shift_m.shape == (4096, 3)
    assert p.kp_strength.shape == (4096, 12) and p.kd_strength.shape == (4096, 12)
    assert bool(((p.friction >= 0.6) & (p.friction <= 2.0)).all())
    assert p.friction.unique().numel() <= 64 and int(p.friction_bucket.max()) < 64
    assert bool(((p.added_mass_kg >= 0.0) & (p.added_mass_kg <= 3.0)).all())
    assert bool((p.com_shift_m.abs() <= 0.2).all())
    for s in (p.kp_strength, p.kd_strength):
        assert bool(((s >= 0.8) & (s <= 1.2)).all())
    # Kp and Kd factors are independent draws.
    assert not torch.equal(p.kp_strength, p.kd_strength)


def test_seeded_and_switches():
    cfg = parkour_teacher()
    a = sample_domain_params(8, cfg, torch.Generator().manual_seed(3))
    b = sample_domain_params(8, cfg, torch.Generator().manual_seed(3))
    assert all(torch.equal(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))
    off = dataclasses.replace(
        cfg, randomize_friction=False, randomize_base_mass=False, randomize_base_com=False, randomize_motor=False
    )
    p = sample_domain_params(8, off, torch.Generator().manual_seed(3))
    assert p.friction.eq(1).all() and p.added_mass_kg.eq(0).all() and p.com_shift_m.eq(0).all()
    assert p.kp_strength.eq(1).all() and p.kd_strength.eq(1).all()


def test_push_velocities():
    v = push_velocities(1000, parkour_teacher(), torch.Generator().manual_seed(0))
    assert v.shape == (1000, 2) and bool((v.abs() <= 0.5).all()) and float(v.abs().max()) > 0.45
