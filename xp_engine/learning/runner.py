"""rsl-rl's OnPolicyRunner with checkpoints that are data and resume exactly, a time limit, and a training curve.

What ``ParkourRunner`` adds to rsl-rl 5.5.1's runner (its rollout loop, storage and TensorBoard logging are kept):

- **Checkpoints** ``model_<it>.pt`` written atomically, holding only tensors, numbers and strings (they load with
  ``torch.load(..., weights_only=True)``; one that needs unpickling is rejected): the models and the three
  optimizers (``ROAPPO.save``), the iteration, the env's state (terrain levels, step counter, random stream;
  ``ParkourEnv.state_dict``), the torch RNG states, the training curve so far, and a ``meta`` block (observation
  layout, robot, network) that ``check_checkpoint`` compares before anything is built.
- **``learn(..., max_minutes=M)``**: stops after the first iteration that ends past M minutes and writes its
  checkpoint, so a long run is chained in pieces (``--resume``).
- **Curve**: per iteration the mean episode reward, terrain level, goals reached, falls, diverged worlds, solver
  capacity overflows and the collection / update times, kept in the checkpoint and written as ``curve.json`` and
  ``curve.png`` next to the checkpoints at the end of each piece.
"""

from __future__ import annotations

import os
import statistics
import time

import torch
from rsl_rl.runners import OnPolicyRunner

from xp_engine.learning.ppo import PPOCfg, atomic_torch_save, load_torch_data

CHECKPOINT_FORMAT = 2
ROBOT = "unitree_a1"


class _Deadline(Exception):
    """Raised after the iteration that passed the time limit has been logged."""


def checkpoint_meta(obs_layout: dict[str, int], ppo_cfg: PPOCfg, task: str) -> dict:
    """What a checkpoint must agree on with the run that loads it."""
    return {"format": CHECKPOINT_FORMAT, "robot": ROBOT, "task": task,
            "obs_layout": {k: int(v) for k, v in obs_layout.items()},
            "actor_obs_groups": list(ppo_cfg.actor_obs_groups), "critic_obs_groups": list(ppo_cfg.critic_obs_groups),
            "actor_hidden_dims": list(ppo_cfg.actor_hidden_dims), "critic_hidden_dims": list(ppo_cfg.critic_hidden_dims),
            "obs_normalization": bool(ppo_cfg.obs_normalization), "num_actions": 12}


def read_checkpoint(path: str, map_location: str | None = "cpu") -> dict:
    """Load a checkpoint as data (``weights_only=True``). ValueError, naming the file, when it is missing, empty,
    truncated, not a torch file, carries pickled objects, or is not an xp_engine teacher checkpoint."""
    ckpt = load_torch_data(path, map_location)
    if not isinstance(ckpt, dict) or "meta" not in ckpt or "actor_state_dict" not in ckpt:
        keys = sorted(ckpt)[:8] if isinstance(ckpt, dict) else type(ckpt).__name__
        raise ValueError(f"checkpoint {path!r} is not an xp_engine teacher checkpoint (no 'meta'/'actor_state_dict'; "
                         f"found {keys})")
    return ckpt


def check_checkpoint(ckpt: dict, expected_meta: dict, path: str = "checkpoint") -> None:
    """ValueError listing every field in which ``ckpt['meta']`` differs from ``expected_meta``."""
    meta = ckpt["meta"]
    if meta.get("format") != expected_meta["format"]:
        raise ValueError(f"{path}: checkpoint format {meta.get('format')!r}, this version reads "
                         f"{expected_meta['format']}")
    diffs = [f"{k}: checkpoint {meta.get(k)!r}, this run {v!r}" for k, v in expected_meta.items()
             if k not in ("format", "task") and meta.get(k) != v]
    if diffs:
        raise ValueError(f"{path} does not match this run: " + "; ".join(diffs))


def _since_last(curve: list[dict], total_key: str, total: float) -> float:
    """This iteration's count of a running total: ``total`` minus the last record's (all of it after a resume, where
    the env's totals restart from zero, and at the first record)."""
    prev = curve[-1].get(total_key, -1.0) if curve else -1.0
    return total - prev if 0 <= prev <= total else total


class ParkourRunner(OnPolicyRunner):
    """OnPolicyRunner + exact resume, data-only atomic checkpoints, ``max_minutes`` and a curve (module doc)."""

    def __init__(self, env, ppo_cfg: PPOCfg, log_dir: str | None, device: str, meta: dict):
        self.ppo_cfg, self.meta = ppo_cfg, meta
        self.curve: list[dict] = []
        super().__init__(env, ppo_cfg.to_rsl_rl(), log_dir=log_dir, device=device)
        self._wrap_logger()

    # ------------------------------------------------------------------------------------------ curve
    def _wrap_logger(self) -> None:
        """rsl-rl's logger reads finished episodes back to the host at every env step (``nonzero``, ``cpu``); this
        one sums them on the device and hands the logger the iteration's mean episode reward and length at log
        time (one read per iteration). Then each logged iteration is also recorded in ``self.curve``."""
        lg = self.logger
        log = lg.log
        n, dev = self.env.num_envs, self.device
        ep_reward, ep_len = torch.zeros(n, device=dev), torch.zeros(n, device=dev)
        done_sums = torch.zeros(3, device=dev)  # reward, length, count of the episodes ended this iteration

        def process_env_step(rewards, dones, extras, intrinsic_rewards=None):
            if lg.writer is None:
                return
            if "episode" in extras:
                lg.ep_extras.append(extras["episode"])
            elif "log" in extras:
                lg.ep_extras.append(extras["log"])
            ep_reward.add_(rewards if intrinsic_rewards is None else rewards + intrinsic_rewards)
            ep_len.add_(1.0)
            d = (dones > 0).float()
            done_sums.add_(torch.stack([(ep_reward * d).sum(), (ep_len * d).sum(), d.sum()]))
            ep_reward.mul_(1.0 - d)
            ep_len.mul_(1.0 - d)

        def log_and_record(**kw):
            r_sum, l_sum, count = done_sums.tolist()
            done_sums.zero_()
            if count > 0:
                lg.rewbuffer.clear()
                lg.lenbuffer.clear()
                lg.rewbuffer.append(r_sum / count)
                lg.lenbuffer.append(l_sum / count)
            rewards = list(lg.rewbuffer)
            log(**kw)
            env = self.env
            record = {
                "iteration": int(kw["it"]), "mean_reward": statistics.fmean(rewards) if rewards else float("nan"),
                "terrain_level": float(env.terrain_levels.float().mean()),
                "goals_reached_frac": float(env.last_goals_frac.mean()), "fell_frac": float(env.last_fell.mean())}
            counters = {"diverged": float(env.diverged_total), "overflow": float(env.sim.overflow_count.sum()),
                        "unconverged": float(env.sim.solver_unconverged_count.sum())}
            for name, key in (("diverged", "diverged_envs"), ("overflow", "overflow_substeps"),
                              ("unconverged", "unconverged_substeps")):
                record[f"{name}_total"] = counters[name]
                record[key] = _since_last(self.curve, f"{name}_total", counters[name])
            record["losses"] = {k: float(v) for k, v in (kw.get("loss_dict") or {}).items()}
            record["learning_rate"] = float(kw["learning_rate"]) if kw.get("learning_rate") is not None else None
            std = kw.get("action_std")
            record["action_std"] = float(std.detach().float().mean()) if torch.is_tensor(std) else None
            record.update({"collect_s": float(kw["collect_time"]), "update_s": float(kw["learn_time"]),
                           "wall_s": time.perf_counter() - self._t_start + self._wall_before})
            self.curve.append(record)
            if self._deadline is not None and self._past_deadline():
                raise _Deadline()

        lg.process_env_step = process_env_step
        lg.log = log_and_record
        self._deadline = None
        self._t_start = time.perf_counter()
        self._wall_before = 0.0

    def _configure_multi_gpu(self) -> None:
        """rsl-rl's torchrun set-up (NCCL, one process per GPU, device cuda:LOCAL_RANK); on the CPU the same with
        the gloo backend (tests and CPU clusters)."""
        if int(os.getenv("WORLD_SIZE", "1")) > 1 and torch.device(self.device).type == "cpu":
            self.gpu_world_size = int(os.environ["WORLD_SIZE"])
            self.gpu_local_rank = int(os.getenv("LOCAL_RANK", "0"))
            self.gpu_global_rank = int(os.getenv("RANK", "0"))
            self.is_distributed = True
            self.cfg["multi_gpu"] = {"global_rank": self.gpu_global_rank, "local_rank": self.gpu_local_rank,
                                     "world_size": self.gpu_world_size}
            if not torch.distributed.is_initialized():
                torch.distributed.init_process_group(backend="gloo", rank=self.gpu_global_rank,
                                                     world_size=self.gpu_world_size)
            return
        super()._configure_multi_gpu()

    def _past_deadline(self) -> bool:
        """Whether the time limit has passed, as rank 0 sees it (all ranks stop at the same iteration)."""
        late = self._deadline is not None and time.perf_counter() > self._deadline
        if self.is_distributed:
            flag = torch.tensor([1.0 if late else 0.0], device=self.device)
            torch.distributed.broadcast(flag, src=0)
            late = bool(flag.item() > 0)
        return late

    def learn(self, num_learning_iterations: int, init_at_random_ep_len: bool = False,
              max_minutes: float | None = None) -> None:
        """rsl-rl's loop for ``num_learning_iterations``, or until an iteration ends past ``max_minutes``."""
        self._t_start = time.perf_counter()
        self._wall_before = self.curve[-1]["wall_s"] if self.curve else 0.0
        self._deadline = None if max_minutes is None else self._t_start + 60.0 * max_minutes
        try:
            super().learn(num_learning_iterations, init_at_random_ep_len=init_at_random_ep_len)
        except _Deadline:
            if self.logger.writer is not None:
                self.save(os.path.join(self.logger.log_dir, f"model_{self.current_learning_iteration}.pt"))
                self.logger.stop_logging_writer()
        finally:
            self._deadline = None

    # ------------------------------------------------------------------------------------ checkpoints
    def save(self, path: str, infos: dict | None = None) -> None:
        """The checkpoint (module doc), written through a temp file and a rename."""
        saved = self.alg.save()
        saved["iter"] = int(self.current_learning_iteration)
        saved["meta"] = self.meta
        saved["env_state"] = self.env.state_dict()
        saved["rng_state"] = {"torch": torch.get_rng_state()}
        if torch.cuda.is_available():
            saved["rng_state"]["cuda"] = torch.cuda.get_rng_state_all()
        saved["curve"] = list(self.curve)
        atomic_torch_save(saved, path)
        self.logger.save_model(path, self.current_learning_iteration)
        if self.logger.writer is not None and self.curve:
            self.write_curve(os.path.dirname(path))

    def write_curve(self, folder: str) -> None:
        """``curve.json`` / ``curve.png`` of this run into ``folder``."""
        from xp_engine.learning.curve import write_curve

        write_curve(self.curve, folder)

    def load(self, path: str, load_cfg: dict | None = None, strict: bool = True,
             map_location: str | None = None) -> dict:
        """Load a checkpoint written by ``save`` (checked against this run's meta) and restore everything: models,
        optimizers, iteration, ROA counter, env state, RNG states, curve. Returns the checkpoint dict."""
        ckpt = read_checkpoint(path, map_location=map_location or str(self.device))
        check_checkpoint(ckpt, self.meta, path)
        if self.alg.load(ckpt, load_cfg, strict):
            self.current_learning_iteration = int(ckpt["iter"])
        self.restore_run_state(ckpt)
        return ckpt

    def restore_run_state(self, ckpt: dict) -> None:
        """The env state, RNG states and curve of a checkpoint written by ``save``."""
        # with several ranks every rank keeps its own random streams (seeded per rank): restoring rank 0's
        # everywhere would make the ranks' rollouts identical
        self.env.load_state_dict(ckpt["env_state"], restore_rng=not self.is_distributed)
        rng = ckpt.get("rng_state", {}) if not self.is_distributed else {}
        if "torch" in rng:
            torch.set_rng_state(rng["torch"].cpu())
        if "cuda" in rng and torch.cuda.is_available() and len(rng["cuda"]) == torch.cuda.device_count():
            torch.cuda.set_rng_state_all([s.cpu() for s in rng["cuda"]])
        self.curve = list(ckpt.get("curve", []))
