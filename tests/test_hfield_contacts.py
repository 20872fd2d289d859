"""Probe-sphere heightfield contacts: the Warp kernel against its numpy reference, hand-checked cases, probes."""

import newton
import numpy as np
import pytest
import warp as wp

from xp_engine.kernels.height_grid import make_height_grid
from xp_engine.kernels.hfield_contacts import (
    build_probes,
    hfield_probe_contacts,
    hfield_probe_contacts_numpy,
    shape_probes,
)

CELL = 0.05
ORIGIN = (-0.3, -0.25)
GAP = 0.01


def _terrain():
    """12 x 10 cells: flat at 0, a 0.2 m step from x >= 0, a 0.1 m-deep pit, a sloped patch."""
    h = np.zeros((13, 11), np.float32)
    xs = ORIGIN[0] + np.arange(13) * CELL
    h[xs >= 0.0, :] = 0.2
    h[2:4, 6:9] = -0.1
    h[9:12, 0:4] += np.linspace(0.0, 0.08, 4)[None, :]
    return h


def _run(device, world_pts, radius, heights, body_rot=(0.0, 0.0, 0.0, 1.0), capacity=None):
    """Probes fixed in one body at the origin with rotation ``body_rot`` (xyzw): local = R^T world."""
    q = np.asarray(body_rot, np.float64)
    u, w = -q[:3], q[3]
    t = 2.0 * np.cross(u, world_pts)
    local = world_pts + w * t + np.cross(u, t)
    n = len(world_pts)
    probes = {"shape": wp.array(np.arange(n, dtype=np.int32), device=device),
              "body": wp.zeros(n, dtype=wp.int32, device=device),
              "local": wp.array(local.astype(np.float32), dtype=wp.vec3, device=device),
              "radius": wp.array(radius.astype(np.float32), device=device)}
    body_q = wp.array([np.concatenate([[0, 0, 0], q]).astype(np.float32)], dtype=wp.transform, device=device)
    cap = 2 * n if capacity is None else capacity
    contacts = newton.Contacts(cap, 0, device=device)
    probe_of = wp.full(cap, -1, dtype=wp.int32, device=device)
    overflow = wp.zeros(1, dtype=wp.int32, device=device)
    hfield_probe_contacts(body_q, probes, make_height_grid(heights, ORIGIN, CELL, device=device), GAP, 99, 0.0,
                          wp.zeros(n, dtype=wp.float32, device=device), contacts, probe_of, overflow, device)
    k = int(contacts.rigid_contact_count.numpy()[0])
    out = {f: getattr(contacts, "rigid_contact_" + f).numpy()[:k] for f in
           ("shape0", "shape1", "point0", "point1", "offset1", "normal", "margin1")}
    out["probe"] = probe_of.numpy()[:k]
    out["generation"] = int(contacts.contact_generation.numpy()[0])
    out["overflow"] = int(overflow.numpy()[0])
    return out


def _separation(out, world_pts, radius):
    """Newton's separation of each written contact: n . (p1_world - p0_world) - margins."""
    p1 = world_pts[out["probe"]]
    return np.einsum("ij,ij->i", out["normal"], p1 - out["point0"]) - radius[out["probe"]]


def test_kernel_matches_numpy_reference_on_random_probes(device):
    rng = np.random.default_rng(3)
    h = _terrain()
    n = 400
    pts = np.stack([rng.uniform(ORIGIN[0] - 0.05, ORIGIN[0] + 0.65, n), rng.uniform(ORIGIN[1] - 0.05, 0.3, n),
                    rng.uniform(-0.15, 0.35, n)], axis=1)
    radius = rng.choice([0.0, 0.02, 0.046], n)
    out = _run(device, pts, radius, h, body_rot=(0.0, 0.0, np.sin(0.3), np.cos(0.3)))
    ref = hfield_probe_contacts_numpy(pts, radius, h, ORIGIN, CELL, GAP)
    active = np.array([r is not None for r in ref])
    assert 50 < active.sum() < n  # the workload has contacts and non-contacts
    assert np.array_equal(np.sort(out["probe"]), np.flatnonzero(active))
    assert np.all(out["shape0"] == 99) and np.array_equal(out["shape1"], out["probe"])
    order = np.argsort(out["probe"])
    # a normal (p - c) / |p - c| of a probe within a millimetre of the surface amplifies float32 round-off
    for key, atol in (("point0", 2e-5), ("normal", 1e-3)):
        got = out[key][order]
        want = np.array([ref[i][key] for i in np.flatnonzero(active)])
        np.testing.assert_allclose(got, want, atol=atol)
    sep = _separation(out, pts, radius)[order]
    np.testing.assert_allclose(sep, [ref[i]["separation"] for i in np.flatnonzero(active)], atol=2e-5)
    np.testing.assert_allclose(np.linalg.norm(out["normal"], axis=1), 1.0, atol=1e-5)
    assert out["generation"] == 1


def test_hand_checked_cases(device):
    h = _terrain()
    pts = np.array([
        [-0.2, -0.1, 0.025],    # toe (r 2 cm) 5 mm above flat ground: separation +5 mm, normal up
        [-0.2, -0.1, 0.015],    # 5 mm into the ground
        [-0.2, -0.1, 0.05],     # 3 cm clear: no contact (gap 1 cm)
        [0.05, 0.1, 0.15],      # box corner (r 0) 5 cm below the step top: pushed up and out
        [-0.04, 0.1, 0.1],      # toe beside the 0.2 m riser (which spans x in [-0.05, 0]): pushed back along -x
    ])
    radius = np.array([0.02, 0.02, 0.02, 0.0, 0.02])
    out = _run(device, pts, radius, h)
    by_probe = {int(p): i for i, p in enumerate(out["probe"])}
    assert set(by_probe) == {0, 1, 3, 4}
    sep = _separation(out, pts, radius)
    np.testing.assert_allclose(sep[by_probe[0]], 0.005, atol=1e-5)
    np.testing.assert_allclose(sep[by_probe[1]], -0.005, atol=1e-5)
    np.testing.assert_allclose(out["normal"][by_probe[0]], [0, 0, 1], atol=1e-5)
    np.testing.assert_allclose(out["normal"][by_probe[1]], [0, 0, 1], atol=1e-5)
    assert sep[by_probe[3]] < -0.03 and out["normal"][by_probe[3]][2] > 0.1
    n_riser = out["normal"][by_probe[4]]
    assert n_riser[0] < -0.9 and sep[by_probe[4]] < 0.0
    # the sphere's offset is -r n in the body frame (identity body here), its margin the radius
    np.testing.assert_allclose(out["offset1"][by_probe[0]], [0, 0, -0.02], atol=1e-6)
    np.testing.assert_allclose(out["margin1"][by_probe[0]], 0.02, atol=1e-7)


def test_non_finite_probe_writes_nothing(device):
    pts = np.array([[np.nan, 0.0, 0.0], [-0.2, -0.1, 0.01]])
    out = _run(device, pts, np.array([0.02, 0.02]), _terrain())
    assert list(out["probe"]) == [1]


def test_shape_probes():
    pts, r = shape_probes("sphere", (0.02, 0.0, 0.0), CELL)
    assert pts.shape == (1, 3) and r[0] == pytest.approx(0.02)
    pts, r = shape_probes("capsule", (0.046, 0.02, 0.0), CELL)
    np.testing.assert_allclose(pts[:, 2], [-0.02, 0.0, 0.02]) and np.testing.assert_allclose(r, 0.046)
    pts, r = shape_probes("box", (0.1, 0.008, 0.008), CELL)  # the A1 calf: 8 corners + 3 points on 4 long edges
    assert pts.shape == (8 + 4 * 3, 3) and np.all(r == 0)
    assert np.all(np.abs(pts) <= np.array([0.1, 0.008, 0.008]) + 1e-7)
    gaps = np.diff(np.unique(np.round(pts[:, 0], 6)))
    assert gaps.max() <= CELL + 1e-6  # no terrain cell fits between two probes along the long edges
    half = np.array([0.1335, 0.097, 0.057])  # the A1 trunk: 7 x 5 x 4 lattice, its 5 x 3 x 2 interior left out
    pts, r = shape_probes("box", half, CELL)
    assert len(pts) == 7 * 5 * 4 - 5 * 3 * 2
    on_face = np.isclose(np.abs(pts), half, atol=1e-6)
    assert np.all(on_face.any(axis=1))  # every probe lies on the surface
    front = pts[np.isclose(pts[:, 0], half[0], atol=1e-6)]
    assert len(front) == 5 * 4  # the front face is covered, not only its rim: a step edge cannot hit it unseen
    assert np.min(np.linalg.norm(front[:, 1:], axis=1)) < CELL / 2
    for axis in range(3):  # neighbours along each axis of a face are at most one cell apart
        assert np.diff(np.unique(np.round(pts[:, axis], 6))).max() <= CELL + 1e-6
    with pytest.raises(ValueError, match="not supported"):
        shape_probes("cylinder", (0.1, 0.1, 0.0), CELL)


def test_build_probes_places_probes_in_the_body_frame():
    # one sphere shape offset 0.1 m along the body's x, the shape rotated 90 degrees about z (irrelevant for a sphere)
    s = np.sin(np.pi / 4)
    table = build_probes([0], ["sphere"], [(0.02, 0, 0)], [[0.1, 0, 0, 0, 0, s, s]], [5], CELL)
    np.testing.assert_allclose(table["local"], [[0.1, 0.0, 0.0]], atol=1e-7)
    assert table["body"].tolist() == [5] and table["shape"].tolist() == [0]


def test_full_buffer_keeps_the_count_at_capacity_and_counts_the_overflow(device):
    pts = np.array([[-0.2 + 0.05 * k, -0.1, 0.015] for k in range(4)])  # four toes 5 mm into flat ground
    out = _run(device, pts, np.full(4, 0.02), _terrain(), capacity=3)
    assert len(out["probe"]) == 3 and len(set(out["probe"].tolist())) == 3
    assert out["overflow"] == 1
    assert _run(device, pts, np.full(4, 0.02), _terrain())["overflow"] == 0


def test_riser_in_the_next_cell_is_found(device):
    """A toe 2 mm short of the cell where the 0.2 m riser rises (x in [-0.05, 0]) still meets the riser: its
    separation is the distance to the riser's plane minus the radius, 2.62 cm - 2 cm."""
    pts = np.array([[-0.052, -0.1, 0.1]])
    out = _run(device, pts, np.array([0.02]), _terrain())
    assert list(out["probe"]) == [0]
    n = np.array([-0.2, 0.05]) / np.hypot(0.2, 0.05)  # the riser's normal in the x-z plane
    np.testing.assert_allclose(out["normal"][0][[0, 2]], n, atol=1e-4)
    foot_of_riser = np.array([-0.05, 0.0])
    expected = float(n @ (pts[0, [0, 2]] - foot_of_riser)) - 0.02
    np.testing.assert_allclose(_separation(out, pts, np.array([0.02]))[0], expected, atol=1e-5)
