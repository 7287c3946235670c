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

from duet_envs.robots.robot import Robot


@dataclasses.dataclass(frozen=True)
class Segment:
    robot: str
    kind: str  # "joints", "grasp" or "base"
    start: int
    stop: int


class ActionLayout:
    """Index map of the centralised action."""

    def __init__(self, robots: Iterable[Robot]):
        self.robots = tuple(robots)
        self.segments: list[Segment] = []
        self.names: list[str] = []
        self.units: list[str] = []
        lows, highs = [], []
        i = 0
        for r in self.robots:
            lo, hi = r.action_bounds()
            lows.append(lo)
            highs.append(hi)
            for kind, n, unit in (("joints", r.n_joints, "rad"), ("grasp", r.n_grasp, "1"),
                                  ("base", r.n_base, None)):
                if n == 0:
                    continue
                self.segments.append(Segment(r.name, kind, i, i + n))
                i += n
                if unit is not None:
                    self.units += [unit] * n
                else:
                    self.units += ["m/s", "m/s", "rad/s"]
            self.names += r.action_names()
        self._low = np.concatenate(lows)
        self._high = np.concatenate(highs)
        self.size = i
        self.agent_slices = {r.name: slice(min(s.start for s in self.segments if s.robot == r.name),
                                           max(s.stop for s in self.segments if s.robot == r.name))
                             for r in self.robots}

    @classmethod
    def from_robots(cls, robots: Iterable[Robot]) -> "ActionLayout":
        return cls(robots)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self._low.copy(), self._high.copy()

    def split(self, action: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
        """{robot: {"joints": ..., "grasp": ..., "base": ...}} views into `action`."""
        out: dict[str, dict[str, np.ndarray]] = {r.name: {} for r in self.robots}
        for s in self.segments:
            out[s.robot][s.kind] = action[s.start:s.stop]
        return out

    def markdown_table(self) -> str:
        """Every index of the action with its name, units and limits (docs/action.md)."""
        lines = ["| index | agent | name | units | low | high |", "|---|---|---|---|---|---|"]
        for i, name in enumerate(self.names):
            agent, short = name.split("/", 1)
            lines.append(f"| {i} | {agent} | {short} | {self.units[i]} | {self._low[i]:.4g} | {self._high[i]:.4g} |")
        return "\n".join(lines)


def action_doc(layout: ActionLayout) -> str:
    """The text of docs/action.md."""
    return (
        "# The action\n\n"
        "Written by `duet action-table` from `duet_envs.action.ActionLayout`; do not edit by hand.\n\n"
        + (__doc__ or "").strip().split("\n\n", 1)[1]
        + "\n\nOut-of-range values are clipped to these limits; NaN, inf or a wrong shape raise "
        "`ValueError`.\n\n" + layout.markdown_table() + "\n"
    )
