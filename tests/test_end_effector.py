"""control_mode="ee": hand poses in each robot's root frame, solved by the experts' IK."""

import numpy as np
import pytest

import duet_envs
from duet_envs.action import ActionLayout
from duet_envs.robots.ik import ArmIK
from duet_envs.robots import ROBOTS


@pytest.fixture
def env():
    e = duet_envs.make("BoardTilting", control_mode="ee")
    e.reset(seed=0)
    yield e
    e.close()


def test_layout():
    layout = ActionLayout(ROBOTS.values(), "ee")
    assert layout.size == 2 * 7 + 2 + 2 * 7 + 2 + 3 == 35
    assert layout.names[:7] == [f"g1/left_{a}" for a in ("x", "y", "z", "qw", "qx", "qy", "qz")]
    assert layout.names[-3:] == ["vega1/base_vx", "vega1/base_vy", "vega1/base_wz"]


def test_the_env_uses_the_experts_ik_class(env):
    assert all(isinstance(ik, ArmIK) for ik in env._ik.values())


def test_hold_action_holds_the_hands(env):
    before = {n: env.hand_poses(n).copy() for n in env.robots}
    action = env.hold_action()
    for _ in range(10):
        env.step(action)
    for name, pose in before.items():
        np.testing.assert_allclose(env.hand_poses(name)[:, :3], pose[:, :3], atol=2e-3)


@pytest.mark.parametrize("agent, hand, offset", [("g1", 0, (0.1, 0.0, 0.05)), ("vega1", 1, (0.0, -0.05, -0.1))])
def test_hands_reach_commanded_positions(env, agent, hand, offset):
    action = env.hold_action()
    part = env.layout.split(action)[agent]["ee"].reshape(-1, 7)
    part[hand, :3] += offset
    target = part[hand, :3].copy()
    for _ in range(25):
        env.step(action)
    reached = env.hand_poses(agent)[hand, :3]
    assert np.linalg.norm(reached - target) < 0.01, (reached, target)


def test_quaternions_are_normalised_and_zero_ones_rejected(env):
    action = env.hold_action()
    action[3:7] *= 3.0  # same orientation, not unit
    env.step(action)
    action[3:7] = 0.0
    with pytest.raises(ValueError, match="g1 left hand target has a zero quaternion"):
        env.step(action)


def test_waist_and_torso_hold_in_ee_mode(env):
    action = env.hold_action()
    action[0] += 0.15
    for _ in range(10):
        env.step(action)
    g1 = env.proprioception("g1")["g1_qpos"]
    np.testing.assert_allclose(g1[:3], 0.0, atol=1e-3)
