"""Observation layout sizes, the write_* functions filling exactly their slices, and the proprio history."""

import torch

from xp_engine.task import observations as O


def test_layout_sizes():
    assert O.PROPRIO_DIM == 53 and O.SCANDOT_DIM == 132 and O.PRIV_EXPLICIT_DIM == 9 and O.PRIV_LATENT_DIM == 29
    assert O.HISTORY_DIM == 530 and O.TEACHER_OBS_DIM == 753
    blocks = (O.PROPRIO, O.SCANDOTS, O.PRIV_EXPLICIT, O.PRIV_LATENT, O.HISTORY)
    assert [(s.start, s.stop) for s in blocks] == [(0, 53), (53, 185), (185, 194), (194, 223), (223, 753)]
    proprio_fields = (
        O.ANG_VEL,
        O.ROLL_PITCH,
        O.ZERO_YAW,
        O.HEADING,
        O.ZERO_CMD,
        slice(O.V_CMD, O.FLAT_FLAG + 1),
        O.DOF_POS,
        O.DOF_VEL,
        O.LAST_ACTION,
        O.CONTACT,
    )
    # The proprio fields tile 0:53 without gaps or overlaps.
    assert sum(s.stop - s.start for s in proprio_fields) == 53
    assert [s.start for s in proprio_fields] == [0, 3, 5, 6, 8, 10, 13, 25, 37, 49]
    blind = O.obs_layout(blind=True)
    assert blind.scandots.stop - blind.scandots.start == 0 and blind.total == 753 - 132


def _proprio_inputs(n: int) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(0)

    def r(*shape: int) -> torch.Tensor:
        return torch.randn(*shape, generator=g)

    return {
        "base_ang_vel_b": r(n, 3),
        "roll": r(n),
        "pitch": r(n),
        "delta_yaw": r(n),
        "delta_next_yaw": r(n),
        "v_cmd": r(n).abs(),
        "is_flat": torch.tensor([True, False, False])[:n],
        "dof_pos": r(n, 12),
        "default_dof_pos": r(12),
        "dof_vel": r(n, 12),
        "last_action": r(n, 12),
        "contact_filt": torch.tensor([[True, False, True, False]] * n),
    }


def test_write_proprio_values():
    n = 3
    x = _proprio_inputs(n)
    obs = torch.full((n, O.TEACHER_OBS_DIM), float("nan"))
    O.write_proprio(obs[:, O.PROPRIO], **x)
    p = obs[:, O.PROPRIO]
    torch.testing.assert_close(p[:, O.ANG_VEL], x["base_ang_vel_b"] * 0.25)
    torch.testing.assert_close(p[:, 3], x["roll"])
    torch.testing.assert_close(p[:, 4], x["pitch"])
    assert p[:, 5].eq(0).all() and p[:, O.ZERO_CMD].eq(0).all()
    torch.testing.assert_close(p[:, O.DELTA_YAW], x["delta_yaw"])
    torch.testing.assert_close(p[:, O.DELTA_NEXT_YAW], x["delta_next_yaw"])
    torch.testing.assert_close(p[:, O.V_CMD], x["v_cmd"])
    assert p[:, O.PARKOUR_FLAG].tolist() == [0.0, 1.0, 1.0] and p[:, O.FLAT_FLAG].tolist() == [1.0, 0.0, 0.0]
    torch.testing.assert_close(p[:, O.DOF_POS], x["dof_pos"] - x["default_dof_pos"])
    torch.testing.assert_close(p[:, O.DOF_VEL], x["dof_vel"] * 0.05)
    torch.testing.assert_close(p[:, O.LAST_ACTION], x["last_action"])
    assert p[:, O.CONTACT].tolist() == [[0.5, -0.5, 0.5, -0.5]] * n
    # Exactly the proprio slice was written.
    assert not obs[:, O.PROPRIO].isnan().any() and obs[:, O.PROPRIO.stop :].isnan().all()


def test_write_priv_slices():
    n = 2
    obs = torch.full((n, O.TEACHER_OBS_DIM), float("nan"))
    v = torch.tensor([[1.0, 2.0, 3.0], [0.5, 0.0, -1.0]])
    O.write_priv_explicit(obs[:, O.PRIV_EXPLICIT], v)
    torch.testing.assert_close(obs[:, O.PRIV_EXPLICIT][:, :3], v * 2.0)
    assert obs[:, O.PRIV_EXPLICIT][:, 3:].eq(0).all()
    O.write_priv_latent(
        obs[:, O.PRIV_LATENT],
        added_mass_kg=torch.tensor([1.5, 0.0]),
        com_shift_m=torch.tensor([[0.1, -0.1, 0.05], [0.0, 0.0, 0.0]]),
        friction=torch.tensor([0.7, 1.9]),
        kp_strength=torch.full((n, 12), 1.1),
        kd_strength=torch.full((n, 12), 0.9),
    )
    lat = obs[:, O.PRIV_LATENT]
    torch.testing.assert_close(lat[0, :5], torch.tensor([1.5, 0.1, -0.1, 0.05, 0.7]))
    torch.testing.assert_close(lat[:, 5:17], torch.full((n, 12), 0.1))
    torch.testing.assert_close(lat[:, 17:29], torch.full((n, 12), -0.1))
    written = torch.zeros(O.TEACHER_OBS_DIM, dtype=torch.bool)
    written[O.PRIV_EXPLICIT] = True
    written[O.PRIV_LATENT] = True
    assert not obs[:, written].isnan().any() and obs[:, ~written].isnan().all()


def test_history_push_fill_and_order():
    n = 2
    h = O.HistoryBuffer(n, length=10, dim=53)
    assert h.flat().shape == (n, 530)
    assert h.flat().data_ptr() == h.buf.data_ptr()  # a view, no copy

    def step(k: int) -> torch.Tensor:
        return torch.full((n, 53), float(k))

    # A fresh episode is filled with 10 copies (6:8 zeroed); later pushes drop the oldest.
    h.fill(torch.ones(n, dtype=torch.bool), step(1))
    assert h.buf[:, :, 0].eq(1).all() and h.buf[:, :, 6:8].eq(0).all()
    for k in range(2, 5):
        h.push(step(k))
    # Oldest first: seven 1s, then 2, 3, 4.
    assert h.buf[0, :, 0].tolist() == [1.0] * 7 + [2.0, 3.0, 4.0]
    assert h.buf[:, :, 6:8].eq(0).all() and h.buf[:, -1, 8].eq(4).all()
    torch.testing.assert_close(h.flat()[:, -53:], h.buf[:, -1])
    # Fill only env 1; reset only env 0.
    h.fill(torch.tensor([False, True]), step(9))
    assert h.buf[0, -1, 0] == 4 and h.buf[1, :, 0].eq(9).all()
    h.reset(torch.tensor([True, False]))
    assert h.buf[0].eq(0).all() and h.buf[1, :, 0].eq(9).all()


def test_history_excludes_current_step_when_used_as_documented():
    # The env writes the obs from the buffer *before* pushing this step's proprio.
    n = 1
    h = O.HistoryBuffer(n)
    obs = torch.zeros(n, O.TEACHER_OBS_DIM)
    current = torch.full((n, 53), 5.0)
    obs[:, O.HISTORY] = h.flat()
    h.push(current)
    assert obs[:, O.HISTORY].eq(0).all() and h.buf[0, -1, 0] == 5.0
