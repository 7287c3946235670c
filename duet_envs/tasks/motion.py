"""Small motion primitives shared by the scripted experts (`duet_policies.experts`) and the
simulated human demonstrators (`duet_envs.human.sim.plans`): minimum-jerk phases and rotation
matrices about one axis. Angles in radians, times in seconds; rotations act on column vectors."""

from __future__ import annotations

import numpy as np


def smoothstep(u: float) -> float:
    """Minimum-jerk profile on [0, 1]: 0 -> 1 with zero velocity and acceleration at both ends."""
    u = float(np.clip(u, 0.0, 1.0))
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


def phase(t: float, start: float, end: float) -> float:
    """Progress (0..1, smoothed) of a phase that runs from `start` to `end` seconds."""
    if end <= start:
        return 1.0 if t >= end else 0.0
    return smoothstep((t - start) / (end - start))


def rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix of `angle` rad about `axis` (any non-zero length; Rodrigues)."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)
