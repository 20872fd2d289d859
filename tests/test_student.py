"""The depth student (issue 18): depth observations, the model, DAgger distillation, CLI, export, bad inputs (CPU)."""

import dataclasses

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from xp_engine import train
from xp_engine.learning.distill import StudentCfg, StudentRunner, student_meta
from xp_engine.learning.runner import read_checkpoint
from xp_engine.learning.student import HIDDEN_DIM, DepthStudent, heading_fed
from xp_engine.train_student import depth_layout
from xp_engine.task import env_cfg as E

STEPS = 10


def _student(heading="mts", reset_on_done=False, n=3, encoder_proprio="all"):
    obs = TensorDict({"policy": torch.randn(n, 583), "depth": torch.rand(n, 1, 58, 87) - 0.5,
                      "depth_fresh": torch.ones(n, 1)}, batch_size=[n])
    cfg = StudentCfg(heading=heading, reset_on_done=reset_on_done, encoder_proprio=encoder_proprio).student_cfg()
    cfg.pop("class_name")
    return DepthStudent(obs, {"student": ["policy", "depth", "depth_fresh"]}, "student", 12, **cfg), obs


# ------------------------------------------------------------------------------------------- model only
def test_heading_modes_feed_what_they_say():
    pred = torch.tensor([[0.1, 0.2], [0.5, -0.3], [1.2, 0.0], [-0.9, 0.4]])
    oracle = torch.tensor([[0.2, 0.1], [1.3, 0.3], [0.5, 0.7], [-0.8, -1.0]])
    assert torch.equal(heading_fed("oracle", pred, oracle), oracle)
    assert torch.equal(heading_fed("mask", pred, oracle), torch.zeros(4, 2))
    assert torch.equal(heading_fed("both", pred, oracle), pred)
    # mts: |pred - oracle| < 0.6 on delta_yaw -> prediction (rows 0, 3), else the oracle (rows 1: 0.8, 2: 0.7)
    assert torch.equal(heading_fed("mts", pred, oracle), torch.stack([pred[0], oracle[1], oracle[2], pred[3]]))
    # mts-code: oracle delta_yaw < 0.6 (signed) -> prediction (rows 0, 2, 3)
    assert torch.equal(heading_fed("mts-code", pred, oracle), torch.stack([pred[0], oracle[1], pred[2], pred[3]]))
    # a larger threshold: row 2 (0.7 off) passes at 0.75 rad, row 1 (0.8 off) not; infinite is "both", 0 the oracle
    assert torch.equal(heading_fed("mts", pred, oracle, 0.75), torch.stack([pred[0], oracle[1], pred[2], pred[3]]))
    assert torch.equal(heading_fed("mts", pred, oracle, float("inf")), pred)
    assert torch.equal(heading_fed("mts", pred, oracle, 0.0), oracle)
    with pytest.raises(ValueError):
        heading_fed("bogus", pred, oracle)


@pytest.mark.parametrize("mode", ["mts", "mts-code", "both", "mask", "oracle"])
def test_student_policy_input_carries_the_mode_heading(mode):
    """A held (constructed) prediction, no new frame: the actor's proprio columns 6:8 are what the mode says."""
    s, obs = _student(mode)
    pred = torch.tensor([[0.3, -0.2], [0.9, 0.1], [-1.2, 0.6]])
    held = torch.zeros(3, 34)
    held[:, 32:] = pred / 1.5
    s.reset(hidden_state=(torch.zeros(1, 3, 512), held))
    obs["policy"][:, 6:8] = torch.tensor([[0.5, 0.0], [0.1, 0.2], [1.0, 0.6]])
    s.frame_hint = False
    with torch.no_grad():
        latent = s.get_latent(obs)
    fed = latent[:, 6:8] * s.policy_scale[6:8] + s.policy_mean[6:8]
    expect = heading_fed(mode, pred, obs["policy"][:, 6:8])
    assert torch.allclose(fed, expect, atol=1e-5)
    assert torch.allclose(s.yaw_pred, pred, atol=1e-6)
    assert torch.equal(latent[:, 53:85], held[:, :32])  # the held depth latent in the scan-latent slots


def test_gru_runs_only_on_fresh_frames_and_reset_decision():
    s, obs = _student("both", reset_on_done=False)
    with torch.no_grad():
        s.frame_hint = True
        s(obs)
        h1 = s.get_hidden_state()
        s.frame_hint = False
        obs2 = obs.clone()
        obs2["depth"] = torch.rand(3, 1, 58, 87) - 0.5
        s(obs2)
        assert s.get_hidden_state()[0] is h1[0]  # held: no GRU step without a new frame
        # per-env masked update without a hint: only the fresh rows step
        obs2["depth_fresh"] = torch.tensor([[1.0], [0.0], [1.0]])
        s.frame_hint = None
        s(obs2)
        h2 = s.get_hidden_state()
        assert torch.equal(h2[0][:, 1], h1[0][:, 1]) and not torch.equal(h2[0][:, 0], h1[0][:, 0])
        # the decision: the reference never resets the GRU on episode ends (default) ...
        s.reset(torch.tensor([1, 0, 0]))
        assert torch.equal(s.get_hidden_state()[0], h2[0])
        # ... reset_on_done=True zeroes the ended envs only
        s.reset_on_done = True
        s.reset(torch.tensor([1, 0, 0]))
        h3, held3 = s.get_hidden_state()
        assert torch.all(h3[:, 0] == 0) and torch.all(held3[0] == 0) and torch.equal(h3[:, 1:], h2[0][:, 1:])


def test_bad_depth_resolution_is_rejected_by_the_model():
    obs = TensorDict({"policy": torch.zeros(2, 583), "depth": torch.zeros(2, 1, 60, 106),
                      "depth_fresh": torch.ones(2, 1)}, batch_size=[2])
    with pytest.raises(ValueError, match="58 x 87"):
        DepthStudent(obs, {"student": ["policy", "depth", "depth_fresh"]}, "student", 12)


def test_teacher_input_order_is_explicit():
    cfg = StudentCfg().to_rsl_rl()
    assert cfg["obs_groups"]["teacher"] == ["policy", "scandots", "privileged"]
    assert cfg["teacher"]["hist_encoding"] is True
    assert cfg["student"]["distribution_cfg"]["learn_std"] is False
    assert E.smoke().depth is None and E.parkour_teacher(num_envs=1).depth is None  # the teacher pays nothing


@pytest.mark.parametrize("oracle", [False, True])
def test_export_step_feeds_the_prediction_or_the_oracle_heading(oracle):
    """The export's ``step(..., oracle_heading)`` acts as the student in mode ``oracle`` (waypoint heading) or
    ``both`` (its prediction, what ``forward`` runs), and returns the prediction either way."""
    from xp_engine.learning.student import DeployableStudent

    torch.manual_seed(3)
    s, obs = _student("oracle" if oracle else "both")
    obs["policy"][:, 6:8] = torch.tensor([[0.4, -0.1], [-0.7, 0.2], [1.1, 0.5]])
    jit = torch.jit.script(DeployableStudent(s).eval())
    with torch.no_grad():
        s.reset()
        s.frame_hint = True
        ref = s(obs)
        a, _, yaw = jit.step(obs["depth"], obs["policy"], torch.zeros(3, HIDDEN_DIM), obs["depth_fresh"], oracle)
        a_fwd, _, _ = jit(obs["depth"], obs["policy"], torch.zeros(3, HIDDEN_DIM), obs["depth_fresh"])
    assert torch.allclose(a, ref, atol=1e-5)
    assert torch.allclose(yaw, s.yaw_pred, atol=1e-6)
    assert torch.allclose(a, a_fwd, atol=1e-6) != oracle  # forward is the prediction's


@pytest.mark.parametrize("mode", ["all", "no_yaw_rate", "attitude"])
def test_encoder_proprio_hides_the_turn_from_the_heading_only(mode):
    """Under ``encoder_proprio`` no_yaw_rate / attitude the predicted heading does not move with the body yaw rate
    (proprio column 2), and the export computes the same; the actor still reads it. Under all (the reference), the
    prediction moves. attitude keeps roll and pitch (3:5) only."""
    from xp_engine.learning.student import YAW_RATE_COL, DeployableStudent, encoder_proprio_of

    torch.manual_seed(5)
    s, obs = _student("both", encoder_proprio=mode)
    blind = mode != "all"
    assert YAW_RATE_COL == 2 and float(s.encoder_keep[YAW_RATE_COL]) == (0.0 if blind else 1.0)
    assert float(s.encoder_keep[6:8].abs().sum()) == 0.0  # the heading columns never reach the encoder
    seen = s.encoder_keep.nonzero().view(-1).tolist()
    assert {"all": len(seen) == 51, "no_yaw_rate": len(seen) == 50, "attitude": seen == [3, 4]}[mode]
    assert encoder_proprio_of(s.encoder_keep) == mode
    jit = torch.jit.script(DeployableStudent(s).eval())
    outs = []
    for yaw_rate in (-1.0, 1.0):
        o = obs.clone()
        o["policy"][:, YAW_RATE_COL] = yaw_rate
        with torch.no_grad():
            s.reset()
            s.frame_hint = True
            actions = s(o)
            a_jit, _, yaw_jit = jit(o["depth"], o["policy"], torch.zeros(3, HIDDEN_DIM), o["depth_fresh"])
        assert torch.allclose(a_jit, actions, atol=1e-5) and torch.allclose(yaw_jit, s.yaw_pred, atol=1e-6)
        outs.append((actions, s.yaw_pred.clone()))
    heading_moved = not torch.allclose(outs[0][1], outs[1][1], atol=1e-7)
    assert heading_moved != blind
    assert not torch.allclose(outs[0][0], outs[1][0], atol=1e-6)  # the actor sees the yaw rate either way


# ------------------------------------------------------------------------------------------- on the env
@pytest.fixture(scope="module")
def rollout(smoke_teacher_ckpt):
    """A StudentRunner on smoke_student (2 envs) with the teacher loaded, one rollout of STEPS steps driven like
    rsl-rl's loop; records what the student acted on and the teacher's labels, step by step."""
    from xp_engine.task.env import ParkourEnv

    env_cfg = E.smoke_student(num_envs=2, device="cpu")
    env = ParkourEnv(env_cfg)
    cfg = StudentCfg(num_steps_per_env=STEPS, heading="mts")
    meta = student_meta({**train.expected_obs_layout(env_cfg), **depth_layout(env_cfg)}, cfg, "smoke_student", "smoke")
    runner = StudentRunner(env, cfg, log_dir=None, device="cpu", meta=meta)
    runner.load_teacher(read_checkpoint(smoke_teacher_ckpt))
    alg = runner.alg
    alg.train_mode()
    seen, labels, fresh_host, counters = [], [], [], []
    obs = env.get_observations()
    with torch.inference_mode():
        for _ in range(STEPS):
            seen.append(obs.clone())
            labels.append(alg.teacher(obs).clone())
            fresh_host.append(env._depth.fresh)
            actions = alg.act(obs)
            obs, rew, dones, extras = env.step(actions)
            counters.append(env.common_step_counter)
            alg.process_env_step(obs, rew, dones, extras)
    return runner, seen, labels, fresh_host, counters


def test_stored_inputs_and_labels_are_those_of_their_step(rollout):
    runner, seen, labels, fresh_host, counters = rollout
    st = runner.alg.storage
    assert st.step == STEPS
    for t in range(STEPS):
        for key in ("policy", "scandots", "privileged", "depth", "depth_fresh"):
            assert torch.equal(st.observations[key][t], seen[t][key]), (t, key)
        assert torch.equal(st.privileged_actions[t], labels[t]), t
    # a new frame on the first obs and every 5th step after, exactly the host flags the student used
    assert fresh_host == [True] + [c % 5 == 0 for c in counters[:-1]]
    assert [bool(seen[t]["depth_fresh"].all()) for t in range(STEPS)] == fresh_host
    assert [bool(seen[t]["depth_fresh"].any()) for t in range(STEPS)] == fresh_host
    assert runner.alg._fresh_log == fresh_host
    # the depth group holds the previous frame between refreshes, in [-0.5, 0.5]
    d = torch.stack([s["depth"] for s in seen])
    assert d.shape == (STEPS, 2, 1, 58, 87) and float(d.min()) >= -0.5 - 1e-6 and float(d.max()) <= 0.5 + 1e-6
    for t in range(1, STEPS):
        if not fresh_host[t]:
            assert torch.equal(d[t], d[t - 1]), t


def test_replay_reproduces_the_rollout_and_exports_match(rollout, tmp_path):
    """The replay (with gradients) computes the actions the student took (up to its tiny std); the TorchScript
    and ONNX exports match PyTorch on the recorded inputs, step by step with the hidden state passed along."""
    import onnxruntime as ort

    from xp_engine.learning.export import export_deployable

    runner, seen, labels, fresh_host, _ = rollout
    alg = runner.alg
    st = alg.storage
    student = alg.get_policy()
    # the replay's deterministic actions vs the sampled ones (std 1e-3)
    saved = student.get_hidden_state()
    h0 = alg._h0
    student.reset(hidden_state=(h0[0].clone(), h0[1].clone())) if h0 is not None else student.reset()
    with torch.no_grad():
        for t in range(STEPS):
            student.frame_hint = fresh_host[t]
            a = student(st.observations[t])
            assert torch.allclose(a, st.actions[t], atol=1e-2), t
    student.frame_hint = None
    out = export_deployable(student, str(tmp_path))
    assert "onnx" in out, out
    jit = torch.jit.load(out["torchscript"])
    sess = ort.InferenceSession(out["onnx"])
    heading = student.heading
    student.heading = "both"  # the export always feeds the prediction
    try:
        student.reset()
        h_jit = torch.zeros(2, HIDDEN_DIM)
        h_onnx = np.zeros((2, HIDDEN_DIM), np.float32)
        with torch.no_grad():
            for t in range(STEPS):
                obs = seen[t]
                ref = student(obs)
                a_j, h_jit, y_j = jit(obs["depth"], obs["policy"], h_jit, obs["depth_fresh"])
                a_o, h_onnx, y_o = sess.run(None, {"depth": obs["depth"].numpy(), "policy": obs["policy"].numpy(),
                                                   "hidden": h_onnx, "fresh": obs["depth_fresh"].numpy()})
                assert torch.allclose(a_j, ref, atol=1e-5), t
                assert np.allclose(a_o, ref.numpy(), atol=1e-4), t
                assert torch.allclose(y_j, student.yaw_pred, atol=1e-5)
        # batch size free: one row alone gives the same as in the batch
        with torch.no_grad():
            a1, _, _ = jit(seen[0]["depth"][:1], seen[0]["policy"][:1], torch.zeros(1, HIDDEN_DIM),
                           seen[0]["depth_fresh"][:1])
            a2, _, _ = jit(seen[0]["depth"], seen[0]["policy"], torch.zeros(2, HIDDEN_DIM), seen[0]["depth_fresh"])
        assert torch.allclose(a1, a2[:1], atol=1e-5)
    finally:
        student.heading = heading
        student.reset(hidden_state=saved)


def test_loss_falls_on_a_fixed_batch(rollout):
    runner = rollout[0]
    alg = runner.alg
    for group in alg.optimizer.param_groups:  # a fixed batch of 20 samples: a smaller step than the run's 1e-3
        group["lr"] = 1e-4
    losses = []
    for _ in range(12):
        loss = alg.update()  # clears only the cursor: the same window is replayed from the same start state
        losses.append(loss["action"] + loss["heading"])
    assert all(np.isfinite(losses))
    assert max(losses[-3:]) < losses[0] * 0.8, losses


@pytest.fixture()
def alg_settings(rollout):
    """The rollout's algorithm with its latent / chunk settings and learning rates restored after the test."""
    alg = rollout[0].alg
    saved = (alg.latent_loss_coef, alg.updates_per_window, [g["lr"] for g in alg.optimizer.param_groups])
    yield alg
    alg.latent_loss_coef, alg.updates_per_window = saved[0], saved[1]
    for g, lr in zip(alg.optimizer.param_groups, saved[2]):
        g["lr"] = lr


def test_latent_target_is_the_teacher_scan_latent_the_depth_latent_replaces(rollout, alg_settings):
    """The latent error is the distance, on the frame steps, between the student's depth latent and the teacher's
    scan latent in the same slots of their actors' inputs (columns 53:85), on the stored observations."""
    runner, seen, labels, fresh_host, counters = rollout
    alg = alg_settings
    student, teacher = alg._raw_student, alg._raw_teacher
    st = alg.storage
    alg.latent_loss_coef = 1.0
    def restart():  # the rollout's start state (None: zeros)
        student.reset(hidden_state=(alg._h0[0].clone(), alg._h0[1].clone())) if alg._h0 is not None else student.reset()

    errs = []
    with torch.no_grad():
        restart()
        for t in range(STEPS):
            student.frame_hint = fresh_host[t]
            z_student = student.get_latent(st.observations[t])[:, 53:85]
            z_teacher = teacher.get_latent(st.observations[t])[:, 53:85]
            if fresh_host[t]:
                errs.append(torch.linalg.vector_norm(z_student - z_teacher, dim=-1).mean())
            student.reset(st.dones[t].view(-1))
        student.frame_hint = None
        restart()
        _, _, _, lat = alg.replay_loss(0, STEPS)
    assert len(errs) == sum(fresh_host) >= 2
    assert float(lat) == pytest.approx(float(torch.stack(errs).mean()), rel=1e-5)
    assert float(lat) > 0.0


def test_chunked_update_carries_the_state_and_steps_once_per_chunk(rollout, alg_settings):
    """With the learning rate at 0 the parameters stay, so a window replayed in 2 chunks (state carried on) reports
    the errors of one replay of the whole window; the optimizer steps twice per update."""
    alg = alg_settings
    for g in alg.optimizer.param_groups:
        g["lr"] = 0.0
    first = next(p for p in alg.actor_parameters() if p.requires_grad)
    alg.updates_per_window = 1
    whole = alg.update()
    steps0 = int(alg.optimizer.state[first]["step"])
    alg.updates_per_window = 2
    chunked = alg.update()
    assert int(alg.optimizer.state[first]["step"]) == steps0 + 2
    assert chunked["action"] == pytest.approx(whole["action"], rel=1e-5)
    assert chunked["heading"] == pytest.approx(whole["heading"], rel=1e-5)
    alg.latent_loss_coef = 0.5
    with_latent = alg.update()
    assert with_latent["latent"] > 0.0 and set(with_latent) == {"action", "heading", "latent", "blind_floor"}


def test_frozen_actor_keeps_the_teacher_weights_while_the_depth_encoder_trains(rollout, alg_settings):
    """``freeze_actor_updates``: for that many gradient steps the actor (MLP, history encoder) stays bit-equal to the
    teacher's while the depth encoder moves; the step after, the actor trains too. The count is saved."""
    import copy

    alg = alg_settings
    student = alg._raw_student
    saved_state = copy.deepcopy(student.state_dict())
    saved_opt = copy.deepcopy(alg.optimizer.state_dict())
    saved_counts = (alg.gradient_steps, alg.freeze_actor_updates)
    try:
        alg.updates_per_window, alg.gradient_steps, alg.freeze_actor_updates = 2, 0, 2
        actor0 = [p.detach().clone() for p in alg.actor_parameters()]
        enc0 = [p.detach().clone() for p in student.depth_encoder.parameters()]
        alg.update()  # two chunks: two frozen steps
        assert alg.gradient_steps == 2
        assert all(torch.equal(a, p) for a, p in zip(actor0, alg.actor_parameters()))
        assert any(not torch.equal(a, p) for a, p in zip(enc0, student.depth_encoder.parameters()))
        assert alg.save()["distill_state"]["gradient_steps"] == 2
        alg.update()
        assert any(not torch.equal(a, p) for a, p in zip(actor0, alg.actor_parameters()))
    finally:
        student.load_state_dict(saved_state)
        alg.optimizer.load_state_dict(saved_opt)
        alg.gradient_steps, alg.freeze_actor_updates = saved_counts


def test_blind_floor_is_the_teacher_fed_the_mean_scan_latent(rollout):
    """``blind_floor``: the teacher's action error against its own labels with its scan latent replaced by the
    (running) mean scan latent. For one env the first step's mean is its own latent (floor 0); for two it is the
    error of the teacher fed their mean, computed here by hand; the update reports it."""
    runner, seen, labels, fresh_host, counters = rollout
    alg = runner.alg
    teacher = alg._raw_teacher
    saved = (alg._scan_mean, alg._floor_sum, alg._floor_steps)
    try:
        obs = seen[3]
        with torch.no_grad():
            label = teacher(obs)
            alg._scan_mean, alg._floor_sum, alg._floor_steps = None, None, 0
            assert torch.equal(alg._teacher_labels(obs[:1]), teacher(obs[:1]))  # the labels: the teacher's forward
            assert float(alg._floor_sum) == pytest.approx(0.0, abs=1e-6)
            alg._scan_mean, alg._floor_sum, alg._floor_steps = None, None, 0
            assert torch.equal(alg._teacher_labels(obs), label)
            s = teacher.split(obs)
            scan = teacher.scan_encoder(s["scandots"])
            mean = scan.mean(0, keepdim=True).expand_as(scan)
            blind = teacher.mlp(teacher.backbone_input(s["proprio"], mean, s["priv_explicit"],
                                                       teacher.history_encoder(s["history"])))
            want = float(torch.linalg.vector_norm(blind - label, dim=-1).mean())
        assert want > 1e-3 and float(alg._floor_sum) == pytest.approx(want, rel=1e-5)
        assert alg._floor_steps == 1
    finally:
        alg._scan_mean, alg._floor_sum, alg._floor_steps = saved


def test_student_cfg_refuses_bad_distillation_settings():
    with pytest.raises(ValueError, match="updates_per_window .7. must divide num_steps_per_env .120."):
        StudentCfg(updates_per_window=7)
    with pytest.raises(ValueError, match="StudentCfg.updates_per_window must be an int >= 1"):
        StudentCfg(updates_per_window=0)
    with pytest.raises(ValueError, match="StudentCfg.latent_loss_coef must be a number >= 0"):
        StudentCfg(latent_loss_coef=-1.0)
    with pytest.raises(ValueError, match="latent_loss_coef must be a number >= 0, got nan"):
        StudentCfg(latent_loss_coef=float("nan"))
    with pytest.raises(ValueError, match="StudentCfg.freeze_actor_updates must be an int >= 0, got -1"):
        StudentCfg(freeze_actor_updates=-1)


# ------------------------------------------------------------------------------------------- CLI
def _student_args(tmp, teacher, *extra):
    return ["--student", "--teacher", teacher, "--task", "smoke_student", "--num-envs", "2", "--device", "cpu",
            "--log-dir", tmp, *extra]


def test_two_iteration_run_writes_a_checkpoint_that_resumes(smoke_teacher_ckpt, tmp_path, capsys):
    tmp = str(tmp_path)
    assert train.main(_student_args(tmp, smoke_teacher_ckpt, "--max-iterations", "2", "--run-name", "s",
                                    "--num-steps-per-env", "5")) == 0
    run = tmp_path / "s"
    for name in ("model_1.pt", "curve.png", "curve.json", "config.json", "exported/policy.pt", "exported/policy.onnx",
                 "exported/policy_io.json"):
        assert (run / name).is_file(), name
    ck = torch.load(run / "model_1.pt", weights_only=True)
    assert ck["iter"] == 1 and ck["meta"]["kind"] == "depth_student" and len(ck["curve"]) == 2
    assert ck["meta"]["num_steps_per_env"] == 5  # the window the run trained with
    # a resume with another window is refused (exact resume), one without the flag keeps the run's window
    assert train.main(["--student", "--resume", str(run / "model_1.pt"), "--task", "smoke_student", "--num-envs", "2",
                       "--device", "cpu", "--max-iterations", "1", "--log-dir", tmp, "--num-steps-per-env",
                       "10"]) == 2
    assert not (run / "model_2.pt").exists()
    assert {"action_loss", "heading_error", "goals_reached_frac"} <= set(ck["curve"][-1])
    assert train.main(["--student", "--resume", str(run / "model_1.pt"), "--task", "smoke_student", "--num-envs", "2",
                       "--device", "cpu", "--max-iterations", "1", "--log-dir", tmp, "--no-export"]) == 0
    ck2 = torch.load(run / "model_2.pt", weights_only=True)
    assert ck2["iter"] == 2 and len(ck2["curve"]) == 3 and ck2["meta"]["num_steps_per_env"] == 5
    assert torch.equal(ck2["teacher_state_dict"]["mlp.0.weight"], ck["teacher_state_dict"]["mlp.0.weight"])
    # a student checkpoint whose meta matches but whose tensors do not: refused before the env build, no folder
    sd = ck2["student_state_dict"]
    key = next(k for k, v in sd.items() if v.ndim == 2)
    sd[key] = torch.zeros(sd[key].shape[0] + 1, sd[key].shape[1])
    torch.save(ck2, tmp_path / "wrong.pt")
    assert train.main(["--student", "--resume", str(tmp_path / "wrong.pt"), "--task", "smoke_student", "--num-envs",
                       "2", "--device", "cpu", "--log-dir", tmp]) == 2
    assert "do not fit" in capsys.readouterr().err and not (tmp_path / "wrong").exists()
    # a resume of the earlier model_0.pt goes on in s_resume0: model_1/2.pt and curve.json of s stay as they are
    kept = {name: (run / name).read_bytes() for name in ("model_1.pt", "model_2.pt", "curve.json")}
    assert train.main(["--student", "--resume", str(run / "model_0.pt"), "--task", "smoke_student", "--num-envs",
                       "2", "--device", "cpu", "--max-iterations", "1", "--log-dir", tmp, "--no-export"]) == 0
    assert {name: (run / name).read_bytes() for name in kept} == kept
    assert torch.load(tmp_path / "s_resume0" / "model_1.pt", weights_only=True)["iter"] == 1
    # the exported student plays (its recurrent state carried by the loader) and writes a depth strip
    from xp_engine import play as play_cli

    png = tmp_path / "depth.png"
    assert play_cli.main(["--checkpoint", str(run / "exported" / "policy.pt"), "--num-envs", "2", "--seconds", "0.6",
                          "--device", "cpu", "--depth-png", str(png)]) == 0
    assert png.is_file() and png.stat().st_size > 1000


def _one_line_error(capsys, rc, needle):
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("error:") and needle in err[0], err
    return err[0]


class _Pickled:
    """A Python object, which a data-only checkpoint must not carry."""


def test_bad_inputs(smoke_teacher_ckpt, tmp_path, capsys, monkeypatch):
    tmp = str(tmp_path)
    _one_line_error(capsys, train.main(_student_args(tmp, str(tmp_path / "missing.pt"))), "does not exist")
    _one_line_error(capsys, train.main(["--student", "--task", "smoke_student", "--device", "cpu", "--log-dir", tmp]),
                    "--teacher")
    # a teacher of another task
    _one_line_error(capsys, train.main(["--student", "--teacher", smoke_teacher_ckpt, "--task", "parkour_student",
                                        "--device", "cpu", "--log-dir", tmp]), "task 'smoke'")
    # a teacher of another layout
    ck = torch.load(smoke_teacher_ckpt, weights_only=True)
    ck["meta"]["obs_layout"]["policy"] = 53 * 21
    bad = str(tmp_path / "other_layout.pt")
    torch.save(ck, bad)
    _one_line_error(capsys, train.main(_student_args(tmp, bad)), "obs_layout")
    # a teacher checkpoint passed as a student one
    _one_line_error(capsys, train.main(["--student", "--resume", smoke_teacher_ckpt, "--device", "cpu", "--log-dir", tmp]),
                    "depth-student")
    # a student resume file that is pickled or truncated
    torch.save({"meta": {"kind": "x"}, "payload": _Pickled()}, tmp_path / "pickled.pt")
    _one_line_error(capsys, train.main(["--student", "--resume", str(tmp_path / "pickled.pt"), "--device", "cpu",
                                        "--log-dir", tmp]), "pickled")
    (tmp_path / "trunc.pt").write_bytes(open(smoke_teacher_ckpt, "rb").read()[:200])
    _one_line_error(capsys, train.main(["--student", "--resume", str(tmp_path / "trunc.pt"), "--device", "cpu",
                                        "--log-dir", tmp]), "cannot be read")
    # a depth resolution the backbone is not built for
    def wrong_depth(num_envs=4, device=None):
        cfg = E.smoke_student(num_envs, device)
        return dataclasses.replace(cfg, depth=dataclasses.replace(cfg.depth, out_size=(60, 106)))

    monkeypatch.setitem(E.ENV_PRESETS, "smoke_student", wrong_depth)
    _one_line_error(capsys, train.main(_student_args(tmp, smoke_teacher_ckpt)), "built for [58, 87]")
    assert not any(p.name.endswith("_mts") for p in tmp_path.iterdir())  # nothing was started


def test_unreadable_or_wrong_checkpoints_are_refused_before_the_env_build(smoke_teacher_ckpt, tmp_path, capsys,
                                                                          monkeypatch):
    """A text file as --teacher or --resume, a student checkpoint as --teacher, a teacher whose meta matches but
    whose tensors do not: one line naming the flag and the file, exit 2, no env built, no folder."""
    monkeypatch.setattr("xp_engine.task.env.ParkourEnv.__init__", lambda *a, **k: pytest.fail("env built"))
    logs = tmp_path / "logs"
    hello = tmp_path / "hello.pt"
    hello.write_text("hello")
    line = _one_line_error(capsys, train.main(_student_args(str(logs), str(hello))), "cannot be read")
    assert line.startswith(f"error: --teacher: checkpoint '{hello}'") and "KeyError" not in line
    line = _one_line_error(capsys, train.main(["--student", "--resume", str(hello), "--device", "cpu", "--log-dir",
                                               str(logs)]), "cannot be read")
    assert line.startswith(f"error: --resume: checkpoint '{hello}'")
    student = tmp_path / "student.pt"
    torch.save({"meta": {"kind": "depth_student"}, "student_state_dict": {}}, student)
    _one_line_error(capsys, train.main(_student_args(str(logs), str(student))), "is a depth-student checkpoint")
    _one_line_error(capsys, train.main(["--student", "--resume", smoke_teacher_ckpt, "--device", "cpu", "--log-dir",
                                        str(logs)]), "is a teacher checkpoint")
    ck = torch.load(smoke_teacher_ckpt, weights_only=True)
    ck["actor_state_dict"]["scan_encoder.0.weight"] = torch.zeros(128, 133)
    wrong = tmp_path / "wrong_shapes.pt"
    torch.save(ck, wrong)
    line = _one_line_error(capsys, train.main(_student_args(str(logs), str(wrong))), "do not fit")
    assert line.startswith(f"error: --teacher: {wrong}") and "scan_encoder.0.weight" in line
    assert not logs.exists()


def test_student_export_evaluates_with_its_heading_error(smoke_teacher_ckpt, tmp_path):
    """An exported student in the evaluation, fed its own heading or the oracle's (the paper's baseline): the
    report says which, and carries the prediction's heading error per robot and a table of it."""
    import json

    from xp_engine import evaluate

    tmp = str(tmp_path)
    assert train.main(_student_args(tmp, smoke_teacher_ckpt, "--max-iterations", "1", "--run-name", "s",
                                    "--num-steps-per-env", "5")) == 0
    policy = str(tmp_path / "s" / "exported" / "policy.pt")
    reports = {}
    for heading in ("prediction", "oracle"):
        out = tmp_path / f"eval_{heading}"
        assert evaluate.main(["--checkpoint", policy, "--num-envs", "2", "--seconds", "0.5", "--terrains", "hurdle",
                              "--device", "cpu", "--out", str(out), "--quiet", "--student-heading", heading]) == 0
        reports[heading] = json.loads((out / "eval.json").read_text())
        assert reports[heading]["protocol"]["student_heading"] == heading
        (pol,) = reports[heading]["policies"].values()
        err = pol["terrains"]["hurdle"]["heading_error_rad"]
        assert err["n"] == 2 and err["mean"] is not None and err["mean"] > 0.0
        assert "## Heading of the depth students" in (out / "eval.md").read_text()


def test_distillation_settings_from_the_command_line(smoke_teacher_ckpt, tmp_path, capsys):
    """--latent-loss / --heading-loss / --updates-per-window reach the run's StudentCfg (its config.json), are
    refused without --student, and a window they do not divide is refused naming the field."""
    import json

    tmp = str(tmp_path)
    assert train.main(["--latent-loss", "1", "--device", "cpu", "--log-dir", tmp]) == 2
    assert "--latent-loss is a distillation setting: it needs --student" in capsys.readouterr().err
    assert train.main(_student_args(tmp, smoke_teacher_ckpt, "--num-steps-per-env", "10", "--updates-per-window",
                                    "3", "--run-name", "bad")) == 2
    assert "updates_per_window (3) must divide num_steps_per_env (10)" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()
    assert train.main(_student_args(tmp, smoke_teacher_ckpt, "--max-iterations", "1", "--num-steps-per-env", "10",
                                    "--updates-per-window", "2", "--latent-loss", "0.5", "--heading-loss", "2",
                                    "--freeze-actor", "1", "--run-name", "s", "--no-export")) == 0
    saved = json.loads((tmp_path / "s" / "config.json").read_text())["student"]
    assert (saved["updates_per_window"], saved["latent_loss_coef"], saved["yaw_loss_coef"]) == (2, 0.5, 2.0)
    assert saved["freeze_actor_updates"] == 1
    curve = json.loads((tmp_path / "s" / "curve.json").read_text())
    assert curve[-1]["latent_error"] > 0.0
    assert curve[-1]["blind_floor"] > 0.0  # the teacher fed a constant scan latent is off its own labels
    assert saved["encoder_proprio"] == "all" and saved["mts_threshold_rad"] == 0.6
    assert train.main(["--mts-threshold", "1", "--device", "cpu", "--log-dir", tmp]) == 2
    assert "--mts-threshold is a distillation setting: it needs --student" in capsys.readouterr().err
    assert train.main(_student_args(tmp, smoke_teacher_ckpt, "--mts-threshold", "-1", "--run-name", "bad2")) == 2
    assert "StudentCfg.mts_threshold_rad must be a number >= 0" in capsys.readouterr().err
    assert train.main(["--encoder-proprio", "attitude", "--device", "cpu", "--log-dir", tmp]) == 2
    assert "--encoder-proprio is a distillation setting: it needs --student" in capsys.readouterr().err
    assert train.main(["--freeze-actor", "5", "--device", "cpu", "--log-dir", tmp]) == 2
    assert "--freeze-actor is a distillation setting: it needs --student" in capsys.readouterr().err
    assert train.main(_student_args(tmp, smoke_teacher_ckpt, "--freeze-actor", "-2", "--run-name", "bad3")) == 2
    assert "StudentCfg.freeze_actor_updates must be an int >= 0" in capsys.readouterr().err
    assert not (tmp_path / "bad3").exists()


def test_encoder_proprio_run_resumes_and_packs_with_its_inputs(smoke_teacher_ckpt, tmp_path):
    """--encoder-proprio reaches the checkpoint's meta, a resume without the flag keeps it, and the export's compact
    form rebuilds a student whose encoder sees the same columns."""
    import json

    from xp_engine.learning.student import encoder_keep_mask
    from xp_engine.pretrained.student_files import compact_weights, student_from_weights

    tmp = str(tmp_path)
    assert train.main(_student_args(tmp, smoke_teacher_ckpt, "--max-iterations", "1", "--num-steps-per-env", "5",
                                    "--encoder-proprio", "attitude", "--mts-threshold", "1.2", "--run-name", "b")) == 0
    assert json.loads((tmp_path / "b" / "config.json").read_text())["student"]["mts_threshold_rad"] == 1.2
    run = tmp_path / "b"
    ck = torch.load(run / "model_0.pt", weights_only=True)
    assert ck["meta"]["encoder_proprio"] == "attitude"
    assert train.main(["--student", "--resume", str(run / "model_0.pt"), "--task", "smoke_student", "--num-envs", "2",
                       "--device", "cpu", "--max-iterations", "1", "--log-dir", tmp, "--no-export"]) == 0
    assert json.loads((run / "config.json").read_text())["student"]["encoder_proprio"] == "attitude"
    torch.save(compact_weights(run / "exported" / "policy.pt"), tmp_path / "w.pt")
    rebuilt = student_from_weights(tmp_path / "w.pt")
    assert rebuilt.encoder_proprio == "attitude" and torch.equal(rebuilt.encoder_keep, encoder_keep_mask("attitude"))
