"""Task configuration: reward scales and every task number (commands, goals, heading, terminations, curriculum,
domain randomization, delay, observation sizes), as frozen dataclasses with presets as functions.

Reference values are from extreme-parkour's A1 parkour config (https://github.com/chengxuxin/extreme-parkour:
``legged_gym/envs/a1/a1_parkour_config.py``, ``legged_robot_config.py``, ``legged_robot.py``). Variants are made with ``dataclasses.replace``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

__all__ = [
    "PENALTY_TERMS",
    "POSITIVE_TERMS",
    "TASK_PRESETS",
    "RewardScales",
    "TaskCfg",
    "handstand",
    "no_clear",
    "no_inner",
    "noisy",
    "parkour_teacher",
    "smoke",
]

CURRICULUM_MODES = ("adaptive", "uniform")
"""``TaskCfg.curriculum``: adaptive (the reference: levels move with the distance walked), uniform (every reset
draws its level uniformly over all rows: the whole difficulty range whatever the policy does)."""
POSITIVE_TERMS = ("tracking_goal_vel", "tracking_base_vel", "tracking_yaw", "handstand")
"""Reward terms whose scale must be >= 0 (the term function returns a reward)."""
PENALTY_TERMS = (
    "lin_vel_z",
    "ang_vel_xy",
    "orientation",
    "dof_acc",
    "collision",
    "action_rate",
    "delta_torques",
    "torques",
    "hip_pos",
    "dof_error",
    "feet_stumble",
    "feet_edge",
)
"""Reward terms whose scale must be <= 0 (the term function returns a non-negative cost)."""


@dataclass(frozen=True, kw_only=True)
class RewardScales:
    """Per-term weights, before the ``x dt`` of ``compute_rewards``. A scale of 0 skips the term.

    Field names are the term names of ``rewards.REWARD_TERMS``.
    """

    tracking_goal_vel: float = 1.5
    """min(<d_hat, v_xy_w>, v_cmd) / v_cmd toward the current waypoint."""
    tracking_base_vel: float = 0.0
    """NoInner ablation: min(v_x_b, v_cmd) / v_cmd. 0 unless ``TaskCfg.no_inner`` (which moves the weight here)."""
    tracking_yaw: float = 0.5
    """exp(-|target_yaw - yaw|)."""
    lin_vel_z: float = -1.0
    """v_z_b^2 [m^2/s^2], halved on non-flat terrain."""
    ang_vel_xy: float = -0.05
    """sum of omega_xy_b^2 [rad^2/s^2]."""
    orientation: float = -1.0
    """sum of g_xy_b^2, flat terrain only."""
    dof_acc: float = -2.5e-7
    """sum of joint accelerations^2 [rad^2/s^4]."""
    collision: float = -10.0
    """Number of penalized bodies (thigh, calf, trunk) in contact."""
    action_rate: float = -0.1
    """L2 norm (not squared) of the action change."""
    delta_torques: float = -1.0e-7
    """sum of (tau - tau_last)^2 [N^2 m^2]."""
    torques: float = -1.0e-5
    """sum of tau^2 [N^2 m^2]."""
    hip_pos: float = -0.5
    """sum of (q_hip - q_hip_default)^2 [rad^2]."""
    dof_error: float = -0.04
    """sum of (q - q_default)^2 [rad^2] over all 12 joints."""
    feet_stumble: float = -1.0
    """1 if any foot pushes sideways harder than 4x its vertical force."""
    feet_edge: float = -1.0
    """Number of contacting feet on edge cells (level-gated)."""
    handstand: float = 0.0
    """Stylized handstand reward W [0.5 <v_fwd, c> + 0.5]^2; on only with ``TaskCfg.handstand``."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise ValueError(f"RewardScales.{f.name} must be a finite number, got {value!r}")
        for name in POSITIVE_TERMS:
            if getattr(self, name) < 0:
                raise ValueError(f"RewardScales.{name} must be >= 0 (it scales a reward), got {getattr(self, name)}")
        for name in PENALTY_TERMS:
            if getattr(self, name) > 0:
                raise ValueError(f"RewardScales.{name} must be <= 0 (it scales a cost), got {getattr(self, name)}")


def _check_range(name: str, lo_hi: tuple[float, float], *, lo_min: float | None = None) -> None:
    lo, hi = lo_hi
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise ValueError(f"TaskCfg.{name} must be a finite (low, high) with low <= high, got {lo_hi}")
    if lo_min is not None and lo < lo_min:
        raise ValueError(f"TaskCfg.{name} low end must be >= {lo_min}, got {lo_hi}")


def _steps(seconds: float, dt: float) -> int:
    # ceil with a tolerance, so 20 s / 0.02 s = 1000 and 0.1 s / 0.02 s = 5 despite float error.
    return math.ceil(seconds / dt - 1e-9)


@dataclass(frozen=True, kw_only=True)
class TaskCfg:
    """Everything the parkour task needs beyond physics and terrain geometry. Defaults = the reference teacher."""

    # --- timing and commands ---
    episode_length_s: float = 20.0
    """Episode length [s] (1000 policy steps at 0.02 s)."""
    policy_dt_s: float = 0.02
    """Policy step [s] (sim dt 0.005 s x decimation 4)."""
    v_cmd_range_mps: tuple[float, float] = (0.3, 0.8)
    """Forward speed command U(low, high) [m/s]."""
    command_resample_s: float = 6.0
    """Commands are resampled when ``episode_length_buf % command_resample_steps == 0`` [s]."""

    # --- goals and heading ---
    goal_reach_radius_m: float = 0.2
    """A waypoint counts as reached while the base xy is closer than this [m]."""
    goal_reach_delay_s: float = 0.1
    """The goal index advances once the reach timer exceeds this many seconds (5 steps) [s]."""
    heading_update_every: int = 5
    """delta_yaw / delta_next_yaw are recomputed every this many global steps (10 Hz) [steps]."""
    wrap_heading: bool = True
    """Wrap delta_yaw, delta_next_yaw and the tracking_yaw error to [-pi, pi]. The reference did not (False)."""

    # --- rewards ---
    rewards: RewardScales = field(default_factory=RewardScales)
    """Reward scales as written; use ``effective_rewards`` (ablations applied) in ``compute_rewards``."""
    only_positive_rewards: bool = True
    """Clip the per-step total reward at 0 from below."""
    edge_penalty_min_level: int = 3
    """feet_edge counts only where terrain level > this (reference: level > 3)."""
    collision_threshold_n: float = 0.1
    """A penalized body is in collision when its contact force norm exceeds this [N]."""
    stumble_ratio: float = 4.0
    """feet_stumble fires when |F_xy| > ratio * |F_z| for any foot."""
    contact_threshold_n: float = 2.0
    """A foot is in contact when its contact force norm exceeds this [N]."""
    handstand_dir_w: tuple[float, float, float] = (0.0, 0.0, -1.0)
    """Stylized-reward target c for the trunk's forward axis (world frame, unit): straight down = handstand."""

    # --- terminations ---
    termination_roll_rad: float = 1.5
    """Terminate when |roll| exceeds this [rad]."""
    termination_pitch_rad: float = 1.5
    """Terminate when |pitch| exceeds this [rad]; a limit of pi/2 or more is measured on the trunk's axes (side tilt
    against ``termination_roll_rad``, sagittal angle against this; ``terminations.py``)."""
    fall_height_m: float = -0.25
    """Terminate when the base world z drops below this [m] (ground at 0, pits below)."""

    # --- curriculum ---
    curriculum: str = "adaptive"
    """How levels move at a reset (``CURRICULUM_MODES``): adaptive (the reference), uniform (a fresh uniform draw
    over all rows, initial levels too; e.g. to distil a student over the evaluation's whole range)."""
    curriculum_promote_frac: float = 0.8
    """Move up a level when the distance walked exceeds this fraction of v_cmd * episode_length_s."""
    curriculum_demote_frac: float = 0.4
    """Move down a level when the distance walked is below this fraction of v_cmd * episode_length_s."""
    max_init_level: int = 5
    """Initial levels are drawn uniformly from [0, max_init_level] (inclusive)."""

    # --- domain randomization ---
    randomize_friction: bool = True
    """Per-env robot friction from ``friction_buckets`` values drawn U(friction_range); else 1.0."""
    friction_range: tuple[float, float] = (0.6, 2.0)
    """Friction coefficient range of the buckets."""
    friction_buckets: int = 64
    """Number of distinct friction values shared by the envs."""
    randomize_base_mass: bool = True
    """Add U(added_mass_range_kg) to the trunk; else 0."""
    added_mass_range_kg: tuple[float, float] = (0.0, 3.0)
    """Added trunk mass [kg]."""
    randomize_base_com: bool = True
    """Shift the trunk COM by U(com_shift_range_m) per axis; else 0."""
    com_shift_range_m: tuple[float, float] = (-0.2, 0.2)
    """Trunk COM shift per axis x, y, z [m]."""
    randomize_motor: bool = True
    """Scale Kp and Kd per env and joint by independent U(motor_strength_range); else 1."""
    motor_strength_range: tuple[float, float] = (0.8, 1.2)
    """Motor-strength factor range, used separately for Kp and for Kd."""
    push_robots: bool = True
    """Set every env's base v_xy to U(-push_max_vel_xy_mps, +push_max_vel_xy_mps) every push_interval_s."""
    push_interval_s: float = 8.0
    """Push period [s] (400 steps)."""
    push_max_vel_xy_mps: float = 0.5
    """Push velocity bound per axis x, y [m/s]."""

    # --- actions and delay ---
    action_delay_steps: tuple[int, ...] = (0, 1)
    """Delay schedule [policy steps]: entry k applies from env step k * delay_update_env_steps on; the last stays."""
    delay_update_env_steps: int = 192000
    """Env (policy) steps between schedule entries (24 steps/iter x 8000 iters)."""
    max_action_delay: int = 8
    """Capacity of the action delay buffer [policy steps]."""
    action_scale: float = 0.25
    """q_target = action_scale * a + q_default [rad per action unit]."""
    action_clip: float = 4.8
    """Actions are clipped to +-this (1.2 rad / action_scale) [action units]."""

    # --- observations ---
    obs_clip: float = 100.0
    """Observations are clipped to +-this."""
    history_len: int = 10
    """Number of past proprio vectors in the observation."""

    # --- ablations and variants ---
    no_inner: bool = False
    """Ablation: track base-frame x velocity, min(v_x_b, v_cmd)/v_cmd, instead of the inner product with d_hat."""
    no_clear: bool = False
    """Ablation: no clearance term (feet_edge scale forced to 0)."""
    noisy_scandots: bool = False
    """Add noise to the scandots (applied by the env)."""
    handstand: bool = False
    """Stylized handstand reward on (needs ``rewards.handstand > 0``)."""
    blind: bool = False
    """No scandots in the policy observation."""

    def __post_init__(self) -> None:
        positive = (
            "episode_length_s",
            "policy_dt_s",
            "command_resample_s",
            "goal_reach_radius_m",
            "goal_reach_delay_s",
            "push_interval_s",
            "action_scale",
            "action_clip",
            "obs_clip",
            "contact_threshold_n",
            "stumble_ratio",
        )
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"TaskCfg.{name} must be a finite number > 0, got {value!r}")
        for name in ("collision_threshold_n", "push_max_vel_xy_mps"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"TaskCfg.{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("heading_update_every", "friction_buckets", "history_len", "delay_update_env_steps"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise ValueError(f"TaskCfg.{name} must be an int >= 1, got {getattr(self, name)!r}")
        for name in ("edge_penalty_min_level", "max_init_level", "max_action_delay"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 0):
                raise ValueError(f"TaskCfg.{name} must be an int >= 0, got {getattr(self, name)!r}")
        _check_range("v_cmd_range_mps", self.v_cmd_range_mps)
        if self.v_cmd_range_mps[0] <= 0:
            raise ValueError(
                f"TaskCfg.v_cmd_range_mps must be > 0 (tracking divides by v_cmd), got {self.v_cmd_range_mps}"
            )
        _check_range("friction_range", self.friction_range, lo_min=0.0)
        _check_range("added_mass_range_kg", self.added_mass_range_kg)
        _check_range("com_shift_range_m", self.com_shift_range_m)
        _check_range("motor_strength_range", self.motor_strength_range, lo_min=0.0)
        if self.policy_dt_s > self.episode_length_s:
            raise ValueError(
                f"TaskCfg.policy_dt_s ({self.policy_dt_s}) exceeds episode_length_s ({self.episode_length_s})"
            )
        if self.curriculum not in CURRICULUM_MODES:
            raise ValueError(f"TaskCfg.curriculum must be one of {CURRICULUM_MODES}, got {self.curriculum!r}")
        if not (0.0 <= self.curriculum_demote_frac < self.curriculum_promote_frac):
            raise ValueError(
                "TaskCfg.curriculum_demote_frac must satisfy 0 <= demote < promote, got "
                f"demote={self.curriculum_demote_frac}, promote={self.curriculum_promote_frac}"
            )
        for name in ("termination_roll_rad", "termination_pitch_rad"):
            if not (0 < getattr(self, name) <= math.pi):
                raise ValueError(f"TaskCfg.{name} must be in (0, pi], got {getattr(self, name)!r}")
        if not math.isfinite(self.fall_height_m):
            raise ValueError(f"TaskCfg.fall_height_m must be finite, got {self.fall_height_m}")
        if len(self.action_delay_steps) == 0:
            raise ValueError("TaskCfg.action_delay_steps must hold at least one delay")
        for d in self.action_delay_steps:
            if not (isinstance(d, int) and 0 <= d <= self.max_action_delay):
                raise ValueError(
                    f"TaskCfg.action_delay_steps entries must be ints in [0, max_action_delay={self.max_action_delay}],"
                    f" got {self.action_delay_steps}"
                )
        c = self.handstand_dir_w
        if len(c) != 3 or abs(math.sqrt(sum(x * x for x in c)) - 1.0) > 1e-6:
            raise ValueError(f"TaskCfg.handstand_dir_w must be a unit 3-vector, got {c}")
        if not isinstance(self.rewards, RewardScales):
            raise TypeError(f"TaskCfg.rewards must be a RewardScales, got {type(self.rewards).__name__}")
        if self.handstand and self.rewards.handstand <= 0:
            raise ValueError("TaskCfg.rewards.handstand must be > 0 when handstand=True")
        if not self.handstand and self.rewards.handstand != 0:
            raise ValueError("TaskCfg.rewards.handstand must be 0 unless handstand=True")
        if self.rewards.tracking_base_vel != 0:
            raise ValueError(
                "TaskCfg.rewards.tracking_base_vel must be 0: set no_inner=True, which moves the tracking_goal_vel "
                "weight onto tracking_base_vel in effective_rewards"
            )

    # --- derived step counts (all exact for the reference values) ---
    @property
    def max_episode_steps(self) -> int:
        """Episode length in policy steps (1000)."""
        return _steps(self.episode_length_s, self.policy_dt_s)

    @property
    def command_resample_steps(self) -> int:
        """Command resampling period in policy steps (300)."""
        return _steps(self.command_resample_s, self.policy_dt_s)

    @property
    def goal_reach_delay_steps(self) -> int:
        """The goal index advances when the reach timer is > this (5)."""
        return _steps(self.goal_reach_delay_s, self.policy_dt_s)

    @property
    def push_interval_steps(self) -> int:
        """Push period in policy steps (400)."""
        return _steps(self.push_interval_s, self.policy_dt_s)

    @property
    def effective_rewards(self) -> RewardScales:
        """Reward scales with the ablations applied: ``no_inner`` moves tracking_goal_vel's weight onto
        tracking_base_vel; ``no_clear`` zeroes feet_edge. Pass this to ``rewards.compute_rewards``."""
        r = self.rewards
        if self.no_inner:
            r = dataclasses.replace(r, tracking_base_vel=r.tracking_goal_vel, tracking_goal_vel=0.0)
        if self.no_clear:
            r = dataclasses.replace(r, feet_edge=0.0)
        return r


def parkour_teacher() -> TaskCfg:
    """The reference teacher task (extreme-parkour A1, all defaults)."""
    return TaskCfg()


HANDSTAND_MAX_PITCH_RAD = 0.5 * math.pi + 0.5
"""Handstand preset's tilt limit on the sagittal angle (``terminations.py``): the nose may go down to vertical (the
pose the stylized reward asks for) and 0.5 rad beyond before the robot counts as fallen over onto its back."""


def handstand() -> TaskCfg:
    """Stylized handstand: the paper's W [0.5 <v_fwd, c> + 0.5]^2 reward (scale 1.0) with c = -z, trained blind.

    The reference's |pitch| > 1.5 rad termination would end an episode in the very pose the reward asks for (nose
    down, pitch pi/2): the pitch limit is ``HANDSTAND_MAX_PITCH_RAD`` instead, measured on the trunk's axes (side
    tilt > 1.5 rad and over-rotation onto the back still terminate)."""
    return TaskCfg(handstand=True, blind=True, rewards=RewardScales(handstand=1.0),
                   termination_pitch_rad=HANDSTAND_MAX_PITCH_RAD)


def no_inner() -> TaskCfg:
    """Ablation NoInner: base-frame forward-velocity tracking instead of the inner product with the goal direction."""
    return TaskCfg(no_inner=True)


def no_clear() -> TaskCfg:
    """Ablation NoClear: no feet-on-edge clearance penalty."""
    return TaskCfg(no_clear=True)


def noisy() -> TaskCfg:
    """Teacher with noisy scandots."""
    return TaskCfg(noisy_scandots=True)


def smoke() -> TaskCfg:
    """Short episodes for CPU smoke runs: 2 s episodes, 1 s command period, 1 s pushes, delay from step 0 to 1 at 100."""
    return TaskCfg(
        episode_length_s=2.0,
        command_resample_s=1.0,
        push_interval_s=1.0,
        delay_update_env_steps=100,
    )


TASK_PRESETS: dict[str, Callable[[], TaskCfg]] = {
    "parkour_teacher": parkour_teacher,
    "handstand": handstand,
    "no_inner": no_inner,
    "no_clear": no_clear,
    "noisy": noisy,
    "smoke": smoke,
}
"""Preset name -> function returning a fresh ``TaskCfg``."""
