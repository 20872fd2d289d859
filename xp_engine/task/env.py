"""The parkour task as an rsl-rl-lib 5.5.1 VecEnv: the Newton binding of the task core (``core.py``).

``ParkourEnv`` owns the physics (``sim/physics.py``), the terrain and its curriculum, the domain randomization, the
sensors (``sensor.py``: scandots, feet on edges, the student's depth camera) and the CUDA graphs of the step; the
task itself (actions to joint targets, waypoints and heading, terminations, rewards, observations, the task part
of the resets) is ``ParkourTask``'s, read off Newton's state through a ``NewtonReadout`` (views, no copies). The
task core's state is also shown under the env's attribute names (``TASK_STATE``).

Observations (TensorDict, batch [N]): the groups of ``obs_contract`` (``xp_engine/contract.py``): ``policy`` [583]
(proprio 53 then history 10 x 53: what the deployed robot has), ``scandots`` [132], ``privileged`` [38], views of one
[N, 753] tensor in that order; the actor and the critic both read all three (the reference's critic sees the same
753 values; ``obs_buf`` in the reference order [proprio | scandots | priv_explicit | priv_latent | history] stays
available). With the depth camera, ``depth`` and ``depth_fresh`` too. What ``step()`` returns stays untouched while
the next action is stepped (``obs_publish.py``); ``get_observations()`` returns fresh tensors.

``step()`` issues no host synchronization: resets are masks, Python branches read only host counters and configs.
"""

from __future__ import annotations

import operator

import torch
from tensordict import TensorDict

try:  # rsl-rl is the only consumer; keep the env importable without it for tooling
    from rsl_rl.env import VecEnv
except ImportError:  # pragma: no cover
    VecEnv = object

from xp_engine.contract import NUM_ACTIONS, TEACHER_GROUPS, teacher_contract
from xp_engine.kernels.height_grid import shared_height_grid
from xp_engine.sim.build_timer import BuildTimer
from xp_engine.sim.physics import PhysicsCore
from xp_engine.task import observations as O
from xp_engine.task.core import ParkourTask
from xp_engine.task.curriculum import assign_columns, initial_levels, update_levels
from xp_engine.task.delay import DelaySchedule
from xp_engine.task.depth_obs import DepthObs
from xp_engine.task.edge_sensor import FeetOnEdgeSensor
from xp_engine.task.env_cfg import EnvCfg
from xp_engine.task.newton_readout import NewtonReadout
from xp_engine.task.obs_publish import ObsPublisher
from xp_engine.task.randomization import push_velocities, sample_domain_params
from xp_engine.task.rewards import NUM_REWARD_TERMS, REWARD_TERM_NAMES
from xp_engine.task.respawn import Respawn
from xp_engine.task.scandot_sensor import ScandotSensor
from xp_engine.task.sensor import SensorMount
from xp_engine.task.step_graph import StepGraphs
from xp_engine.terrain.generate import generate_terrain
from xp_engine.terrain.map import TerrainMap, TerrainType


class ParkourEnv(VecEnv):
    """N A1 robots on the parkour map; rsl-rl VecEnv with auto-reset inside ``step``."""

    OBS_GROUPS = TEACHER_GROUPS
    """The observation groups of the flat tensor, in its column order (``obs_contract`` has all of them)."""

    def __init__(self, cfg: EnvCfg, terrain: TerrainMap | None = None):
        self.cfg = cfg
        tc = self.task_cfg = cfg.task
        timer = self.build_timer = BuildTimer("env")
        tm = self.terrain = terrain if terrain is not None else generate_terrain(cfg.terrain)
        timer.mark("terrain")
        n = self.num_envs = cfg.sim.num_envs
        self.num_actions = NUM_ACTIONS
        self.max_episode_length = tc.max_episode_steps
        self.step_dt = tc.policy_dt_s

        # Terrain assignment (host, build time): columns fixed per env, levels from the curriculum.
        gen_cpu = torch.Generator().manual_seed(cfg.seed)
        cols = assign_columns(n, tm.num_cols)
        top = tm.num_rows - 1 if tc.curriculum == "uniform" else min(tc.max_init_level, tm.num_rows - 1)
        levels = initial_levels(n, top, generator=gen_cpu)
        sim = self.sim = PhysicsCore(cfg.sim, terrain=tm, spawn_xyz_m=tm.spawn_xyz_m[levels.numpy(), cols.numpy()])
        timer.mark("sim")
        dev = self.device = sim.torch_device
        f32 = dict(device=dev, dtype=torch.float32)
        self.gen = torch.Generator(device=dev).manual_seed(cfg.seed)
        self.terrain_cols, self.terrain_levels = cols.to(dev), levels.to(dev)
        self.spawn_w = torch.as_tensor(tm.spawn_xyz_m, **f32)
        self.goals_table_w = torch.as_tensor(tm.goals_xyz_m, **f32)
        self.type_table = torch.as_tensor(tm.type_ids, device=dev, dtype=torch.long)
        self.num_levels = tm.num_rows
        self.height_grid = shared_height_grid(tm, sim.device)
        """The terrain on the device (``kernels/height_grid.py``): one copy per map and process, shared with the
        physics' contacts and the depth camera."""

        # Domain randomization, drawn once per env (reference).
        d = self.domain = sample_domain_params(n, tc, generator=self.gen, device=dev)
        if tc.randomize_friction:
            sim.set_friction(d.friction)
        sim.set_base_mass_com(d.added_mass_kg if tc.randomize_base_mass else torch.zeros(n, device=dev),
                              d.com_shift_m if tc.randomize_base_com else torch.zeros(n, 3, device=dev))
        if tc.randomize_motor:
            sim.set_gain_scales(d.kp_strength, d.kd_strength)
        self._priv_latent = torch.zeros(n, O.PRIV_LATENT_DIM, **f32)
        """The domain parameters' observation columns [N, 29] (written once per build or load)."""
        O.write_priv_latent(self._priv_latent, added_mass_kg=d.added_mass_kg, com_shift_m=d.com_shift_m,
                            friction=d.friction, kp_strength=d.kp_strength, kd_strength=d.kd_strength)

        # The task core on Newton's state, and the sensors.
        # bodies the collision term counts: trunk, thighs, calves (the reference's base, thigh, calf)
        penalized = [("trunk" in b) or ("upper" in b) or ("lower" in b) for b in sim.body_names]
        self.task = ParkourTask(tc, n, tm.num_goals, sim.cfg.default_joint_pos_rad, device=dev, generator=self.gen,
                                penalized_bodies=torch.tensor(penalized, device=dev))
        """The task core (``core.py``); its state is also read through the env's attributes (``TASK_STATE``)."""
        self.readout = NewtonReadout(sim, penalized)
        mount = SensorMount(num_envs=n, device=dev, physics=sim, terrain=tm, height_grid=self.height_grid,
                            episode_length=self.task.episode_length, refresh_every=tc.heading_update_every,
                            seed=cfg.seed)
        self.edges = FeetOnEdgeSensor(mount, mode=cfg.edge_mode, trenches=cfg.edge_trenches)
        """Feet on terrain edges [N, 4] (the clearance reward's input), every step before the rewards."""
        self.scandot_sensor = ScandotSensor(mount, noisy=tc.noisy_scandots, every_step=cfg.scandots_every_step)
        self.sensors = [self.scandot_sensor] + ([DepthObs(mount, cfg.depth)] if cfg.depth is not None else [])
        """The observation sensors, updated in this order after the resets of each step (``sensor.py``)."""
        self.obs_contract = sum((s.groups for s in self.sensors), teacher_contract(tc.history_len))
        """The observation groups this env publishes, their shapes and parts (``xp_engine/contract.py``)."""
        self._publisher = ObsPublisher(self.obs_contract, self.task.layout, n, dev, self.sensors)

        # Binding state: the resets' spawn origins and physics side, the action delay in force, the log names.
        self.env_origin_w = torch.zeros(n, 3, **f32)
        self.respawn = Respawn(sim, tm, self.task.default_dof_pos, cfg.reset_joint_offset_rad, self.gen)
        self.delay_schedule = DelaySchedule(tc.action_delay_steps, tc.delay_update_env_steps)
        self._delay_steps = torch.zeros((), device=dev, dtype=torch.int64)
        """Action delay in force [policy steps], 0-dim (a device value so a captured step reads the current one)."""
        self._delay_host = 0
        self._log_names = ([f"Episode_Reward/{name}" for name in REWARD_TERM_NAMES[:NUM_REWARD_TERMS]]
                           + ["Curriculum/terrain_level", "Episode/goals_reached_frac", "Episode/fell_frac",
                              "Sim/contact_overflow_substeps", "Sim/diverged_resets", "Sim/solver_unconverged_substeps"])
        self.extras: dict = {}
        self.common_step_counter = 0
        self._reset_envs(torch.ones(n, dtype=torch.bool, device=dev), update_curriculum=False)
        self._compute_observations(force_refresh=True)
        timer.mark("task_buffers_first_obs")
        self._graphs = None
        if cfg.capture_step and sim.device.startswith("cuda") and sim.cfg.use_cuda_graph:
            self._graphs = StepGraphs(self._step_pre, sim.step, self._step_post, self.actions, sim.device,
                                      sim.inline_launches, generator=self.gen)
            timer.mark("step_capture")

    # ----------------------------------------------------------------------------------- rsl-rl API
    @property
    def episode_length_buf(self) -> torch.Tensor:
        """Steps taken in the current episode, [N] int64 (assignment copies in place)."""
        return self.task.episode_length

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        self.task.episode_length.copy_(value)

    def get_observations(self) -> TensorDict:
        """Current observation groups as fresh tensors (no later step changes them)."""
        return self._publisher.fresh(self.obs_buf)

    def state_dict(self) -> dict:
        """What a resumed run needs to go on as if it had not stopped: the curriculum's terrain levels [N], the
        step counter (action-delay schedule) and the env's random stream. Tensors on the CPU (checkpoint data)."""
        return {"terrain_levels": self.terrain_levels.detach().cpu().clone(),
                "common_step_counter": int(self.common_step_counter),
                "generator_state": self.gen.get_state().cpu().clone(),
                "last_goals_frac": self.last_goals_frac.detach().cpu().clone(),
                "last_fell": self.last_fell.detach().cpu().clone(),
                "last_episode_sums": self.last_episode_sums.detach().cpu().clone()}

    def load_state_dict(self, state: dict, restore_rng: bool = True) -> None:
        """Restore ``state_dict()`` and respawn every env on its restored level. A checkpoint of another env count
        (another number of GPUs) gives env i the saved level of env i mod saved count."""
        levels = torch.as_tensor(state["terrain_levels"], dtype=torch.long)
        if levels.ndim != 1 or levels.numel() == 0:
            raise ValueError(f"env state 'terrain_levels' must be a non-empty 1-D tensor, got shape "
                             f"{tuple(levels.shape)}")
        if int(levels.max()) >= self.num_levels or int(levels.min()) < 0:
            raise ValueError(f"env state 'terrain_levels' holds levels outside 0..{self.num_levels - 1} "
                             f"(this map has {self.num_levels} rows)")
        idx = torch.arange(self.num_envs) % levels.numel()
        self.terrain_levels.copy_(levels[idx].to(self.device))
        self.common_step_counter = int(state["common_step_counter"])
        for name in ("last_goals_frac", "last_fell", "last_episode_sums"):  # the logged episode statistics
            if name in state:
                saved = torch.as_tensor(state[name])
                getattr(self, name).copy_(saved[idx % saved.shape[0]].to(self.device))
        if restore_rng and levels.numel() == self.num_envs:
            self.gen.set_state(torch.as_tensor(state["generator_state"]).to(self.gen.get_state().device))
        self._reset_envs(torch.ones(self.num_envs, dtype=torch.bool, device=self.device), update_curriculum=False)
        self._compute_observations(force_refresh=True)

    def step(self, actions: torch.Tensor):
        """One policy step.

        1. clip the actions, push them into the delay buffer, write the delayed targets to the sim;
        2. physics (``decimation`` substeps), pushes on schedule;
        3. state in base frame, foot contacts, feet on edges, waypoints;
        4. terminations (incl. diverged envs), rewards;
        5. masked reset of the ended envs (curriculum, spawn, randomized joints);
        6. observations (heading and scandots at 10 Hz), history, extras.

        On CUDA with ``EnvCfg.capture_step`` the step is three graph launches: a torch graph of the work before
        the physics, the physics graph, a torch graph of the rest, captured per combination of the host-side
        flags (push this step, heading refresh this step); see ``step_graph.py``.
        """
        tc = self.task_cfg
        delay = self.delay_schedule.delay_at(self.common_step_counter)
        if delay != self._delay_host:
            self._delay_host = delay
            self._delay_steps.fill_(delay)
        counter = self.common_step_counter + 1
        key = (bool(tc.push_robots and counter % tc.push_interval_steps == 0), counter % tc.heading_update_every == 0)
        if self._graphs is not None:
            (reset, time_out, log_vec), replayed = self._graphs.run(key, actions)
            if replayed:  # graph outputs are overwritten by the next replay: hand out a copy of the log values
                log_vec = log_vec.clone()
        else:
            self._step_pre(actions, *key)
            self.sim.step()
            reset, time_out, log_vec = self._step_post(*key)
        self.common_step_counter = counter
        self.extras = {"time_outs": time_out, "log": dict(zip(self._log_names, log_vec.unbind(0)))}
        return self._publisher.publish(self.obs_buf, self.common_step_counter), self.rew_buf, reset, self.extras

    def _step_pre(self, actions: torch.Tensor, push_now: bool, refresh: bool) -> None:
        """Device work before the physics (eager or under capture): clip, delay, joint targets."""
        self.task.joint_targets(actions, self._delay_steps, out=self.sim.joint_pos_target)

    def _step_post(self, push_now: bool, refresh: bool):
        """Device work after the physics (eager or under capture); returns (reset [N] bool, time_out [N] bool,
        log values [L])."""
        tc, sim, task = self.task_cfg, self.sim, self.task
        task.begin_step()
        if push_now:
            sim.root_lin_vel_w[:, :2] = push_velocities(self.num_envs, tc, generator=self.gen, device=self.device)
        robot = self.readout.refresh()
        self.edges.update()
        reset, time_out, bad = task.terminate(robot)
        task.reward(self.readout.with_penalized_forces(robot), bad, feet_on_edge=self.edges.values,
                    terrain_level=self.terrain_levels)
        self._reset_envs(reset, update_curriculum=True, fell=reset & ~time_out)
        self._compute_observations(refresh=refresh)
        return reset, time_out, self._log_values()

    # ------------------------------------------------------------------------------------ internals
    def _is_flat(self) -> torch.Tensor:
        return self.type_table[self.terrain_levels, self.terrain_cols] == int(TerrainType.FLAT)

    def _reset_envs(self, mask: torch.Tensor, *, update_curriculum: bool, fell: torch.Tensor | None = None) -> None:
        """Reset the envs in ``mask`` ([N] bool) without host sync: every write is masked. The curriculum moves the
        levels of the ended episodes (``update_curriculum``), then the physics respawn and the task's new episodes."""
        tc = self.task_cfg
        if update_curriculum:
            dist = torch.linalg.vector_norm(self.sim.root_pos_w[:, :2] - self.env_origin_w[:, :2], dim=1)
            new = update_levels(self.terrain_levels, torch.nan_to_num(dist, nan=0.0), self.task.v_cmd,
                                tc.episode_length_s, mask, tc.curriculum_promote_frac, tc.curriculum_demote_frac,
                                self.num_levels, generator=self.gen, mode=tc.curriculum)
            self.terrain_levels.copy_(new)
            self.task.end_episodes(mask, fell)
        lv, cl = self.terrain_levels, self.terrain_cols
        self.env_origin_w.copy_(torch.where(mask.view(-1, 1), self.spawn_w[lv, cl], self.env_origin_w))
        self.respawn(mask, self.env_origin_w, lv, cl)
        self.task.start_episodes(mask, self.goals_table_w[lv, cl], self._is_flat())

    def _compute_observations(self, refresh: bool = False, force_refresh: bool = False) -> None:
        """Sensors, then the task core's observation. ``refresh``: this is a 10 Hz step (held headings and scandots
        are renewed); ``force_refresh``: every sensor anew and the goal directions recomputed (build, load)."""
        robot = self.readout.refresh()
        for sensor in self.sensors:  # after the resets: new episodes get a frame of their own
            if force_refresh:
                sensor.reset()
            else:
                sensor.update(refresh)
        # the domain parameters are drawn once per env (construction): their columns are written once
        self.task.observe(robot, self.scandot_sensor.values, refresh=refresh, force_refresh=force_refresh,
                          priv_latent=self._priv_latent if force_refresh else None)

    def _log_values(self) -> torch.Tensor:
        """The ``extras["log"]`` values in ``_log_names`` order, one float tensor [L] (one graph output). The Sim/
        counters are this step's (substeps with a capacity overflow, summed over the envs; envs reset as diverged;
        substeps where the solver hit its iteration limit), so rsl-rl's mean over an iteration is a rate per step;
        the running totals stay in ``diverged_total``, ``sim.overflow_count`` and ``sim.solver_unconverged_count``."""
        sim, task = self.sim, self.task
        parts = [task.last_episode_sums.mean(dim=0),
                 torch.stack([self.terrain_levels.float().mean(), task.last_goals_frac.mean(), task.last_fell.mean(),
                              sim.overflow_step.sum().float(), task.diverged_step.float(),
                              sim.solver_unconverged_step.sum().float()])]
        return torch.cat(parts)


TASK_STATE = ("cur_goal_idx", "reach_goal_timer", "goals_w", "v_cmd", "delta_yaw", "delta_next_yaw", "style_weight",
              "delay", "actions", "last_actions", "last_dof_vel", "last_torques", "last_contact", "contact_filt",
              "history", "layout", "obs_buf", "policy_buf", "rew_buf", "reward_terms", "episode_sums",
              "last_episode_sums", "last_goals_frac", "last_goals_reached", "last_fell", "diverged_total",
              "diverged_step", "default_dof_pos", "penalized_bodies", "rewards_cfg")
"""The task core's state the env shows under the same names (read-only attributes; tensors update in place)."""
SENSOR_STATE = {"scandots": "scandot_sensor.values", "_scan_heights": "scandot_sensor.heights",
                "scan_grid": "scandot_sensor.grid", "feet_on_edge": "edges.values", "base_state": "readout.base_state"}
"""Sensor and readout data under the env's former attribute names."""
for _name, _path in {**{k: f"task.{k}" for k in TASK_STATE}, **SENSOR_STATE}.items():
    setattr(ParkourEnv, _name, property(operator.attrgetter(_path), doc=f"``{_path}``."))
ParkourEnv._depth = property(lambda self: next((s for s in self.sensors if isinstance(s, DepthObs)), None),
                             doc="The student's depth camera (``depth_obs.DepthObs``), or None.")
