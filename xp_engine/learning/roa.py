"""PPO with Regularized Online Adaptation and the velocity estimator (the Extreme Parkour teacher's algorithm).

A subclass of rsl-rl 5.5.1's ``PPO`` that adds what the library lacks (reference: Cheng et al. 2023,
https://github.com/chengxuxin/extreme-parkour, ``PPO.update`` / ``update_dagger``):

- **ROA term** in the PPO loss: ``coef(counter) * mean ||z_priv - sg(z_hist)||_2`` pulls the privileged encoder's
  latent toward the history encoder's. ``coef`` follows the reference's schedule ``(start value, end value, start
  counter, ramp length) = (0, 0.1, 2000, 3000)``; ``counter`` grows by one per update and one per history update.
- **History encoder update** on every ``dagger_update_freq``-th iteration (the rollout of that iteration acts with
  the history latent): ``mean ||sg(z_priv) - z_hist||_2`` with its own Adam (lr 2e-4, clip 1).
- **Estimator regression** every minibatch: MSE of ``estimator(proprio)`` to the true priv_explicit, own Adam
  (lr 1e-4, clip 1). Both run inside the PPO minibatch loop, as in the reference: the estimate and the history
  latent enter the PPO and ROA terms detached, so the three losses touch disjoint parameters and one forward and
  one backward per minibatch serve the three optimizers. ``separate_extra_pass=True`` instead trains the two after
  the PPO epochs, over as many minibatches, keeping the actor's inputs fixed during the PPO epochs.
- The update uses the actor inputs the rollout acted on (estimated velocity, and the history latent on history
  iterations), so the PPO ratio is exactly 1 before the first gradient step. The reference instead recomputes the
  log-probabilities with the true velocity and the privileged latent; ``update_with_true_state=True`` does that.

Speed: the learning rate is a device tensor and the adaptive-KL schedule runs on the device (no host round trip
per minibatch), losses are accumulated on the device and read once per update, Adam is fused on CUDA.
"""

from __future__ import annotations

import torch
from rsl_rl.algorithms import PPO
from rsl_rl.utils import reduce_gradients_in_buckets
from torch import nn


def priv_reg_coef(counter: int, schedule: tuple[float, float, float, float]) -> float:
    """The ROA coefficient at ``counter``: ``v0 + (v1 - v0) * clip((counter - start) / ramp, 0, 1)``."""
    v0, v1, start, ramp = schedule
    frac = min(max((counter - start) / max(ramp, 1e-9), 0.0), 1.0)
    return float(v0 + (v1 - v0) * frac)


class ROAPPO(PPO):
    """rsl-rl PPO + ROA + estimator for ``ParkourActor`` (see the module doc). Extra ``algorithm`` keys:

    Args:
        priv_reg_coef_schedule: (v0, v1, start counter, ramp length) of the ROA coefficient.
        dagger_update_freq: every this many iterations the rollout uses the history latent and the history
            encoder is trained.
        estimator_lr, history_lr: learning rates of the two extra Adams.
        extra_grad_clip: gradient-norm clip of the two extra updates.
        update_with_true_state: recompute the PPO log-probabilities with the true velocity and the privileged
            latent, as the reference does (the ratio is then not 1 before the first step).
        act_with_estimate: act (and update) with the estimator's velocity, as the reference; False: with the true
            velocity (an option to measure what the estimate costs).
        fused_optimizer: fused Adam on CUDA (a measured option).
        separate_extra_pass: train the estimator and the history encoder in a pass of their own after the PPO
            epochs (the actor's inputs then stay fixed during them) instead of in the PPO minibatch loop, as the
            reference does (one forward and one backward serve all three losses).
        graph_update: on one CUDA GPU, replay each minibatch step as a CUDA graph (``graph_update.py``); the
            update is then bound by the GPU instead of kernel launches.
    """

    def __init__(self, actor, critic, storage, *, priv_reg_coef_schedule=(0.0, 0.1, 2000.0, 3000.0),
                 dagger_update_freq: int = 20, estimator_lr: float = 1e-4, history_lr: float = 2e-4,
                 extra_grad_clip: float = 1.0, update_with_true_state: bool = False, act_with_estimate: bool = True,
                 fused_optimizer: bool = True,
                 separate_extra_pass: bool = False, graph_update: bool = False, **kwargs):
        for name in ("history_encoder", "priv_encoder", "estimator", "split"):
            if not hasattr(actor, name):
                raise ValueError(f"ROAPPO needs a ParkourActor (xp_engine.learning.teacher), got {type(actor).__name__}"
                                 f" without '{name}'")
        if int(dagger_update_freq) < 1:
            raise ValueError(f"ROAPPO: dagger_update_freq must be >= 1, got {dagger_update_freq}")
        if len(priv_reg_coef_schedule) != 4:
            raise ValueError("ROAPPO: priv_reg_coef_schedule must be (v0, v1, start, ramp), got "
                             f"{priv_reg_coef_schedule!r}")
        self._lr_t: torch.Tensor | None = None
        super().__init__(actor, critic, storage, **kwargs)
        self.priv_reg_coef_schedule = tuple(float(v) for v in priv_reg_coef_schedule)
        self.dagger_update_freq = int(dagger_update_freq)
        self.extra_grad_clip = float(extra_grad_clip)
        self.update_with_true_state = bool(update_with_true_state)
        self.act_with_estimate = bool(act_with_estimate)
        self.separate_extra_pass = bool(separate_extra_pass)
        self.counter = 0
        """ROA schedule counter: +1 per update, +1 per history-encoder update (the reference's)."""
        self.iteration = 0
        """Learning iterations completed (history iterations are those with ``iteration % freq == 0``)."""
        cuda = torch.device(self.device).type == "cuda"
        graph_update = bool(graph_update) and cuda and not self.is_multi_gpu and not self.separate_extra_pass
        fused = dict(fused=True) if (cuda and fused_optimizer) else dict(foreach=False)
        if graph_update:
            fused = dict(fused=True, capturable=True)
        self._lr_t = torch.tensor(float(self.learning_rate), device=self.device)
        raw = self._raw_actor
        skip = {id(p) for m in (raw.history_encoder, raw.estimator) for p in m.parameters()}
        ppo_params = [p for p in list(raw.parameters()) + list(self._raw_critic.parameters()) if id(p) not in skip]
        self.optimizer = torch.optim.Adam(ppo_params, lr=self._lr_t, **fused)
        self.estimator_optimizer = torch.optim.Adam(raw.estimator.parameters(), lr=estimator_lr, **fused)
        self.history_optimizer = torch.optim.Adam(raw.history_encoder.parameters(), lr=history_lr, **fused)
        self._groups = self._param_groups()
        self._coef_t = torch.zeros((), device=self.device)
        self._graphs = None
        if graph_update:
            from xp_engine.learning.graph_update import GraphedUpdate

            self._graphs = GraphedUpdate(self)

    # ----------------------------------------------------------------------------------- lr on the device
    @property
    def learning_rate(self) -> float:
        """PPO learning rate (reads the device value: one sync, at logging time)."""
        return float(self._lr_t) if self._lr_t is not None else self._lr_init

    @learning_rate.setter
    def learning_rate(self, value: float) -> None:
        if self._lr_t is None:
            self._lr_init = float(value)
        else:
            self._lr_t.fill_(float(value))

    def _adapt_lr(self, kl_mean: torch.Tensor) -> None:
        """The adaptive-KL schedule of rsl-rl (x1/1.5 above 2 x desired, x1.5 below half, bounds 1e-5..1e-2), on
        the device."""
        d, lr = self.desired_kl, self._lr_t
        down = torch.clamp(lr / 1.5, min=1e-5)
        up = torch.clamp(lr * 1.5, max=1e-2)
        new = torch.where(kl_mean > 2.0 * d, down, torch.where((kl_mean < 0.5 * d) & (kl_mean > 0.0), up, lr))
        lr.copy_(new)

    # ----------------------------------------------------------------------------------- rollout
    @property
    def history_iteration(self) -> bool:
        """This iteration's rollout acts with the history latent and trains the history encoder."""
        return self.iteration % self.dagger_update_freq == 0

    @property
    def priv_reg_coef(self) -> float:
        return priv_reg_coef(self.counter, self.priv_reg_coef_schedule)

    def process_env_step(self, obs, rewards, dones, extras) -> None:
        super().process_env_step(obs, rewards, dones, extras)
        if self.storage.step == self.storage.num_transitions_per_env and torch.device(self.device).type == "cuda":
            # one wait per iteration, after the last env step: the runner's collection time then includes the GPU
            # work of the rollout instead of handing it to the update's time
            torch.cuda.synchronize(self.device)

    def act(self, obs):
        self._raw_actor.hist_encoding = self.history_iteration
        self._raw_actor.use_estimator = self.act_with_estimate
        return super().act(obs)

    # ----------------------------------------------------------------------------------- update
    def _begin_update(self) -> tuple[float, bool]:
        """(ROA coefficient, whether this is a history iteration) of the update about to run; the coefficient goes
        to its device value, and ``update_with_true_state`` switches the actor to the true velocity and latent."""
        if self.update_with_true_state:
            self._raw_actor.hist_encoding, self._raw_actor.use_estimator = False, False
        coef = self.priv_reg_coef
        self._coef_t.fill_(coef)
        return coef, self.history_iteration

    def update(self) -> dict[str, float]:
        if self.separate_extra_pass:
            return self._update_two_passes()
        coef, train_hist = self._begin_update()
        if self._graphs is not None:
            sums, num = self._graphs.run(train_hist)
        else:
            sums, num = torch.zeros(7, device=self.device), 0
            for batch in self.storage.mini_batch_generator(self.num_mini_batches, self.num_learning_epochs):
                sums += self._minibatch_step(batch.observations, batch.actions, batch.values, batch.returns,
                                             batch.old_actions_log_prob, batch.advantages,
                                             batch.old_distribution_params, train_hist, set_to_none=True)
                num += 1
        self.counter += 2 if train_hist else 1
        return self._finish_update(sums, num, coef, train_hist)

    def _minibatch_step(self, obs, actions, values_old, returns, old_log_prob, advantages, old_params,
                        train_hist: bool, set_to_none: bool, extra_losses: bool = True) -> torch.Tensor:
        """One PPO + ROA + estimator (+ history encoder) gradient step on a minibatch; returns the 7 logged values
        [value, surrogate, entropy, priv_reg, kl, estimator, history] as a device tensor. No host reads, no
        data-dependent branches: the same function is replayed as a CUDA graph (``graph_update``). Without
        ``extra_losses`` only the PPO and ROA terms are stepped (the estimator and history encoder stay put)."""
        actor = self._raw_actor
        adv = advantages.squeeze(-1)
        if self.normalize_advantage_per_mini_batch:
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        amp = dict(device_type=torch.device(self.device).type, enabled=self.use_mixed_precision, dtype=torch.bfloat16)
        with torch.autocast(**amp):
            s = actor.split(obs)
            estimate = actor.estimator(s["proprio"])
            z_priv = actor.priv_encoder(s["priv_latent"])
            z_hist = actor.history_encoder(s["history"])
            actor.act_from_latent(actor.latent_from_parts(s, estimate, z_hist, z_priv))
            log_prob = actor.get_output_log_prob(actions)
            values = self.critic(obs)
            dist_params = tuple(actor.output_distribution_params)
            entropy = actor.output_entropy
            priv_reg = torch.linalg.vector_norm(z_priv - z_hist.detach(), dim=-1).mean()
            est_loss = (estimate.float() - s["priv_explicit"].float()).pow(2).mean()
            hist_loss = torch.linalg.vector_norm(z_priv.detach() - z_hist, dim=-1).mean()
        with torch.no_grad():
            kl_mean = actor.get_kl_divergence(old_params, dist_params).mean()
            if self.is_multi_gpu:
                torch.distributed.all_reduce(kl_mean, op=torch.distributed.ReduceOp.SUM)
                kl_mean /= self.gpu_world_size
            if self.desired_kl is not None and self.schedule == "adaptive":
                self._adapt_lr(kl_mean)
        ratio = torch.exp(log_prob - old_log_prob.squeeze(-1))
        surrogate = torch.max(-adv * ratio, -adv * torch.clamp(ratio, 1.0 - self.clip_param, 1.0 + self.clip_param))
        surrogate_loss = surrogate.mean()
        if self.use_clipped_value_loss:
            v_clipped = values_old + (values - values_old).clamp(-self.clip_param, self.clip_param)
            value_loss = torch.max((values - returns).pow(2), (v_clipped - returns).pow(2)).mean()
        else:
            value_loss = (returns - values).pow(2).mean()
        # the three losses touch disjoint parameters (the estimate and the history latent enter the PPO and ROA
        # terms detached), so one backward serves the three optimizers
        loss = surrogate_loss + self.value_loss_coef * value_loss - self.entropy_coef * entropy.mean() \
            + self._coef_t * priv_reg
        if extra_losses:
            loss = loss + est_loss + (hist_loss if train_hist else 0.0)
        ppo_params, est_params, hist_params = self._groups
        for opt in (self.optimizer, self.estimator_optimizer, self.history_optimizer):
            opt.zero_grad(set_to_none=set_to_none)
        loss.backward()
        if self.is_multi_gpu:
            self.reduce_parameters()  # every actor and critic gradient, the estimator's and history's included
        nn.utils.clip_grad_norm_(ppo_params["actor"], self.max_grad_norm)
        nn.utils.clip_grad_norm_(ppo_params["critic"], self.max_grad_norm)
        self.optimizer.step()
        if extra_losses:
            nn.utils.clip_grad_norm_(est_params, self.extra_grad_clip)
            self.estimator_optimizer.step()
        if extra_losses and train_hist:
            nn.utils.clip_grad_norm_(hist_params, self.extra_grad_clip)
            self.history_optimizer.step()
        return torch.stack([value_loss.detach(), surrogate_loss.detach(), entropy.mean().detach(), priv_reg.detach(),
                            kl_mean, est_loss.detach(), hist_loss.detach()]).float()

    def _param_groups(self):
        actor = self._raw_actor
        extra = {id(p) for m in (actor.history_encoder, actor.estimator) for p in m.parameters()}
        ppo = {"actor": [p for p in actor.parameters() if id(p) not in extra],
               "critic": list(self._raw_critic.parameters())}
        return ppo, list(actor.estimator.parameters()), list(actor.history_encoder.parameters())

    def _finish_update(self, sums: torch.Tensor, num: int, coef: float, train_hist: bool) -> dict[str, float]:
        obs = self.storage.observations.flatten(0, 1)
        for model in (self._raw_actor, self._raw_critic):
            norm = model.obs_normalizer
            std = getattr(norm, "_std", None)
            model.update_normalization(obs)
            if std is not None and norm._std is not std:  # rsl-rl rebinds _std: keep the tensor graphs captured
                std.copy_(norm._std)
                norm._std = std
        means = (sums / max(num, 1)).tolist()  # the one host read of the update
        self.storage.clear()
        self.iteration += 1
        out = {"value": means[0], "surrogate": means[1], "entropy": means[2], "priv_reg": means[3],
               "priv_reg_weighted": coef * means[3], "priv_reg_coef": coef, "kl": means[4], "estimator": means[5]}
        if train_hist:
            out["history_encoder"] = means[6]
        return out

    def _update_two_passes(self) -> dict[str, float]:
        """The PPO epochs with the estimator and history encoder frozen, then their own pass over as many
        minibatches (``separate_extra_pass=True``; the actor's inputs stay fixed during the PPO epochs)."""
        coef, train_hist = self._begin_update()
        sums, num = torch.zeros(7, device=self.device), 0
        for batch in self.storage.mini_batch_generator(self.num_mini_batches, self.num_learning_epochs):
            sums += self._minibatch_step(batch.observations, batch.actions, batch.values, batch.returns,
                                         batch.old_actions_log_prob, batch.advantages, batch.old_distribution_params,
                                         train_hist, set_to_none=True, extra_losses=False)
            num += 1
        self.counter += 1
        est, hist = self._update_estimator_and_history()
        sums[5] = est * max(num, 1)
        sums[6] = hist * max(num, 1)
        return self._finish_update(sums, num, coef, train_hist)

    def _update_estimator_and_history(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Estimator regression on as many minibatches as the PPO update used, and on history iterations the
        history encoder's regression to the (fixed) privileged latent."""
        actor = self._raw_actor
        train_hist = self.history_iteration
        est_sum = torch.zeros((), device=self.device)
        hist_sum = torch.zeros((), device=self.device)
        num = 0
        est_params = list(actor.estimator.parameters())
        hist_params = list(actor.history_encoder.parameters())
        for batch in self.storage.mini_batch_generator(self.num_mini_batches, self.num_learning_epochs):
            s = actor.split(batch.observations)
            est_loss = (actor.estimator(s["proprio"]) - s["priv_explicit"]).pow(2).mean()
            loss = est_loss
            if train_hist:
                with torch.no_grad():
                    z_priv = actor.priv_encoder(s["priv_latent"])
                hist_loss = torch.linalg.vector_norm(z_priv - actor.history_encoder(s["history"]), dim=-1).mean()
                loss = loss + hist_loss
                hist_sum += hist_loss.detach()
            self.estimator_optimizer.zero_grad(set_to_none=True)
            self.history_optimizer.zero_grad(set_to_none=True)
            loss.backward()
            if self.is_multi_gpu:
                reduce_gradients_in_buckets(est_params + (hist_params if train_hist else []), self.gpu_world_size,
                                            self.grad_reduce_bucket_mb)
            nn.utils.clip_grad_norm_(est_params, self.extra_grad_clip)
            self.estimator_optimizer.step()
            if train_hist:
                nn.utils.clip_grad_norm_(hist_params, self.extra_grad_clip)
                self.history_optimizer.step()
            est_sum += est_loss.detach()
            num += 1
        if train_hist:
            self.counter += 1
        return est_sum / max(num, 1), hist_sum / max(num, 1)

    # ----------------------------------------------------------------------------------- checkpoint
    def save(self) -> dict:
        saved = super().save()
        saved["estimator_optimizer_state_dict"] = self.estimator_optimizer.state_dict()
        saved["history_optimizer_state_dict"] = self.history_optimizer.state_dict()
        saved["roa_state"] = {"counter": int(self.counter), "iteration": int(self.iteration),
                              "learning_rate": float(self.learning_rate)}
        return saved

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        out = super().load(loaded_dict, load_cfg, strict)
        if load_cfg is None or load_cfg.get("optimizer"):
            self.estimator_optimizer.load_state_dict(loaded_dict["estimator_optimizer_state_dict"])
            self.history_optimizer.load_state_dict(loaded_dict["history_optimizer_state_dict"])
            # the loaded param group holds a new lr tensor: alias it again as the schedule's device value
            lr = torch.tensor(float(loaded_dict["roa_state"]["learning_rate"]), device=self.device)
            self._lr_t = lr
            for group in self.optimizer.param_groups:
                group["lr"] = lr
        if load_cfg is None or load_cfg.get("iteration"):
            st = loaded_dict["roa_state"]
            self.counter, self.iteration = int(st["counter"]), int(st["iteration"])
        return out
