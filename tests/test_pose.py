"""The paper's 57-number pose: shape, order, head-relative frame."""

import mujoco
import numpy as np
import pytest

import duet_envs
from duet_envs.pose import BASE_VELOCITY_SLICE, G1_SLICE, POSE_SIZE, VEGA1_SLICE
from duet_envs.robots import g1, vega1
from duet_envs.tasks.base import RootPose
from tests.conftest import hold_action


@pytest.fixture
def env():
    e = duet_envs.make("BoardTilting")
    e.reset(seed=0)
    yield e
    e.close()


def test_pose_shape_and_keypoint_order():
    assert POSE_SIZE == 57
    assert len(g1.KEYPOINTS) == 9 and len(vega1.KEYPOINTS) == 9
    assert g1.KEYPOINTS[0] == "head" and vega1.KEYPOINTS[0] == "head_j3"
    assert vega1.KEYPOINTS[-1] == vega1.KEYPOINTS[-2] == "torso_j3"


def test_head_entry_is_zero_and_torso_is_repeated(env):
    pose = env.pose()
    assert pose.shape == (57,)
    np.testing.assert_allclose(pose[0:3], 0.0, atol=1e-12)
    np.testing.assert_allclose(pose[27:30], 0.0, atol=1e-12)
    np.testing.assert_array_equal(pose[48:51], pose[51:54])


def test_pose_is_invariant_to_where_the_robots_stand(env):
    before = env.pose()
    env.place_robot("g1", RootPose(0.3, -1.0, 1.1))
    env.place_robot("vega1", RootPose(-2.0, 2.0, -0.7))
    mujoco.mj_forward(env.model, env.data)
    np.testing.assert_allclose(env.pose(), before, atol=1e-9)


def test_pose_is_expressed_in_the_root_frame(env):
    """G1's hip keypoints sit below and behind its head, left hip at +y, in the pelvis frame."""
    kp = env.pose()[G1_SLICE].reshape(9, 3)
    left_hip, right_hip = kp[7], kp[8]
    assert left_hip[2] < -0.4 and right_hip[2] < -0.4
    assert left_hip[1] > 0 > right_hip[1]
    np.testing.assert_allclose(left_hip[1], -right_hip[1], atol=1e-9)
    kp_v = env.pose()[VEGA1_SLICE].reshape(9, 3)
    assert kp_v[5][1] > 0 > kp_v[6][1]  # left arm j1 at +y of the base


def test_pose_follows_the_arms(env):
    before = env.pose()
    action = hold_action(env)
    parts = env.layout.split(action)
    parts["g1"]["joints"][g1.JOINTS.index("left_elbow")] += 0.5
    for _ in range(5):
        env.step(action)
    moved = np.abs(env.pose() - before).reshape(-1)
    assert moved[G1_SLICE].max() > 0.02  # G1's left wrist moved
    assert moved[VEGA1_SLICE].max() < 2e-3  # Vega1 held still


def test_base_velocity_pseudo_joint_is_the_command(env):
    action = hold_action(env)
    action[-3:] = [0.2, -0.1, 0.3]
    env.step(action)
    np.testing.assert_allclose(env.pose()[BASE_VELOCITY_SLICE], [0.2, -0.1, 0.3])
