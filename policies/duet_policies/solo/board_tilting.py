"""Single-robot strategies for T3 Board Tilting, the other robot holding its reset posture.

The board twists (the task file's collaboration note): whatever one robot does at its own end of
the board, the far end stays nearly flat on the table and the item there stays. These are the
strategies written to break that; `benchmarks/RESULTS.md` has their scores.

- `TwoHandedTilt` (the strongest, `duet_policies.solo:g1` / `:vega1` on this task): the robot takes
  both corners of its end of the board, one hand each, and turns its end about the table's -y
  edge as far as vertical (`tilt_deg` 90, the expert stops at 40): the two pinches apply a couple
  about the board's long axis, the most one robot can put into the twist. With
  `second=("far", depth)` the second hand instead pinches the far edge `depth` m in from the end
  (a lever; by default the deepest point over the table's overhang that the arm reaches).
- `Sweep`: the robot pushes the items off the board's -y edge with a closed hand, without
  tilting, as far along the board as its arm reaches.

Vega1 drives as close to the board as its base and torso allow; each robot may use its waist or
torso to reach further (the experts keep them still). Grasps and strokes are checked at reset with
the robot's own IK (`REACH_TOLERANCE`); a hand that reaches nothing stays out of the way.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from duet_envs.robots.g1 import G1
from duet_envs.robots.ik import ArmIK
from duet_envs.robots.vega1 import VEGA1
from duet_envs.tasks import board_tilting as T
from duet_envs.tasks.base import RootPose
from duet_policies.experts.board_tilting import BoardTiltingPlan
from duet_policies.experts.common import LeadCompensator, drive_base, phase, rot_z, to_root

REACH_TOLERANCE = (0.01, 0.15)  # m and rad: an IK solution closer than this reaches the grasp
EDGE_DEPTHS = np.arange(0.70, 0.04, -0.04)  # m from the robot's end of the board, deepest first
RISE, ABOVE = 0.25, 0.12  # m: how far a hand rises first, and above its pre-grasp it arrives
RISE_END, ABOVE_END = 0.3, 0.75  # fractions of the reach phase: rise, then move over, then come down
EDGE_INSET = 0.04  # m: a pinch on a long edge closes this far inside it
FINGER_CLEARANCE = 0.04  # m: a pinch on a long edge needs this much overhang beyond the table top
NEAR_CORNER = ("end", 2 * T.BOARD_HALF[1] - T.GRASP_INSET)  # the end's -y corner, as far from the far corner as the far corner is from the far edge
# Vega1 drives to this spot instead of the expert's: 10 cm closer to the board's end and 10 cm
# toward the far edge (its base clears the board's end at this distance).
VEGA1_SPOT = RootPose(T.VEGA1_WORK.x - 0.10, T.VEGA1_WORK.y + 0.10, T.VEGA1_WORK.yaw)


@dataclasses.dataclass
class SoloTiltPlan(BoardTiltingPlan):
    tilt_deg: float = 90.0


class _SoloRobot:
    """What both strategies share: `robot`'s IK (waist or torso free: it extends the reach;
    Vega1's head stays still), a reusable reach probe, the planning frame (Vega1's `spot` when it
    drives to one), and sending joint targets and the base command."""

    def __init__(self, task: str, robot: str, spot: RootPose | None):
        self.task, self.robot = task, robot
        self.spec = G1 if robot == "g1" else VEGA1
        frozen = () if robot == "g1" else ("head_j1", "head_j2", "head_j3")
        self.ik = ArmIK(self.spec, frozen=frozen)
        self._probe = ArmIK(self.spec, frozen=frozen)
        self.spot = spot if robot == "vega1" else None

    def _root(self, env):
        root_pos, root_rot = env.root_pose(self.robot)
        if self.spot is not None:
            # Plan in the spot's frame while driving: the hands arrive with the base.
            root_pos = np.array([self.spot.x, self.spot.y, root_pos[2]])
            root_rot = rot_z(self.spot.yaw)
        return root_pos, root_rot

    def _reaches(self, joint_qpos, hand: int, root_pos, root_rot, pos, rot, tolerance=REACH_TOLERANCE) -> bool:
        """Whether `hand` reaches the world pose (pos, rot) from `joint_qpos`, within `tolerance`
        (m, rad), by 60 IK steps of the probe from scratch."""
        probe = self._probe
        probe.configuration.update(probe.model.qpos0.copy())
        probe.reset(joint_qpos)
        probe.active = [False] * len(probe.active)
        want_pos, want_rot = to_root(root_pos, root_rot, pos, rot)
        probe.set_target(hand, want_pos, want_rot)
        probe.solve(0.1, iterations=60)
        got_pos, got_rot = probe.hand_pose(hand)
        angle = np.arccos(np.clip((np.trace(got_rot.T @ want_rot) - 1) / 2, -1, 1))
        return np.linalg.norm(got_pos - want_pos) < tolerance[0] and angle < tolerance[1]

    def _start(self, env) -> np.ndarray:
        """Reset the IK and the lead compensator from the measured joints; returns them."""
        self.env, self.dt, self.t = env, env.dt, 0.0
        q0 = env.proprioception(self.robot)[f"{self.robot}_qpos"]
        self.ik.reset(q0)
        self.lead = LeadCompensator(self.dt)
        self.lead.reset(q0)
        self.hold = env.hold_action()
        return q0

    def _send(self, part, observation) -> None:
        """IK's joint targets (lead-compensated for Vega1's smoothing) and the drive to the spot."""
        q = self.ik.solve(self.dt, iterations=2)
        part["joints"][:] = self.lead(q) if self.robot == "vega1" else q
        if self.spot is not None:
            part["base"][:] = drive_base(observation["vega1_base"], (self.spot.x, self.spot.y), self.spot.yaw,
                                         VEGA1.base_velocity_limits)
        self.t += self.dt


class TwoHandedTilt(_SoloRobot):
    """`robot` ("g1" or "vega1") tilts the board alone with both hands (module docstring)."""

    def __init__(self, task: str, robot: str, plan: SoloTiltPlan | None = None,
                 second: tuple[str, float] | None = NEAR_CORNER):
        super().__init__(task, robot, VEGA1_SPOT)
        self.second = second
        self.plan = plan or SoloTiltPlan()

    # Grasps --------------------------------------------------------------------------------------

    def _edge_grasp(self, board_pos, board_rot, edge: str, depth: float) -> tuple[np.ndarray, np.ndarray]:
        """World pose of a pinch on the board (fingers above and below it). `edge` "far": on the
        +y edge, `depth` m from this robot's end of the board, approaching across the board;
        "end": on this robot's end of the board, `depth` m from the far edge, approaching along the
        board (as the expert's corner grasp)."""
        sign = -1.0 if self.robot == "g1" else 1.0  # G1 holds the -x end, Vega1 the +x end
        hx, hy = T.BOARD_HALF[:2]
        yaw = np.arctan2(board_rot[1, 0], board_rot[0, 0])
        if edge == "far":
            local, heading = (sign * (hx - depth), hy - EDGE_INSET), yaw - np.pi / 2
        else:
            local, heading = (sign * (hx - self.plan.grasp_depth[self.robot]), hy - depth), yaw + (np.pi if sign > 0 else 0.0)
        rot = rot_z(heading)
        if self.robot == "vega1":
            rot = rot @ np.diag([1.0, -1.0, -1.0])  # Vega1's grasp frame: closing axis down (corner_grasps)
        return board_pos + board_rot @ np.array([*local, 0.0]), rot

    def _choose_grasps(self, env, board_pos, board_rot):
        """{hand: world grasp pose}, {hand: approach direction}: the corner for one hand, the
        `second` grasp for the other, with the hand assignment whose grasps both reach. `second`
        is (edge, depth) as `_edge_grasp` takes it; None: the deepest far-edge pinch the other
        hand reaches over the table's overhang."""
        corner = T.corner_grasps(board_pos, board_rot, self.plan.grasp_depth[self.robot], self.plan.grasp_inset)[self.robot]
        root_pos, root_rot = self._root(env)
        joint_qpos = env.proprioception(self.robot)[f"{self.robot}_qpos"]
        overhang = T.BOARD_HALF[0] - T.TABLE_HALF_XY[0] - FINGER_CLEARANCE
        if self.second is None:
            options = [("far", d) for d in EDGE_DEPTHS if d <= overhang]
        else:
            options = [self.second]
        for edge, depth in options:
            other = self._edge_grasp(board_pos, board_rot, edge, depth)
            for corner_hand in range(2):
                other_hand = 1 - corner_hand
                if (self._reaches(joint_qpos, corner_hand, root_pos, root_rot, *corner)
                        and self._reaches(joint_qpos, other_hand, root_pos, root_rot, *other)):
                    self.chosen = (edge, float(depth))
                    return ({corner_hand: corner, other_hand: other},
                            {corner_hand: corner[1][:, 0], other_hand: other[1][:, 0]})
        # Nothing reachable for the second hand: lift the corner with the expert's hand alone.
        self.chosen = None
        hand = self.spec.grippers.index(T.GRASP_HAND[self.robot])
        return {hand: corner}, {hand: corner[1][:, 0]}

    # Episode -------------------------------------------------------------------------------------

    def reset(self, *, env, seed=None) -> None:
        board = env.data.body("board")
        board_pos, board_rot = board.xpos.copy(), board.xmat.reshape(3, 3).copy()
        self.grasps, self.approach = self._choose_grasps(env, board_pos, board_rot)
        self.pivot, self.axis = T.tilt_hinge(board_pos, board_rot)
        self._start(env)
        root_pos, root_rot = self._root(env)
        # Each hand first rises straight up from where it starts, then moves above its pre-grasp
        # and comes down to it: a straight path from the home posture would pass under the board's
        # end and shove it along the table.
        self.start = {hand: root_pos + root_rot @ self.ik.hand_pose(hand)[0] for hand in self.grasps}

    def __call__(self, observation) -> np.ndarray:
        env, p, t = self.env, self.plan, self.t
        action = self.hold.copy()
        part = env.layout.split(action)[self.robot]
        grasp = phase(t, p.approach_end, p.close_end) * (1.0 - phase(t, p.lower_end, p.release_end))
        out = 1.0 - phase(t, p.reach_end, p.approach_end)
        angle = np.radians(p.tilt_deg) * (phase(t, p.close_end, p.tilt_end) - phase(t, p.hold_end, p.lower_end))
        root_pos, root_rot = self._root(env)
        for hand, (pos, rot) in self.grasps.items():
            waiting = pos - self.approach[hand] * p.pregrasp_back * out
            if t < p.reach_end:
                raised = self.start[hand] + (0.0, 0.0, RISE)
                above = waiting + (0.0, 0.0, ABOVE)
                a, b, c = (phase(t, 0.0, RISE_END * p.reach_end), phase(t, RISE_END * p.reach_end, ABOVE_END * p.reach_end),
                           phase(t, ABOVE_END * p.reach_end, p.reach_end))
                waiting = (self.start[hand] + a * (raised - self.start[hand]) + b * (above - raised)
                           + c * (waiting - above))
            target = T.tilted(self.pivot, self.axis, angle, waiting, rot)
            self.ik.set_target(hand, *to_root(root_pos, root_rot, *target))
            part["grasp"][hand] = grasp
        self._send(part, observation)
        return action


# Sweeping ------------------------------------------------------------------------------------------

SWEEP_HEIGHT = 0.035   # m above the board's top face: the closed hand pushes the items at this height
SWEEP_BEHIND = 0.09    # m: the hand comes down this far on the +y side of an item's centre
SWEEP_PAST = 0.02      # m: it pushes on until this far beyond the board's -y edge (the item, ahead of
                       # the hand, is then over the bin)
SWEEP_CLEAR = 0.15     # m: the height above the sweep at which the hand travels between items
# Seconds per item: travel over it, come down, push across the board, rise.
SWEEP_PHASES = (1.2, 0.6, 1.6, 0.5)
SWEEP_START = 2.5      # s: Vega1 first drives to its spot
# Vega1 sweeps from as close to the board as its torso allows (the torso stands at the back of the
# base; closer, it meets the board's end).
VEGA1_SWEEP_SPOT = RootPose(0.98, -0.13, np.pi)
# The hand pushes with whatever it points: a sweep needs its position, not its orientation.
SWEEP_TOLERANCE = (0.02, np.pi)
DOWN = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # grasp-site axes: approach straight down


class Sweep(_SoloRobot):
    """`robot` pushes the items off the board's -y edge into the bin with one closed hand, nearest
    item first, without tilting the board; items its arm cannot reach (its own IK, waist or torso
    included) are skipped. The other robot holds its reset posture."""

    def __init__(self, task: str, robot: str):
        super().__init__(task, robot, VEGA1_SWEEP_SPOT)
        # The hand on the side of the board's far edge: G1 faces +x (its left is +y), Vega1 faces -x.
        self.hand = self.spec.grippers.index("left" if robot == "g1" else "right")

    def reset(self, *, env, seed=None) -> None:
        q0 = self._start(env)
        d = env.data
        board = d.body("board")
        top = board.xpos[2] + T.BOARD_HALF[2]
        edge_y = board.xpos[1] - T.BOARD_HALF[1]
        root_pos, root_rot = self._root(env)
        sign = 1.0 if self.robot == "vega1" else -1.0  # nearest first: Vega1 from +x, G1 from -x
        items = sorted((d.body(n).xpos.copy() for n in T.ITEMS), key=lambda p: -sign * p[0])
        self.strokes = []
        for p in items:
            start = np.array([p[0], p[1] + SWEEP_BEHIND, top + SWEEP_HEIGHT])
            end = np.array([p[0], edge_y - SWEEP_PAST, top + SWEEP_HEIGHT])
            for hand in (self.hand, 1 - self.hand):
                if all(self._reaches(q0, hand, root_pos, root_rot, w, DOWN, SWEEP_TOLERANCE) for w in (start, end)):
                    self.strokes.append((start, end, hand))
                    break
        self.rest = {hand: root_pos + root_rot @ self.ik.hand_pose(hand)[0] for hand in (0, 1)}

    def _target(self, t: float) -> tuple[int, np.ndarray]:
        """(hand, world target of its grasp site) at time t; the other hand rests."""
        clear = np.array([0.0, 0.0, SWEEP_CLEAR])
        if not self.strokes:
            return self.hand, self.rest[self.hand]
        first = self.strokes[0][2]
        if t < SWEEP_START:
            return first, self.rest[first] + phase(t, 0.0, SWEEP_START) * clear
        k, into = divmod(t - SWEEP_START, sum(SWEEP_PHASES))
        k = int(k)
        if k >= len(self.strokes):
            return self.strokes[-1][2], self.strokes[-1][1] + clear
        start, end, hand = self.strokes[k]
        before = self.strokes[k - 1][1] + clear if k and self.strokes[k - 1][2] == hand else self.rest[hand] + clear
        travel, down, push, up = np.cumsum(SWEEP_PHASES)
        if into < travel:
            return hand, before + phase(into, 0.0, travel) * (start + clear - before)
        if into < down:
            return hand, start + clear * (1.0 - phase(into, travel, down))
        if into < push:
            return hand, start + phase(into, down, push) * (end - start)
        return hand, end + clear * phase(into, push, up)

    def __call__(self, observation) -> np.ndarray:
        env = self.env
        action = self.hold.copy()
        part = env.layout.split(action)[self.robot]
        root_pos, root_rot = self._root(env)
        hand, target = self._target(self.t)
        self.ik.set_target(hand, *to_root(root_pos, root_rot, target, DOWN))
        self.ik.set_target(1 - hand, *to_root(root_pos, root_rot, self.rest[1 - hand], DOWN))
        part["grasp"][:] = 1.0  # a closed hand is a paddle
        self._send(part, observation)
        return action


def lever_g1(task: str):
    """`--policy duet_policies.solo.board_tilting:lever_g1`: G1's far-edge lever, alone."""
    return TwoHandedTilt(task, "g1", second=None)


def lever_vega1(task: str):
    """`--policy duet_policies.solo.board_tilting:lever_vega1`: Vega1's far-edge lever, alone."""
    return TwoHandedTilt(task, "vega1", second=None)


def sweep_g1(task: str):
    """`--policy duet_policies.solo.board_tilting:sweep_g1`: G1 sweeps the items by hand, alone."""
    return Sweep(task, "g1")


def sweep_vega1(task: str):
    """`--policy duet_policies.solo.board_tilting:sweep_vega1`: Vega1 sweeps the items by hand, alone."""
    return Sweep(task, "vega1")
