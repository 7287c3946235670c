"""The description every robot module fills in: names in action order, keypoints, camera, limits."""

from __future__ import annotations

import dataclasses
from typing import Callable

import mujoco
import numpy as np

from duet_envs.robots.base import GripperSpec


@dataclasses.dataclass(frozen=True)
class Robot:
    """One embodiment, as the envs see it.

    name:            agent name and MJCF prefix ("g1", "vega1").
    joints:          actuated arm/torso/head joints, in the order of this robot's joint block.
    joint_limits:    (n, 2) position limits of `joints` (rad); targets are clipped to them.
    grippers:        hand names in action order ("left", "right").
    gripper:         the gripper's open/close positions and force limit.
    finger_joints:   per hand, the two finger slide joints.
    grasp_sites:     per hand, the site between the pads (the end-effector frame).
    keypoints:       the paper's 9 pose keypoints, as site names, in the paper's order.
    camera:          egocentric camera name.
    root_body:       the body whose frame the pose and end-effector targets are expressed in.
    base_velocity_limits: (vx m/s, vy m/s, wz rad/s) for a mobile base; None for a fixed root.
    build:           `build(fixed_root: bool) -> MjSpec`; fixed_root welds the root at the origin
                     (the model mink's IK runs on).
    arm_joints:      the joints of both arms (a subset of `joints`).
    ee_workspace:    (low xyz, high xyz) box in the root frame (m) that end-effector targets are
                     clipped to (control_mode "ee").
    """

    name: str
    joints: tuple[str, ...]
    joint_limits: np.ndarray
    grippers: tuple[str, ...]
    gripper: GripperSpec
    finger_joints: tuple[tuple[str, str], ...]
    grasp_sites: tuple[str, ...]
    keypoints: tuple[str, ...]
    camera: str
    root_body: str
    build: Callable[..., mujoco.MjSpec]
    arm_joints: tuple[str, ...] = ()
    ee_workspace: tuple[tuple[float, float, float], tuple[float, float, float]] = ((-1.0,) * 3, (1.0,) * 3)
    base_velocity_limits: tuple[float, float, float] | None = None
    home: dict[str, float] = dataclasses.field(default_factory=dict)

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def n_grasp(self) -> int:
        return len(self.grippers)

    @property
    def n_base(self) -> int:
        return 0 if self.base_velocity_limits is None else 3

    @property
    def action_size(self) -> int:
        return self.n_joints + self.n_grasp + self.n_base

    def arm_mask(self) -> np.ndarray:
        """Boolean mask over `joints`: True for arm joints."""
        return np.isin(np.array(self.joints), np.array(self.arm_joints))

    def home_qpos(self) -> np.ndarray:
        """Joint positions of the home posture, in `joints` order (rad)."""
        return np.array([self.home.get(j, 0.0) for j in self.joints])

