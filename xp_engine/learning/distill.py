"""DAgger distillation of the teacher into the depth student: a thin subclass of rsl-rl 5.5.1's ``Distillation``,
its config, and a runner with the teacher runner's conventions.

The reference (Cheng et al. 2023, https://github.com/chengxuxin/extreme-parkour, ``OnPolicyRunner.learn_vision``):
the student acts in the env (DAgger with beta = 0), the teacher labels every step with the history latent
(``hist_encoding=True``; by default with the true priv_explicit as there, ``teacher_true_velocity``). Once per
iteration, over the whole window of ``num_steps_per_env`` steps (BPTT through the GRU's frames):

    loss = mean ||a_teacher - a_student||_2 + yaw_loss_coef * mean ||heading_oracle - heading_pred||_2

(L2 norms, not squared errors; the heading term over the steps with a new frame), Adam lr 1e-3, one gradient
step, gradient norm clipped to 1.0 on the actor's parameters (MLP + history encoder; the reference clips its
``depth_actor`` only).

Three options go past the reference (all off in its recipe, ``StudentCfg.reference()``; the default takes 5
updates per window, no latent loss and no freeze, chosen on ``benchmarks/distill_recipes.py``):
- ``latent_loss_coef``: adds ``coef * mean ||z_scan_teacher - z_depth||_2`` over the frame steps, the teacher's
  scan latent (its scan encoder on the true scandots) as a dense target for the depth latent that replaces it
  (the reference's ``update_depth_encoder``, commented out there);
- ``updates_per_window``: the window is replayed in that many consecutive chunks (truncated BPTT), one gradient
  step after each, the hidden state carried on (detached) from chunk to chunk: more gradient steps for the same
  replay work;
- ``freeze_actor_updates``: for the first that many gradient steps the actor (MLP and history encoder) keeps the
  teacher's weights and only the depth encoder trains. Started from the teacher's actor, the action loss falls
  fastest by bending the MLP to a depth latent that carries no terrain (to the level of the teacher fed a constant
  scan latent); held at the teacher's weights, the MLP passes the encoder the gradient of the teacher's own use of
  the latent.

What differs from rsl-rl's ``Distillation.update`` and why: the loss above instead of a summed MSE; the replay
restores the student's hidden state from the start of the rollout and replays it with the same per-step "new
frame" flags the rollout had (recorded host-side in ``act``), so the replay computes exactly what the student did;
after the step the hidden state goes on from where the rollout left it. The teacher is an MLP (no state).

The teacher's inputs are ``obs_groups["teacher"] = ["policy", "scandots", "privileged"]``, set explicitly: the env
also has no group of that name, but a silent fallback to a same-named group would permute the inputs.
"""

from __future__ import annotations

import dataclasses
import statistics
from dataclasses import dataclass

import torch
from rsl_rl.algorithms import Distillation
from torch import nn

from xp_engine.contract import TEACHER_GROUPS
from xp_engine.learning.ppo import PPOCfg, load_torch_data
from xp_engine.learning.runner import CHECKPOINT_FORMAT, ROBOT, ParkourRunner
from xp_engine.learning.student import ENCODER_PROPRIO, HEADING_COLS, HEADING_MODES, LATENT_DIM, STUDENT_OBS_GROUPS

TEACHER_OBS_GROUPS = TEACHER_GROUPS


@dataclass(frozen=True, kw_only=True)
class StudentCfg:
    """The distillation settings (reference values) and the rsl-rl train_cfg built from them."""

    num_steps_per_env: int = 120
    """Env steps per iteration: the window of one gradient step (24 frames at 10 Hz; the reference's 5 x 24)."""
    save_interval: int = 100
    learning_rate: float = 1.0e-3
    max_grad_norm: float = 1.0
    yaw_loss_coef: float = 1.0
    latent_loss_coef: float = 0.0
    """Weight of the depth latent's L2 distance to the teacher's scan latent (module doc); 0: the reference."""
    updates_per_window: int = 5
    """Gradient steps per iteration, each over one consecutive chunk of the window (module doc); 1: the reference.
    5 (24-step chunks of the 120-step window, about 5 frames each) reaches the reference rule's held-out action
    error with less than half its replay work (benchmarks/RESULTS.md "Distillation recipes")."""
    heading: str = "mts"
    freeze_actor_updates: int = 0
    """Gradient steps at the start during which the actor (MLP and history encoder) keeps the teacher's weights and
    only the depth encoder trains (module doc); 0: both train from the first step (the reference)."""
    reset_on_done: bool = False
    """Zero the GRU state of ended episodes (the reference never does)."""
    encoder_proprio: str = "all"
    """Proprio columns the depth encoder sees (``student.py``): all (the reference), no_yaw_rate, attitude."""
    mts_threshold_rad: float = 0.6
    """Threshold of the ``mts`` / ``mts-code`` heading rules [rad] (the paper's and the reference's 0.6)."""
    action_std: float = 1.0e-3
    """Fixed std of the student's Gaussian (rsl-rl samples it; the reference acts with the mean)."""
    teacher_true_velocity: bool = True
    """The teacher labels with the true priv_explicit (the reference) instead of its estimator's."""
    teacher: PPOCfg = dataclasses.field(default_factory=PPOCfg)
    """The teacher's network settings (its actor cfg is rebuilt verbatim, so its checkpoint loads strictly)."""
    check_for_nan: bool = False
    logger: str = "tensorboard"

    def __post_init__(self) -> None:
        if self.encoder_proprio not in ENCODER_PROPRIO:
            raise ValueError(f"StudentCfg.encoder_proprio must be one of {ENCODER_PROPRIO}, got {self.encoder_proprio!r}")
        if self.heading not in HEADING_MODES:
            raise ValueError(f"StudentCfg.heading must be one of {HEADING_MODES}, got {self.heading!r}")
        if not (isinstance(self.freeze_actor_updates, int) and self.freeze_actor_updates >= 0):
            raise ValueError(f"StudentCfg.freeze_actor_updates must be an int >= 0, got {self.freeze_actor_updates!r}")
        for name in ("num_steps_per_env", "save_interval", "updates_per_window"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise ValueError(f"StudentCfg.{name} must be an int >= 1, got {getattr(self, name)!r}")
        if self.num_steps_per_env % self.updates_per_window:
            raise ValueError(f"StudentCfg.updates_per_window ({self.updates_per_window}) must divide "
                             f"num_steps_per_env ({self.num_steps_per_env}): the window is split into equal chunks")
        for name in ("yaw_loss_coef", "latent_loss_coef", "mts_threshold_rad"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v >= 0.0 and v == v):
                raise ValueError(f"StudentCfg.{name} must be a number >= 0, got {v!r}")

    def student_cfg(self) -> dict:
        return {"class_name": "xp_engine.learning.student:DepthStudent",
                "hidden_dims": list(self.teacher.actor_hidden_dims), "activation": "elu", "obs_normalization": False,
                "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": self.action_std,
                                     "std_type": "scalar", "learn_std": False},
                "heading": self.heading, "reset_on_done": self.reset_on_done, "encoder_proprio": self.encoder_proprio,
                "mts_threshold_rad": self.mts_threshold_rad}

    def teacher_cfg(self) -> dict:
        return {**self.teacher.actor_cfg(), "hist_encoding": True, "use_estimator": not self.teacher_true_velocity}

    def to_rsl_rl(self) -> dict:
        """The train_cfg dict of rsl-rl's runner (a fresh dict each call; ``ParkourRunner`` calls this)."""
        return {
            "num_steps_per_env": self.num_steps_per_env, "save_interval": self.save_interval, "run_name": "",
            "check_for_nan": self.check_for_nan, "torch_compile_mode": None, "logger": self.logger,
            "obs_groups": {"student": list(STUDENT_OBS_GROUPS), "teacher": list(TEACHER_OBS_GROUPS)},
            "algorithm": {"class_name": "xp_engine.learning.distill:DepthDistillation", "num_learning_epochs": 1,
                          "gradient_length": self.num_steps_per_env, "learning_rate": self.learning_rate,
                          "max_grad_norm": self.max_grad_norm, "loss_type": "mse", "optimizer": "adam",
                          "yaw_loss_coef": self.yaw_loss_coef, "latent_loss_coef": self.latent_loss_coef,
                          "updates_per_window": self.updates_per_window,
                          "freeze_actor_updates": self.freeze_actor_updates},
            "student": self.student_cfg(),
            "teacher": self.teacher_cfg(),
        }

    def replace(self, **kw) -> StudentCfg:
        return dataclasses.replace(self, **kw)

    @classmethod
    def reference(cls, **kw) -> StudentCfg:
        """The reference's recipe: one gradient step per window, action and heading supervision only."""
        return cls(**{"updates_per_window": 1, "latent_loss_coef": 0.0, "freeze_actor_updates": 0, **kw})


def teacher_actions(teacher, obs, scan_latent: torch.Tensor | None = None,
                    use_estimator: bool | None = None) -> torch.Tensor:
    """The teacher actor's mean actions [N, 12] on ``obs`` with its history latent, one input optionally replaced:
    ``scan_latent`` [N, 32] in place of its scan encoder's output (None: its own); ``use_estimator`` True / False:
    its estimator's / the true priv_explicit (None: the actor's own setting)."""
    s, scan, pe, z = teacher_parts(teacher, obs, use_estimator)
    return teacher.mlp(teacher.backbone_input(s["proprio"], scan if scan_latent is None else scan_latent, pe, z))


def teacher_parts(teacher, obs, use_estimator: bool | None = None):
    """The teacher actor's inputs to its MLP as DAgger labels with them: (``split`` parts, scan latent [N, 32],
    priv_explicit [N, 9] (its estimator's if ``use_estimator``, None: the actor's own setting), history latent
    [N, 20])."""
    s = teacher.split(obs)
    est = teacher.use_estimator if use_estimator is None else use_estimator
    pe = teacher.estimator(s["proprio"]) if est else s["priv_explicit"]
    return s, teacher.scan_encoder(s["scandots"]), pe, teacher.history_encoder(s["history"])


class DepthDistillation(Distillation):
    """rsl-rl Distillation with the reference's loss and one BPTT step per iteration (module doc)."""

    def __init__(self, student, teacher, storage, *, yaw_loss_coef: float = 1.0, latent_loss_coef: float = 0.0,
                 updates_per_window: int = 1, freeze_actor_updates: int = 0, **kwargs):
        for name in ("depth_encoder", "init_from_teacher", "frame_hint"):
            if not hasattr(student, name):
                raise ValueError(f"DepthDistillation needs a DepthStudent, got {type(student).__name__}")
        super().__init__(student, teacher, storage, **kwargs)
        self.yaw_loss_coef = float(yaw_loss_coef)
        self.latent_loss_coef = float(latent_loss_coef)
        self.updates_per_window = int(updates_per_window)
        self.freeze_actor_updates = int(freeze_actor_updates)
        self.gradient_steps = 0
        """Gradient steps taken (saved with the checkpoint: a resume keeps the actor's freeze where it was)."""
        self.depth_source = None
        """The env's ``DepthObs`` (host flag ``fresh``), attached by ``construct_algorithm``."""
        self._fresh_log: list[bool] = []
        self._h0 = None
        self._scan_mean = None
        """Running mean of the teacher's scan latent over the rollouts' steps [1, 32] (for ``blind_floor``)."""
        self._floor_sum = None
        self._floor_steps = 0

    @staticmethod
    def construct_algorithm(obs, env, cfg, device):
        groups = cfg.get("obs_groups", {})
        if list(groups.get("teacher", [])) != list(TEACHER_OBS_GROUPS):
            raise ValueError(f"DepthDistillation: obs_groups['teacher'] must be {list(TEACHER_OBS_GROUPS)} (the "
                             f"teacher's input order), got {groups.get('teacher')}")
        alg = Distillation.construct_algorithm(obs, env, cfg, device)
        alg.depth_source = getattr(env, "_depth", None)
        if alg.depth_source is None:
            raise ValueError("DepthDistillation: the env renders no depth (EnvCfg.depth is None)")
        return alg

    # ----------------------------------------------------------------------------------- rollout
    def _frame_hint(self) -> bool | None:
        return None if self.depth_source is None else bool(self.depth_source.fresh)

    def act(self, obs):
        student = self._raw_student
        if self.storage.step == 0:  # first step of the rollout: where the replay starts from
            self._fresh_log = []
            hs = student.get_hidden_state()
            self._h0 = None if hs is None else (hs[0].clone(), hs[1].clone())
        hint = self._frame_hint()
        self._fresh_log.append(hint)
        student.frame_hint = hint
        try:
            self.transition.actions = self.student(obs, stochastic_output=True).detach()
        finally:
            student.frame_hint = None
        self.transition.privileged_actions = self._teacher_labels(obs)
        self.transition.observations = obs
        return self.transition.actions

    @torch.no_grad()
    def _teacher_labels(self, obs) -> torch.Tensor:
        """The teacher's labels [N, 12] (its forward: history latent, true priv_explicit by default), and, from the
        same encoder outputs, this step's ``blind_floor`` accumulated on the device: the action error ||a_teacher -
        a_blind|| of the teacher fed a running mean of its scan latent (the latent of a depth encoder that reads
        nothing of the frame); the level a student that learns no terrain can reach."""
        teacher = self._raw_teacher  # always history latent and scandots (``StudentCfg.teacher_cfg``, init_from_teacher)
        s, scan, pe, z = teacher_parts(teacher, obs)
        labels = teacher.mlp(teacher.backbone_input(s["proprio"], scan, pe, z))
        batch_mean = scan.mean(0, keepdim=True)
        if self._scan_mean is None:
            self._scan_mean = batch_mean.clone()
        else:
            self._scan_mean.lerp_(batch_mean, 0.01)
        blind = teacher.mlp(teacher.backbone_input(s["proprio"], self._scan_mean.expand_as(scan), pe, z))
        err = torch.linalg.vector_norm(blind - labels, dim=-1).mean()
        self._floor_sum = err.clone() if self._floor_sum is None else self._floor_sum + err
        self._floor_steps += 1
        return labels

    # ----------------------------------------------------------------------------------- update
    def replay_loss(self, start: int = 0, stop: int | None = None
                    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Replay steps ``start:stop`` of the stored window with gradients, from the student's current hidden state
        (the caller sets it): (loss, mean action error, mean heading error, mean latent error), the errors
        detached; the latent error is the depth latent's L2 distance to the teacher's scan latent."""
        student, teacher = self._raw_student, self._raw_teacher
        st = self.storage
        steps = st.step if st.step > 0 else st.num_transitions_per_env
        stop = steps if stop is None else min(stop, steps)
        act_sum, yaw_sum, lat_sum, frames = 0.0, 0.0, 0.0, 0
        a, b = HEADING_COLS
        want_latent = self.latent_loss_coef > 0.0
        for t in range(start, stop):
            obs = st.observations[t]
            hint = self._fresh_log[t] if t < len(self._fresh_log) else None
            student.frame_hint = hint
            try:
                actions = self.student(obs)
            finally:
                student.frame_hint = None
            act_sum = act_sum + torch.linalg.vector_norm(actions - st.privileged_actions[t], dim=-1).mean()
            if hint is None or hint:
                m = None if hint is not None else (obs["depth_fresh"].view(-1) > 0.5).float()

                def masked_mean(err, m=m):
                    return err.mean() if m is None else (err * m).sum() / m.sum().clamp(min=1.0)

                yaw_sum = yaw_sum + masked_mean(torch.linalg.vector_norm(student.yaw_pred - obs["policy"][:, a:b],
                                                                         dim=-1))
                if want_latent:
                    with torch.no_grad():
                        target = teacher.scan_encoder(teacher.split(obs)["scandots"])
                    z = student.hidden[1][:, :LATENT_DIM]
                    lat_sum = lat_sum + masked_mean(torch.linalg.vector_norm(z - target, dim=-1))
                frames += 1
            student.reset(st.dones[t].view(-1))
        n = max(stop - start, 1)
        act_loss = act_sum / n
        yaw_loss = yaw_sum / max(frames, 1)
        lat_loss = lat_sum / max(frames, 1)
        loss = act_loss + self.yaw_loss_coef * yaw_loss
        if want_latent:
            loss = loss + self.latent_loss_coef * lat_loss
        return (loss, torch.as_tensor(act_loss).detach(), torch.as_tensor(yaw_loss).detach(),
                torch.as_tensor(lat_loss).detach())

    def actor_parameters(self) -> list[nn.Parameter]:
        s = self._raw_student
        return list(s.mlp.parameters()) + list(s.history_encoder.parameters())

    def update(self) -> dict[str, float]:
        """``updates_per_window`` gradient steps, each over one chunk of the window (module doc); returns the
        window's mean action, heading and latent errors (as the replay measured them, chunk by chunk)."""
        self.num_updates += 1
        student = self._raw_student
        end_state = student.get_hidden_state()
        st = self.storage
        steps = st.step if st.step > 0 else st.num_transitions_per_env
        k = self.updates_per_window
        bounds = [round(i * steps / k) for i in range(k + 1)]
        h0 = None if self._h0 is None else (self._h0[0].clone(), self._h0[1].clone())  # normal tensors
        student.reset(hidden_state=h0) if h0 is not None else student.reset()
        sums = []
        for start, stop in zip(bounds[:-1], bounds[1:]):
            if stop <= start:
                continue
            loss, act_loss, yaw_loss, lat_loss = self.replay_loss(start, stop)
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            if self.is_multi_gpu:
                self.reduce_parameters()
            if self.gradient_steps < self.freeze_actor_updates:
                for p in self.actor_parameters():  # Adam skips parameters without a gradient
                    p.grad = None
            elif self.max_grad_norm:
                nn.utils.clip_grad_norm_(self.actor_parameters(), self.max_grad_norm)
            self.optimizer.step()
            self.gradient_steps += 1
            student.detach_hidden_state()  # the next chunk goes on from here, without a graph into this one
            sums.append(torch.stack([act_loss, yaw_loss.to(act_loss), lat_loss.to(act_loss)]))
        # the next rollout goes on from the state the rollout left
        student.reset(hidden_state=end_state) if end_state is not None else student.reset()
        student.yaw_pred = None
        self.storage.clear()
        floor = (self._floor_sum / self._floor_steps).to(sums[0]) if self._floor_steps else torch.full_like(
            sums[0][:1], float("nan"))[0]
        self._floor_sum, self._floor_steps = None, 0
        vals = torch.cat([torch.stack(sums).mean(0), floor.view(1)]).tolist()  # the one host read of the update
        out = {"action": vals[0], "heading": vals[1], "blind_floor": vals[3]}
        if self.latent_loss_coef > 0.0:
            out["latent"] = vals[2]
        return out

    # ----------------------------------------------------------------------------------- checkpoint
    def init_student_from_teacher(self) -> None:
        self._raw_student.init_from_teacher(self._raw_teacher)

    def save(self) -> dict:
        saved = super().save()
        hs = self._raw_student.get_hidden_state()
        saved["distill_state"] = {"num_updates": int(self.num_updates), "gradient_steps": int(self.gradient_steps)}
        if hs is not None:
            saved["student_hidden"] = [hs[0].detach().cpu().clone(), hs[1].detach().cpu().clone()]
        return saved

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        out = super().load(loaded_dict, load_cfg, strict)
        if "distill_state" in loaded_dict:
            state = loaded_dict["distill_state"]
            self.num_updates = int(state["num_updates"])
            self.gradient_steps = int(state.get("gradient_steps", self.num_updates * self.updates_per_window))
        if "student_hidden" in loaded_dict:
            h, held = loaded_dict["student_hidden"]
            self._raw_student.reset(hidden_state=(h.to(self.device).clone(), held.to(self.device).clone()))
        return out


# --------------------------------------------------------------------------------------------------- checkpoints
STUDENT_KIND = "depth_student"


def student_meta(obs_layout: dict, cfg: StudentCfg, task: str, teacher_task: str) -> dict:
    """What a student checkpoint must agree on with the run that resumes it (``encoder_proprio`` only when not the
    reference's ``all``, so that checkpoints from before the option still match)."""
    return {"format": CHECKPOINT_FORMAT, "robot": ROBOT, "kind": STUDENT_KIND, "task": task,
            "teacher_task": teacher_task, "obs_layout": {k: list(v) if isinstance(v, (list, tuple)) else int(v)
                                                         for k, v in obs_layout.items()},
            "student_obs_groups": list(STUDENT_OBS_GROUPS), "teacher_obs_groups": list(TEACHER_OBS_GROUPS),
            "actor_hidden_dims": list(cfg.teacher.actor_hidden_dims),
            "teacher_obs_normalization": bool(cfg.teacher.obs_normalization), "num_actions": 12,
            "num_steps_per_env": int(cfg.num_steps_per_env),
            **({"encoder_proprio": cfg.encoder_proprio} if cfg.encoder_proprio != "all" else {})}


def read_student_checkpoint(path: str, map_location: str | None = "cpu") -> dict:
    """Load a student checkpoint as data; ValueError, naming the file, when it is missing, unreadable, pickled,
    or not a depth-student checkpoint."""
    ckpt = load_torch_data(path, map_location)
    meta = ckpt.get("meta") if isinstance(ckpt, dict) else None
    if not isinstance(meta, dict) or meta.get("kind") != STUDENT_KIND or "student_state_dict" not in ckpt:
        if isinstance(meta, dict) and "actor_state_dict" in ckpt:
            raise ValueError(f"checkpoint {path!r} is a teacher checkpoint, not a depth-student one (distill it with "
                             "--student --teacher CKPT)")
        raise ValueError(f"checkpoint {path!r} is not an xp_engine depth-student checkpoint")
    return ckpt


def check_student_checkpoint(ckpt: dict, expected: dict, path: str) -> None:
    meta = ckpt["meta"]
    diffs = [f"{k}: checkpoint {meta.get(k)!r}, this run {v!r}" for k, v in expected.items() if meta.get(k) != v]
    if diffs:
        raise ValueError(f"{path} does not match this run: " + "; ".join(diffs))


# --------------------------------------------------------------------------------------------------- curve
STUDENT_PANELS = ((("action_loss", "blind_floor"), "action error mean ||a_t - a||: student, teacher with a blind latent"),
                  ("heading_error", "heading error [rad]"),
                  ("goals_reached_frac", "goals reached (fraction)"), ("mean_reward", "mean episode reward"))


def write_student_curve(curve: list[dict], folder: str) -> tuple[str, str]:
    """``curve.json`` and ``curve.png`` (action loss, heading error, goals reached, reward) into ``folder``."""
    from xp_engine.learning.curve import write_curve

    return write_curve(curve, folder, panels=STUDENT_PANELS, title="depth student: ", what="distillation")


# --------------------------------------------------------------------------------------------------- runner
class StudentRunner(ParkourRunner):
    """``ParkourRunner`` (rollout loop, data-only atomic checkpoints, resume, ``max_minutes``, curve) driving
    ``DepthDistillation``; the curve adds the action loss and the heading error."""

    def __init__(self, env, cfg: StudentCfg, log_dir: str | None, device: str, meta: dict):
        super().__init__(env, cfg, log_dir=log_dir, device=device, meta=meta)
        self.student_cfg = cfg
        inner = self.logger.log

        def log(**kw):
            try:
                inner(**kw)
            finally:
                if self.curve and self.curve[-1].get("iteration") == int(kw["it"]):
                    losses = kw.get("loss_dict", {})
                    self.curve[-1]["action_loss"] = float(losses.get("action", float("nan")))
                    self.curve[-1]["heading_error"] = float(losses.get("heading", float("nan")))
                    if "latent" in losses:
                        self.curve[-1]["latent_error"] = float(losses["latent"])
                    self.curve[-1]["blind_floor"] = float(losses.get("blind_floor", float("nan")))
                    self.curve[-1]["depth_frames"] = int(env._depth.frames_rendered * env.num_envs)

        self.logger.log = log

    console_prefix = "[xp_engine.train --student]"

    def progress_fields(self, record: dict, kw: dict) -> str:
        losses = kw.get("loss_dict") or {}
        return (f"action loss {float(losses.get('action', float('nan'))):.3f} (blind floor "
                f"{float(losses.get('blind_floor', float('nan'))):.3f}), heading error "
                f"{float(losses.get('heading', float('nan'))):.3f} rad, "
                + (f"latent error {float(losses['latent']):.3f}, " if "latent" in losses else "")
                + f"goals {record['goals_reached_frac']:.2f}, "
                f"reward {record['mean_reward']:.2f}")

    def load_teacher(self, ckpt: dict) -> None:
        """Load the teacher actor from a teacher checkpoint dict (strict) and initialise the student from it."""
        try:
            self.alg._raw_teacher.load_state_dict(ckpt["actor_state_dict"], strict=True)
        except RuntimeError as err:
            raise ValueError(f"the teacher checkpoint holds another network: {str(err).splitlines()[0]}") from None
        self.alg.teacher_loaded = True
        self.alg.init_student_from_teacher()

    def learn(self, num_learning_iterations: int, init_at_random_ep_len: bool = False,
              max_minutes: float | None = None) -> None:
        if not self.alg.teacher_loaded:
            raise ValueError("StudentRunner: load a teacher first (load_teacher or load)")
        super().learn(num_learning_iterations, init_at_random_ep_len=init_at_random_ep_len, max_minutes=max_minutes)

    def write_curve(self, folder: str) -> None:
        write_student_curve(self.curve, folder)

    def load(self, path: str, load_cfg: dict | None = None, strict: bool = True,
             map_location: str | None = None) -> dict:
        ckpt = read_student_checkpoint(path, map_location=map_location or str(self.device))
        check_student_checkpoint(ckpt, self.meta, path)
        self.alg.load(ckpt, {"student": True, "teacher": True, "optimizer": True, "iteration": True}, strict)
        self.current_learning_iteration = int(ckpt["iter"])
        self.restore_run_state(ckpt)
        return ckpt


def curve_summary(curve: list[dict]) -> str:
    if not curve:
        return "no iterations"
    last = curve[-1]
    goals = [c.get("goals_reached_frac", float("nan")) for c in curve[-10:]]
    return (f"action loss {last.get('action_loss', float('nan')):.3f}, heading error "
            f"{last.get('heading_error', float('nan')):.3f} rad, goals reached {statistics.fmean(goals):.2f}")
