"""Composition of the stage configs into one environment config, with presets as functions."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from xp_engine.contract import ObsContract, depth_groups, teacher_contract
from xp_engine.raycast.config import DepthCameraCfg
from xp_engine.sim.config import SimCfg
from xp_engine.task import config as task_presets
from xp_engine.task.config import TaskCfg
from xp_engine.terrain.config import TerrainCfg, default_terrain_cfg, small_terrain_cfg

EDGE_MODES = ("x", "xy")


@dataclass(frozen=True, kw_only=True)
class EnvCfg:
    """Everything the parkour env needs: task numbers, physics, terrain, plus env-level switches."""

    task: TaskCfg = field(default_factory=TaskCfg)
    sim: SimCfg = field(default_factory=SimCfg)
    terrain: TerrainCfg = field(default_factory=default_terrain_cfg)
    edge_mode: str = "x"
    """Clearance edge mask: "x" (the reference: jumps along x only, decided in the terrain's height units) or
    "xy" (an option: all sides and diagonals; ``kernels/edges.py``)."""
    edge_trenches: bool = False
    """Edge mode "x": also mark one-cell trenches, which the reference's rule misses (an option)."""
    scandots_every_step: bool = True
    """Scandot values clip(base_z - 0.3 - h, -1, 1) from the current base height at every step, with the terrain
    heights h held from the last 10 Hz sampling (the reference); False holds the values themselves at 10 Hz."""
    reset_joint_offset_rad: tuple[float, float] = (0.0, 0.9)
    """Reset joint angles = default + U(lo, hi) per joint (the reference's positive-only offset), then clipped to
    the joint limits."""
    seed: int = 1
    capture_step: bool = True
    """On CUDA, replay the policy step as two torch graphs (task code and kernels before and after the physics)
    around the physics graph, per host-flag combination (``step_graph.py``); off, or on CPU, the step runs
    eagerly. Same results either way, up to
    the random stream."""
    depth: DepthCameraCfg | None = None
    """The student's depth camera (``task/depth_obs.py``): observation groups ``depth`` [N, 1, 58, 87] and
    ``depth_fresh`` [N, 1], rendered at the 10 Hz refresh steps with robot self hits; None (the default) renders
    nothing and adds no group, so the teacher pays nothing."""

    def __post_init__(self) -> None:
        if self.edge_mode not in EDGE_MODES:
            raise ValueError(f"EnvCfg.edge_mode must be one of {EDGE_MODES}, got {self.edge_mode!r}")
        lo, hi = self.reset_joint_offset_rad
        if not lo <= hi:
            raise ValueError(f"EnvCfg.reset_joint_offset_rad must be (low, high) with low <= high, got {(lo, hi)}")
        if abs(self.sim.policy_dt_s - self.task.policy_dt_s) > 1e-9:
            raise ValueError(f"EnvCfg: sim policy dt ({self.sim.policy_dt_s} s = dt_s x decimation) must equal "
                             f"task.policy_dt_s ({self.task.policy_dt_s} s)")


def parkour_teacher(num_envs: int = 4096, device: str | None = None) -> EnvCfg:
    """The reference teacher task on the full 10 x 40 parkour map."""
    return EnvCfg(task=task_presets.parkour_teacher(), sim=SimCfg(num_envs=num_envs, device=device))


def handstand(num_envs: int = 4096, device: str | None = None) -> EnvCfg:
    """The paper's stylized handstand walking, trained blind."""
    return EnvCfg(task=task_presets.handstand(), sim=SimCfg(num_envs=num_envs, device=device))


def no_inner(num_envs: int = 4096, device: str | None = None) -> EnvCfg:
    """Ablation NoInner: base-frame velocity tracking instead of the inner product."""
    return EnvCfg(task=task_presets.no_inner(), sim=SimCfg(num_envs=num_envs, device=device))


def no_clear(num_envs: int = 4096, device: str | None = None) -> EnvCfg:
    """Ablation NoClear: no clearance (feet-on-edge) term."""
    return EnvCfg(task=task_presets.no_clear(), sim=SimCfg(num_envs=num_envs, device=device))


def noisy(num_envs: int = 4096, device: str | None = None) -> EnvCfg:
    """Baseline Noisy: scandots with the elevation-map noise model."""
    return EnvCfg(task=task_presets.noisy(), sim=SimCfg(num_envs=num_envs, device=device))


def smoke(num_envs: int = 8, device: str | None = None) -> EnvCfg:
    """A tiny map and short episodes: runs in seconds on a CPU."""
    return EnvCfg(task=task_presets.smoke(), sim=SimCfg(num_envs=num_envs, device=device), terrain=small_terrain_cfg())


def parkour_student(num_envs: int = 2048, device: str | None = None) -> EnvCfg:
    """The depth student's task: the teacher task plus the reference depth camera (``depth`` group)."""
    return dataclasses.replace(parkour_teacher(num_envs, device), depth=DepthCameraCfg())


def smoke_student(num_envs: int = 4, device: str | None = None) -> EnvCfg:
    """The smoke task plus the depth camera: a student run in seconds on a CPU."""
    return dataclasses.replace(smoke(num_envs, device), depth=DepthCameraCfg())


ENV_PRESETS = {"parkour_teacher": parkour_teacher, "handstand": handstand, "no_inner": no_inner,
               "no_clear": no_clear, "noisy": noisy, "smoke": smoke,
               "parkour_student": parkour_student, "smoke_student": smoke_student}
"""Preset name -> function(num_envs, device) returning a fresh EnvCfg."""


def obs_contract(cfg: EnvCfg) -> ObsContract:
    """The observation groups ``cfg``'s env publishes (``ParkourEnv.obs_contract``), without building it: the
    teacher's groups, then the depth camera's when ``cfg.depth`` is set."""
    groups = teacher_contract(history_len=cfg.task.history_len)
    return groups if cfg.depth is None else groups + depth_groups(cfg.depth.out_size)


def with_curriculum(cfg: EnvCfg, mode: str) -> EnvCfg:
    """Copy of ``cfg`` whose terrain levels move by ``mode`` (``TaskCfg.curriculum``: adaptive or uniform)."""
    return dataclasses.replace(cfg, task=dataclasses.replace(cfg.task, curriculum=mode))


def with_run_curriculum(cfg: EnvCfg, mode: str | None, resume: str | None) -> EnvCfg:
    """``cfg`` with the curriculum ``mode`` (``--curriculum``), else a resumed run's own (``resume``: its checkpoint),
    else ``cfg`` as it is."""
    mode = mode or (saved_curriculum(resume) if resume else None)
    return with_curriculum(cfg, mode) if mode else cfg


def saved_curriculum(checkpoint_path: str) -> str | None:
    """The ``TaskCfg.curriculum`` that the run folder of ``checkpoint_path`` recorded in its ``config.json``, or
    None (no readable config, or one written before the field existed)."""
    import json
    import os

    try:
        with open(os.path.join(os.path.dirname(os.path.abspath(checkpoint_path)), "config.json")) as f:
            mode = json.load(f)["env"]["task"]["curriculum"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return mode if isinstance(mode, str) else None


def with_overrides(cfg: EnvCfg, **sim_overrides) -> EnvCfg:
    """Copy of ``cfg`` with SimCfg fields replaced (e.g. ``num_envs``, ``device``)."""
    return dataclasses.replace(cfg, sim=dataclasses.replace(cfg.sim, **sim_overrides))
