"""The parkour task's per-step bookkeeping for robots simulated outside ``ParkourEnv`` (sim-to-sim).

``Sim2SimTask`` is ``ParkourEnv._step_pre`` / ``_step_post`` / ``_compute_observations`` for N robots whose
physics runs elsewhere (plain MuJoCo here), without rewards, curriculum, randomization, pushes or resets: one trial
per robot. It calls the same pure functions as the env (``task/observations.py``, ``task/goals.py``,
``task/contacts.py``, ``task/terminations.py``, ``task/commands.py``, ``task/delay.py``) and the numpy references
of the env's kernels (base state, scandots), in the env's order, so the ``policy`` [N, 583] and ``scandots``
[N, 132] it hands the policy are the env's for the same state (``tests/test_sim2sim.py`` compares them with
``ParkourEnv.obs_buf``).

The physics side hands in a ``RobotState`` in the physics core's layout (``xp_engine/sim/physics.py``): free-joint
coordinates first, quaternion xyzw, root linear velocity = trunk COM velocity (world), angular velocity (world),
joints in hardware order FR, FL, RR, RL x (hip, thigh, calf), feet FR, FL, RR, RL.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch

from xp_engine.kernels import base_state as BS
from xp_engine.kernels.scandots import (
    ScandotGrid,
    sample_scandot_heights_reference,
    scandots_from_heights_reference,
)
from xp_engine.task import goals as G
from xp_engine.task import observations as O
from xp_engine.task.commands import command_resample_due, resample_commands
from xp_engine.task.config import TaskCfg
from xp_engine.task.contacts import update_foot_contacts
from xp_engine.task.delay import ActionDelayBuffer
from xp_engine.task.math import wrap_to_pi
from xp_engine.task.terminations import check_termination
from xp_engine.terrain.map import TerrainMap

__all__ = ["RobotState", "Sim2SimTask", "StepResult"]

# ParkourEnv's constants (xp_engine/task/env.py; not imported: that module pulls in Newton; a test checks them)
STYLE_WEIGHT_INDEX = 8
"""Proprio column that carries the handstand style weight W."""
DIVERGED_VEL = 1.0e3
"""A generalized velocity above this [m/s or rad/s] counts as a diverged robot."""


class RobotState(NamedTuple):
    """One physics state of N robots (float32 CPU tensors), the physics core's layout."""

    joint_q: torch.Tensor
    """[N, 19]: base position [m], quaternion xyzw, 12 joint angles [rad]."""
    joint_qd: torch.Tensor
    """[N, 18]: base COM linear velocity (world) [m/s], angular velocity (world) [rad/s], 12 joint rates [rad/s]."""
    foot_pos_w: torch.Tensor
    """[N, 4, 3]: foot (toe centre) positions, world [m]."""
    foot_force_w: torch.Tensor
    """[N, 4, 3]: net contact force on each foot, world [N]."""

    @property
    def root_pos_w(self) -> torch.Tensor:
        return self.joint_q[:, :3]

    @property
    def root_pose_w(self) -> torch.Tensor:
        """[N, 7]: position and quaternion xyzw."""
        return self.joint_q[:, :7]

    @property
    def joint_pos(self) -> torch.Tensor:
        return self.joint_q[:, 7:]

    @property
    def joint_vel(self) -> torch.Tensor:
        return self.joint_qd[:, 6:]


class StepResult(NamedTuple):
    """What one ``post_step`` decided (each [N])."""

    done: torch.Tensor
    """The trial ended this step (fall, divergence, last waypoint, horizon), bool."""
    fell: torch.Tensor
    """It ended by a fall or a diverged state (not a time-out), bool."""
    goals_reached: torch.Tensor
    """Waypoints reached after this step (the env's ``cur_goal_idx``), int64."""


def base_state(state: RobotState) -> dict[str, torch.Tensor]:
    """Roll, pitch, yaw, base-frame velocities (``kernels/base_state.py``'s numpy reference)."""
    b = torch.as_tensor(base_state_rows(state), dtype=torch.float32)
    return {"roll": b[:, BS.ROLL], "pitch": b[:, BS.PITCH], "yaw": b[:, BS.YAW], "lin_vel_b": b[:, BS.LIN_VEL_B],
            "ang_vel_b": b[:, BS.ANG_VEL_B], "gravity_b": b[:, BS.GRAVITY_B]}


def base_state_rows(state: RobotState) -> np.ndarray:
    q = state.joint_q.detach().double().numpy()
    qd = state.joint_qd.detach().double().numpy()
    if not (np.isfinite(q).all() and np.isfinite(qd).all()):  # the reference's math on NaN: NaN rows
        out = np.full((q.shape[0], BS.BASE_STATE_DIM), np.nan)
        ok = np.isfinite(q).all(axis=1) & np.isfinite(qd).all(axis=1)
        if ok.any():
            out[ok] = BS.base_state_reference(q[ok], qd[ok])
        return out
    return BS.base_state_reference(q, qd)


class Sim2SimTask:
    """Goals, heading, scandots, proprio and history of N robots on one ``TerrainMap`` (see the module doc).

    Args:
        task_cfg: The policy's task settings (``ENV_PRESETS[task]().task``).
        terrain: The map the robots walk on (its heights feed the scandots).
        goals_w: Waypoints of each robot's course, world [m], [N, G, 3] (padded here).
        is_flat: The robots' sub-terrain is flat ground (proprio flat flag), [N] bool.
        default_joint_pos_rad: [12].
        max_episode_steps: A trial is a time-out after this many policy steps (``check_termination``).
        action_delay_steps: Policy steps between an action and its application (the env: 0 until its step
            counter reaches ``TaskCfg.delay_update_env_steps``).
        v_cmd_mps: Fixed forward command [m/s], or None to draw it as the env does (U(v_cmd_range_mps) at the
            start and every ``command_resample_steps``).
        seed: Seed of the command / style-weight draws.
        scandots_every_step: ``EnvCfg.scandots_every_step``.
    """

    def __init__(self, task_cfg: TaskCfg, terrain: TerrainMap, goals_w: torch.Tensor, is_flat: torch.Tensor,
                 default_joint_pos_rad, *, max_episode_steps: int, action_delay_steps: int = 0,
                 v_cmd_mps: float | None = None, seed: int = 0, scandots_every_step: bool = True):
        tc = self.task_cfg = task_cfg
        self.terrain = terrain
        n = self.num_envs = int(goals_w.shape[0])
        f32 = dict(dtype=torch.float32)
        self.gen = torch.Generator().manual_seed(int(seed))
        self.max_episode_steps = int(max_episode_steps)
        if not 0 <= int(action_delay_steps) <= tc.max_action_delay:
            raise ValueError(f"action delay must be in [0, {tc.max_action_delay}] policy steps, got {action_delay_steps}")
        self.action_delay_steps = int(action_delay_steps)
        self.v_cmd_fixed = None if v_cmd_mps is None else float(v_cmd_mps)
        self.scandots_every_step = bool(scandots_every_step)
        self.default_dof_pos = torch.tensor(default_joint_pos_rad, **f32)
        self.goals_w = G.pad_goals(torch.as_tensor(goals_w, **f32))
        self.is_flat = torch.as_tensor(is_flat, dtype=torch.bool).view(n)
        self.cur_goal_idx = torch.zeros(n, dtype=torch.long)
        self.reach_goal_timer = torch.zeros(n, dtype=torch.long)
        self.episode_length = torch.zeros(n, dtype=torch.long)
        self.common_step_counter = 0
        self.v_cmd = torch.zeros(n, **f32)
        self.delta_yaw, self.delta_next_yaw = torch.zeros(n, **f32), torch.zeros(n, **f32)
        self.style_weight = torch.zeros(n, **f32)
        self.delay = ActionDelayBuffer(n, 12, tc.max_action_delay)
        self.actions = torch.zeros(n, 12, **f32)
        self.last_contact = torch.zeros(n, 4, dtype=torch.bool)
        self.contact_filt = torch.zeros(n, 4, dtype=torch.bool)
        self.history = O.HistoryBuffer(n, tc.history_len, O.PROPRIO_DIM)
        self.layout = O.obs_layout(blind=False, history_len=tc.history_len)
        self.obs_buf = torch.zeros(n, self.layout.total, **f32)
        """The env's [N, 753] reference-order buffer (``ParkourEnv.obs_buf``); priv_latent stays zero."""
        self.scan_grid = ScandotGrid()
        self.scan_heights = np.zeros((n, self.scan_grid.num_points))
        """Terrain heights under the scandots [N, P] m, sampled at 10 Hz (the env's ``_scan_heights``)."""
        self._target_yaws = (torch.zeros(n, **f32), torch.zeros(n, **f32))

    # ------------------------------------------------------------------------------------------ episode
    def start(self, state: RobotState) -> None:
        """The env's reset of every robot (goals, command, buffers) and its first observation of ``state``."""
        everyone = torch.ones(self.num_envs, dtype=torch.bool)
        self.episode_length.zero_()
        G.reset_goals(everyone, self.cur_goal_idx, self.reach_goal_timer)
        self._draw_commands(everyone)
        if self.task_cfg.handstand:
            self.style_weight.copy_((torch.rand(self.num_envs, generator=self.gen) < 0.5).float())
        self.delay.reset(everyone)
        self.history.reset(everyone)
        self.actions.zero_()
        self.last_contact.zero_()
        self.contact_filt.zero_()
        self.delta_yaw.zero_()
        self.delta_next_yaw.zero_()
        self.compute_observations(state, force_refresh=True)

    def _draw_commands(self, mask: torch.Tensor) -> None:
        if self.v_cmd_fixed is not None:
            self.v_cmd.fill_(self.v_cmd_fixed)
        else:
            resample_commands(self.v_cmd, mask, self.task_cfg.v_cmd_range_mps, generator=self.gen)

    def pre_step(self, actions: torch.Tensor) -> torch.Tensor:
        """``ParkourEnv._step_pre``: clip, delay; returns the joint position targets [N, 12] rad."""
        tc = self.task_cfg
        clipped = torch.clamp(torch.nan_to_num(actions.detach().float(), nan=0.0), -tc.action_clip, tc.action_clip)
        self.delay.push(clipped)
        self.actions.copy_(self.delay.delayed(self.action_delay_steps))
        return self.default_dof_pos + tc.action_scale * self.actions

    def post_step(self, state: RobotState) -> StepResult:
        """``ParkourEnv._step_post`` after the physics, minus rewards and resets: contacts, waypoints,
        terminations, then the next observation."""
        tc = self.task_cfg
        self.episode_length += 1
        due = command_resample_due(self.episode_length, tc.command_resample_steps)
        if self.v_cmd_fixed is None:
            resample_commands(self.v_cmd, due, tc.v_cmd_range_mps, generator=self.gen)
        st = base_state(state)
        self.contact_filt.copy_(update_foot_contacts(state.foot_force_w, self.last_contact, tc.contact_threshold_n))
        gs = G.update_goals(self.goals_w, self.cur_goal_idx, self.reach_goal_timer, state.root_pos_w,
                            reach_radius_m=tc.goal_reach_radius_m, reach_delay_steps=tc.goal_reach_delay_steps)
        self._target_yaws = G.target_yaws(gs.target_pos_rel_w, gs.next_target_pos_rel_w)
        diverged = ~(torch.isfinite(state.joint_q).all(dim=1) & torch.isfinite(state.joint_qd).all(dim=1)
                     & (state.joint_qd.abs() < DIVERGED_VEL).all(dim=1))
        done, time_out = check_termination(st["roll"], st["pitch"], state.root_pos_w[:, 2], self.episode_length,
                                           gs.reached_last, max_episode_steps=self.max_episode_steps,
                                           max_roll_rad=tc.termination_roll_rad,
                                           max_pitch_rad=tc.termination_pitch_rad, fall_height_m=tc.fall_height_m)
        done = done | diverged
        time_out = time_out & ~diverged
        self.common_step_counter += 1
        self.compute_observations(state, refresh=self.common_step_counter % tc.heading_update_every == 0, st=st)
        return StepResult(done=done, fell=done & ~time_out, goals_reached=self.cur_goal_idx.clone())

    # ------------------------------------------------------------------------------------- observations
    def compute_observations(self, state: RobotState, refresh: bool = False, force_refresh: bool = False,
                             st: dict | None = None) -> None:
        """``ParkourEnv._compute_observations`` for ``state`` (same order, same functions)."""
        tc, lay = self.task_cfg, self.layout
        st = base_state(state) if st is None else st
        root = state.root_pos_w.float()
        if force_refresh:
            gs = G.update_goals(self.goals_w, self.cur_goal_idx, self.reach_goal_timer, root,
                                reach_radius_m=tc.goal_reach_radius_m, reach_delay_steps=tc.goal_reach_delay_steps)
            self._target_yaws = G.target_yaws(gs.target_pos_rel_w, gs.next_target_pos_rel_w)
        rel = self.goals_w[:, 0, :2] - root[:, :2]
        rel_next = self.goals_w[:, 1, :2] - root[:, :2]
        fresh = self.episode_length == 0
        target_yaw, next_target_yaw = self._target_yaws
        ty0, nty0 = G.target_yaws(rel, rel_next)
        target_yaw = torch.where(fresh, ty0, target_yaw)
        next_target_yaw = torch.where(fresh, nty0, next_target_yaw)
        dy, dny = target_yaw - st["yaw"], next_target_yaw - st["yaw"]
        if tc.wrap_heading:
            dy, dny = wrap_to_pi(dy), wrap_to_pi(dny)
        pose = state.root_pose_w.detach().double().numpy()
        if refresh or force_refresh:
            self.delta_yaw.copy_(dy)
            self.delta_next_yaw.copy_(dny)
            if np.isfinite(pose).all():
                self.scan_heights = sample_scandot_heights_reference(self.terrain.heights_m, self.terrain.origin_xy_m,
                                                                     self.terrain.cell_m, pose, grid=self.scan_grid)
        else:
            self.delta_yaw.copy_(torch.where(fresh, dy, self.delta_yaw))
            self.delta_next_yaw.copy_(torch.where(fresh, dny, self.delta_next_yaw))
        if refresh or force_refresh or self.scandots_every_step:
            scan = scandots_from_heights_reference(self.scan_heights, pose)
            self.obs_buf[:, lay.scandots] = torch.as_tensor(scan, dtype=torch.float32)
        proprio = self.obs_buf[:, lay.proprio]
        O.write_proprio(proprio, base_ang_vel_b=st["ang_vel_b"], roll=st["roll"], pitch=st["pitch"],
                        delta_yaw=self.delta_yaw, delta_next_yaw=self.delta_next_yaw, v_cmd=self.v_cmd,
                        is_flat=self.is_flat, dof_pos=state.joint_pos.float(), default_dof_pos=self.default_dof_pos,
                        dof_vel=state.joint_vel.float(), last_action=self.delay.latest(),
                        contact_filt=self.contact_filt)
        if tc.handstand:
            proprio[:, STYLE_WEIGHT_INDEX] = self.style_weight
        O.write_priv_explicit(self.obs_buf[:, lay.priv_explicit], st["lin_vel_b"])
        self.obs_buf[:, lay.history] = self.history.flat()
        self.history.push(proprio)
        self.history.fill(self.episode_length <= 1, proprio)
        torch.nan_to_num_(self.obs_buf, nan=0.0, posinf=tc.obs_clip, neginf=-tc.obs_clip)
        self.obs_buf.clamp_(-tc.obs_clip, tc.obs_clip)

    def observations(self) -> tuple[torch.Tensor, torch.Tensor]:
        """The deployable policy's inputs: ``policy`` [N, 53 * (history_len + 1)] (proprio then history) and
        ``scandots`` [N, 132], fresh tensors."""
        lay = self.layout
        policy = torch.cat([self.obs_buf[:, lay.proprio], self.obs_buf[:, lay.history]], dim=1)
        return policy, self.obs_buf[:, lay.scandots].clone()
