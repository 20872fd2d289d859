"""benchmarks/contact_census.py: link classes and the census summary (the rollout is the evaluation's own)."""

import importlib.util
from pathlib import Path

import pytest

spec = importlib.util.spec_from_file_location("contact_census", Path(__file__).parents[1] / "benchmarks" /
                                              "contact_census.py")
census = importlib.util.module_from_spec(spec)
spec.loader.exec_module(census)


def test_link_classes_of_the_a1_bodies():
    assert [census.link_class(n) for n in ("a1/FR_toe", "a1/RL_lower", "a1/FL_upper", "a1/trunk", "a1/RR_hip")] == \
        ["toe", "calf", "thigh", "trunk", "hip"]
    assert census.link_class("a1/imu") == "imu"


def test_summary_counts_depths_and_the_deep_contacts_directions():
    per_step = {"calf": [0, 2, 1, 0], "toe": [4, 4, 4, 4]}
    # (depth m, normal z from the terrain to the link, contact height above the heightfield m)
    contacts = {("calf", "hfield"): [(0.01, 1.0, -0.005), (0.10, -1.0, 0.04), (0.20, -1.0, 0.06), (0.05, 1.0, -0.02)],
                ("toe", "box"): [(0.002, 1.0, -0.001)]}
    out = census.summarize(per_step, contacts, deep_m=0.03)
    assert out["per_step"]["calf"] == {"mean": 0.75, "steps_with_any": 0.5}
    calf = out["contacts"]["calf/hfield"]
    assert calf["n"] == 4 and calf["deep_n"] == 3 and calf["depth_max_m"] == pytest.approx(0.20)
    assert calf["depth_mean_m"] == pytest.approx(0.09)
    assert calf["deep_normal_down_frac"] == pytest.approx(2 / 3) and calf["deep_above_surface_frac"] == pytest.approx(2 / 3)
    toe = out["contacts"]["toe/box"]
    assert toe["deep_n"] == 0 and toe["deep_normal_down_frac"] is None
