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
