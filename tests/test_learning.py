"""The teacher's learning code, tested for what it feeds the algorithm: stored observations, PPO ratio, ROA term,
estimator, exact resume, and the deployable export against the PyTorch actor."""

import importlib.util
import math

import pytest
import torch

from xp_engine.learning.policy_io import build_actor
from xp_engine.learning.ppo import PPOCfg
from xp_engine.learning.roa import priv_reg_coef
from xp_engine.learning.runner import ParkourRunner, checkpoint_meta
from xp_engine.task.env import ParkourEnv
from xp_engine.task.env_cfg import smoke

N = 4
CFG = PPOCfg(num_steps_per_env=4, num_mini_batches=2, num_learning_epochs=2, dagger_update_freq=2,
             actor_hidden_dims=(32, 32), critic_hidden_dims=(32, 32), save_interval=1)
LAYOUT = {"policy": 583, "scandots": 132, "privileged": 38}


@pytest.fixture(scope="module")
def env():
    torch.manual_seed(0)
    return ParkourEnv(smoke(num_envs=N, device="cpu"))


class PickledPayload:
    """An arbitrary Python object: a checkpoint holding one must be refused."""


def make_runner(env, cfg=CFG, log_dir=None):
    torch.manual_seed(0)
    return ParkourRunner(env, cfg, log_dir=log_dir, device="cpu", meta=checkpoint_meta(LAYOUT, cfg, "smoke"))


def test_priv_reg_coef_schedule():
    s = (0.0, 0.1, 2000.0, 3000.0)
    assert priv_reg_coef(0, s) == 0.0 and priv_reg_coef(2000, s) == 0.0
    assert priv_reg_coef(3500, s) == pytest.approx(0.05)
    assert priv_reg_coef(5000, s) == pytest.approx(0.1) and priv_reg_coef(9000, s) == pytest.approx(0.1)


def test_stored_observations_are_the_ones_acted_on_and_ratio_is_one(env, capsys):
    """Over three iterations (history and privileged ones), storage[t] equals the obs passed to act at step t, and
    before the first gradient step of each update the PPO ratio on the first minibatch is 1."""
    runner = make_runner(env)
    alg = runner.alg
    acted, ratios, hist_flags = [], [], []
    real_act, real_update = alg.act, alg.update

    def act(obs):
        acted.append(obs.clone())
        hist_flags.append(alg.history_iteration)
        return real_act(obs)

    def update():
        stored = alg.storage.observations
        for t in range(CFG.num_steps_per_env):
            for key in ("policy", "scandots", "privileged"):
                assert torch.equal(stored[key][t], acted[t][key]), (t, key)
        acted.clear()
        with torch.no_grad():
            batch = next(alg.storage.mini_batch_generator(CFG.num_mini_batches, 1))
            alg.actor(batch.observations, stochastic_output=True)
            log_prob = alg.actor.get_output_log_prob(batch.actions)
            ratios.append(torch.exp(log_prob - batch.old_actions_log_prob.squeeze(-1)))
        return real_update()

    alg.act, alg.update = act, update
    runner.learn(3)
    capsys.readouterr()
    assert len(ratios) == 3
    for r in ratios:
        torch.testing.assert_close(r, torch.ones_like(r), rtol=0, atol=1e-5)
    # iteration 0 and 2 act with the history latent, iteration 1 with the privileged latent
    steps = CFG.num_steps_per_env
    assert hist_flags[0] and not hist_flags[steps] and hist_flags[2 * steps]
    # the last action in the stored obs is the previous step's action, not the one taken on it
    assert not torch.equal(alg.storage.observations["policy"][1, :, 37:49], alg.storage.actions[1])


def test_roa_term_zero_before_schedule_positive_after(env, capsys):
    runner = make_runner(env, CFG.replace(priv_reg_coef_schedule=(0.0, 0.1, 2.0, 1.0)))
    runner.learn(1)
    capsys.readouterr()
    alg = runner.alg
    assert alg.counter == 2  # one update + one history-encoder update (iteration 0 is a history iteration)
    # the same stored rollout, updated at both ends of the schedule
    alg.counter = 0
    alg.storage.step = CFG.num_steps_per_env
    out0 = alg.update()
    assert out0["priv_reg_coef"] == 0.0 and out0["priv_reg_weighted"] == 0.0 and out0["priv_reg"] > 0.0
    alg.counter = 10
    alg.storage.step = CFG.num_steps_per_env
    out1 = alg.update()
    assert out1["priv_reg_coef"] == pytest.approx(0.1) and out1["priv_reg_weighted"] > 0.0


def test_estimator_loss_falls_on_a_fixed_batch(env, capsys):
    runner = make_runner(env, CFG.replace(estimator_lr=3e-3))
    runner.learn(1)
    capsys.readouterr()
    alg = runner.alg
    losses = [float(alg._update_estimator_and_history()[0]) for _ in range(40)]
    assert losses[-1] < 0.5 * losses[0]


@pytest.mark.parametrize("separate", [False, True])
def test_estimator_trains_in_the_update_and_ppo_leaves_it_alone(env, capsys, separate):
    """The estimator moves in every update (its own loss) and the history encoder only on history iterations,
    in both update layouts; the PPO loss alone never moves either."""
    runner = make_runner(env, CFG.replace(separate_extra_pass=separate))
    alg = runner.alg
    est0 = [p.detach().clone() for p in alg.actor.estimator.parameters()]
    hist0 = [p.detach().clone() for p in alg.actor.history_encoder.parameters()]
    alg.iteration = 1
    runner.learn(1)
    capsys.readouterr()
    assert not all(torch.equal(a, b) for a, b in zip(est0, alg.actor.estimator.parameters()))
    assert all(torch.equal(a, b) for a, b in zip(hist0, alg.actor.history_encoder.parameters()))
    assert runner.curve and alg.counter == 1


def test_history_encoder_trains_only_on_history_iterations(env, capsys):
    runner = make_runner(env)
    alg = runner.alg
    hist0 = [p.detach().clone() for p in alg.actor.history_encoder.parameters()]
    alg.iteration = 1  # a privileged iteration: the history encoder stays put
    runner.learn(1)
    assert all(torch.equal(a, b) for a, b in zip(hist0, alg.actor.history_encoder.parameters()))
    runner.learn(1)  # iteration 2: a history iteration
    capsys.readouterr()
    assert not all(torch.equal(a, b) for a, b in zip(hist0, alg.actor.history_encoder.parameters()))


def test_resume_restores_levels_counter_optimizers_and_roa_state(tmp_path, capsys):
    env_a = ParkourEnv(smoke(num_envs=N, device="cpu"))
    runner = make_runner(env_a, log_dir=str(tmp_path))
    runner.learn(3)
    env_a.terrain_levels.copy_(torch.tensor([1, 0, 1, 1]))  # as if the curriculum had moved them
    runner.save(str(tmp_path / "ckpt.pt"))
    saved_opt = runner.alg.optimizer.state_dict()
    env_b = ParkourEnv(smoke(num_envs=N, device="cpu"))
    env_b.terrain_levels.zero_()
    resumed = make_runner(env_b)
    resumed.load(str(tmp_path / "ckpt.pt"))
    capsys.readouterr()
    assert torch.equal(env_b.terrain_levels, torch.tensor([1, 0, 1, 1]))
    assert torch.equal(env_b.last_goals_frac, env_a.last_goals_frac)  # logged statistics go on too
    assert env_b.common_step_counter == env_a.common_step_counter == 3 * CFG.num_steps_per_env
    # respawned on the restored levels
    assert torch.equal(env_b.env_origin_w, env_b.spawn_w[env_b.terrain_levels, env_b.terrain_cols])
    assert resumed.current_learning_iteration == 2
    assert (resumed.alg.counter, resumed.alg.iteration) == (runner.alg.counter, runner.alg.iteration)
    assert resumed.alg.learning_rate == pytest.approx(runner.alg.learning_rate)
    got = resumed.alg.optimizer.state_dict()
    for k, st in saved_opt["state"].items():
        for name, value in st.items():
            if torch.is_tensor(value):
                torch.testing.assert_close(got["state"][k][name], value)
    for a, b in zip(runner.alg.actor.parameters(), resumed.alg.actor.parameters()):
        assert torch.equal(a, b)
    assert [c["iteration"] for c in resumed.curve] == [0, 1, 2]
    assert [c["terrain_level"] for c in resumed.curve] == [c["terrain_level"] for c in runner.curve]
    # the learning rate stays a live device value after loading: the schedule still moves it
    resumed.alg._adapt_lr(torch.tensor(1.0))
    assert resumed.alg.optimizer.param_groups[0]["lr"] is resumed.alg._lr_t


def test_checkpoint_is_data_and_foreign_ones_are_refused(tmp_path, env, capsys):
    from xp_engine.learning.runner import check_checkpoint, read_checkpoint

    runner = make_runner(env, log_dir=str(tmp_path))
    runner.learn(1)
    capsys.readouterr()
    path = str(tmp_path / "model_0.pt")
    ckpt = torch.load(path, weights_only=True)  # data only
    assert ckpt["meta"]["obs_layout"] == LAYOUT and ckpt["env_state"]["terrain_levels"].shape == (N,)
    other = checkpoint_meta({**LAYOUT, "policy": 53 * 21}, CFG, "smoke")
    with pytest.raises(ValueError, match="obs_layout"):
        check_checkpoint(ckpt, other, path)
    with pytest.raises(ValueError, match="actor_hidden_dims"):
        check_checkpoint(ckpt, checkpoint_meta(LAYOUT, CFG.replace(actor_hidden_dims=(64,)), "smoke"), path)

    torch.save({"meta": {}, "actor_state_dict": {}, "x": PickledPayload()}, tmp_path / "pickled.pt")
    with pytest.raises(ValueError, match="pickled"):
        read_checkpoint(str(tmp_path / "pickled.pt"))
    (tmp_path / "trunc.pt").write_bytes(open(path, "rb").read()[:200])
    with pytest.raises(ValueError, match="cannot be read"):
        read_checkpoint(str(tmp_path / "trunc.pt"))
    torch.save({"model": torch.zeros(2)}, tmp_path / "foreign.pt")
    with pytest.raises(ValueError, match="not an xp_engine teacher checkpoint"):
        read_checkpoint(str(tmp_path / "foreign.pt"))


def test_short_random_files_are_one_value_error_each(tmp_path):
    """Short text and random bytes (16 of them, and 1..64; some with a pickle header), which torch's unpickler
    answers with IndexError, KeyError, struct.error and the like: both checkpoint readers raise one ValueError
    naming the file, for every one of them (seeded, so the same inputs each run)."""
    import random

    from xp_engine.learning.distill import read_student_checkpoint
    from xp_engine.learning.runner import read_checkpoint

    rng = random.Random(38)
    contents = [b"hello", b"hello\n", bytes(range(16)), bytes(range(240, 256))]
    for k in range(150):
        body = rng.randbytes(16 if k % 3 == 0 else rng.randint(1, 64))
        contents.append(b"\x80" + bytes([rng.randint(2, 5)]) + body if k % 2 else body)
    path = tmp_path / "short.pt"
    for content in contents:
        path.write_bytes(content)
        for read in (read_checkpoint, read_student_checkpoint):
            with pytest.raises(ValueError) as info:
                read(str(path))
            text = str(info.value)
            assert str(path) in text and "\n" not in text, (content, text)
            assert "cannot be read" in text or "pickled" in text or "not an xp_engine" in text, (content, text)


def _recorded_inputs(env, steps=3):
    out = []
    for _ in range(steps):
        obs, *_ = env.step(0.3 * torch.randn(N, 12, generator=torch.Generator().manual_seed(len(out))))
        out.append({k: v.clone() for k, v in obs.items()})
    return out


def test_deployable_export_matches_the_pytorch_actor(env, tmp_path):
    from xp_engine.learning.export import export_deployable

    torch.manual_seed(1)
    actor = build_actor(env, CFG)
    actor.obs_normalizer.update(torch.cat([env.get_observations()[g] for g in actor.obs_groups], dim=-1))
    actor.eval()
    actor.hist_encoding = True
    written = export_deployable(actor, str(tmp_path / "exported"))
    assert "onnx_error" not in written, written.get("onnx_error")
    jit = torch.jit.load(written["torchscript"])
    sess = None
    if importlib.util.find_spec("onnxruntime") is not None:
        import onnx
        import onnxruntime as ort

        onnx.checker.check_model(onnx.load(written["onnx"]))
        sess = ort.InferenceSession(written["onnx"], providers=["CPUExecutionProvider"])
    for obs in _recorded_inputs(env):
        with torch.no_grad():
            ref = actor(obs)
            # the privileged group is not read by the export: garbage there changes nothing
            torch.testing.assert_close(jit(obs["policy"], obs["scandots"]), ref, atol=1e-5, rtol=1e-5)
        if sess is not None:
            got = sess.run(["actions"], {"policy": obs["policy"].numpy(), "scandots": obs["scandots"].numpy()})[0]
            torch.testing.assert_close(torch.from_numpy(got), ref, atol=1e-4, rtol=1e-4)
    assert sorted(p.name for p in (tmp_path / "exported").iterdir()) == ["policy.onnx", "policy.pt"]


def test_actor_rejects_a_foreign_layout(env):
    with pytest.raises(ValueError, match="obs_groups"):
        build_actor(env, CFG.replace(actor_obs_groups=("scandots", "policy", "privileged")))


def _snapshot(alg) -> tuple:
    """Everything an update changes (networks, the three optimizers, learning rate, ROA counter, iteration)."""
    import copy

    return copy.deepcopy((alg.actor.state_dict(), alg.critic.state_dict(), alg.optimizer.state_dict(),
                          alg.estimator_optimizer.state_dict(), alg.history_optimizer.state_dict(),
                          float(alg._lr_t), alg.counter, alg.iteration))


def _restore(alg, state: tuple) -> None:
    """Put ``_snapshot``'s state back and re-open the last rollout in storage, so it can be updated again."""
    alg.actor.load_state_dict(state[0])
    alg.critic.load_state_dict(state[1])
    alg.optimizer.load_state_dict(state[2])
    alg.estimator_optimizer.load_state_dict(state[3])
    alg.history_optimizer.load_state_dict(state[4])
    alg._lr_t = alg.optimizer.param_groups[0]["lr"] = torch.tensor(state[5])
    alg.counter, alg.iteration = state[6], state[7]
    alg.storage.step = CFG.num_steps_per_env


def test_graph_update_staging_matches_the_eager_update(env, capsys):
    """The CUDA-graph update's staged minibatches (flat buffers, gathered by a static index) give the same
    parameters as the eager update from the same rollout and permutation; on the CPU the capture itself is
    skipped (``use_graphs=False``), the rest is the code the graphs replay."""

    from xp_engine.learning.graph_update import GraphedUpdate

    runner = make_runner(env)
    runner.learn(1)
    capsys.readouterr()
    alg = runner.alg
    alg.storage.step = CFG.num_steps_per_env  # the last rollout is still in storage: update it twice
    state = _snapshot(alg)
    torch.manual_seed(7)
    eager = alg.update()
    eager_params = [p.detach().clone() for p in alg.actor.parameters()]
    _restore(alg, state)
    alg._graphs = GraphedUpdate(alg, use_graphs=False)
    torch.manual_seed(7)
    staged = alg.update()
    for a, b in zip(eager_params, alg.actor.parameters()):
        torch.testing.assert_close(b, a, rtol=1e-5, atol=1e-6)
    for key in ("value", "surrogate", "kl", "estimator"):
        assert staged[key] == pytest.approx(eager[key], rel=1e-4, abs=1e-7)


def test_curve_records_the_physics_counters_per_iteration(env, capsys):
    """Each curve record carries this iteration's diverged envs, capacity-overflow and solver-limit substeps: the
    difference of the env's running totals between records (the whole total after a resume, where they restart)."""
    from xp_engine.learning.runner import _since_last

    runner = make_runner(env)
    runner.learn(2)
    capsys.readouterr()
    first, second = runner.curve[-2:]
    for name, key in (("diverged", "diverged_envs"), ("overflow", "overflow_substeps"),
                      ("unconverged", "unconverged_substeps")):
        assert second[key] == second[f"{name}_total"] - first[f"{name}_total"] >= 0.0
    assert second["unconverged_total"] == float(env.sim.solver_unconverged_count.sum())
    # the update's losses, learning rate and action noise travel with the curve (curve.json is self-contained)
    assert {"surrogate", "value", "estimator", "priv_reg"} <= set(second["losses"])
    assert all(math.isfinite(v) for v in second["losses"].values())
    assert second["learning_rate"] == pytest.approx(runner.alg.learning_rate) and second["action_std"] > 0.0
    assert _since_last([], "overflow_total", 5.0) == 5.0
    assert _since_last([{"overflow_total": 3.0}], "overflow_total", 5.0) == 2.0
    assert _since_last([{"overflow_total": 9.0}], "overflow_total", 4.0) == 4.0  # totals restarted at a resume


@pytest.mark.parametrize("with_estimate", [True, False])
def test_actor_velocity_is_the_estimate_or_the_true_one(env, capsys, with_estimate):
    """``act_with_estimate``: the velocity slots of the actor's input are the estimator's output (the reference) or the
    true priv_explicit, while acting and in the update, so the ratio before the first step stays 1 either way."""
    runner = make_runner(env, CFG.replace(act_with_estimate=with_estimate))
    alg = runner.alg
    seen = {}
    real_parts = alg.actor.latent_from_parts

    def latent_from_parts(s, estimate, z_hist, z_priv):
        out = real_parts(s, estimate, z_hist, z_priv)
        pe, lat = s["priv_explicit"].shape[-1], (z_priv if z_hist is None else z_hist).shape[-1]
        seen["velocity"] = out[:, -(pe + lat):-lat].detach().clone()  # [proprio | scan | priv_explicit | latent]
        seen["true"] = s["priv_explicit"].detach().clone()
        return out

    alg.actor.latent_from_parts = latent_from_parts
    obs = env.get_observations()
    with torch.no_grad():
        alg.act(obs)
    capsys.readouterr()
    assert alg.actor.use_estimator is with_estimate
    if with_estimate:
        assert not torch.equal(seen["velocity"], seen["true"])
    else:
        torch.testing.assert_close(seen["velocity"], seen["true"])


def test_graph_update_falls_back_to_eager_steps_when_the_capture_fails(env, capsys, monkeypatch):
    """A capture the driver refuses (here every CUDA-graph call raises, as a capture that hits a host sync does):
    the update warns, finishes every minibatch eagerly with the same result as the eager update, and stays eager."""
    import contextlib

    from xp_engine.learning import graph_update as GU

    class _Stream:
        def wait_stream(self, other):
            pass

    @contextlib.contextmanager
    def _refused_capture(graph):
        raise RuntimeError("operation not permitted when stream is capturing")
        yield

    monkeypatch.setattr(torch.cuda, "Stream", _Stream)
    monkeypatch.setattr(torch.cuda, "current_stream", lambda *a, **k: _Stream())
    monkeypatch.setattr(torch.cuda, "stream", lambda s: contextlib.nullcontext())
    monkeypatch.setattr(torch.cuda, "CUDAGraph", object)
    monkeypatch.setattr(torch.cuda, "graph", _refused_capture)

    runner = make_runner(env)
    runner.learn(1)
    capsys.readouterr()
    alg = runner.alg
    alg.iteration = 1  # a privileged iteration
    alg.storage.step = CFG.num_steps_per_env
    state = _snapshot(alg)
    torch.manual_seed(7)
    eager = alg.update()
    eager_params = [p.detach().clone() for p in alg.actor.parameters()]
    _restore(alg, state)
    graphs = alg._graphs = GU.GraphedUpdate(alg, use_graphs=True)
    torch.manual_seed(7)
    with pytest.warns(RuntimeWarning, match="capture of the minibatch step failed"):
        fallback = alg.update()
    assert graphs.use_graphs is False and "not permitted" in graphs.failed and not graphs.graphs
    for a, b in zip(eager_params, alg.actor.parameters()):
        torch.testing.assert_close(b, a, rtol=1e-5, atol=1e-6)
    for key in ("value", "surrogate", "kl", "estimator"):
        assert fallback[key] == pytest.approx(eager[key], rel=1e-4, abs=1e-7)


def test_run_config_errors_say_what_is_wrong(tmp_path):
    """A corrupt config.json is reported as corrupt (not as missing), with or without --task; a checkpoint with none
    beside it is told where its settings are, not to pass --task; an export with --task needs none."""
    from xp_engine.learning.policy_io import run_config_for

    ckpt = tmp_path / "model_0.pt"
    ckpt.write_bytes(b"x")
    for task in (None, "smoke"):
        with pytest.raises(ValueError, match="network settings are in the config.json") as err:
            run_config_for(ckpt, jit=False, task=task)
        assert "pass --task" not in str(err.value)
    assert run_config_for(ckpt, jit=True, task="smoke") == {"path": str(ckpt)}
    (tmp_path / "config.json").write_text("{")
    for jit, task in ((False, None), (False, "smoke"), (True, "smoke")):
        with pytest.raises(ValueError, match="config.json' does not parse as JSON"):
            run_config_for(ckpt, jit=jit, task=task)
