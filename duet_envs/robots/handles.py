"""One robot's indices in a compiled scene, and the writes that place it and set its joints.

`RobotHandles(model, name)` looks every index up once (joints, actuators, finger pads, sites,
camera, root body or mocap); the env, the tasks' `initialize_episode` hooks (through
`duet_envs.tasks.base.Physics`) and the scripted experts read the physics through them.
"""

from __future__ import annotations

import mujoco
import numpy as np

from duet_envs.robots import ROBOTS
from duet_envs.robots.g1 import PELVIS_HEIGHT
from duet_envs.robots.vega1 import BASE_JOINTS


class RobotHandles:
    """Indices of one robot's joints, actuators, sites and camera in the compiled scene."""

    def __init__(self, model: mujoco.MjModel, name: str):
        robot = ROBOTS[name]
        self.robot = robot
        p = f"{name}/"
        self.joint_qpos = np.array([model.jnt_qposadr[model.joint(p + j).id] for j in robot.joints])
        self.joint_dof = np.array([model.jnt_dofadr[model.joint(p + j).id] for j in robot.joints])
        self.joint_act = np.array([model.actuator(p + j).id for j in robot.joints])
        self.finger_qpos = np.array([[model.jnt_qposadr[model.joint(p + f).id] for f in pair]
                                     for pair in robot.finger_joints])
        self.finger_act = np.array([[model.actuator(p + f).id for f in pair] for pair in robot.finger_joints])
        # The pad geom of each finger (the finger body's only geom), per hand: (hand, 2).
        self.finger_pads = np.array([[int(model.body(p + f).geomadr[0]) for f in pair]
                                     for pair in robot.finger_joints])
        self.keypoint_sites = np.array([model.site(p + k).id for k in robot.keypoints])
        self.grasp_sites = np.array([model.site(p + s).id for s in robot.grasp_sites])
        self.root_body = model.body(p + robot.root_body).id
        self.camera = model.camera(p + robot.camera).id
        self.mocap = int(model.body_mocapid[self.root_body])
        if robot.base_velocity_limits is not None:
            self.base_qpos = np.array([model.jnt_qposadr[model.joint(p + j).id] for j in BASE_JOINTS])
            self.base_dof = np.array([model.jnt_dofadr[model.joint(p + j).id] for j in BASE_JOINTS])
            self.base_act = np.array([model.actuator(p + a).id for a in ("base_vx", "base_vy", "base_wz")])
        # Actuators with filter dynamics (Vega1's EMA) carry an activation state.
        acts = list(self.joint_act) + (list(self.base_act) if robot.base_velocity_limits else [])
        self.filtered_act = np.array([a for a in acts if model.actuator_dyntype[a] != 0], dtype=int)
        self.filtered_actadr = np.array([model.actuator_actadr[a] for a in self.filtered_act], dtype=int)

    def place(self, data: mujoco.MjData, pose) -> None:
        """Put the robot's root at `pose` (a RootPose: x, y in m, yaw in rad; world), at rest. G1
        stands with its pelvis at PELVIS_HEIGHT."""
        if self.mocap >= 0:
            data.mocap_pos[self.mocap] = [pose.x, pose.y, PELVIS_HEIGHT]
            data.mocap_quat[self.mocap] = [np.cos(pose.yaw / 2), 0.0, 0.0, np.sin(pose.yaw / 2)]
        else:
            data.qpos[self.base_qpos] = [pose.x, pose.y, pose.yaw]
            data.qvel[self.base_dof] = 0.0

    def set_joints(self, data: mujoco.MjData, qpos: np.ndarray, grasp: np.ndarray | None = None) -> None:
        """Set the joint positions (rad, action order; clipped to the limits) and hold them: the
        joint targets (and the EMA filter state) start equal to them, so nothing moves at reset.
        `grasp` (one command in [0, 1] per hand, default open) sets the fingers and their targets."""
        robot = self.robot
        qpos = np.clip(np.asarray(qpos, float), robot.joint_limits[:, 0], robot.joint_limits[:, 1])
        data.qpos[self.joint_qpos] = qpos
        data.qvel[self.joint_dof] = 0.0
        data.ctrl[self.joint_act] = qpos
        grasp = np.zeros(robot.n_grasp) if grasp is None else np.asarray(grasp, float)
        q_finger = robot.gripper.joint_target(grasp)
        for hand in range(robot.n_grasp):
            data.qpos[self.finger_qpos[hand]] = q_finger[hand]
            data.ctrl[self.finger_act[hand]] = q_finger[hand]
        data.act[self.filtered_actadr] = data.ctrl[self.filtered_act]

    def root_pose(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """World position (m) and rotation matrix of the robot's root frame (copies)."""
        return data.xpos[self.root_body].copy(), data.xmat[self.root_body].reshape(3, 3).copy()
