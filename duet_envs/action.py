"""The centralised action: every index, units and limits.

The action is G1's part followed by Vega1's part; each part is the robot's joint block (position
targets, rad), then its grasp commands (0 open .. 1 closed, q = (1 - g) q_open + g q_close), and
for Vega1 the base velocity command (vx, vy in m/s, wz in rad/s, base frame). The full table with
every index is docs/action.md, written by `duet action-table` from this layout (a test keeps the
two equal).

Compared with the paper's 23 + 18 = 41 joint block:
- G1: the paper's 23 joints most likely are legs 6 x 2, waist yaw, and per arm shoulder
  pitch/roll/yaw, elbow, wrist roll. Here the legs are not actuated (G1 stands in place, its
  balance being the whole-body controller's job, see duet_envs.robots.g1), and the waist roll and
  pitch and the wrist pitch and yaw are: 3 + 2 x 7 = 17 joints.
- Vega1: the paper lists 18 without naming them. Here every actuated joint of the arms, torso and
  head is in the block: 3 + 3 + 2 x 7 = 20. The paper's base velocity lives in its pose block;
  here it is also the last 3 numbers of the action, because the simulated robot needs a command.
- Hands: the paper drives Vega1's hand by a grasp command; here both robots' hands are, so the
  action carries 2 + 2 grasp commands.
Total: 17 + 2 + 20 + 2 + 3 = 44.
"""

from __future__ import annotations

import dataclasses
from typing import Iterable

import numpy as np

from duet_envs.constants import EE_DELTA_M, EE_DELTA_RAD
from duet_envs.robots.robot import Robot


@dataclasses.dataclass(frozen=True)
class Segment:
    robot: str
    kind: str  # "joints", "grasp" or "base"
    start: int
    stop: int


EE_DELTA_AXES = ("dx", "dy", "dz", "drx", "dry", "drz")


class ActionLayout:
    """Index map of the centralised action for one control mode: "joint", "ee" or "ee_delta"
    (joint_delta has the joint layout; the env scales its bounds to [-1, 1]). The limits are those
    of the absolute commands (joint targets, poses, grasps, base velocity), except ee_delta's pose
    changes, which are [-1, 1] already."""

    def __init__(self, robots: Iterable[Robot], control_mode: str = "joint"):
        if control_mode not in ("joint", "ee", "ee_delta"):
            raise ValueError(f"unknown control_mode {control_mode!r}; expected 'joint', 'ee' or 'ee_delta'")
        self.control_mode = control_mode
        self.robots = tuple(robots)
        self.segments: list[Segment] = []
        self.names: list[str] = []
        self.units: list[str] = []
        lows, highs = [], []
        i = 0
        for r in self.robots:
            if control_mode == "joint":
                first = ("joints", [f"{r.name}/{j}" for j in r.joints], ["rad"] * r.n_joints,
                         r.joint_limits[:, 0], r.joint_limits[:, 1])
            elif control_mode == "ee_delta":
                n = len(EE_DELTA_AXES) * len(r.grippers)
                first = ("ee_delta", [f"{r.name}/{hand}_{a}" for hand in r.grippers for a in EE_DELTA_AXES],
                         ["1"] * n, -np.ones(n), np.ones(n))
            else:
                names, units, lo, hi = [], [], [], []
                for hand in r.grippers:
                    names += [f"{r.name}/{hand}_{a}" for a in ("x", "y", "z", "qw", "qx", "qy", "qz")]
                    units += ["m"] * 3 + ["1"] * 4
                    lo += list(r.ee_workspace[0]) + [-1.0] * 4
                    hi += list(r.ee_workspace[1]) + [1.0] * 4
                first = ("ee", names, units, np.array(lo), np.array(hi))
            blocks = [first, ("grasp", [f"{r.name}/{h}_grasp" for h in r.grippers], ["1"] * r.n_grasp,
                                np.zeros(r.n_grasp), np.ones(r.n_grasp))]
            if r.base_velocity_limits is not None:
                lim = np.asarray(r.base_velocity_limits, float)
                blocks.append(("base", [f"{r.name}/base_vx", f"{r.name}/base_vy", f"{r.name}/base_wz"],
                               ["m/s", "m/s", "rad/s"], -lim, lim))
            for kind, names, units, lo, hi in blocks:
                self.segments.append(Segment(r.name, kind, i, i + len(names)))
                i += len(names)
                self.names += names
                self.units += units
                lows.append(np.asarray(lo, float))
                highs.append(np.asarray(hi, float))
        self._low = np.concatenate(lows)
        self._high = np.concatenate(highs)
        self.size = i
        self.agent_slices = {r.name: slice(min(s.start for s in self.segments if s.robot == r.name),
                                           max(s.stop for s in self.segments if s.robot == r.name))
                             for r in self.robots}

    @classmethod
    def from_robots(cls, robots: Iterable[Robot], control_mode: str = "joint") -> "ActionLayout":
        return cls(robots, control_mode)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self._low.copy(), self._high.copy()

    def split(self, action: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
        """{robot: {"joints", "ee" or "ee_delta": ..., "grasp": ..., "base": ...}} views into `action`."""
        out: dict[str, dict[str, np.ndarray]] = {r.name: {} for r in self.robots}
        for s in self.segments:
            out[s.robot][s.kind] = action[s.start:s.stop]
        return out

    def markdown_table(self, normalised: bool = False) -> str:
        """Every index of the action with its name, units and limits (docs/action.md).
        normalised: the action's own bounds are [-1, 1]; the table also gives the range each
        number is mapped onto."""
        if not normalised:
            lines = ["| index | agent | name | units | low | high |", "|---|---|---|---|---|---|"]
            for i, name in enumerate(self.names):
                agent, short = name.split("/", 1)
                lines.append(f"| {i} | {agent} | {short} | {self.units[i]} | {self._low[i]:.4g} | {self._high[i]:.4g} |")
            return "\n".join(lines)
        lines = ["| index | agent | name | low | high | maps -1 .. 1 onto |", "|---|---|---|---|---|---|"]
        kinds = {i: s.kind for s in self.segments for i in range(s.start, s.stop)}
        for i, name in enumerate(self.names):
            agent, short = name.split("/", 1)
            if kinds[i] == "ee_delta":
                axis = short.rsplit("_", 1)[1]
                onto = (f"a change of -{EE_DELTA_M:g} .. {EE_DELTA_M:g} m" if axis in ("dx", "dy", "dz") else
                        f"a rotation of -{EE_DELTA_RAD:g} .. {EE_DELTA_RAD:g} rad")
            else:
                onto = f"{self._low[i]:.4g} .. {self._high[i]:.4g} {self.units[i]}"
            lines.append(f"| {i} | {agent} | {short} | -1 | 1 | {onto} |")
        return "\n".join(lines)


def action_doc(robots: Iterable[Robot]) -> str:
    """The text of docs/action.md: both control modes."""
    robots = tuple(robots)
    return (
        "# The action\n\n"
        "Written by `duet action-table` from `duet_envs.action.ActionLayout`; do not edit by hand.\n\n"
        + (__doc__ or "").strip().split("\n\n", 1)[1]
        + "\n\nOut-of-range values are clipped to these limits; NaN, inf or a wrong shape raise "
        "`ValueError`.\n\n## `control_mode=\"joint\"` (default, the paper's action)\n\n"
        + ActionLayout(robots, "joint").markdown_table()
        + "\n\n## `control_mode=\"ee\"`\n\n" + EE_DOC + "\n\n"
        + ActionLayout(robots, "ee").markdown_table()
        + "\n\n## `control_mode=\"joint_delta\"`\n\n" + JOINT_DELTA_DOC
        + "\n\n## `control_mode=\"ee_delta\"`\n\n" + EE_DELTA_DOC + "\n\n"
        + ActionLayout(robots, "ee_delta").markdown_table(normalised=True) + "\n"
    )


JOINT_DELTA_DOC = """For learners: the joint mode's 44 indices, every one in [-1, 1] (a symmetric, normalised Box;
values outside are clipped). A joint's number is a change of its held target: a = 1 moves it by
`duet_envs.constants.JOINT_DELTA_RAD` (0.1 rad, 1 rad/s at 10 Hz), within the joint's limits
above; the targets start at the reset posture. A grasp's number maps [-1, 1] onto its [0, 1]
command (absolute, not a change), and Vega1's base command's onto its limits. `hold_action()`
keeps everything where it is. ManiSkill's `pd_joint_delta_pos` is the model."""


EE_DELTA_DOC = """For learners: per hand a change of its grasp site's target pose, in the robot's root frame as in
the ee mode, then the grasps and Vega1's base command; every number in [-1, 1] (values outside are
clipped). (dx, dy, dz) = 1 moves the target `duet_envs.constants.EE_DELTA_M` along that root
axis, within the workspace box of the ee mode; (drx, dry, drz) is a rotation vector (axis times
angle, root frame) turning the target by up to `EE_DELTA_RAD` about its own position. The targets
start at the hands' reset poses and are held between steps (a target the arm cannot reach stays
where it was sent, and the IK gives the closest pose), then solved by the ee mode's mink IK.
Grasps and the base map [-1, 1] onto their ranges as in joint_delta; `hold_action()` keeps
everything where it is. ManiSkill's `pd_ee_delta_pose` (root-frame translation and rotation) is
the model."""


EE_DOC = """Per hand a target pose of the grasp site (the point between the finger pads) in the robot's
root frame (G1 pelvis, Vega1 base; x forward, y left, z up): position in metres, then orientation
as a unit quaternion (w, x, y, z) of the grasp site's axes (x toward the fingertips, z along which
the fingers open). The quaternion is normalised (a zero quaternion raises `ValueError`; q and -q
are the same target); positions are clipped to the workspace box below. Then the grasp commands
and, for Vega1, the base velocity, as in the joint mode. Inside the env, mink's differential IK
(`duet_envs.robots.ik.ArmIK`, the code the scripted experts use) turns the poses into joint targets every
step, starting from the previous step's solution; it moves the arms only: G1's waist and Vega1's
torso and head hold their reset posture. Unreachable targets give the closest reachable pose."""
