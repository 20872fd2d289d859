"""torchrun data-parallel training on the CPU (gloo): both ranks end with the same parameters from different
rollouts, and only rank 0 writes files."""

import os
import re
import subprocess
import sys

import pytest


@pytest.mark.timeout(600)
def test_two_gloo_ranks_hold_identical_parameters_and_only_rank0_writes(tmp_path):
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}
    worker = os.path.join(os.path.dirname(__file__), "dist_worker.py")
    out = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--nproc_per_node=2", "--master_port=29531",
                          worker, str(tmp_path / "logs")], capture_output=True, text=True, env=env, timeout=580)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    lines = re.findall(r"CHECKSUM rank=(\d) sum=(\S+) first_obs=(\S+) levels=(.*)", out.stdout)
    assert sorted(r for r, *_ in lines) == ["0", "1"], out.stdout[-2000:]
    sums = {r: float(s) for r, s, _, _ in lines}
    obs = {r: float(o) for r, _, o, _ in lines}
    assert sums["0"] == sums["1"]  # gradients averaged: one model
    assert obs["0"] != obs["1"]  # each rank its own envs and random stream
    files = sorted(os.listdir(tmp_path / "logs" / "dist"))
    assert "model_1.pt" in files and "config.json" in files
    # one writer: a single TensorBoard event file, checkpoints only from rank 0
    assert sum(f.startswith("events.out.tfevents") for f in files) == 1
    assert not (tmp_path / "logs" / "dist_rank1").exists()
