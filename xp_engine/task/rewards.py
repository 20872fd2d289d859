"""Reward terms: one pure function per term, an explicit registry, and the weighted sum.

Each term takes explicit tensors and returns shape [N] *before* scaling; a term's sign lives in its scale
(``config.RewardScales``: rewards >= 0, costs <= 0). ``compute_rewards`` multiplies every scale by the policy
``dt`` (as the reference's ``_prepare_reward_function``), skips terms whose scale is 0 (a static decision on the
config), and clips the total at 0 when ``only_positive``. Formulas follow extreme-parkour ``legged_robot.py``
(reference section 5). Joint order is FR, FL, RR, RL x (hip, thigh, calf): hips are columns 0, 3, 6, 9.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import torch

from xp_engine.task.config import RewardScales
from xp_engine.task.math import forward_axis_w, wrap_to_pi

__all__ = [
    "NUM_REWARD_TERMS",
    "REWARD_TERMS",
    "REWARD_TERM_NAMES",
    "RewardInputs",
    "RewardTerm",
    "action_rate",
    "ang_vel_xy",
    "collision",
    "compute_rewards",
    "delta_torques",
    "dof_acc",
    "dof_error",
    "feet_edge",
    "feet_stumble",
    "handstand",
    "hip_pos",
    "lin_vel_z",
    "orientation",
    "torques",
    "tracking_base_vel",
    "tracking_goal_vel",
    "tracking_yaw",
]

_EPS = 1e-5


# ----------------------------------------------------------------------------------------------- task rewards
def tracking_goal_vel(
    target_pos_rel_w: torch.Tensor, base_lin_vel_w: torch.Tensor, v_cmd: torch.Tensor
) -> torch.Tensor:
    """min(<d_hat, v_xy_w>, v_cmd) / (v_cmd + 1e-5), in (-inf, 1].

    Args:
        target_pos_rel_w: Current waypoint minus base position, world xy [m], shape [N, 2].
        base_lin_vel_w: Base linear velocity, world frame [m/s], shape [N, 3] (only xy is used).
        v_cmd: Commanded forward speed [m/s], shape [N].
    """
    d_hat = target_pos_rel_w / (torch.linalg.vector_norm(target_pos_rel_w, dim=-1, keepdim=True) + _EPS)
    speed_toward_goal = (d_hat * base_lin_vel_w[:, :2]).sum(dim=-1)
    return torch.minimum(speed_toward_goal, v_cmd) / (v_cmd + _EPS)


def tracking_base_vel(base_lin_vel_b: torch.Tensor, v_cmd: torch.Tensor) -> torch.Tensor:
    """NoInner ablation: min(v_x_b, v_cmd) / (v_cmd + 1e-5), in (-inf, 1].

    Args:
        base_lin_vel_b: Base linear velocity, base frame [m/s], shape [N, 3].
        v_cmd: Commanded forward speed [m/s], shape [N].
    """
    return torch.minimum(base_lin_vel_b[:, 0], v_cmd) / (v_cmd + _EPS)


def tracking_yaw(target_yaw: torch.Tensor, yaw: torch.Tensor, wrap: bool) -> torch.Tensor:
    """exp(-|target_yaw - yaw|), in (0, 1]; the error is wrapped to [-pi, pi) when ``wrap`` (reference: not).

    Args:
        target_yaw: Yaw of the direction to the current waypoint (every step, not the held one) [rad], shape [N].
        yaw: Base yaw [rad], shape [N].
        wrap: Static flag (``TaskCfg.wrap_heading``).
    """
    err = target_yaw - yaw
    if wrap:
        err = wrap_to_pi(err)
    return torch.exp(-err.abs())


def handstand(base_quat_w: torch.Tensor, weight: torch.Tensor, target_dir_w: torch.Tensor) -> torch.Tensor:
    """The paper's stylized reward W [0.5 <v_fwd, c> + 0.5]^2, in [0, W].

    1 when the trunk's forward axis points along ``c`` (straight down for a handstand), 0.25 when it is
    perpendicular to ``c`` (a level trunk), 0 when opposite.

    Args:
        base_quat_w: Base orientation ``(x, y, z, w)``, shape [N, 4].
        weight: W per env, typically in {0, 1}, shape [N] (float).
        target_dir_w: Unit target direction c, world frame, shape [3].
    """
    cos = (forward_axis_w(base_quat_w) * target_dir_w).sum(dim=-1)
    return weight * torch.square(0.5 * cos + 0.5)


# ----------------------------------------------------------------------------------------------- regularizers
def lin_vel_z(base_lin_vel_b: torch.Tensor, is_flat: torch.Tensor) -> torch.Tensor:
    """v_z_b^2 [m^2/s^2], times 0.5 on non-flat (obstacle) terrain.

    Args:
        base_lin_vel_b: Base linear velocity, base frame [m/s], shape [N, 3].
        is_flat: The env is on flat terrain (reference env_class 17), shape [N], bool.
    """
    return torch.square(base_lin_vel_b[:, 2]) * torch.where(is_flat, 1.0, 0.5)


def ang_vel_xy(base_ang_vel_b: torch.Tensor) -> torch.Tensor:
    """sum of omega_x^2 + omega_y^2 [rad^2/s^2]; ``base_ang_vel_b`` is base frame [rad/s], shape [N, 3]."""
    return torch.square(base_ang_vel_b[:, :2]).sum(dim=-1)


def orientation(projected_gravity_b: torch.Tensor, is_flat: torch.Tensor) -> torch.Tensor:
    """g_x^2 + g_y^2 of the projected gravity (unit), only on flat terrain (0 elsewhere).

    Args:
        projected_gravity_b: Gravity direction in the base frame, shape [N, 3].
        is_flat: The env is on flat terrain, shape [N], bool.
    """
    return torch.square(projected_gravity_b[:, :2]).sum(dim=-1) * is_flat


def dof_acc(dof_vel: torch.Tensor, last_dof_vel: torch.Tensor, dt: float) -> torch.Tensor:
    """sum of ((qd_last - qd) / dt)^2 [rad^2/s^4]; velocities [rad/s] shape [N, 12], ``dt`` policy step [s]."""
    return torch.square((last_dof_vel - dof_vel) / dt).sum(dim=-1)


def collision(
    body_contact_forces_w: torch.Tensor, penalized_bodies: torch.Tensor, threshold_n: float = 0.1
) -> torch.Tensor:
    """Number of penalized bodies whose contact force norm exceeds ``threshold_n``, shape [N] (float).

    Args:
        body_contact_forces_w: Net contact force per body [N], shape [N, B, 3].
        penalized_bodies: Which bodies count (trunk, thighs, calves), shape [B], bool.
        threshold_n: Force threshold [N] (reference 0.1).
    """
    hit = torch.linalg.vector_norm(body_contact_forces_w, dim=-1) > threshold_n
    return (hit & penalized_bodies).sum(dim=-1).to(body_contact_forces_w.dtype)


def action_rate(actions: torch.Tensor, last_actions: torch.Tensor) -> torch.Tensor:
    """||a_last - a||_2, the L2 norm (not squared) of the action change; actions shape [N, 12]."""
    return torch.linalg.vector_norm(last_actions - actions, dim=-1)


def delta_torques(torques: torch.Tensor, last_torques: torch.Tensor) -> torch.Tensor:
    """sum of (tau - tau_last)^2 [N^2 m^2]; torques [N m] shape [N, 12]."""
    return torch.square(torques - last_torques).sum(dim=-1)


def torques(torques: torch.Tensor) -> torch.Tensor:
    """sum of tau^2 [N^2 m^2]; torques [N m] shape [N, 12]."""
    return torch.square(torques).sum(dim=-1)


def hip_pos(dof_pos: torch.Tensor, default_dof_pos: torch.Tensor) -> torch.Tensor:
    """sum over the 4 hips (columns 0, 3, 6, 9) of (q - q_default)^2 [rad^2].

    Args:
        dof_pos: Joint positions [rad], shape [N, 12].
        default_dof_pos: Default joint positions [rad], shape [12] or [N, 12].
    """
    err = dof_pos - default_dof_pos
    return torch.square(err[:, 0::3]).sum(dim=-1)


def dof_error(dof_pos: torch.Tensor, default_dof_pos: torch.Tensor) -> torch.Tensor:
    """sum over all 12 joints of (q - q_default)^2 [rad^2]; ``default_dof_pos`` shape [12] or [N, 12]."""
    return torch.square(dof_pos - default_dof_pos).sum(dim=-1)


def feet_stumble(feet_contact_forces_w: torch.Tensor, ratio: float = 4.0) -> torch.Tensor:
    """1 if any foot has |F_xy| > ratio * |F_z|, else 0, shape [N] (float).

    Args:
        feet_contact_forces_w: Net contact force on each foot [N], world frame, shape [N, 4, 3].
        ratio: Horizontal-to-vertical force ratio (reference 4).
    """
    f = feet_contact_forces_w
    stumble = torch.linalg.vector_norm(f[..., :2], dim=-1) > ratio * f[..., 2].abs()
    return stumble.any(dim=-1).to(f.dtype)


def feet_edge(
    contact_filt: torch.Tensor, feet_on_edge: torch.Tensor, terrain_level: torch.Tensor, min_level: int
) -> torch.Tensor:
    """(terrain_level > min_level) * number of feet with contact_filt AND on an edge cell, shape [N] (float).

    Args:
        contact_filt: Filtered foot contact (contact now or last step), shape [N, 4], bool.
        feet_on_edge: The foot's terrain cell is in the edge mask, shape [N, 4], bool.
        terrain_level: Curriculum level (row), shape [N], int.
        min_level: Static gate (``TaskCfg.edge_penalty_min_level``, reference 3).
    """
    count = (contact_filt & feet_on_edge).sum(dim=-1)
    return (count * (terrain_level > min_level)).to(torch.float32)


# ----------------------------------------------------------------------------------------------- registry
@dataclass
class RewardInputs:
    """The tensors the reward terms read, for one policy step. Shapes: N envs, B bodies.

    Inputs used only by terms whose scale is 0 may be left ``None``.
    """

    target_pos_rel_w: torch.Tensor
    """Current waypoint minus base position, world xy [m], [N, 2] (``goals.update_goals``)."""
    target_yaw: torch.Tensor
    """Yaw of the direction to the current waypoint, this step [rad], [N]."""
    yaw: torch.Tensor
    """Base yaw [rad], [N]."""
    v_cmd: torch.Tensor
    """Commanded forward speed [m/s], [N]."""
    base_lin_vel_w: torch.Tensor
    """Base linear velocity, world frame [m/s], [N, 3]."""
    base_lin_vel_b: torch.Tensor
    """Base linear velocity, base frame [m/s], [N, 3]."""
    base_ang_vel_b: torch.Tensor
    """Base angular velocity, base frame [rad/s], [N, 3]."""
    projected_gravity_b: torch.Tensor
    """Gravity direction in the base frame (unit), [N, 3]."""
    is_flat: torch.Tensor
    """Env is on flat terrain, [N] bool."""
    dof_pos: torch.Tensor
    """Joint positions [rad], [N, 12]."""
    default_dof_pos: torch.Tensor
    """Default joint positions [rad], [12] or [N, 12]."""
    dof_vel: torch.Tensor
    """Joint velocities [rad/s], [N, 12]."""
    last_dof_vel: torch.Tensor
    """Joint velocities of the previous policy step [rad/s], [N, 12]."""
    actions: torch.Tensor
    """Action applied this step (after delay and clip) [action units], [N, 12]."""
    last_actions: torch.Tensor
    """Action applied the previous step, [N, 12]."""
    torques: torch.Tensor
    """Joint torques of the last substep [N m], [N, 12]."""
    last_torques: torch.Tensor
    """``torques`` of the previous policy step [N m], [N, 12]."""
    body_contact_forces_w: torch.Tensor
    """Net contact force per body [N], [N, B, 3]."""
    penalized_bodies: torch.Tensor
    """Bodies counted by ``collision`` (trunk, thighs, calves), [B] bool."""
    feet_contact_forces_w: torch.Tensor
    """Net contact force per foot FR, FL, RR, RL [N], [N, 4, 3]."""
    contact_filt: torch.Tensor
    """Filtered foot contact, [N, 4] bool."""
    feet_on_edge: torch.Tensor
    """Foot cell is in the terrain edge mask, [N, 4] bool."""
    terrain_level: torch.Tensor
    """Curriculum level, [N] int."""
    base_quat_w: torch.Tensor | None = None
    """Base orientation (x, y, z, w), [N, 4]; needed by ``handstand``."""
    stylized_weight: torch.Tensor | None = None
    """Handstand weight W, [N] float; needed by ``handstand``."""
    handstand_dir_w: torch.Tensor | None = None
    """Handstand target direction c, [3] float; needed by ``handstand``."""
    edge_min_level: int = 3
    """Static: feet_edge counts only where level > this."""
    collision_threshold_n: float = 0.1
    """Static: collision force threshold [N]."""
    stumble_ratio: float = 4.0
    """Static: feet_stumble ratio."""
    wrap_heading: bool = True
    """Static: wrap the tracking_yaw error to [-pi, pi)."""


class RewardTerm(NamedTuple):
    """A registered term: its name (a ``RewardScales`` field) and a function of (inputs, dt) -> [N]."""

    name: str
    fn: Callable[[RewardInputs, float], torch.Tensor]


REWARD_TERMS: tuple[RewardTerm, ...] = (
    RewardTerm("tracking_goal_vel", lambda i, dt: tracking_goal_vel(i.target_pos_rel_w, i.base_lin_vel_w, i.v_cmd)),
    RewardTerm("tracking_base_vel", lambda i, dt: tracking_base_vel(i.base_lin_vel_b, i.v_cmd)),
    RewardTerm("tracking_yaw", lambda i, dt: tracking_yaw(i.target_yaw, i.yaw, i.wrap_heading)),
    RewardTerm("lin_vel_z", lambda i, dt: lin_vel_z(i.base_lin_vel_b, i.is_flat)),
    RewardTerm("ang_vel_xy", lambda i, dt: ang_vel_xy(i.base_ang_vel_b)),
    RewardTerm("orientation", lambda i, dt: orientation(i.projected_gravity_b, i.is_flat)),
    RewardTerm("dof_acc", lambda i, dt: dof_acc(i.dof_vel, i.last_dof_vel, dt)),
    RewardTerm(
        "collision", lambda i, dt: collision(i.body_contact_forces_w, i.penalized_bodies, i.collision_threshold_n)
    ),
    RewardTerm("action_rate", lambda i, dt: action_rate(i.actions, i.last_actions)),
    RewardTerm("delta_torques", lambda i, dt: delta_torques(i.torques, i.last_torques)),
    RewardTerm("torques", lambda i, dt: torques(i.torques)),
    RewardTerm("hip_pos", lambda i, dt: hip_pos(i.dof_pos, i.default_dof_pos)),
    RewardTerm("dof_error", lambda i, dt: dof_error(i.dof_pos, i.default_dof_pos)),
    RewardTerm("feet_stumble", lambda i, dt: feet_stumble(i.feet_contact_forces_w, i.stumble_ratio)),
    RewardTerm("feet_edge", lambda i, dt: feet_edge(i.contact_filt, i.feet_on_edge, i.terrain_level, i.edge_min_level)),
    RewardTerm("handstand", lambda i, dt: handstand(i.base_quat_w, i.stylized_weight, i.handstand_dir_w)),
)
"""Every term, in the column order of ``compute_rewards``'s ``out_terms``."""

REWARD_TERM_NAMES: tuple[str, ...] = tuple(t.name for t in REWARD_TERMS)
"""Term names, column order of ``out_terms`` (use for ``extras["log"]`` keys)."""
NUM_REWARD_TERMS: int = len(REWARD_TERMS)
"""Number of columns of ``out_terms``."""


@functools.lru_cache(maxsize=32)
def _scale_list(scales: RewardScales) -> tuple[float, ...]:
    values = dataclasses.asdict(scales)
    return tuple(float(values[name]) for name in REWARD_TERM_NAMES)


def compute_rewards(
    inputs: RewardInputs,
    scales: RewardScales,
    dt: float,
    only_positive: bool,
    out_terms: torch.Tensor | None = None,
    out: torch.Tensor | None = None,
) -> torch.Tensor:
    """Total reward sum_k scale_k * dt * term_k, clipped at >= 0 when ``only_positive``.

    Args:
        inputs: This step's tensors.
        scales: Effective scales (``TaskCfg.effective_rewards``); a 0 scale skips the term (static).
        dt: Policy step [s]; multiplies every scale and is the finite-difference step of ``dof_acc``.
        only_positive: Clip the total at 0 from below (reference True).
        out_terms: Optional preallocated [N, NUM_REWARD_TERMS] buffer; receives each term's *scaled* value
            (0 for skipped terms), before the total is clipped. Columns follow ``REWARD_TERM_NAMES``.
        out: Optional preallocated [N] buffer for the total.

    Returns:
        The total reward, shape [N] (``out`` when given).
    """
    n = inputs.v_cmd.shape[0]
    zeros = None
    values = []
    for term, scale in zip(REWARD_TERMS, _scale_list(scales)):
        if scale == 0.0:  # static skip: the column reads 0
            if zeros is None:
                zeros = torch.zeros(n, dtype=torch.float32, device=inputs.v_cmd.device)
            values.append(zeros)
        else:
            values.append(term.fn(inputs, dt).to(torch.float32) * (scale * dt))
    # one stack and one row sum instead of an add and a column write per term (fewer kernels per step)
    terms = torch.stack(values, dim=1, out=out_terms) if out_terms is not None else torch.stack(values, dim=1)
    out = torch.sum(terms, dim=1, out=out) if out is not None else terms.sum(dim=1)
    if only_positive:
        out.clamp_(min=0.0)
    return out
