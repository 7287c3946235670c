"""Bad input gets a clear error naming the problem; out-of-range targets are clipped."""

import gymnasium as gym
import numpy as np
import pytest

import duet_envs
from tests.conftest import hold_action


def test_wrong_action_shape_raises(env):
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action has shape \(3,\), expected \(44,\)"):
        env.step(np.zeros(3))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_raises(env, bad):
    env.reset(seed=0)
    action = hold_action(env)
    action[5] = bad
    with pytest.raises(ValueError, match=r"NaN or inf at indices \[5\] \(g1/left_shoulder_yaw\)"):
        env.step(action)


def test_non_numeric_action_raises(env):
    env.reset(seed=0)
    with pytest.raises(ValueError, match="numeric array"):
        env.step(["a"] * 44)


def test_unknown_task_lists_known_tasks():
    with pytest.raises(ValueError, match=r"unknown task 'Juggling'; known tasks: BoardTilting"):
        duet_envs.make("Juggling")


def test_unknown_options_are_named():
    with pytest.raises(ValueError, match="obs_mode"):
        gym.make("Duet/BoardTilting-v0", obs_mode="depth")
    with pytest.raises(ValueError, match="control_mode"):
        duet_envs.make("BoardTilting", control_mode="torque")
    with pytest.raises(ValueError, match="image_size"):
        duet_envs.make("BoardTilting", image_size=(2, 2, 2))


def test_out_of_range_targets_are_clipped_to_joint_limits(env):
    env.reset(seed=0)
    action = hold_action(env)
    action[:] = 1e3  # far past every limit
    env.step(action)
    low, high = env.action_space.low, env.action_space.high
    for name, h in env.robots.items():
        ctrl = env.data.ctrl[h.joint_act]
        np.testing.assert_allclose(ctrl, h.robot.joint_limits[:, 1])
    base = env.data.ctrl[env.robots["vega1"].base_act]
    np.testing.assert_allclose(base, high[-3:])
    assert np.all(low < high)


def test_physics_instability_truncates_with_flag(env, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs the warning to MUJOCO_LOG.TXT in the working dir
    env.reset(seed=0)
    env.data.qvel[:] = 1e12  # an exploded state
    obs, reward, terminated, truncated, info = env.step(hold_action(env))
    assert truncated and not terminated
    assert info["physics_unstable"] is True
    assert all(np.isfinite(v).all() for v in obs.values())


@pytest.mark.parametrize("dtype", [bool, complex, str])
def test_actions_that_are_not_real_numbers_are_refused(env, dtype):
    env.reset(seed=0)
    with pytest.raises(ValueError, match="real-valued numeric array"):
        env.step(hold_action(env).astype(dtype))


@pytest.mark.parametrize("seed", [True, -1, 1.5, "3"])
def test_seeds_must_be_non_negative_ints(env, seed):
    with pytest.raises(ValueError, match="seed must be a non-negative int"):
        env.reset(seed=seed)
    env.reset(seed=np.int64(3))  # numpy integers are ints


def test_reset_options_are_refused_not_ignored(env):
    with pytest.raises(ValueError, match="takes no options"):
        env.reset(seed=0, options={"difficulty": 3})
    env.reset(seed=0, options={})


@pytest.mark.parametrize("size, message", [(64.5, "of ints"), ("64", "of ints"), (True, "of ints"),
                                           (10000, "8 to 2048"), ((64, 4), "8 to 2048")])
def test_image_size_must_be_whole_pixels_in_range(size, message):
    with pytest.raises(ValueError, match=message):
        duet_envs.make("BoardTilting", obs_mode="rgb", image_size=size)


def test_terminate_on_success_must_be_a_bool():
    with pytest.raises(ValueError, match="terminate_on_success must be True or False"):
        duet_envs.make("BoardTilting", terminate_on_success="no")


def test_the_gymnasium_env_needs_a_reset_before_and_after_an_episode():
    from gymnasium.error import ResetNeeded

    env = gym.make("Duet/BoardTilting-v0", max_episode_steps=3)
    with pytest.raises(ResetNeeded):  # gymnasium's own order enforcing
        env.step(env.action_space.sample())
    raw = duet_envs.make("BoardTilting")
    with pytest.raises(ResetNeeded, match="call reset"):
        raw.step(hold_action(raw))
    raw.reset(seed=0)
    steps = 0
    while True:
        _, _, terminated, truncated, _ = raw.step(hold_action(raw))
        steps += 1
        if terminated or truncated:
            break
    assert steps == raw.max_episode_steps
    with pytest.raises(ResetNeeded, match="episode has ended"):
        raw.step(hold_action(raw))
    raw.reset(seed=0)
    raw.step(hold_action(raw))  # a reset starts another


def test_the_parallel_env_refuses_steps_without_agents_and_unknown_agents():
    from gymnasium.error import ResetNeeded

    env = duet_envs.parallel_env("BoardTilting")
    with pytest.raises(ResetNeeded, match="no agent is active"):
        env.step({})
    env.reset(seed=0)
    hold = {a: hold_action(env.env)[env.env.layout.agent_slices[a]] for a in env.agents}
    with pytest.raises(ValueError, match=r"unknown agents \['h1'\]"):
        env.step({**hold, "h1": np.zeros(3)})
    env.env.max_episode_steps = 2
    for _ in range(2):
        _, _, _, truncated, _ = env.step(hold)
    assert all(truncated.values()) and env.agents == []
    with pytest.raises(ResetNeeded, match="no agent is active"):
        env.step({})
    assert env.env._steps == 2  # nothing ran


@pytest.mark.parametrize("kwargs, message", [
    ({"delay": {"G1": 2}}, r"unknown robots \['G1'\]"),
    ({"drop": {"vega": 0.1}}, r"unknown robots \['vega'\]"),
    ({"delay": {"g1": 1.5}}, "whole ticks"),
    ({"delay": {"g1": (0.2, 2.7)}}, "whole ticks"),
    ({"delay": {"g1": (3, 1)}}, "low <= high"),
    ({"delay": 2}, "a dict keyed by robot"),
    ({"drop": {"g1": 1.0}}, r"in \[0, 1\)"),
    ({"drop": {"g1": "0.1"}}, r"in \[0, 1\)"),
])
def test_deployment_fault_settings_are_checked(env, kwargs, message):
    from duet_envs.evaluation.deployment import SynchronizedDeployment

    with pytest.raises(ValueError, match=message):
        SynchronizedDeployment(env, **kwargs)
