"""The Unitree A1 as xp_engine uses it: asset path, joint order, default pose, foot offset.

Joint order (sim, observations and actions alike) is the Unitree hardware order FR, FL, RR, RL, each leg
(hip, thigh, calf). The packaged URDF lists the legs in that order, so Newton's DFS joint order is the
hardware order and nothing is ever reindexed (the reference reindexes because Isaac Gym sorts joints by name).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

LEG_NAMES = ("FR", "FL", "RR", "RL")
"""Leg order of every per-leg array (hardware order)."""

JOINT_NAMES = tuple(f"{leg}_{part}_joint" for leg in LEG_NAMES for part in ("hip", "upper", "lower"))
"""The 12 actuated joints, in sim/policy order."""

DEFAULT_JOINT_POS_RAD = (
    -0.1, 0.8, -1.5,   # FR
    0.1, 0.8, -1.5,    # FL
    -0.1, 1.0, -1.5,   # RR
    0.1, 1.0, -1.5,    # RL
)
"""Default standing pose [rad] (reference init_state), sim order."""

FOOT_LINK_NAMES = ("FR_toe", "FL_toe", "RR_toe", "RL_toe")
"""The foot bodies, order FR, FL, RR, RL: each toe is its own body (a 0.02 m sphere of 0.06 kg fixed 0.2 m below
the calf joint), as in the reference's A1, not merged into the calf."""

FOOT_OFFSET_M = (0.0, 0.0, 0.0)
"""Toe centre in the foot (``*_toe``) body frame [m]."""

CALF_FOOT_OFFSET_M = (0.0, 0.0, -0.2)
"""Toe centre in the calf (``*_lower``) body frame [m], for a robot whose toes are merged into the calves
(``SimCfg(foot_link_names=("FR_lower", ...), foot_offset_m=CALF_FOOT_OFFSET_M)``)."""

FOOT_RADIUS_M = 0.02

TRUNK_BODY = 0
"""Index of the trunk (root) body within one env."""

CALF_BODIES = (3, 7, 11, 15)
"""Indices of the calf bodies within one env, order FR, FL, RR, RL (bodies: trunk, then hip, thigh, calf, toe per
leg)."""

FOOT_BODIES = (4, 8, 12, 16)
"""Indices of the foot (toe) bodies within one env, order FR, FL, RR, RL."""


def a1_urdf_path() -> Path:
    """Path of the A1 URDF shipped inside the package."""
    return Path(str(resources.files("xp_engine") / "assets" / "a1.urdf"))
