"""Task plans for the two simulated demonstrators, with human timing.

A plan is open-loop: `reset(scene, rng)` reads the episode's start (object poses drawn by the
task's own `initialize_episode`, privileged, as the scripted experts read them) and draws the
people's own variation (where they start, their tempo) from `rng`; `posture(role, t)` is then a
smooth function of time. The geometry is the scripted robot experts'
(policies/duet_policies/experts/*.py): the same grasp points, the same arcs, the same phases; the
timing is the paper's human clip (the robot clip divided by 1.5, "Data Preprocessing": T3 13 s
instead of 20 s) with minimum-jerk profiles, and the bodies walk in from a few decimetres back
rather than starting at the table.

Roles: "g1" is the person standing in for G1, "vega1" the one standing in for Vega1; they stand
where the robots work and use the hands the robots use.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from duet_envs.human.sim.body import Posture, rest_hands
from duet_envs.tasks import board_tilting
from duet_envs.tasks.motion import axis_angle, phase, rot_z, smoothstep


def slerp_rot(r0: np.ndarray, r1: np.ndarray, u: float) -> np.ndarray:
    """Rotation on the geodesic from r0 (u = 0) to r1 (u = 1)."""
    rel = r0.T @ r1
    angle = float(np.arccos(np.clip((np.trace(rel) - 1) / 2, -1.0, 1.0)))
    if angle < 1e-6:
        return r1.copy()
    if np.pi - angle < 1e-3:
        # Half turn: the axis is the eigenvector of rel with eigenvalue 1.
        w, v = np.linalg.eigh((rel + rel.T) / 2)
        axis = v[:, np.argmax(w)]
    else:
        axis = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]]) / (2 * np.sin(angle))
    return r0 @ axis_angle(axis, u * angle)


def blend_pose(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray], u: float):
    return (1 - u) * a[0] + u * b[0], slerp_rot(a[1], b[1], u)


class HumanPlan:
    """What every plan provides: `reset(scene, rng)`, `posture(role, t)`, and `observe(scene, t)`
    called after every 0.1 s step (a plan may read where an object really is)."""

    clip_seconds: float

    def observe(self, scene, t: float) -> None:
        pass


class BoardTiltingHumans(HumanPlan):
    """T3 Board Tilting by two people (13 s): both walk to the board's ends, lean in, pinch the
    board's far corners (G1's person with the left hand, Vega1's with the right, as the robots),
    lift the far edge together along the expert's arc about the table's -y edge to TILT_DEG,
    hold while the items slide into the bin, lower the board and let go.

    Phases (s, before the episode's tempo factor): walk 0 - 2.0; lean and reach the pre-grasp
    2.0 - 3.4 (10 cm outside the board's end); slide in 3.4 - 4.2; close 4.2 - 4.7; tilt
    4.7 - 7.6; hold 7.6 - 9.4; lower 9.4 - 11.2; open 11.2 - 11.6; straighten up 11.6 - 12.8.
    """

    clip_seconds = 13.0
    times: ClassVar[dict[str, float]] = dict(walk=2.0, reach=3.4, approach=4.2, close=4.7, tilt=7.6, hold=9.4, lower=11.2, release=11.6,
                 recover=12.8)
    grasp_depth = 0.022  # m inside the board's end: the palm stays 3 mm clear of it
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
        self.tempo = float(rng.uniform(0.93, 1.03))  # < 1 is faster; the clip stays 13 s
        # The expert's grasps and arc (the task file's geometry), the people's own grasp depth.
        grasps = T.corner_grasps(board_pos, board_rot, self.grasp_depth)
        self.grasp = {role: pos for role, (pos, _) in grasps.items()}
        self.grasp_rot = {role: rot for role, (_, rot) in grasps.items()}
        self.hand = dict(T.GRASP_HAND)
        self.pivot, self.axis = T.tilt_hinge(board_pos, board_rot)
        self.tilt_deg, self.pregrasp_back = T.TILT_DEG, T.PREGRASP_BACK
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
        working = board_tilting.tilted(self.pivot, self.axis, angle, pos, rot)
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




def to_frame(root: np.ndarray, pose: tuple[np.ndarray, np.ndarray]):
    """A world pose in the frame of a person's root (x, y, yaw; the floor under the mid-hip)."""
    r = rot_z(root[2])
    return r.T @ (pose[0] - np.array([root[0], root[1], 0.0])), r.T @ pose[1]


def from_frame(root: np.ndarray, pose: tuple[np.ndarray, np.ndarray]):
    r = rot_z(root[2])
    return r @ pose[0] + np.array([root[0], root[1], 0.0]), r @ pose[1]


def lerp_root(a: np.ndarray, b: np.ndarray, u: float) -> np.ndarray:
    """Root poses (x, y, yaw) blended along the shorter turn."""
    dyaw = (b[2] - a[2] + np.pi) % (2 * np.pi) - np.pi
    return np.array([a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1]), a[2] + u * dyaw])


class DollPassingHumans(HumanPlan):
    """T4 Doll Passing by two people (20 s): Vega1's person walks up to the stool, pinches the
    sitting doll by its hips with the left hand from the doll's left (the expert's grasp), lifts
    it, carries it over and holds it out in front of G1's person, who pinches its chest with the
    left hand from the doll's right (read where the doll really is, as the expert does); Vega1's
    person lets go and draws the hand back, G1's person draws the doll in.

    Phases (s): Vega1 walk in 0 - 2.2, reach the pre-grasp (12 cm out, 10 cm up) 1.2 - 2.6, lower
    2.6 - 3.2, slide in 3.2 - 4.0, close 4.0 - 4.5, lift 17.5 cm 4.5 - 5.4, carry 5.4 - 7.6; G1 reach
    (13 cm short) 6.4 - 8.4, slide in 8.4 - 9.6, close 9.6 - 10.2; Vega1 opens 10.2 - 10.7,
    withdraws 14 cm 10.7 - 11.8, back to rest 11.8 - 13.2 while G1 draws the doll 10 cm in.
    """

    clip_seconds = 20.0
    times: ClassVar[dict[str, float]] = dict(walk=2.2, reach=2.6, lower=3.2, approach=4.0, close=4.5, lift=5.4, carry=7.6, g_reach0=6.4,
                 g_reach=8.4, g_approach=9.6, g_close=10.2, release=10.7, withdraw=11.8, retreat=13.2)
    vega1_grasp_point = (0.0, 0.01, -0.03)
    g1_grasp_point = (0.0, -0.01, 0.035)
    pregrasp_back, pregrasp_up, lift, withdraw = 0.12, 0.10, 0.175, 0.14
    g1_pregrasp_back, g1_draw_in, handover_ahead = 0.13, 0.10, 0.45
    squeeze = 0.004
    stand_back, stand_aside, lean, drop = 0.40, 0.17, 0.45, 0.10

    def reset(self, scene, rng: np.random.Generator) -> None:
        from duet_envs.human.sim.body import GRIP
        from duet_envs.tasks import doll_passing as T

        d = scene.data
        doll_pos, doll_rot = d.body("doll").xpos.copy(), d.body("doll").xmat.reshape(3, 3).copy()
        self.tempo = float(rng.uniform(0.95, 1.03))
        q_squeezed = T.TORSO_HALF[0] - self.squeeze
        self.closed = (GRIP.q_open - q_squeezed) / (GRIP.q_open - GRIP.q_close)
        g1 = scene.placed["g1"]
        self.g1_root = np.array([g1.x, g1.y, g1.yaw])
        v = scene.placed["vega1"]
        self.v_start = np.array([v.x, v.y, v.yaw])
        grasp = (doll_pos + doll_rot @ np.array(self.vega1_grasp_point), self._vega1_rot(doll_rot))
        self.v_pick = self._stand_for(grasp)
        fwd_g1 = rot_z(g1.yaw)[:, 0]
        present_pos = np.array([g1.x, g1.y, 0.0]) + self.handover_ahead * fwd_g1
        present_pos[2] = T.DOLL_REST_Z + self.lift
        self.present = (present_pos, rot_z(g1.yaw + T.DOLL_NOMINAL_YAW))
        self.v_hand = opposed = to_frame(self.v_pick, grasp)
        self.v_hand_lifted = (opposed[0] + np.array([0.0, 0.0, self.lift]), opposed[1])
        present_grasp = (self.present[0] + self.present[1] @ np.array(self.vega1_grasp_point),
                         self._vega1_rot(self.present[1]))
        self.v_hand_over = self._stand_for(present_grasp)
        self.doll_seen = None
        self.jitter = rng.uniform(-0.005, 0.005, size=3)

    def _vega1_rot(self, doll_rot):
        x, y, z = doll_rot.T
        return np.stack([-y, -z, x], axis=1)

    def _g1_rot(self, doll_rot):
        x, y, z = doll_rot.T
        return np.stack([y, -z, -x], axis=1)

    def _stand_for(self, grasp) -> np.ndarray:
        """The root pose from which the left hand reaches `grasp` in the working posture: facing
        the grasp's approach, the hand ahead and to the left."""
        a = grasp[1][:, 0]
        yaw = float(np.arctan2(a[1], a[0]))
        r = rot_z(yaw)
        xy = grasp[0][:2] - self.stand_back * r[:2, 0] - self.stand_aside * r[:2, 1]
        return np.array([xy[0], xy[1], yaw])

    @property
    def _t(self) -> dict[str, float]:
        return {k: v * self.tempo for k, v in self.times.items()}

    def observe(self, scene, t: float) -> None:
        if self.doll_seen is None and t >= self._t["g_reach"] - 1e-9:
            body = scene.data.body("doll")
            self.doll_seen = (body.xpos.copy(), body.xmat.reshape(3, 3).copy())

    def _g1_site(self, doll, back: float):
        pos, rot = doll
        return pos + rot @ np.array(self.g1_grasp_point) - rot[:, 1] * back, self._g1_rot(rot)

    def posture(self, role: str, t: float) -> Posture:
        p = self._t
        if role == "vega1":
            walk_in = phase(t, 0.0, p["walk"])
            carry = phase(t, p["lift"], p["carry"])
            root = lerp_root(lerp_root(self.v_start, self.v_pick, walk_in), self.v_hand_over, carry)
            bend = phase(t, p["walk"] * 0.55, p["reach"]) * (1 - phase(t, p["withdraw"], p["retreat"]))
            x, y, yaw = root
            rest = rest_hands(x, y, yaw, self.drop * bend, self.lean * bend)
            grasp_rel = self.v_hand
            a_rel = grasp_rel[1][:, 0]
            pre = (grasp_rel[0] - a_rel * self.pregrasp_back + np.array([0, 0, self.pregrasp_up]), grasp_rel[1])
            low = (grasp_rel[0] - a_rel * self.pregrasp_back, grasp_rel[1])
            withdrawn = (self.v_hand_lifted[0] - a_rel * self.withdraw, grasp_rel[1])
            # The hand's path in the person's frame, keyframe to keyframe.
            if t < p["reach"]:
                hand = blend_pose(to_frame(root, rest["left"]), pre, phase(t, p["walk"] * 0.55, p["reach"]))
            elif t < p["lower"]:
                hand = blend_pose(pre, low, phase(t, p["reach"], p["lower"]))
            elif t < p["close"]:
                hand = blend_pose(low, grasp_rel, phase(t, p["lower"], p["approach"]))
            elif t < p["release"]:
                hand = blend_pose(grasp_rel, self.v_hand_lifted, phase(t, p["close"], p["lift"]))
            elif t < p["withdraw"]:
                hand = blend_pose(self.v_hand_lifted, withdrawn, phase(t, p["release"], p["withdraw"]))
            else:
                hand = blend_pose(withdrawn, to_frame(root, rest["left"]), phase(t, p["withdraw"], p["retreat"]))
            rest["left"] = from_frame(root, hand)
            grip = self.closed * phase(t, p["approach"], p["close"]) * (1 - phase(t, p["g_close"], p["release"]))
            return Posture(x, y, yaw, hands=rest, drop=self.drop * bend, lean=self.lean * bend,
                           head_pitch=0.35 + 0.2 * bend, grip={"left": grip, "right": 0.0})
        x, y, yaw = self.g1_root
        bend = 0.2 * phase(t, p["g_reach0"], p["g_reach"])
        rest = rest_hands(x, y, yaw, 0.0, bend)
        pre = self._g1_site(self.present, self.g1_pregrasp_back)
        pre = (pre[0] + self.jitter, pre[1])
        at = self._g1_site(self.doll_seen or self.present, 0.0)
        drawn = (at[0] - at[1][:, 0] * self.g1_draw_in, at[1])
        if t < p["g_reach"]:
            hand = blend_pose(rest["left"], pre, phase(t, p["g_reach0"], p["g_reach"]))
        elif t < p["withdraw"]:
            hand = blend_pose(pre, at, phase(t, p["g_reach"], p["g_approach"]))
        else:
            hand = blend_pose(at, drawn, phase(t, p["withdraw"], p["retreat"]))
        rest["left"] = hand
        grip = self.closed * phase(t, p["g_approach"], p["g_close"])
        return Posture(x, y, yaw, hands=rest, lean=bend, head_pitch=0.4, grip={"left": grip, "right": 0.0})




class TrashCollectionHumans(HumanPlan):
    """T1 Trash Collection by two people (20 s): Vega1's person carries the bin by its two tabs
    (a pinch on each, fingers above and below, as the robot holds it), walks from afar to 30 cm
    short of the table's -y edge, squats to bring the bin under the edge's height, steps in so that
    the bin slides 3 cm under the table top (the expert's goal) and holds it there; G1's person
    raises the open right hand over the table's end, hovers over the sweep line and, once the bin
    is in place (read from the simulator, as the expert's timing coupling), sweeps the hand
    fingers-down across the table past the edge: the pieces fall into the bin.

    Phases (s): Vega1 walk 0.3 - 5.5, lower 5.5 - 7.0, step in 7.0 - 8.5; G1 raise 0 - 2.0, hover
    2.0 - 4.0, sweep from max(8.0, bin ready): lower 0.7, sweep 2.5, lift 0.7.
    """

    clip_seconds = 20.0
    times: ClassVar[dict[str, float]] = dict(walk0=0.3, walk=5.5, lower=7.0, step=8.5, raise_=2.0, hover=4.0, earliest=8.0)
    lower_time, sweep_time, lift_time = 0.7, 2.5, 0.7
    hold_ahead = 0.42          # m: grasp sites ahead of the pelvis
    carry_z = 0.98             # m: tab height while walking upright
    pre_spot_back = 0.30       # m: where the person stops before stepping in
    squat_lean, squat_drop = 0.45, 0.22
    sweep_lean, sweep_drop, sweep_stand_back, sweep_aside = 0.5, 0.12, 0.42, 0.15
    hover, clearance, past_edge, start_behind = 0.10, 0.006, 0.05, 0.05
    bin_ready_tol = 0.03

    def initial_finger_q(self, role: str, side: str):
        """Vega1's person starts with both pads resting on the tabs' faces (as the task starts the
        robot)."""
        from duet_envs.tasks import trash_collection as T

        return T.BIN_TAB_HALF_THICKNESS if role == "vega1" else None

    def reset(self, scene, rng: np.random.Generator) -> None:
        from duet_envs.human.sim.body import GRIP
        from duet_envs.tasks import trash_collection as T
        from duet_envs.tasks.base import set_free_body, yaw_quat

        d = scene.data
        self.tempo = float(rng.uniform(0.95, 1.03))
        v = scene.placed["vega1"]
        self.v_start = np.array([v.x, v.y, v.yaw])
        goal_yaw = np.pi / 2  # facing +y, toward the table's -y edge
        goal_sites_y = T.BIN_GOAL_XY[1] - T.HOLD_SITE_BEHIND_TAB
        self.v_work = np.array([T.BIN_GOAL_XY[0], goal_sites_y - self.hold_ahead, goal_yaw])
        self.v_pre = self.v_work - np.array([0.0, self.pre_spot_back, 0.0])
        # The robots' bin height at the edge (Vega1's base holds the tabs 0.614 m up, the rim at 0.62 m,
        # under the table top).
        from duet_envs.robots.vega1 import BASE_HEIGHT

        tab_z = BASE_HEIGHT + T.VEGA1_HOLD_SITE[2]
        level = np.diag([1.0, -1.0, -1.0])  # approach forward, fingers above and below the tab
        self.v_hold = {side: (np.array([self.hold_ahead, sign * T.BIN_TAB_CENTRE[0], 0.0]), level)
                       for side, sign in (("left", 1.0), ("right", -1.0))}
        self.carry_rel = {s: (np.array([p[0], p[1], self.carry_z]), r) for s, (p, r) in self.v_hold.items()}
        self.final_rel = {s: (np.array([p[0], p[1], tab_z]), r) for s, (p, r) in self.v_hold.items()}
        # The bin starts in the hands: tabs' centres 1 cm ahead of the sites, at the sites' height.
        r = rot_z(self.v_start[2])
        sites = [np.array([*self.v_start[:2], 0.0]) + r @ self.carry_rel[s][0] for s in ("left", "right")]
        centre = np.mean(sites, axis=0) + r[:, 0] * T.HOLD_SITE_BEHIND_TAB - np.array([0, 0, T.BIN_TAB_CENTRE[2]])
        set_free_body(scene.model, d, "bin", centre, yaw_quat(self.v_start[2] - np.pi / 2))
        self.closed = 1.0
        # G1's person: the sweep of the expert (fingers down, open: a rake along the sweep line).
        trash = np.array([d.body(n).xpos.copy() for n in T.TRASH])
        self.sweep_x = float(trash[:, 0].mean())
        self.sweep_z = T.TABLE_TOP_Z + self.clearance + GRIP.finger_length / 2
        self.y_start = float(trash[:, 1].max()) + T.TRASH_HALF[1] + self.start_behind
        self.y_end = -T.TABLE_HALF_XY[1] - self.past_edge
        mid_y = 0.5 * (self.y_start + self.y_end)
        self.g1_root = np.array([self.sweep_x - self.sweep_stand_back, mid_y + self.sweep_aside + 0.05, 0.0])
        self.paddle = np.column_stack([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
        self.sweep_start = None

    @property
    def _t(self) -> dict[str, float]:
        return {k: v * self.tempo for k, v in self.times.items()}

    def observe(self, scene, t: float) -> None:
        from duet_envs.tasks import trash_collection as T

        if self.sweep_start is None and t >= self._t["earliest"]:
            xy = scene.data.body("bin").xpos[:2]
            if np.linalg.norm(xy - np.array(T.BIN_GOAL_XY)) < self.bin_ready_tol:
                self.sweep_start = t

    def posture(self, role: str, t: float) -> Posture:
        p = self._t
        if role == "vega1":
            walk = phase(t, p["walk0"], p["walk"])
            step = phase(t, p["lower"], p["step"])
            root = lerp_root(lerp_root(self.v_start, self.v_pre, walk), self.v_work, step)
            squat = phase(t, p["walk"], p["lower"])
            x, y, yaw = root
            hands = {}
            for side in ("left", "right"):
                rel = blend_pose(self.carry_rel[side], self.final_rel[side], squat)
                hands[side] = from_frame(root, rel)
            return Posture(x, y, yaw, hands=hands, drop=self.squat_drop * squat, lean=self.squat_lean * squat,
                           head_pitch=0.4, grip={"left": self.closed, "right": self.closed})
        x, y, yaw = self.g1_root
        bend = phase(t, 0.0, p["hover"])
        lean, drop = self.sweep_lean * bend, self.sweep_drop * bend
        rest = rest_hands(x, y, yaw, drop, lean)
        raised = np.array([x + 0.25, self.y_start, self.sweep_z + 2.5 * self.hover])
        hover = np.array([self.sweep_x, self.y_start, self.sweep_z + self.hover])
        if self.sweep_start is None or t < self.sweep_start:
            if t < p["raise_"]:
                hand = blend_pose(rest["right"], (raised, self.paddle), phase(t, 0.0, p["raise_"]))
            else:
                hand = blend_pose((raised, self.paddle), (hover, self.paddle), phase(t, p["raise_"], p["hover"]))
        else:
            t0 = self.sweep_start
            t1, t2 = t0 + self.lower_time, t0 + self.lower_time + self.sweep_time
            t3 = t2 + self.lift_time
            yy = self.y_start + (self.y_end - self.y_start) * phase(t, t1, t2)
            z = self.sweep_z + self.hover * (1.0 - phase(t, t0, t1)) + 2 * self.hover * phase(t, t2, t3)
            hand = (np.array([self.sweep_x, yy, z]), self.paddle)
        rest["right"] = hand
        return Posture(x, y, yaw, hands=rest, drop=drop, lean=lean, head_pitch=0.5)




class Track:
    """A hand's path through keyframes (time s, position, rotation), minimum-jerk between
    consecutive keyframes (positions straight, rotations along the geodesic), held before the
    first and after the last; a keyframe that leaves a part out keeps it."""

    def __init__(self, t: float, pos, rot):
        self.keys = [(float(t), np.array(pos, float), np.array(rot, float))]

    def to(self, t: float, pos=None, rot=None) -> Track:
        _, p, r = self.keys[-1]
        self.keys.append((float(t), p if pos is None else np.array(pos, float), r if rot is None else np.array(rot, float)))
        return self

    def truncate(self, t: float) -> Track:
        """Drop keyframes after time t (a replan from there on)."""
        self.keys = [k for k in self.keys if k[0] <= t] or self.keys[:1]
        return self

    def __call__(self, t: float):
        for (ta, pa, ra), (tb, pb, rb) in zip(self.keys, self.keys[1:]):
            if t < tb:
                return blend_pose((pa, ra), (pb, rb), phase(t, ta, tb))
        return self.keys[-1][1], self.keys[-1][2]


class BoxOrganizationHumans(HumanPlan):
    """T2 Box Organization by two people (40 s), on the expert's geometry
    (policies/duet_policies/experts/box_organization.py) at 2/3 of its times: G1's person makes
    fists and sweeps the object sideways out of the workspace region with the side of the left palm
    (`sweep_hand`, as the expert's);
    Vega1's person walks to the stand, squats, pinches the box's two tabs (fingers above and
    below), lifts it, walks sideways to the table's +x side and sets it down past the boundary line
    (the "perception boundary"), planned from where the box sits in the hands, opens and backs off;
    G1's person then nudges it back inside with both fists.
    """

    clip_seconds = 40.0
    scale = 2.0 / 3.0
    robot_times: ClassVar[dict[str, float]] = dict(raise_end=2.0, sweep_reach_end=4.5, sweep_lower_end=6.0, sweep_contact_end=7.0, sweep_end=11.0,
                       sweep_release_end=11.5, sweep_withdraw_end=13.0, ready_end=14.5, drive_end=4.0,
                       pregrasp_end=5.5, grasp_in_end=7.5, close_end=8.5, lift_end=11.0, carry_start=12.0,
                       transfer_end=18.0, approach_end=20.5, lower_end=23.0, set_down_end=24.5, open_end=25.5,
                       withdraw_end=27.5, tuck_end=29.5, nudge_start=29.5, nudge_reach_end=32.0,
                       nudge_lower_end=33.5, nudge_end=37.0, nudge_back_end=38.0, nudge_ready_end=40.5)
    push_height, hover_height = 0.82, 0.92
    sweep_clearance, sweep_to_y, sweep_backoff = 0.02, 0.27, 0.015
    tip_gap, pregrasp_back, carry_clearance, transfer_back = 0.005, 0.10, 0.28, 0.10
    set_down_hover, set_down_press, hand_withdraw = 0.02, 0.004, 0.12
    place_overshoot, place_y = (0.01, 0.04), (-0.02, 0.02)
    nudge_spread, nudge_back, nudge_margin = 0.06, 0.06, 0.03
    sweep_hand = "left"         # as the expert's plan: the left hand sweeps the object to +y
    g1_stand_x = -0.44          # m: G1's person's pelvis (world x), behind the table's -x edge
    g1_lean, g1_drop = 0.50, 0.10
    hold_ahead = 0.42           # Vega1's person: grasp sites ahead of the pelvis
    squat_lean, squat_drop = 0.45, 0.22
    carry_lean, carry_drop = 0.15, 0.05
    place_lean, place_drop = 0.35, 0.08

    def reset(self, scene, rng: np.random.Generator) -> None:
        from duet_envs.human.sim.body import GRIP
        from duet_envs.tasks import box_organization as T

        self.tempo = float(rng.uniform(0.96, 1.03))
        self.T = {k: v * self.scale * self.tempo for k, v in self.robot_times.items()}
        p = self.T
        d = scene.data
        g1 = scene.placed["g1"]
        self.g1_root = np.array([self.g1_stand_x, g1.y, g1.yaw])
        fist = rot_z(g1.yaw)  # approach forward, fingers above and below
        obj = d.body("object").xpos.copy()
        s = T.sweep_sign(self.sweep_hand, obj[1])
        self.sweep_side = "left" if s > 0 else "right"
        yaw = np.arctan2(d.body("object").xmat[3], d.body("object").xmat[0])
        palm_half_side = GRIP.palm_half[1]
        behind = GRIP.site_ahead_of_palm
        reach_y = T.OBJECT_HALF[0] * (abs(np.cos(yaw)) + abs(np.sin(yaw))) + palm_half_side
        x = obj[0] + behind
        contact = np.array([x, obj[1] - s * reach_y, self.push_height])
        outside = contact - [0.0, s * self.sweep_clearance, 0.0]
        swept = np.array([x, s * (self.sweep_to_y - T.OBJECT_HALF[1] - palm_half_side), self.push_height])
        rest = rest_hands(*self.g1_root)
        self.g1_tracks = {}
        for side in ("left", "right"):
            ready = self._g1_ready(side)
            track = Track(0.0, *rest[side])
            if side == self.sweep_side:
                backed = swept - [0.0, s * self.sweep_backoff, 0.0]
                withdrawn = np.array([self.g1_root[0] + 0.35, backed[1], self.push_height + 0.05])
                (track.to(p["raise_end"], ready, fist).to(p["sweep_reach_end"], [*outside[:2], self.hover_height])
                 .to(p["sweep_lower_end"], outside).to(p["sweep_contact_end"], contact).to(p["sweep_end"], swept)
                 .to(p["sweep_release_end"], backed).to(p["sweep_withdraw_end"], withdrawn)
                 .to(p["ready_end"], ready))
            else:
                track.to(p["raise_end"], ready, fist)
            self.g1_tracks[side] = track
        self.fist = fist
        self.closed_g1 = 1.0
        # Vega1's person: the pick, planned now; the set-down from where the box sits in the hands.
        box_pos, box_rot = d.body("box").xpos.copy(), d.body("box").xmat.reshape(3, 3).copy()
        box_yaw = float(np.arctan2(box_rot[1, 0], box_rot[0, 0]))
        v = scene.placed["vega1"]
        self.v_start = np.array([v.x, v.y, v.yaw])
        grasp_yaw = box_yaw + np.pi
        grip_x = T.BOX_HALF[0] + self.tip_gap + GRIP.finger_length / 2
        grasp_xy = (box_pos + box_rot @ [grip_x + self.hold_ahead, 0.0, 0.0])[:2]
        self.grasp_root = np.array([*grasp_xy, grasp_yaw])
        self.overshoot, self.place_at_y = rng.uniform(*self.place_overshoot), rng.uniform(*self.place_y)
        self.box_target = np.array([T.REGION_LOW[0] - self.overshoot + T.BOX_HALF[0], self.place_at_y,
                                    T.TABLE_TOP_Z + T.BOX_HALF[2] - self.set_down_press])
        self.place_root = np.array([self.box_target[0] + grip_x + self.hold_ahead, self.place_at_y, np.pi])
        self.transfer_root = self.place_root + [self.transfer_back, 0.0, 0.0]
        grip_rot = box_rot @ np.diag([-1.0, 1.0, -1.0])
        self.v_tracks = {}
        r_grasp = rot_z(grasp_yaw)
        for side, sign in (("left", 1.0), ("right", -1.0)):
            tab = max((np.array([grip_x, c[1], c[2]]) for c in T.TAB_CENTERS),
                      key=lambda g: sign * (r_grasp.T @ (box_rot @ g))[1])
            grip_pos = box_pos + box_rot @ tab
            pre = grip_pos + box_rot @ [self.pregrasp_back, 0.0, 0.0]
            lifted = grip_pos + [0.0, 0.0, self.carry_clearance]
            start = to_frame(self.v_start, rest_hands(*self.v_start)[side])
            g = lambda pos: to_frame(self.grasp_root, (pos, grip_rot))
            track = Track(0.0, *start)
            (track.to(p["drive_end"], *g(pre)).to(p["pregrasp_end"]).to(p["grasp_in_end"], *g(grip_pos))
             .to(p["close_end"]).to(p["lift_end"], *g(lifted)).to(p["approach_end"]))
            self.v_tracks[side] = track
        self.set_down_planned = False
        self.nudge_planned = False

    def _g1_ready(self, side: str) -> np.ndarray:
        x, y, yaw = self.g1_root
        sign = 1.0 if side == "left" else -1.0
        return np.array([x, y, 0.0]) + rot_z(yaw) @ np.array([0.2, sign * 0.24, 0.98])

    def _v_root(self, t: float) -> np.ndarray:
        p = self.T
        root = lerp_root(self.v_start, self.grasp_root, phase(t, 0.0, p["drive_end"]))
        root = lerp_root(root, self.transfer_root, phase(t, p["carry_start"], p["transfer_end"]))
        return lerp_root(root, self.place_root, phase(t, p["transfer_end"], p["approach_end"]))

    def observe(self, scene, t: float) -> None:
        from duet_envs.tasks import box_organization as T

        p, d = self.T, scene.data
        if not self.set_down_planned and t >= p["carry_start"]:
            self.set_down_planned = True
            box_pos, box_rot = d.body("box").xpos.copy(), d.body("box").xmat.reshape(3, 3).copy()
            root = self._v_root(t)
            for side, track in self.v_tracks.items():
                world = from_frame(root, track(t))
                in_box = (box_rot.T @ (world[0] - box_pos), box_rot.T @ world[1])
                down = self.box_target + in_box[0]   # the box lands square to the line
                hover = down + [0.0, 0.0, self.set_down_hover + self.set_down_press]
                back = down + [self.hand_withdraw, 0.0, 0.0]
                f = lambda pos, rot=in_box[1]: to_frame(self.place_root, (pos, rot))
                (track.truncate(p["approach_end"]).to(p["lower_end"], *f(hover)).to(p["set_down_end"], *f(down))
                 .to(p["open_end"]).to(p["withdraw_end"], *f(back))
                 .to(p["tuck_end"], *to_frame(self.place_root, rest_hands(*self.place_root)[side])))
        if not self.nudge_planned and t >= p["nudge_start"]:
            self.nudge_planned = True
            task = scene.task
            corners = np.concatenate([T.box_corners(scene.model, d, g) for g in task.box_geoms])
            near_x = corners[:, 0].min()
            box_y = d.body("box").xpos[1]
            from duet_envs.human.sim.body import GRIP

            tip = GRIP.finger_length / 2
            target_x = T.REGION_LOW[0] + self.nudge_margin - tip
            contact_x = near_x - tip
            for side, track in self.g1_tracks.items():
                y = box_y + (self.nudge_spread if side == "left" else -self.nudge_spread)
                behind = np.array([contact_x - self.nudge_back, y, self.push_height])
                pushed = np.array([max(target_x, contact_x), y, self.push_height])
                (track.truncate(p["nudge_start"]).to(p["nudge_start"]).to(p["nudge_reach_end"], [*behind[:2], self.hover_height], self.fist)
                 .to(p["nudge_lower_end"], behind).to(p["nudge_end"], pushed)
                 .to(p["nudge_back_end"], pushed - [self.nudge_back, 0.0, 0.0])
                 .to(p["nudge_ready_end"], self._g1_ready(side)))

    def posture(self, role: str, t: float) -> Posture:
        p = self.T
        if role == "g1":
            x, y, yaw = self.g1_root
            bend = phase(t, 0.0, p["raise_end"])
            hands = {side: track(t) for side, track in self.g1_tracks.items()}
            grip = phase(t, 0.0, p["raise_end"])
            return Posture(x, y, yaw, hands=hands, drop=self.g1_drop * bend, lean=self.g1_lean * bend, head_pitch=0.5,
                           grip={"left": grip, "right": grip})
        root = self._v_root(t)
        x, y, yaw = root
        squat = phase(t, 0.0, p["drive_end"]) * (1 - phase(t, p["close_end"], p["lift_end"]))
        carry = phase(t, p["close_end"], p["lift_end"])
        place = phase(t, p["approach_end"], p["lower_end"]) * (1 - phase(t, p["withdraw_end"], p["tuck_end"]))
        lean = self.squat_lean * squat + self.carry_lean * carry * (1 - place) + self.place_lean * place
        drop = self.squat_drop * squat + self.carry_drop * carry * (1 - place) + self.place_drop * place
        hands = {side: from_frame(root, track(t)) for side, track in self.v_tracks.items()}
        closed = phase(t, p["grasp_in_end"], p["close_end"]) * (1.0 - phase(t, p["set_down_end"], p["open_end"]))
        return Posture(x, y, yaw, hands=hands, drop=drop, lean=lean, head_pitch=0.45,
                       grip={"left": closed, "right": closed})


