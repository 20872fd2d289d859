"""Action delay ring buffer and the step-based delay schedule."""

import pytest
import torch

from xp_engine.task.delay import ActionDelayBuffer, DelaySchedule


def _act(k: float, n: int = 2) -> torch.Tensor:
    return torch.full((n, 3), k)


def test_delay_zero_and_one():
    buf = ActionDelayBuffer(2, 3, max_delay=8)
    buf.push(_act(1.0))
    # Delay 0: this step's action; delay 1 right after a reset: the zeroed history.
    torch.testing.assert_close(buf.delayed(0), _act(1.0))
    torch.testing.assert_close(buf.delayed(1), _act(0.0))
    buf.push(_act(2.0))
    torch.testing.assert_close(buf.delayed(0), _act(2.0))
    torch.testing.assert_close(buf.delayed(1), _act(1.0))
    torch.testing.assert_close(buf.delayed(torch.tensor(1)), _act(1.0))
    torch.testing.assert_close(buf.latest(), _act(2.0))


def test_wraps_around_capacity():
    buf = ActionDelayBuffer(2, 3, max_delay=3)  # 4 slots
    for k in range(1, 12):
        buf.push(_act(float(k)))
    # Newest is 11; delay d gives 11 - d for d = 0..3.
    for d in range(4):
        torch.testing.assert_close(buf.delayed(d), _act(11.0 - d))
    # A tensor delay beyond max is clamped to max_delay.
    torch.testing.assert_close(buf.delayed(torch.tensor(9)), _act(8.0))
    with pytest.raises(ValueError):
        buf.delayed(4)


def test_reset_mask_zero_or_fill():
    buf = ActionDelayBuffer(2, 3, max_delay=2)
    for k in (1.0, 2.0, 3.0):
        buf.push(_act(k))
    buf.reset(torch.tensor([True, False]))
    torch.testing.assert_close(buf.delayed(2), torch.tensor([[0.0] * 3, [1.0] * 3]))
    buf.reset(torch.tensor([False, True]), fill=_act(7.0))
    torch.testing.assert_close(buf.delayed(1), torch.tensor([[0.0] * 3, [7.0] * 3]))
    # Buffers are preallocated: push writes into the same storage.
    ptr = buf.buf.data_ptr()
    buf.push(_act(4.0))
    assert buf.buf.data_ptr() == ptr


def test_schedule_reference():
    s = DelaySchedule((0, 1), 192000)
    assert [s.delay_at(t) for t in (0, 191999, 192000, 10**9)] == [0, 0, 1, 1]
    assert DelaySchedule((1, 1), 192000).delay_at(0) == 1
    assert [DelaySchedule((0, 2, 4), 10).delay_at(t) for t in (9, 10, 20, 35)] == [0, 2, 4, 4]
