"""Evaluation of a parkour policy with the protocol of *Extreme Parkour with Legged Robots* (Cheng et al. 2023,
https://arxiv.org/abs/2309.14341; reference code https://github.com/chengxuxin/extreme-parkour,
``legged_gym/scripts/evaluate.py``).

- ``metrics``: pure torch metric functions (MXD, goals-reached MXD, MEV, falls, time to first fall) and the
  per-robot trial recorder;
- ``courses``: one course per terrain type at fixed difficulties, built from the terrain generators;
- ``rollout``: runs any ``policy(obs) -> actions`` callable on a course in a ``ParkourEnv``;
- ``report``: the JSON report, the markdown tables made from it, and the PNG chart.

The command line is ``python -m xp_engine.evaluate`` (``xp_engine/evaluate.py``).
"""
