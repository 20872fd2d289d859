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
