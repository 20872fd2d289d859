"""StepGraphs bookkeeping: warm-up on first use, capture on second, loud eager fallback when capture fails."""

import contextlib

import pytest
import torch

from xp_engine.task.step_graph import StepGraphs


def _counting_body():
    calls = []

    def body(actions, flag):
        calls.append(flag)
        return actions * 2.0 + (1.0 if flag else 0.0)

    return body, calls


def test_first_use_runs_eagerly_then_failed_capture_falls_back_with_a_warning():
    body, calls = _counting_body()
    graphs = StepGraphs(body, torch.zeros(3, 2), "cpu", contextlib.nullcontext, generator=None)
    a = torch.ones(3, 2)
    out, replayed = graphs.run((True,), a)  # warm-up: eager
    assert not replayed and torch.equal(out, torch.full((3, 2), 3.0)) and calls == [True]
    with pytest.warns(RuntimeWarning, match="capture failed"):  # a CPU device cannot be captured
        out, replayed = graphs.run((True,), 2 * a)
    assert not replayed and not graphs.enabled and graphs.replays == 0
    assert torch.equal(out, torch.full((3, 2), 5.0))  # the step still happened, eagerly
    out, replayed = graphs.run((False,), a)
    assert not replayed and torch.equal(out, torch.full((3, 2), 2.0))
    assert calls == [True, True, False]
