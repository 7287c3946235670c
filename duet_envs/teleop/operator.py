"""A scripted operator: the controller inputs a person would give to bring their robot's hands
to wanted poses, through the same mapping and jog limits as everyone else.

Used to check that the interface can do a task (tests, benchmarks/retarget.py), and to make
input logs from any planner: the operator only ever produces `ControllerState`s, so what it
records replays like a person's session. Inputs are limited as a gamepad's are: sticks analog
(with the mapping's dead zone), the d-pad digital (-1, 0, 1), one wrist axis at a time.
"""

from __future__ import annotations

import mujoco
import numpy as np

from duet_envs.teleop import mapping
from duet_envs.teleop.devices import ControllerState


def stick(v) -> tuple[float, float]:
    """The stick deflection whose dead-zoned output is `v` (x right, y up; clipped to the rim)."""
    v = np.asarray(v, float)
    r = float(np.linalg.norm(v))
    if r < 1e-9:
        return (0.0, 0.0)
    r_in = mapping.STICK_DEADZONE + (1.0 - mapping.STICK_DEADZONE) * min(r, 1.0)
    return (float(v[0] / r * r_in), float(v[1] / r * r_in))


def _rotation_vector(r: np.ndarray) -> np.ndarray:
    angle = float(np.arccos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)))
    if angle < 1e-9:
        return np.zeros(3)
    return angle / (2.0 * np.sin(angle)) * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])


class JogOperator:
    """One operator jogging one hand of their robot (the other hand's stick stays centred).

    name: "g1" or "vega1". hand: 0 (left) or 1 (right). dt: the session's tick (s).
    """

    def __init__(self, name: str, hand: int, dt: float = 0.1):
        self.name, self.hand, self.dt = name, int(hand), float(dt)

    def arms(self, target: np.ndarray, position: np.ndarray, rotation: np.ndarray, grasp: float,
             buttons=()) -> ControllerState:
        """Inputs that move the hand's target (`target`: the session's (7,) target of this hand:
        position, quaternion) toward `position` (m) and `rotation` (3, 3) in the root frame, with
        the grasp command `grasp` (0 opens with the grip, above 0 closes with the trigger)."""
        step = mapping.JOG_SPEED * self.dt
        delta = np.asarray(position, float) - target[:3]
        sticks = {"left_axis": (0.0, 0.0), "right_axis": (0.0, 0.0)}
        # Stick up = +x, stick left = +y (mapping's jog).
        sticks["left_axis" if self.hand == 0 else "right_axis"] = stick([-delta[1] / step, delta[0] / step])
        lift = float(np.sign(delta[2])) if abs(delta[2]) > 0.5 * mapping.LIFT_SPEED * self.dt else 0.0
        now = np.zeros(9)
        mujoco.mju_quat2Mat(now, target[3:])
        w = _rotation_vector(np.asarray(rotation) @ now.reshape(3, 3).T)  # root frame
        threshold = 0.5 * mapping.WRIST_SPEED * self.dt
        turn, held = 0.0, set(buttons)
        axis = int(np.argmax(np.abs(w)))  # one axis per tick: the one furthest off
        if abs(w[axis]) > threshold:
            if axis == 1:
                turn = float(np.sign(w[1]))
            elif axis == 0:
                turn = float(np.sign(w[0]))
                held.add("right_axis_click")  # the d-pad rolls about x while it is held
            else:
                turn = -float(np.sign(w[2]))  # d-pad left turns left (+z)
                held.add(mapping.YAW_MODIFIER[self.name])
        side = "left" if self.hand == 0 else "right"
        analog = {f"{side}_trigger": float(np.clip(grasp, 0.0, 1.0)), f"{side}_grip": 1.0 if grasp <= 0.0 else 0.0}
        return ControllerState.make(held, dpad=(turn, lift), **sticks, **analog)

    def drive(self, command, limits, buttons=()) -> ControllerState:
        """Vega1's sticks for the base command (vx, vy, wz) within `limits` (the drive layer)."""
        vx, vy, wz = (float(c) / float(lim) for c, lim in zip(command, limits))
        return ControllerState.make(buttons, right_axis=stick([-vy, vx]), left_axis=stick([-wz, 0.0]))
