"""Two humans into the shared pose space (paper, appendix "Data Preprocessing").

From the 70 mhr70 keypoints of each person (world convention: x forward, y left, z up, metres):
the nine joints in the robots' order (neck, left/right wrist, left/right elbow, left/right
shoulder, left/right hip), recentred at the neck, rotated by the recording's R_role (intrinsic
XYZ Euler angles in degrees); for the person standing in for Vega1,
the base-velocity pseudo-joint (vx, vy, wz) from finite differences of the rotated but uncentred
mid-hip and of the unwrapped inter-hip azimuth, times 0.667. Result: (T, 57), the robots' layout.

R_role maps the master camera's world-convention axes (x along the optical axis, y to the image's
left, z to its top) into the frame of the robot the person stands in for, at the heading it works
at (x forward, y left, z up): then a person's pose and a robot's share one frame. The paper's
angles (`role_rotation_deg`, its training table) hold for its own camera placement, and are the
default for a real recording that states none; a recording made elsewhere states its own, as every
simulated recording does (`role_rotation_from_camera`, from its master camera's extrinsics and the
task's `working_yaw`).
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


def role_rotation_from_camera(camera_rot: np.ndarray, heading_yaw: float) -> np.ndarray:
    """R_role (3, 3) of a person filmed by a master camera whose optical-frame rotation in the
    world is `camera_rot` (columns: optical x right, y down, z forward), standing in for a robot
    that works at world heading `heading_yaw` (rad, about +z). Maps the camera's world-convention
    axes into the robot's working frame; the camera's pitch and roll come out with it, so z is
    the world's up."""
    from duet_envs.human.pipeline.calibration import OPTICAL_TO_WORLD
    from duet_envs.tasks.motion import rot_z

    camera_to_world = np.asarray(camera_rot, float) @ OPTICAL_TO_WORLD.T
    return rot_z(heading_yaw).T @ camera_to_world


def euler_intrinsic_xyz(rotation: np.ndarray) -> np.ndarray:
    """Intrinsic X-Y-Z Euler angles (degrees) of a rotation matrix: the inverse of
    `rotation_intrinsic_xyz` (the middle angle in [-90, 90])."""
    r = np.asarray(rotation, float)
    b = np.arcsin(np.clip(r[0, 2], -1.0, 1.0))
    if abs(r[0, 2]) < 1.0 - 1e-9:
        a, c = np.arctan2(-r[1, 2], r[2, 2]), np.arctan2(-r[0, 1], r[0, 0])
    else:  # gimbal lock: only a + c (or a - c) is defined; put it all in a
        a, c = np.arctan2(r[2, 1], r[1, 1]), 0.0
    return np.degrees([a, b, c])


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


def human_pose(g1_person: np.ndarray, vega1_person: np.ndarray, task: str, dt: float,
               rotation_deg=None) -> np.ndarray:
    """(T, 57) pose from two people's (T, 70, 3) keypoints for `task`. rotation_deg: R_role of
    (G1's person, Vega1's person) as intrinsic XYZ Euler angles (deg); None: the paper's for
    `task` (`role_rotation_deg`)."""
    degrees = role_rotation_deg(task) if rotation_deg is None else rotation_deg
    r_g1, r_vega1 = (rotation_intrinsic_xyz(d) for d in degrees)
    return np.concatenate([nine_joints(g1_person, r_g1).reshape(len(g1_person), 27),
                           nine_joints(vega1_person, r_vega1).reshape(len(vega1_person), 27),
                           base_velocity(vega1_person, r_vega1, dt)], axis=1)
