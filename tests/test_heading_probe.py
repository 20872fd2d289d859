"""benchmarks/heading_probe.py: each change alters only what it names, and the probe's recomputation on the
recorded inputs gives the predictions the rollout made."""

import json
import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import heading_probe  # noqa: E402

from xp_engine import train  # noqa: E402
from xp_engine.contract import DOF_POS, DOF_VEL, LAST_ACTION, PROPRIO_DIM  # noqa: E402


def test_each_change_alters_only_what_it_names():
    torch.manual_seed(0)
    depth, policy, hidden = torch.rand(3, 1, 58, 87) - 0.5, torch.randn(3, 583), torch.randn(3, 546)
    mean = torch.randn(583)
    kept = (depth.clone(), policy.clone(), hidden.clone())
    for change in heading_probe.CHANGES:
        d, p, h = heading_probe.changed_inputs(change, depth, policy, hidden, 512, mean)
        changed = {"depth": not torch.equal(d, depth), "hidden": not torch.equal(h, hidden),
                   "policy_cols": sorted(set((p != policy).nonzero()[:, 1].tolist()))}
        if change.startswith("depth"):
            assert changed == {"depth": True, "hidden": False, "policy_cols": []}, change
        elif change == "memory_zero":
            assert changed["hidden"] and not changed["depth"] and changed["policy_cols"] == []
            assert torch.equal(h[:, 512:], hidden[:, 512:]) and float(h[:, :512].abs().sum()) == 0.0
        else:
            want = {"yaw_rate_zero": [2], "yaw_rate_flip": [2],
                    "joints_mean": list(range(DOF_POS.start, DOF_VEL.stop)),
                    "last_action_mean": list(range(LAST_ACTION.start, LAST_ACTION.stop)),
                    "proprio_mean": list(range(PROPRIO_DIM))}[change]
            assert changed == {"depth": False, "hidden": False, "policy_cols": want}, change
    d, _, _ = heading_probe.changed_inputs("depth_mirror", depth, policy, hidden, 512, mean)
    assert torch.equal(d[..., 0], depth[..., -1])
    _, p, _ = heading_probe.changed_inputs("yaw_rate_flip", depth, policy, hidden, 512, mean)
    assert torch.equal(p[:, 2], -policy[:, 2])
    assert all(torch.equal(a, b) for a, b in zip(kept, (depth, policy, hidden)))  # the recorded inputs stay
    with pytest.raises(ValueError, match="change must be one of"):
        heading_probe.changed_inputs("bogus", depth, policy, hidden, 512, mean)


def test_fit_recovers_known_slopes():
    torch.manual_seed(1)
    a, b = torch.randn(500), torch.randn(500)
    w, r2 = heading_probe.fit(0.4 * a - 0.2 * b + 0.1, [a, b])
    assert w == pytest.approx([0.4, -0.2, 0.1], abs=1e-6) and r2 == pytest.approx(1.0)


def test_probe_recomputes_the_rollout_predictions(smoke_teacher_ckpt, tmp_path):
    assert train.main(["--student", "--teacher", smoke_teacher_ckpt, "--task", "smoke_student", "--num-envs", "2",
                       "--device", "cpu", "--max-iterations", "1", "--num-steps-per-env", "5",
                       "--log-dir", str(tmp_path), "--run-name", "s"]) == 0
    out = tmp_path / "probe.json"
    assert heading_probe.main(["--student", str(tmp_path / "s" / "exported" / "policy.pt"), "--terrains", "hurdle",
                               "--num-envs", "2", "--seconds", "0.6", "--out", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["check"]["recomputed_equals_recorded"] is True
    assert res["frames"]["hurdle"] == 2 * 6  # 2 robots, a new frame every 5th of 30 steps
    assert set(res["changes"]) == set(heading_probe.CHANGES)
    assert res["changes"]["yaw_rate_zero"]["mean_abs_change_rad"] >= 0.0
    view = res["view"]
    assert view["in_view"]["frames"] + view["out_of_view"]["frames"] == 12
    assert view["in_view_frac"] == pytest.approx(view["in_view"]["frames"] / 12)
