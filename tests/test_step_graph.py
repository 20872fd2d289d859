"""StepGraphs bookkeeping: warm-up on first use, capture on second, loud eager fallback when capture cannot start."""

import contextlib

import pytest
import torch

from xp_engine.task.step_graph import StepGraphs


def _counting_step():
    calls = []
    state = {}

    def pre(actions, flag):
        calls.append(("pre", flag))
        state["a"] = actions * 2.0

    def mid():
        calls.append(("mid",))
        state["a"] = state["a"] + 10.0

    def post(flag):
        calls.append(("post", flag))
        return state["a"] + (1.0 if flag else 0.0)

    return (pre, mid, post), calls


def test_first_use_runs_eagerly_then_failed_capture_falls_back_with_a_warning():
    (pre, mid, post), calls = _counting_step()
    graphs = StepGraphs(pre, mid, post, torch.zeros(3, 2), "cpu", contextlib.nullcontext, generator=None)
    a = torch.ones(3, 2)
    out, replayed = graphs.run((True,), a)  # warm-up: eager, pre -> mid -> post in order
    assert not replayed and torch.equal(out, torch.full((3, 2), 13.0))
    assert calls == [("pre", True), ("mid",), ("post", True)]
    with pytest.warns(RuntimeWarning, match="capture failed"):  # a CPU device cannot be captured
        out, replayed = graphs.run((True,), 2 * a)
    assert not replayed and not graphs.enabled and graphs.replays == 0
    assert torch.equal(out, torch.full((3, 2), 15.0))  # the step still happened, eagerly
    out, replayed = graphs.run((False,), a)
    assert not replayed and torch.equal(out, torch.full((3, 2), 12.0))
    assert [c[0] for c in calls] == ["pre", "mid", "post"] * 3
