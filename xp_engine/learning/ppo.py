"""Plain rsl-rl PPO on the parkour env (the full ROA teacher comes later): config, runner, atomic checkpoints."""

from __future__ import annotations

import dataclasses
import os
import tempfile
from dataclasses import dataclass, field

import torch


@dataclass(frozen=True, kw_only=True)
class PPOCfg:
    """rsl-rl 5.5.1 OnPolicyRunner settings; the reference PPO hyperparameters (extreme_parkour.md section 8)."""

    num_steps_per_env: int = 24
    save_interval: int = 100
    learning_rate: float = 2.0e-4
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    value_loss_coef: float = 1.0
    entropy_coef: float = 0.01
    max_grad_norm: float = 1.0
    desired_kl: float = 0.01
    schedule: str = "adaptive"
    actor_hidden_dims: tuple[int, ...] = (512, 256, 128)
    critic_hidden_dims: tuple[int, ...] = (512, 256, 128)
    init_std: float = 1.0
    actor_obs_groups: tuple[str, ...] = ("policy", "scandots", "privileged")
    critic_obs_groups: tuple[str, ...] = ("critic",)
    check_for_nan: bool = False
    """rsl-rl's per-step NaN check syncs with the host; the env already resets and counts diverged envs."""
    logger: str = "tensorboard"
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("num_steps_per_env", "save_interval", "num_learning_epochs", "num_mini_batches"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise ValueError(f"PPOCfg.{name} must be an int >= 1, got {getattr(self, name)!r}")
        if self.schedule not in ("adaptive", "fixed"):
            raise ValueError(f"PPOCfg.schedule must be 'adaptive' or 'fixed', got {self.schedule!r}")

    def to_rsl_rl(self) -> dict:
        """The train_cfg dict rsl-rl's OnPolicyRunner expects (a fresh dict each call)."""
        return {
            "num_steps_per_env": self.num_steps_per_env, "save_interval": self.save_interval, "run_name": "",
            "check_for_nan": self.check_for_nan, "torch_compile_mode": None, "logger": self.logger,
            "obs_groups": {"actor": list(self.actor_obs_groups), "critic": list(self.critic_obs_groups)},
            "algorithm": {"class_name": "PPO", "learning_rate": self.learning_rate,
                          "num_learning_epochs": self.num_learning_epochs, "num_mini_batches": self.num_mini_batches,
                          "clip_param": self.clip_param, "gamma": self.gamma, "lam": self.lam,
                          "value_loss_coef": self.value_loss_coef, "entropy_coef": self.entropy_coef,
                          "max_grad_norm": self.max_grad_norm, "optimizer": "adam", "use_clipped_value_loss": True,
                          "schedule": self.schedule, "desired_kl": self.desired_kl,
                          "normalize_advantage_per_mini_batch": False, "rnd_cfg": None, "symmetry_cfg": None},
            "actor": {"class_name": "MLPModel", "hidden_dims": list(self.actor_hidden_dims), "activation": "elu",
                      "obs_normalization": True,
                      "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": self.init_std,
                                           "std_type": "scalar"}},
            "critic": {"class_name": "MLPModel", "hidden_dims": list(self.critic_hidden_dims), "activation": "elu",
                       "obs_normalization": True},
            **self.extra,
        }

    def replace(self, **kw) -> PPOCfg:
        """Copy with fields replaced."""
        return dataclasses.replace(self, **kw)


def atomic_write(path: str, write, suffix: str = "") -> None:
    """``write(tmp_path)`` into a temp file in ``path``'s folder, then rename it to ``path``: a crash never leaves
    a half-written file under the final name (the temp file is removed on failure)."""
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".tmp_", suffix=suffix, dir=folder)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def atomic_torch_save(obj, path: str) -> None:
    """torch.save through ``atomic_write``."""
    atomic_write(path, lambda tmp: torch.save(obj, tmp), suffix=".pt")


def make_runner(env, cfg: PPOCfg, log_dir: str | None, device: str):
    """An OnPolicyRunner whose checkpoints are written atomically."""
    from rsl_rl.runners import OnPolicyRunner

    class AtomicRunner(OnPolicyRunner):
        def save(self, path: str, infos=None) -> None:
            """OnPolicyRunner.save, written through a temp file and a rename."""
            saved = self.alg.save()
            saved["iter"] = self.current_learning_iteration
            saved["infos"] = infos
            atomic_torch_save(saved, path)
            self.logger.save_model(path, self.current_learning_iteration)

    return AtomicRunner(env, cfg.to_rsl_rl(), log_dir=log_dir, device=device)
