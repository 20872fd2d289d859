"""The Extreme Parkour depth student as an rsl-rl 5.5.1 model, and its deployable form.

Architecture of the reference (Cheng et al. 2023, https://arxiv.org/abs/2309.14341; code
https://github.com/chengxuxin/extreme-parkour, ``DepthOnlyFCBackbone58x87``, ``RecurrentDepthBackbone``), ELU unless
noted:

- depth backbone for a 58 x 87 frame: Conv2d(1->32, 5x5) [32, 54, 83], MaxPool2d(2, 2) [32, 27, 41], ELU,
  Conv2d(32->64, 3x3) [64, 25, 39], ELU, flatten 62400 -> 128 -> 32, ELU output;
- combination: [backbone 32 | proprio 53 with the heading columns 6:8 zeroed] -> 128 -> 32 (``encoder_proprio``
  can zero more of the proprio: below);
- GRU(32 -> hidden 512), one step per new frame;
- output Linear(512, 34) + tanh: ``[:32]`` the depth latent (in place of the teacher's 32-d tanh scan latent),
  ``1.5 * [32:34]`` the predicted (delta_yaw, delta_next_yaw), so +-1.5 rad;
- the actor: a copy of the teacher's (``ParkourActor``: its ``mlp``, history encoder, estimator and observation
  normalizer statistics), fed [proprio with the chosen heading | depth latent | estimated priv_explicit | history
  latent]. The estimator's output is detached (it stays the teacher's); the history encoder and the MLP train.

The depth encoder and the GRU run only on the observations that carry a new frame (every 5th step, 10 Hz); on the
others the latent and heading of the last frame are held (they are part of the hidden state). The algorithm passes
that host-side fact as ``frame_hint`` (``distill.py``: all envs share the cadence, so no device read); without a
hint the model reads the ``depth_fresh`` group per env (a masked update; the exported module does the same).

GRU state on episode ends (``reset_on_done``): the reference never resets it (it only detaches once per
iteration), so a new episode starts from the memory of the previous one; ``reset_on_done=False`` (the default)
keeps that. ``True`` zeroes the GRU state and the held latent of the envs that ended. Both are tested.

Heading fed to the actor (``heading``), with the prediction detached:
- ``mts``: the prediction where ``|pred - oracle| < 0.6`` rad on delta_yaw, else the oracle (the paper; the
  threshold is ``mts_threshold_rad``: larger, the student steers by its own prediction in more of its training);
- ``mts-code``: the prediction where the oracle ``delta_yaw < 0.6`` (signed; the reference code's rule);
- ``both``: always the prediction (what the exported policy does); ``mask``: zeros; ``oracle``: the waypoints'.
The rule is decided per env and applied to both columns.

``encoder_proprio``, the proprio columns the depth encoder sees (the heading never): ``all`` (the reference),
``no_yaw_rate`` (not the body yaw rate, column 2), ``attitude`` (only roll and pitch, columns 3:5, which set how the
camera looks at the ground). Seeing the body, a student can learn the heading from its own turning and gait instead
of from the camera (the teacher turns toward the waypoint, so in the labelled data turning left and a waypoint to
the left go together); steering by that prediction feeds the turn back into itself. ``benchmarks/heading_probe.py``
measures what a student's prediction is read from. The actor still reads the full proprio and history.
"""

from __future__ import annotations

import copy

import torch
from rsl_rl.models import MLPModel
from torch import nn

from xp_engine.contract import (
    ANG_VEL,
    DEPTH,
    DEPTH_FRESH,
    HEADING,
    HISTORY_LEN,
    POLICY,
    PRIV_EXPLICIT_DIM,
    PROPRIO_DIM,
    ROLL_PITCH,
    teacher_contract,
)
from xp_engine.learning.teacher import _mlp

DEPTH_SHAPE = (1, 58, 87)
"""The frame the backbone is built for: 1 channel, 58 x 87 (the reference's DepthOnlyFCBackbone58x87); the env's
``depth`` group (``DepthCameraCfg.out_size``) must match it."""
HEADING_COLS = (HEADING.start, HEADING.stop)
"""Proprio columns of (delta_yaw, delta_next_yaw)."""
POLICY_DIM = teacher_contract()[POLICY].width
"""Columns of the ``policy`` group: proprio then history."""
HEADING_MODES = ("mts", "mts-code", "both", "mask", "oracle")
MTS_THRESHOLD_RAD = 0.6
YAW_SCALE_RAD = 1.5
YAW_RATE_COL = ANG_VEL.start + 2
"""Proprio column of the body yaw rate (z of the body angular velocity)."""
ENCODER_PROPRIO = ("all", "no_yaw_rate", "attitude")
LATENT_DIM = 32
GRU_HIDDEN = 512
STUDENT_OBS_GROUPS = (POLICY, DEPTH, DEPTH_FRESH)


class DepthBackbone58x87(nn.Module):
    """The reference's DepthOnlyFCBackbone58x87: [B, 1, 58, 87] -> [B, 32]."""

    def __init__(self, latent_dim: int = LATENT_DIM):
        super().__init__()
        self.conv = nn.Sequential(nn.Conv2d(1, 32, kernel_size=5), nn.MaxPool2d(2, 2), nn.ELU(),
                                  nn.Conv2d(32, 64, kernel_size=3), nn.ELU(), nn.Flatten())
        self.fc = nn.Sequential(nn.Linear(64 * 25 * 39, 128), nn.ELU(), nn.Linear(128, latent_dim), nn.ELU())

    def forward(self, depth: torch.Tensor) -> torch.Tensor:
        return self.fc(self.conv(depth))


class DepthEncoder(nn.Module):
    """Backbone + combination MLP + GRU + tanh head (the reference's RecurrentDepthBackbone), one GRU step.

    ``forward(depth [B,1,58,87], proprio_zeroed [B,53], h [1,B,512]) -> (out [B,34] in (-1, 1), h' [1,B,512])``.
    """

    def __init__(self, proprio_dim: int = PROPRIO_DIM, latent_dim: int = LATENT_DIM, hidden: int = GRU_HIDDEN):
        super().__init__()
        self.backbone = DepthBackbone58x87(latent_dim)
        self.combination = _mlp([latent_dim + proprio_dim, 128, latent_dim], None)
        self.gru = nn.GRU(latent_dim, hidden, num_layers=1, batch_first=True)
        self.head = nn.Sequential(nn.Linear(hidden, latent_dim + 2), nn.Tanh())

    def forward(self, depth: torch.Tensor, proprio_zeroed: torch.Tensor, h: torch.Tensor):
        x = self.combination(torch.cat([self.backbone(depth), proprio_zeroed], dim=-1))
        y, h_new = self.gru(x.unsqueeze(1), h)
        return self.head(y[:, 0]), h_new


def encoder_keep_mask(encoder_proprio: str = "all") -> torch.Tensor:
    """[PROPRIO_DIM] of 1.0 / 0.0: the proprio columns the depth encoder sees under ``encoder_proprio`` (module
    doc; the heading never)."""
    if encoder_proprio not in ENCODER_PROPRIO:
        raise ValueError(f"encoder_proprio must be one of {ENCODER_PROPRIO}, got {encoder_proprio!r}")
    keep = torch.ones(PROPRIO_DIM)
    if encoder_proprio == "attitude":
        keep.zero_()
        keep[ROLL_PITCH] = 1.0
    keep[HEADING_COLS[0]:HEADING_COLS[1]] = 0.0
    if encoder_proprio == "no_yaw_rate":
        keep[YAW_RATE_COL] = 0.0
    return keep


def encoder_proprio_of(keep: torch.Tensor) -> str:
    """The ``encoder_proprio`` whose mask is ``keep`` [PROPRIO_DIM]; ValueError for any other mask."""
    for mode in ENCODER_PROPRIO:
        if keep.shape == (PROPRIO_DIM,) and torch.equal(keep.float(), encoder_keep_mask(mode)):
            return mode
    raise ValueError("the depth encoder's input mask is not one this version builds")


def heading_fed(mode: str, pred: torch.Tensor, oracle: torch.Tensor,
                threshold_rad: float = MTS_THRESHOLD_RAD) -> torch.Tensor:
    """The (delta_yaw, delta_next_yaw) [N, 2] the actor is fed under ``mode`` (module doc); ``pred`` detached;
    ``threshold_rad``: the MTS rules' threshold (0.6 rad, the paper's and the reference code's)."""
    if mode == "oracle":
        return oracle
    if mode == "mask":
        return torch.zeros_like(oracle)
    if mode == "both":
        return pred
    if mode == "mts":
        ok = (pred[:, :1] - oracle[:, :1]).abs() < threshold_rad
    elif mode == "mts-code":
        ok = oracle[:, :1] < threshold_rad
    else:
        raise ValueError(f"heading mode must be one of {HEADING_MODES}, got {mode!r}")
    return torch.where(ok, pred, oracle)


class DepthStudent(MLPModel):
    """The depth student (module doc) as an rsl-rl ``MLPModel`` subclass; ``self.mlp`` is the teacher's backbone.

    Hidden state (opaque to rsl-rl's Distillation): ``(h [1, N, 512], held [N, 34])``, the GRU state and the last
    head output (depth latent and heading / 1.5).
    """

    is_recurrent = True

    def __init__(self, obs, obs_groups, obs_set, output_dim, hidden_dims=(512, 256, 128), activation="elu",
                 obs_normalization=False, distribution_cfg=None, *, heading="mts", reset_on_done=False,
                 encoder_proprio="all", mts_threshold_rad=MTS_THRESHOLD_RAD, history_latent_dim=20,
                 estimator_dims=(128, 64)):
        if heading not in HEADING_MODES:
            raise ValueError(f"DepthStudent: heading must be one of {HEADING_MODES}, got {heading!r}")
        self.heading = heading
        self.reset_on_done = bool(reset_on_done)
        self.encoder_proprio = str(encoder_proprio)
        self.mts_threshold_rad = float(mts_threshold_rad)
        self.proprio_dim, self.history_len, self.latent_dim = PROPRIO_DIM, HISTORY_LEN, int(history_latent_dim)
        super().__init__(obs, obs_groups, obs_set, output_dim, hidden_dims, activation, False, distribution_cfg)
        from xp_engine.learning.teacher import HistoryEncoder

        self.depth_encoder = DepthEncoder(PROPRIO_DIM, LATENT_DIM, GRU_HIDDEN)
        self.history_encoder = HistoryEncoder(PROPRIO_DIM, HISTORY_LEN, self.latent_dim)
        self.estimator = _mlp([PROPRIO_DIM, *estimator_dims, PRIV_EXPLICIT_DIM], None)
        self.register_buffer("policy_mean", torch.zeros(POLICY_DIM))
        self.register_buffer("policy_scale", torch.ones(POLICY_DIM))
        """The teacher's normalizer statistics of the ``policy`` columns (fixed: the actor was trained on them)."""
        self.register_buffer("encoder_keep", encoder_keep_mask(self.encoder_proprio), persistent=False)
        """[53] 1 / 0 per proprio column the depth encoder sees (``encoder_keep_mask``; set by the config)."""
        self.frame_hint: bool | None = None
        """Set by the algorithm before a call: True/False = every env has / none has a new frame; None = read the
        ``depth_fresh`` group per env."""
        self.hidden: tuple[torch.Tensor, torch.Tensor] | None = None
        self.yaw_pred: torch.Tensor | None = None
        """The predicted heading [N, 2] rad after the last call (held between frames), with its graph."""

    # ------------------------------------------------------------------------------------------ layout
    def _get_obs_dim(self, obs, obs_groups, obs_set):
        groups = list(obs_groups[obs_set])
        if groups != list(STUDENT_OBS_GROUPS):
            raise ValueError(f"DepthStudent: obs_groups['{obs_set}'] must be {list(STUDENT_OBS_GROUPS)}, got {groups}")
        n_pol = POLICY_DIM
        if obs["policy"].shape[-1] != n_pol:
            raise ValueError(f"DepthStudent: group 'policy' has {obs['policy'].shape[-1]} columns, expected {n_pol}")
        if tuple(obs["depth"].shape[1:]) != DEPTH_SHAPE:
            raise ValueError(f"DepthStudent: group 'depth' is {list(obs['depth'].shape[1:])} per env, the depth "
                             f"backbone is built for {list(DEPTH_SHAPE)} (1 x 58 x 87)")
        return groups, n_pol

    def _get_latent_dim(self) -> int:
        return self.proprio_dim + LATENT_DIM + PRIV_EXPLICIT_DIM + self.latent_dim

    # ----------------------------------------------------------------------------------- teacher copy
    @torch.no_grad()
    def init_from_teacher(self, teacher) -> None:
        """Copy the teacher actor's MLP, history encoder, estimator, output std and ``policy`` normalizer
        statistics (in place: optimizer references stay valid)."""
        if not getattr(teacher, "has_scan", False):
            raise ValueError("DepthStudent: the teacher must read scandots (its scan latent is what depth replaces)")
        self.mlp.load_state_dict(teacher.mlp.state_dict())
        self.history_encoder.load_state_dict(teacher.history_encoder.state_dict())
        self.estimator.load_state_dict(teacher.estimator.state_dict())
        n_pol = self.policy_mean.numel()
        if teacher.obs_normalization:
            norm = teacher.obs_normalizer
            self.policy_mean.copy_(norm._mean[0, :n_pol])
            self.policy_scale.copy_(norm._std[0, :n_pol] + norm.eps)
        else:
            self.policy_mean.zero_()
            self.policy_scale.fill_(1.0)

    # ----------------------------------------------------------------------------------- recurrent state
    def _zero_hidden(self, n: int, device) -> tuple[torch.Tensor, torch.Tensor]:
        return (torch.zeros(1, n, GRU_HIDDEN, device=device), torch.zeros(n, LATENT_DIM + 2, device=device))

    def get_hidden_state(self):
        return self.hidden

    def reset(self, dones=None, hidden_state=None) -> None:
        """``dones`` [N]: zero the ended envs' state only with ``reset_on_done`` (the reference never does);
        no arguments: zero everything; ``hidden_state``: restore it."""
        if hidden_state is not None:
            self.hidden = hidden_state
        elif dones is None:
            self.hidden = None
        elif self.reset_on_done and self.hidden is not None:
            keep = (dones.view(-1) == 0)
            h, held = self.hidden
            self.hidden = (h * keep.view(1, -1, 1).to(h.dtype), held * keep.view(-1, 1).to(held.dtype))

    def detach_hidden_state(self, dones=None) -> None:
        """Cut the graph through the hidden state (the algorithm calls it once per iteration)."""
        if self.hidden is not None and dones is None:
            self.hidden = (self.hidden[0].detach(), self.hidden[1].detach())

    def update_normalization(self, obs) -> None:
        """No-op: the actor keeps the teacher's statistics."""

    # ----------------------------------------------------------------------------------------- forward
    def normalize_policy(self, policy: torch.Tensor) -> torch.Tensor:
        return (policy - self.policy_mean) / self.policy_scale

    def get_latent(self, obs, masks=None, hidden_state=None) -> torch.Tensor:
        policy = obs["policy"]
        n = policy.shape[0]
        if self.hidden is None or self.hidden[0].shape[1] != n:
            self.hidden = self._zero_hidden(n, policy.device)
        h, held = self.hidden
        hint = self.frame_hint
        x = self.normalize_policy(policy)
        if hint is None or hint:
            prop0 = x[:, :PROPRIO_DIM] * self.encoder_keep
            out, h_new = self.depth_encoder(obs["depth"], prop0, h)
            if hint is None:
                fresh = obs["depth_fresh"].view(-1) > 0.5
                out = torch.where(fresh.view(-1, 1), out, held)
                h_new = torch.where(fresh.view(1, -1, 1), h_new, h)
            h, held = h_new, out
            self.hidden = (h, held)
        self.yaw_pred = YAW_SCALE_RAD * held[:, LATENT_DIM:]
        depth_latent = held[:, :LATENT_DIM]
        a, b = HEADING_COLS
        fed = heading_fed(self.heading, self.yaw_pred.detach(), policy[:, a:b], self.mts_threshold_rad)
        proprio_raw = torch.cat([policy[:, :a], fed, policy[:, b:PROPRIO_DIM]], dim=-1)
        proprio = (proprio_raw - self.policy_mean[:PROPRIO_DIM]) / self.policy_scale[:PROPRIO_DIM]
        history = x[:, PROPRIO_DIM:].reshape(n, HISTORY_LEN, PROPRIO_DIM)
        pe = self.estimator(proprio).detach()
        return torch.cat([proprio, depth_latent, pe, self.history_encoder(history)], dim=-1)

    # ------------------------------------------------------------------------------------------ export
    def as_jit(self) -> nn.Module:
        return DeployableStudent(self)

    def as_onnx(self, verbose: bool = False) -> nn.Module:
        return DeployableStudent(self)


HIDDEN_DIM = GRU_HIDDEN + LATENT_DIM + 2
"""Width of the exported hidden state: GRU state 512 | held depth latent 32 | held heading / 1.5 (2)."""


class DeployableStudent(nn.Module):
    """The student as a robot runs it: depth encoder + GRU + actor + estimator + history encoder.

    ``forward(depth [B,1,58,87], policy [B,583], hidden [B,546], fresh [B,1]) -> (actions [B,12], hidden_out
    [B,546], heading [B,2])``. ``policy`` is proprio (53, its heading columns are ignored) then the 10 x 53 history;
    ``fresh`` is 1 where ``depth`` is a new frame (10 Hz): those rows step the GRU; the others keep their hidden
    state (the encoder still runs on them: pass the last frame). ``hidden`` starts at zeros; feed ``hidden_out``
    back. The heading fed to the actor is always the prediction (``heading``, rad). Batch size free.
    """

    def __init__(self, student: DepthStudent):
        super().__init__()
        s = student
        self.depth_encoder = copy.deepcopy(s.depth_encoder).cpu()
        self.history_encoder = copy.deepcopy(s.history_encoder).cpu()
        self.estimator = copy.deepcopy(s.estimator).cpu()
        self.mlp = copy.deepcopy(s.mlp).cpu()
        self.register_buffer("policy_mean", s.policy_mean.detach().cpu().clone())
        self.register_buffer("policy_scale", s.policy_scale.detach().cpu().clone())
        self.register_buffer("encoder_keep", s.encoder_keep.detach().cpu().clone())
        self.deterministic_output = (s.distribution.as_deterministic_output_module()
                                     if s.distribution is not None else nn.Identity())
        self.proprio_dim, self.history_len, self.gru_hidden = PROPRIO_DIM, HISTORY_LEN, GRU_HIDDEN
        self.latent_dim, self.yaw_scale = LATENT_DIM, YAW_SCALE_RAD

    def forward(self, depth: torch.Tensor, policy: torch.Tensor, hidden: torch.Tensor, fresh: torch.Tensor):
        return self.step(depth, policy, hidden, fresh, False)

    @torch.jit.export
    def step(self, depth: torch.Tensor, policy: torch.Tensor, hidden: torch.Tensor, fresh: torch.Tensor,
             oracle_heading: bool):
        """``forward``; with ``oracle_heading`` the actor is fed ``policy``'s own heading columns 6:8 (the
        waypoints' heading, an evaluation baseline) instead of the prediction, which is still returned."""
        p, g, lat = self.proprio_dim, self.gru_hidden, self.latent_dim
        x = (policy - self.policy_mean) / self.policy_scale
        h = hidden[:, :g].unsqueeze(0).contiguous()
        held = hidden[:, g:]
        prop0 = x[:, :p] * self.encoder_keep
        out, h_new = self.depth_encoder(depth, prop0, h)
        is_new = fresh > 0.5
        held = torch.where(is_new, out, held)
        h_out = torch.where(is_new, h_new[0], h[0])
        yaw = self.yaw_scale * held[:, lat:]
        fed = policy[:, 6:8] if oracle_heading else yaw
        proprio_raw = torch.cat([policy[:, :6], fed, policy[:, 8:p]], dim=-1)
        proprio = (proprio_raw - self.policy_mean[:p]) / self.policy_scale[:p]
        history = x[:, p:].reshape(-1, self.history_len, p)
        latent = torch.cat([proprio, held[:, :lat], self.estimator(proprio), self.history_encoder(history)],
                           dim=-1)
        actions = self.deterministic_output(self.mlp(latent))
        return actions, torch.cat([h_out, held], dim=-1), yaw

    @torch.jit.export
    def reset(self) -> None:
        """The state is an input and an output (``hidden``): nothing is kept here."""
        pass

    def get_dummy_inputs(self):
        return (torch.zeros(1, *DEPTH_SHAPE), torch.zeros(1, POLICY_DIM),
                torch.zeros(1, HIDDEN_DIM), torch.ones(1, 1))

    @property
    def input_names(self) -> list[str]:
        return ["depth", "policy", "hidden", "fresh"]

    @property
    def output_names(self) -> list[str]:
        return ["actions", "hidden_out", "heading"]
