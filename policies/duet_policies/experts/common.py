"""Pieces every scripted expert uses (smooth phases and rotations live in duet_envs.tasks.motion, shared
with the simulated human demonstrators): axis-angle rotations, frames, base driving, and
compensation of Vega1's command smoothing."""

from __future__ import annotations

import numpy as np

from duet_envs.tasks.motion import axis_angle, phase, rot_z  # noqa: F401 (re-exported: the experts import them from here)
from duet_envs.robots.vega1 import EMA_TIME_CONSTANT


def to_root(root_pos: np.ndarray, root_rot: np.ndarray, pos: np.ndarray, rot: np.ndarray):
    """A world pose expressed in a robot's root frame."""
    return root_rot.T @ (pos - root_pos), root_rot.T @ rot


def drive_base(base_obs: np.ndarray, goal_xy: np.ndarray, goal_yaw: float, limits, gain: float = 1.5,
               yaw_gain: float = 2.0) -> np.ndarray:
    """Base velocity command (vx, vy, wz in the base frame) toward a goal pose (world).

    base_obs: the env's `vega1_base` observation (x, y, yaw, vx, vy, wz)."""
    x, y, yaw = base_obs[:3]
    err_world = np.asarray(goal_xy, float) - (x, y)
    c, s = np.cos(yaw), np.sin(yaw)
    err_base = np.array([c * err_world[0] + s * err_world[1], -s * err_world[0] + c * err_world[1]])
    yaw_err = (goal_yaw - yaw + np.pi) % (2 * np.pi) - np.pi
    cmd = np.array([gain * err_base[0], gain * err_base[1], yaw_gain * yaw_err])
    return np.clip(cmd, -np.asarray(limits), np.asarray(limits))


class LeadCompensator:
    """Cancels the lag of Vega1's EMA on a ramp: command = desired + tau * d(desired)/dt.

    A first-order filter with time constant tau trails a ramp by tau seconds; adding tau times the
    ramp's slope makes the filtered command track the desired one."""

    def __init__(self, dt: float, tau: float = EMA_TIME_CONSTANT):
        self.dt = dt
        self.tau = tau
        self._previous: np.ndarray | None = None

    def reset(self, value: np.ndarray) -> None:
        self._previous = np.array(value, float)

    def __call__(self, desired: np.ndarray) -> np.ndarray:
        desired = np.asarray(desired, float)
        previous = desired if self._previous is None else self._previous
        self._previous = desired.copy()
        return desired + self.tau * (desired - previous) / self.dt
