"""The robot models: kinematic facts from shared/robots.md, mirroring, grippers, EMA."""

import mujoco
import numpy as np
import pytest

from duet_envs.robots import ROBOTS, g1, vega1
from duet_envs.robots.base import ema_time_constant


@pytest.mark.parametrize("name, n_joints, action_size", [("g1", 17, 19), ("vega1", 20, 25)])
def test_joint_blocks(name, n_joints, action_size):
    robot = ROBOTS[name]
    assert robot.n_joints == n_joints and robot.action_size == action_size
    model = robot.build().compile()
    for j, (lo, hi) in zip(robot.joints, robot.joint_limits):
        np.testing.assert_allclose(model.joint(j).range, [lo, hi])
        assert model.actuator(j).forcerange[1] > 0


def test_kinematic_facts_match_the_description():
    m = g1.build().compile()
    np.testing.assert_allclose(m.joint("left_elbow").range, [-1.0472, 2.0944])
    np.testing.assert_allclose(m.body("left_shoulder_pitch_link").pos, [0.0039563, 0.10022, 0.24778])
    np.testing.assert_allclose(m.body("right_shoulder_pitch_link").pos, [0.0039563, -0.10022, 0.24778])
    np.testing.assert_allclose(m.joint("right_shoulder_roll").range, [-2.2515, 1.5882])
    np.testing.assert_allclose(m.actuator("left_wrist_pitch").forcerange, [-5, 5])
    v = vega1.build().compile()
    np.testing.assert_allclose(v.joint("R_arm_j2").range, [-1.553, 0.453])
    np.testing.assert_allclose(v.joint("R_arm_j7").range, [-1.117, 1.378])
    np.testing.assert_allclose(v.jnt_axis[v.joint("R_arm_j1").id], [0, -1, 0])
    np.testing.assert_allclose(v.jnt_axis[v.joint("torso_j1").id], [0, -1, 0])
    np.testing.assert_allclose(v.actuator("torso_j1").forcerange, [-700, 700])
    assert abs(sum(v.body_mass) - 141) < 10


def test_vega1_arm_center_heights():
    """arm_center is 0.93 m up with the torso folded, about 1.56 m with it upright."""
    m = vega1.build().compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert abs(d.body("arm_center").xpos[2] - 0.93) < 0.005
    j1 = 1.57
    for name, q in (("torso_j1", j1), ("torso_j2", 2 * j1), ("torso_j3", j1)):
        d.qpos[m.joint(name).qposadr[0]] = q
    mujoco.mj_forward(m, d)
    assert abs(d.body("arm_center").xpos[2] - 1.56) < 0.02
    # Upright: arm_center keeps the base's orientation.
    np.testing.assert_allclose(d.body("arm_center").xmat.reshape(3, 3), np.eye(3), atol=2e-3)


@pytest.mark.parametrize("name", ["g1", "vega1"])
def test_right_side_mirrors_the_left(name):
    robot = ROBOTS[name]
    m = robot.build(fixed_root=True).compile()
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    left = [j for j in robot.joints if j.startswith(("left", "L_"))]
    for _ in range(20):
        q = {j: rng.uniform(*m.joint(j).range) * 0.8 for j in left}
        d.qpos[:] = 0
        for j, v in q.items():
            r = j.replace("left", "right").replace("L_", "R_")
            d.qpos[m.joint(j).qposadr[0]] = v
            axis_l, axis_r = m.jnt_axis[m.joint(j).id], m.jnt_axis[m.joint(r).id]
            # Same physical motion mirrored: about x or z the sense flips; about y it flips only
            # where the axis itself was flipped.
            flip = -1.0 if abs(axis_l[1]) < 0.5 else float(np.sign(axis_l[1] * axis_r[1]))
            d.qpos[m.joint(r).qposadr[0]] = flip * v if abs(axis_l[1]) > 0.5 else -v
        mujoco.mj_forward(m, d)
        pl = d.site(robot.grasp_sites[0]).xpos
        pr = d.site(robot.grasp_sites[1]).xpos
        np.testing.assert_allclose(pr, pl * [1, -1, 1], atol=1e-9)


@pytest.mark.parametrize("name", ["g1", "vega1"])
def test_gripper_interpolates_between_open_and_closed(name):
    grip = ROBOTS[name].gripper
    np.testing.assert_allclose(grip.joint_target(np.array([0.0, 1.0, 0.5])),
                               [grip.q_open, grip.q_close, 0.5 * (grip.q_open + grip.q_close)])
    assert grip.force > 0


def test_vega1_smoothing_is_the_papers_ema():
    """A step command through the actuator filter equals the paper's EMA, a = 0.01 per 2 ms tick."""
    assert abs(vega1.EMA_TIME_CONSTANT - ema_time_constant(0.01, 0.002)) < 1e-12
    m = vega1.build(fixed_root=True).compile()
    d = mujoco.MjData(m)
    a = m.actuator("L_arm_j3").id
    d.ctrl[a] = 1.0
    mujoco.mj_step(m, d, nstep=int(round(0.1 / m.opt.timestep)))
    ema = 1.0 - (1.0 - 0.01) ** 50  # 0.1 s of 500 Hz ticks
    np.testing.assert_allclose(d.act[m.actuator_actadr[a]], ema, rtol=1e-6)


def test_cameras_and_keypoint_sites_exist():
    for robot in ROBOTS.values():
        m = robot.build().compile()
        m.camera(robot.camera)
        for site in robot.keypoints + robot.grasp_sites:
            m.site(site)
