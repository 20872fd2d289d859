"""Terminations, command resampling, foot-contact filter, and a source check for host syncs."""

import pathlib
import re

import torch

import xp_engine.task
from xp_engine.task.commands import command_resample_due, resample_commands
from xp_engine.task.contacts import update_foot_contacts
from xp_engine.task.terminations import check_termination


def test_check_termination():
    # Rows: upright mid-episode; rolled 1.6; pitched -1.6; fell to z -0.3; step 1001 > 1000; finished course;
    # exactly on the limits (roll 1.5, z -0.25, step 1000): not terminated.
    roll = torch.tensor([0.0, 1.6, 0.0, 0.0, 0.0, 0.0, 1.5])
    pitch = torch.tensor([0.0, 0.0, -1.6, 0.0, 0.0, 0.0, 0.0])
    z = torch.tensor([0.3, 0.3, 0.3, -0.3, 0.3, 0.3, -0.25])
    length = torch.tensor([10, 10, 10, 10, 1001, 10, 1000])
    last = torch.tensor([False, False, False, False, False, True, False])
    reset, time_out = check_termination(roll, pitch, z, length, last, max_episode_steps=1000)
    assert reset.tolist() == [False, True, True, True, True, True, False]
    assert time_out.tolist() == [False, False, False, False, True, True, False]


def test_commands():
    due = command_resample_due(torch.tensor([0, 1, 300, 599, 600]), 300)
    assert due.tolist() == [True, False, True, False, True]
    v = torch.full((5,), -1.0)
    resample_commands(v, due, (0.3, 0.8), torch.Generator().manual_seed(0))
    assert bool(((v[due] >= 0.3) & (v[due] <= 0.8)).all()) and v[~due].eq(-1).all()


def test_foot_contact_filter():
    last = torch.zeros(1, 4, dtype=torch.bool)
    f = torch.zeros(1, 4, 3)
    f[0, 0, 2] = 3.0  # FR 3 N > 2 N; FL exactly 2 N is not contact
    f[0, 1, 2] = 2.0
    assert update_foot_contacts(f, last).tolist() == [[True, False, False, False]]
    # Next step FR lifts off: the filter still reports it once (contact OR last contact).
    assert update_foot_contacts(torch.zeros(1, 4, 3), last).tolist() == [[True, False, False, False]]
    assert update_foot_contacts(torch.zeros(1, 4, 3), last).tolist() == [[False] * 4]


TASK_MODULES = (
    "__init__",
    "math",
    "config",
    "rewards",
    "goals",
    "curriculum",
    "delay",
    "observations",
    "randomization",
    "terminations",
    "commands",
    "contacts",
)


def test_task_sources_have_no_host_syncs():
    # The per-step modules (env.py, which may sync at build time, is not listed).
    root = pathlib.Path(xp_engine.task.__file__).parent
    pattern = re.compile(r"\.(item|cpu|nonzero|numpy|tolist)\(")
    paths = [root / f"{name}.py" for name in TASK_MODULES]
    assert all(p.exists() for p in paths)
    offenders = [
        f"{path.name}:{no}: {line.strip()}"
        for path in paths
        for no, line in enumerate(path.read_text().splitlines(), 1)
        if pattern.search(line)
    ]
    assert not offenders, offenders


def _euler_of(quats_xyzw):
    """Roll and pitch as the env computes them (the base-state kernel's numpy reference) for quaternions [K, 4]."""
    import numpy as np

    from xp_engine.kernels.base_state import PITCH, ROLL, base_state_reference

    q = np.zeros((len(quats_xyzw), 19), dtype=np.float32)
    q[:, 3:7] = quats_xyzw
    b = base_state_reference(q, np.zeros((len(quats_xyzw), 18), dtype=np.float32))
    return torch.tensor(b[:, ROLL], dtype=torch.float32), torch.tensor(b[:, PITCH], dtype=torch.float32)


def _quat(axis, angle):
    import math

    s = math.sin(angle / 2)
    return [axis[0] * s, axis[1] * s, axis[2] * s, math.cos(angle / 2)]


def _qmul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return [aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz]


def test_handstand_pose_terminates_only_in_the_normal_preset():
    import math

    from xp_engine.task.config import handstand, parkour_teacher

    nose_down = _quat((0, 1, 0), math.pi / 2)  # forward axis straight down: the stylized reward's target c = -z
    poses = [
        nose_down,
        _quat((0, 1, 0), math.pi / 2 - 0.05),  # just short of vertical
        _qmul(_quat((1, 0, 0), 0.1), nose_down),  # vertical, leaning 0.1 rad sideways (world x)
        _qmul(_quat((0, 1, 0), 0.3), nose_down),  # 0.3 rad over, towards the back
        _qmul(_quat((0, 0, 1), 1.0), nose_down),  # vertical, facing another way
    ]
    falls = [
        _quat((1, 0, 0), 1.6),  # on its side
        _quat((1, 0, 0), math.pi),  # on its back
        _qmul(_quat((0, 1, 0), 0.8), nose_down),  # 0.8 rad past vertical: going over onto the back
        _qmul(_quat((1, 0, 0), 1.55), nose_down),  # vertical but fallen sideways
    ]
    roll, pitch = _euler_of(poses + falls)
    n = len(roll)
    z = torch.full((n,), 0.3)
    length = torch.full((n,), 10)
    last = torch.zeros(n, dtype=torch.bool)
    expect_falls = [False] * len(poses) + [True] * len(falls)
    for cfg, expected in ((handstand(), expect_falls), (parkour_teacher(), [True] * len(poses) + [True] * len(falls))):
        reset, time_out = check_termination(roll, pitch, z, length, last, max_episode_steps=cfg.max_episode_steps,
                                             max_roll_rad=cfg.termination_roll_rad,
                                             max_pitch_rad=cfg.termination_pitch_rad, fall_height_m=cfg.fall_height_m)
        assert reset.tolist() == expected, (cfg.handstand, reset.tolist())
        assert not time_out.any()
    # upright poses: the axes test of the handstand preset agrees with the reference's Euler test
    roll, pitch = _euler_of([_quat((1, 0, 0), 0.3), _quat((0, 1, 0), -0.4), _quat((1, 0, 0), 1.52)])
    hs = handstand()
    reset, _ = check_termination(roll, pitch, torch.full((3,), 0.3), torch.full((3,), 10), torch.zeros(3, dtype=torch.bool),
                                 max_episode_steps=1000, max_roll_rad=hs.termination_roll_rad,
                                 max_pitch_rad=hs.termination_pitch_rad)
    assert reset.tolist() == [False, False, True]
