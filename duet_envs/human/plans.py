"""Task plans for the two simulated demonstrators, with human timing.

A plan is open-loop: `reset(scene, rng)` reads the episode's start (object poses drawn by the
task's own `initialize_episode`, privileged, as the scripted experts read them) and draws the
people's own variation (where they start, their tempo) from `rng`; `posture(role, t)` is then a
smooth function of time. The geometry is the scripted robot experts' (policies/experts/*.py):
the same grasp points, the same arcs, the same phases; the timing is the paper's human clip
(the robot clip divided by 1.5, "Data Preprocessing": T3 13 s instead of 20 s) with minimum-jerk
profiles, and the bodies walk in from a few decimetres back rather than starting at the table.

Roles: "g1" is the person standing in for G1, "vega1" the one standing in for Vega1; they stand
where the robots work and use the hands the robots use.
"""

from __future__ import annotations

import numpy as np

from duet_envs.human.body import Posture, rest_hands


def smoothstep(u: float) -> float:
    """Minimum-jerk profile on [0, 1] (zero velocity and acceleration at both ends)."""
    u = float(np.clip(u, 0.0, 1.0))
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


def phase(t: float, start: float, end: float) -> float:
    if end <= start:
        return 1.0 if t >= end else 0.0
    return smoothstep((t - start) / (end - start))


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def slerp_rot(r0: np.ndarray, r1: np.ndarray, u: float) -> np.ndarray:
    """Rotation on the geodesic from r0 (u = 0) to r1 (u = 1)."""
    rel = r0.T @ r1
    angle = float(np.arccos(np.clip((np.trace(rel) - 1) / 2, -1.0, 1.0)))
    if angle < 1e-9:
        return r1.copy()
    if np.pi - angle < 1e-6:
        # Half turn: the axis is the eigenvector of rel with eigenvalue 1.
        w, v = np.linalg.eigh((rel + rel.T) / 2)
        axis = v[:, np.argmax(w)]
    else:
        axis = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]]) / (2 * np.sin(angle))
    return r0 @ axis_angle(axis, u * angle)


def blend_pose(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray], u: float):
    return (1 - u) * a[0] + u * b[0], slerp_rot(a[1], b[1], u)


class BoardTiltingHumans:
    """T3 Board Tilting by two people (13 s): both walk to the board's ends, lean in, pinch the
    board's far corners (G1's person with the left hand, Vega1's with the right, as the robots),
    lift the far edge together along the expert's arc about the table's -y edge to TILT_DEG,
    hold while the items slide into the bin, lower the board and let go.

    Phases (s, before the episode's tempo factor): walk 0 - 2.0; lean and reach the pre-grasp
    2.0 - 3.4 (10 cm outside the board's end); slide in 3.4 - 4.2; close 4.2 - 4.7; tilt
    4.7 - 7.6; hold 7.6 - 9.4; lower 9.4 - 11.2; open 11.2 - 11.6; straighten up 11.6 - 12.8.
    """

    clip_seconds = 13.0
    times = dict(walk=2.0, reach=3.4, approach=4.2, close=4.7, tilt=7.6, hold=9.4, lower=11.2, release=11.6,
                 recover=12.8)
    tilt_deg = 32.0
    pregrasp_back = 0.10
    grasp_depth = 0.022  # m inside the board's end: the palm stays 3 mm clear of it
    grasp_inset = 0.05
    stand_back = 0.42    # m: pelvis behind the grasp point along the person's forward axis
    stand_aside = 0.15   # m: pelvis toward -y of the grasp point (the grasping hand reaches in)
    lean = 0.45          # rad, torso forward pitch while working
    drop = 0.10          # m, knee bend while working

    def reset(self, scene, rng: np.random.Generator) -> None:
        from duet_envs.tasks import board_tilting as T

        d = scene.data
        board_pos = d.body("board").xpos.copy()
        board_rot = d.body("board").xmat.reshape(3, 3).copy()
        yaw = float(np.arctan2(board_rot[1, 0], board_rot[0, 0]))
        hx = T.BOARD_HALF[0] - self.grasp_depth
        hy = T.BOARD_HALF[1] - self.grasp_inset
        self.tempo = float(rng.uniform(0.93, 1.03))  # < 1 is faster; the clip stays 13 s
        self.grasp = {"g1": board_pos + board_rot @ np.array([-hx, hy, 0.0]),
                      "vega1": board_pos + board_rot @ np.array([hx, hy, 0.0])}
        # Grasp-site axes (approach, side, closing): approach along the board toward its middle,
        # closing vertical: a finger above and one below the board's end.
        self.grasp_rot = {"g1": rot_z(yaw), "vega1": rot_z(yaw) @ np.diag([-1.0, 1.0, -1.0])}
        self.hand = {"g1": "left", "vega1": "right"}
        self.pivot = np.array([board_pos[0], -T.TABLE_HALF_XY[1], T.TABLE_TOP_Z])
        self.axis = board_rot[:, 0]
        self.work, self.start = {}, {}
        for role, facing in (("g1", yaw), ("vega1", yaw + np.pi)):
            fwd = np.array([np.cos(facing), np.sin(facing)])
            left = np.array([-fwd[1], fwd[0]])
            g = self.grasp[role][:2]
            side = 1.0 if self.hand[role] == "left" else -1.0
            spot = g - self.stand_back * fwd - side * self.stand_aside * left
            self.work[role] = np.array([spot[0], spot[1], facing])
            back = rng.uniform(0.15, 0.4)
            self.start[role] = np.array([*(spot - back * fwd + rng.uniform(-0.15, 0.15) * left),
                                         facing + rng.uniform(-0.3, 0.3)])
        self.jitter = {role: rng.uniform(-0.01, 0.01, size=3) for role in ("g1", "vega1")}

    def grip(self, t: float) -> float:
        p = self._t
        return phase(t, p["approach"], p["close"]) * (1.0 - phase(t, p["lower"], p["release"]))

    @property
    def _t(self) -> dict[str, float]:
        return {k: v * self.tempo for k, v in self.times.items()}

    def posture(self, role: str, t: float) -> Posture:
        p = self._t
        walk = phase(t, 0.0, p["walk"])
        root = (1 - walk) * self.start[role] + walk * self.work[role]
        # Straighten up only once the hand has backed out of the grasp (the second half of recovery).
        mid = 0.5 * (p["release"] + p["recover"])
        bend = phase(t, p["walk"] * 0.6, p["reach"]) * (1.0 - phase(t, mid, p["recover"]))
        x, y, yaw = root
        lean, drop = self.lean * bend, self.drop * bend
        hands = rest_hands(x, y, yaw, drop, lean)
        side = self.hand[role]
        grasp, rot = self.grasp[role] + self.jitter[role] * np.array([1.0, 1.0, 0.0]), self.grasp_rot[role]
        approach = rot[:, 0]
        out = 1.0 - phase(t, p["reach"], p["approach"])
        pos = grasp - approach * self.pregrasp_back * out
        angle = np.radians(self.tilt_deg) * (phase(t, p["close"], p["tilt"]) - phase(t, p["hold"], p["lower"]))
        turn = axis_angle(self.axis, angle)
        working = (self.pivot + turn @ (pos - self.pivot), turn @ rot)
        # To the pre-grasp from the rest posture, and back after letting go (backing out first).
        to_work = phase(t, p["walk"] * 0.6, p["reach"])
        back_out = phase(t, p["release"], p["recover"])
        if back_out > 0:
            retreat = (working[0] - approach * self.pregrasp_back * min(1.0, 2 * back_out), working[1])
            hands[side] = blend_pose(retreat, hands[side], smoothstep(max(0.0, 2 * back_out - 1)))
        else:
            hands[side] = blend_pose(hands[side], working, to_work)
        return Posture(x, y, yaw, hands=hands, drop=drop, lean=lean, head_pitch=0.35 + 0.2 * bend,
                       grip={"left": 0.0, "right": 0.0} | {side: self.grip(t)})


PLANS = {"BoardTilting": BoardTiltingHumans, "BoardTilting-OOD": BoardTiltingHumans}
