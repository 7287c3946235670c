"""Two humans into the shared pose space (paper, appendix "Data Preprocessing").

From the 70 mhr70 keypoints of each person (world convention: x forward, y left, z up, metres):
the nine joints in the robots' order (neck, left/right wrist, left/right elbow, left/right
shoulder, left/right hip), recentred at the neck, rotated by the task's fixed R_role (intrinsic
XYZ Euler angles in degrees, the paper's training table); for the person standing in for Vega1,
the base-velocity pseudo-joint (vx, vy, wz) from finite differences of the rotated but uncentred
mid-hip and of the unwrapped inter-hip azimuth, times 0.667. Result: (T, 57), the robots' layout.
"""

from __future__ import annotations

import numpy as np

from duet_envs.human.mhr70 import LEFT_HIP, NINE_JOINTS, RIGHT_HIP  # noqa: F401 (re-exported)

HUMAN_SPEED_SCALE = 0.667  # the paper's factor matching human to Dexmate odometry speeds


def role_rotation_deg(task: str) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """The paper's R_role of `task` (intrinsic XYZ Euler angles, deg) for (G1's person, Vega1's
    person), from the task's file (`role_rotation_deg`); variants share their task's."""
    from duet_envs.registration import make_task

    return make_task(task).role_rotation_deg


def rotation_intrinsic_xyz(degrees) -> np.ndarray:
    """Rotation matrix of intrinsic X-Y-Z Euler angles (degrees): R = Rx(a) Ry(b) Rz(c)."""
    a, b, c = np.radians(np.asarray(degrees, float))
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return rx @ ry @ rz


def nine_joints(keypoints: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """(T, 9, 3): the nine joints, rotated by R_role, minus the neck."""
    joints = keypoints[:, list(NINE_JOINTS)] @ rotation.T
    return joints - joints[:, :1]


def base_velocity(keypoints: np.ndarray, rotation: np.ndarray, dt: float,
                  scale: float = HUMAN_SPEED_SCALE) -> np.ndarray:
    """(T, 3) (vx, vy, wz) of the person standing in for Vega1: finite differences of the rotated,
    uncentred mid-hip and of the unwrapped azimuth of the inter-hip vector, times `scale`. The
    first frame repeats the second's velocity."""
    hips = keypoints[:, [LEFT_HIP, RIGHT_HIP]] @ rotation.T
    mid = hips.mean(axis=1)
    across = hips[:, 0] - hips[:, 1]
    azimuth = np.unwrap(np.arctan2(across[:, 1], across[:, 0]))
    velocity = np.zeros((len(keypoints), 3))
    if len(keypoints) > 1:
        velocity[1:, :2] = np.diff(mid[:, :2], axis=0) / dt
        velocity[1:, 2] = np.diff(azimuth) / dt
        velocity[0] = velocity[1]
    return scale * velocity


def human_pose(g1_person: np.ndarray, vega1_person: np.ndarray, task: str, dt: float) -> np.ndarray:
    """(T, 57) pose from two people's (T, 70, 3) keypoints for `task` (its R_role)."""
    r_g1, r_vega1 = (rotation_intrinsic_xyz(d) for d in role_rotation_deg(task))
    return np.concatenate([nine_joints(g1_person, r_g1).reshape(len(g1_person), 27),
                           nine_joints(vega1_person, r_vega1).reshape(len(vega1_person), 27),
                           base_velocity(vega1_person, r_vega1, dt)], axis=1)
