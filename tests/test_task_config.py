"""Task configs: reference defaults, validation naming the field, presets returning fresh instances."""

import dataclasses

import pytest

from xp_engine.task.config import TASK_PRESETS, RewardScales, TaskCfg, handstand, no_clear, no_inner, parkour_teacher


def test_reference_defaults():
    cfg = parkour_teacher()
    r = cfg.rewards
    assert (r.tracking_goal_vel, r.tracking_yaw, r.lin_vel_z, r.ang_vel_xy, r.orientation) == (
        1.5,
        0.5,
        -1.0,
        -0.05,
        -1.0,
    )
    assert (r.dof_acc, r.collision, r.action_rate, r.delta_torques, r.torques) == (-2.5e-7, -10.0, -0.1, -1e-7, -1e-5)
    assert (r.hip_pos, r.dof_error, r.feet_stumble, r.feet_edge, r.handstand) == (-0.5, -0.04, -1.0, -1.0, 0.0)
    # 20 s / 0.02 s = 1000 steps; 0.1 s delay = 5 steps; 6 s = 300; 8 s = 400.
    assert (cfg.max_episode_steps, cfg.goal_reach_delay_steps, cfg.command_resample_steps) == (1000, 5, 300)
    assert cfg.push_interval_steps == 400
    assert cfg.action_delay_steps == (0, 1) and cfg.delay_update_env_steps == 192000
    assert cfg.wrap_heading and cfg.only_positive_rewards and cfg.edge_penalty_min_level == 3


def test_presets_are_fresh_and_valid():
    for name, make in TASK_PRESETS.items():
        a, b = make(), make()
        assert isinstance(a, TaskCfg) and a == b and a is not b, name
    hs = handstand()
    assert hs.handstand and hs.blind and hs.rewards.handstand == 1.0


def test_ablations_in_effective_rewards():
    eff = no_inner().effective_rewards
    assert eff.tracking_goal_vel == 0.0 and eff.tracking_base_vel == 1.5
    assert no_clear().effective_rewards.feet_edge == 0.0
    assert parkour_teacher().effective_rewards == parkour_teacher().rewards


@pytest.mark.parametrize(
    "kwargs, field_name",
    [
        ({"episode_length_s": 0.0}, "episode_length_s"),
        ({"v_cmd_range_mps": (0.8, 0.3)}, "v_cmd_range_mps"),
        ({"friction_buckets": 0}, "friction_buckets"),
        ({"curriculum_promote_frac": 0.3}, "curriculum_demote_frac"),
        ({"action_delay_steps": (0, 9)}, "action_delay_steps"),
        ({"handstand": True}, "rewards.handstand"),
        ({"rewards": RewardScales(handstand=1.0)}, "rewards.handstand"),
        ({"rewards": RewardScales(tracking_base_vel=1.0)}, "rewards.tracking_base_vel"),
        ({"handstand_dir_w": (0.0, 0.0, -2.0)}, "handstand_dir_w"),
    ],
)
def test_task_validation_names_field(kwargs, field_name):
    with pytest.raises(ValueError, match=field_name.replace(".", r"\.")):
        TaskCfg(**kwargs)


@pytest.mark.parametrize(
    "kwargs, field_name", [({"collision": 10.0}, "collision"), ({"tracking_yaw": -1.0}, "tracking_yaw")]
)
def test_reward_sign_validation(kwargs, field_name):
    with pytest.raises(ValueError, match=field_name):
        RewardScales(**kwargs)


def test_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        parkour_teacher().episode_length_s = 3.0  # type: ignore[misc]
