"""Differential IK for one robot's hands with mink, in the robot's root frame.

Used by the env's end-effector control mode and by the scripted experts (`duet_policies.experts`):
one implementation for both.

Each robot gets its own IK model, the robot alone with its root fixed at the origin (G1 pelvis,
Vega1 base), so targets are expressed in the root frame and the task objects never enter the
problem. One `ArmIK` keeps its own commanded configuration between calls: the expert sends that
configuration as joint targets, so the commands are smooth whatever the measured state does.
"""

from __future__ import annotations

import mink
import mujoco
import numpy as np

from duet_envs.robots import Robot


class ArmIK:
    """IK on `robot`'s hand sites.

    posture_cost: weight pulling every joint toward the posture it started from (regularises the
    redundant arms and keeps idle joints still).
    frozen: joints (names) that IK must not move.
    """

    def __init__(self, robot: Robot, *, position_cost: float = 1.0, orientation_cost: float = 0.5,
                 posture_cost: float = 1e-2, frozen: tuple[str, ...] = ()):
        self.robot = robot
        self.model = robot.build(fixed_root=True).compile()
        self.configuration = mink.Configuration(self.model)
        self.joint_qpos = np.array([self.model.joint(j).qposadr[0] for j in robot.joints])
        self.hand_tasks = [mink.FrameTask(site, "site", position_cost=position_cost,
                                          orientation_cost=orientation_cost, lm_damping=1e-2)
                           for site in robot.grasp_sites]
        self.posture = mink.PostureTask(self.model, cost=posture_cost)
        self.limits = [mink.ConfigurationLimit(self.model)]
        free = [j for j in robot.joints if j not in frozen]
        self._frozen_dofs = [self.model.joint(j).dofadr[0] for j in frozen]
        self._free = free
        self.active = [False] * len(self.hand_tasks)

    def reset(self, joint_qpos: np.ndarray) -> None:
        """Start from the measured joint positions (rad, the robot's action order)."""
        q = self.configuration.q.copy()
        q[self.joint_qpos] = joint_qpos
        self.configuration.update(q)
        self.posture.set_target_from_configuration(self.configuration)

    def hand_pose(self, hand: int) -> tuple[np.ndarray, np.ndarray]:
        """Position (m) and rotation matrix of a hand's grasp site in the root frame, as commanded."""
        t = self.configuration.get_transform_frame_to_world(self.robot.grasp_sites[hand], "site")
        return t.translation(), t.rotation().as_matrix()

    def set_target(self, hand: int, position: np.ndarray, rotation: np.ndarray) -> None:
        target = mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(rotation), position)
        self.hand_tasks[hand].set_target(target)
        self.active[hand] = True

    def solve(self, dt: float, iterations: int = 3) -> np.ndarray:
        """Run `iterations` IK steps of `dt` seconds; returns joint targets (rad, action order)."""
        tasks = [t for t, on in zip(self.hand_tasks, self.active) if on] + [self.posture]
        constraints = []
        if self._frozen_dofs:
            constraints = [mink.DofFreezingTask(self.model, dof_indices=self._frozen_dofs)]
        for _ in range(iterations):
            vel = mink.solve_ik(self.configuration, tasks, dt, solver="daqp", damping=1e-3,
                                limits=self.limits, constraints=constraints)
            self.configuration.integrate_inplace(vel, dt)
        return self.configuration.q[self.joint_qpos].copy()


class HandFK:
    """Forward kinematics of `robot`'s hand sites in its root frame, on the fixed-root model IK
    runs on: the pose a set of joint targets commands (the inverse of `ArmIK`, so what the ee
    control mode would have been sent for the same motion)."""

    def __init__(self, robot: Robot):
        self.robot = robot
        self.model = robot.build(fixed_root=True).compile()
        self.data = mujoco.MjData(self.model)
        self.joint_qpos = np.array([self.model.joint(j).qposadr[0] for j in robot.joints])
        self.sites = [self.model.site(s).id for s in robot.grasp_sites]

    def __call__(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """joints (T, n_joints) rad, action order -> positions (T, hands, 3) m and rotation
        matrices (T, hands, 3, 3) of the grasp sites, root frame."""
        joints = np.asarray(joints, np.float64)
        if joints.ndim != 2 or joints.shape[1] != self.robot.n_joints:
            raise ValueError(f"joints must be (T, {self.robot.n_joints}), got {joints.shape}")
        pos = np.empty((len(joints), len(self.sites), 3))
        rot = np.empty((len(joints), len(self.sites), 3, 3))
        for t, q in enumerate(joints):
            self.data.qpos[self.joint_qpos] = q
            mujoco.mj_kinematics(self.model, self.data)
            pos[t] = self.data.site_xpos[self.sites]
            rot[t] = self.data.site_xmat[self.sites].reshape(-1, 3, 3)
        return pos, rot
