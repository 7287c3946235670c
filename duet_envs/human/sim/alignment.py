"""Do the simulated people land in the robots' frame? Checks on ground-truth keypoints.

The pose head is pretrained on people and fine-tuned on robots, so a person's nine joints, rotated
by R_role (duet_envs.human.pipeline.pose), must lie as the robot's keypoints do: facing +x, the left
shoulder on +y, and a person walking forward giving a positive vx. These functions measure that on
the simulated people's true keypoints seen through the master camera's world-convention axes (what
the pipeline recovers, without its estimation error), for any R_role.
"""

from __future__ import annotations

import numpy as np

from duet_envs.human.mhr70 import LEFT_HIP, LEFT_SHOULDER, RIGHT_HIP, RIGHT_SHOULDER
from duet_envs.human.pipeline.calibration import optical_to_world
from duet_envs.human.pipeline.pose import base_velocity
from duet_envs.human.sim.estimator import world_to_optical

WALKING_SPEED = 0.15  # m/s: a person's mid-hip moving faster than this along their facing walks
HEADING_COS = 0.7     # ... while facing within about 45 degrees of the robot's working heading


def camera_axes(keypoints_world: np.ndarray, camera_pos: np.ndarray, camera_rot: np.ndarray) -> np.ndarray:
    """(T, 70, 3) world keypoints in the master camera's world-convention axes (x along the optical
    axis, y left, z up of the image), as the pipeline's calibration yields them."""
    k = np.asarray(keypoints_world, float)
    return optical_to_world(world_to_optical(k.reshape(-1, 3), camera_pos, camera_rot)).reshape(k.shape)


def _facing(keypoints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per frame, the shoulder vector (left minus right) and the horizontal facing direction
    (shoulder vector x up), unit length."""
    across = keypoints[:, LEFT_SHOULDER] - keypoints[:, RIGHT_SHOULDER]
    forward = np.cross(across, [0.0, 0.0, 1.0])[:, :2]
    return across, forward / np.maximum(np.linalg.norm(forward, axis=1, keepdims=True), 1e-9)


def alignment(keypoints_camera: np.ndarray, rotation: np.ndarray) -> dict[str, float]:
    """Fractions of frames, after R_role (`rotation`, 3 x 3), in which the person faces +x (within
    45 degrees) and has the left shoulder on the +y side of the right one."""
    k = np.asarray(keypoints_camera, float) @ np.asarray(rotation, float).T
    across, forward = _facing(k)
    return {"faces_x": float(np.mean(forward[:, 0] > abs(np.sin(np.pi / 4)))),
            "left_on_y": float(np.mean(across[:, 1] > 0.0))}


def walking_vx(keypoints_world: np.ndarray, keypoints_camera: np.ndarray, rotation: np.ndarray,
               working_yaw: float, dt: float) -> tuple[float, int]:
    """(fraction, frames): over the frames in which the person walks forward (mid-hip speed along
    their own facing above WALKING_SPEED) while facing the robot's working heading, the fraction
    in which the pipeline's vx (`base_velocity` through `rotation`) is positive; NaN if none."""
    world = np.asarray(keypoints_world, float)
    _, facing = _facing(world)
    mid = world[:, [LEFT_HIP, RIGHT_HIP]].mean(axis=1)[:, :2]
    speed = np.sum(np.gradient(mid, dt, axis=0) * facing, axis=1) if len(mid) > 1 else np.zeros(len(mid))
    heading = np.array([np.cos(working_yaw), np.sin(working_yaw)])
    walking = (speed > WALKING_SPEED) & (facing @ heading > HEADING_COS)
    if not walking.any():
        return float("nan"), 0
    vx = base_velocity(np.asarray(keypoints_camera, float), np.asarray(rotation, float), dt)[:, 0]
    return float(np.mean(vx[walking] > 0.0)), int(walking.sum())
