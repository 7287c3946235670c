"""Milestones: the paper's scoring ("Detail Evaluation Metrics"), as named predicates.

Each task declares an ordered tuple of `Milestone`s worth 0.5 points each. A milestone is achieved
the first time its predicate holds during the episode and stays achieved (the paper scores what a
trial accomplished). The points of an episode are the sum over achieved milestones, so a trial
scores 0, 0.5 or 1; it is a success when every milestone is achieved.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Mapping, Sequence


@dataclasses.dataclass(frozen=True)
class Milestone:
    """name: the key in `info["milestones"]`; predicate: `predicate(task_state) -> bool`."""

    name: str
    predicate: Callable[..., bool]
    points: float = 0.5
    description: str = ""


def points(milestones: Sequence[Milestone], achieved: Mapping[str, bool]) -> float:
    """The points that `achieved` (name -> bool) is worth."""
    return float(sum(m.points for m in milestones if achieved.get(m.name, False)))


def is_success(milestones: Sequence[Milestone], achieved: Mapping[str, bool]) -> bool:
    return all(achieved.get(m.name, False) for m in milestones)


class MilestoneLatch:
    """One episode's milestones: each achieved the first time its predicate holds, then latched.

    `reset()` at the episode's start; `update(task, data)` after every physics step (only the
    pending predicates are evaluated); `points` and `success` are the score so far, `info()` the
    part of an env's `info` that reports it.
    """

    def __init__(self, milestones: Sequence[Milestone]):
        self.milestones = tuple(milestones)
        self.reset()

    def reset(self) -> None:
        self.achieved = {m.name: False for m in self.milestones}
        self.points, self.success = 0.0, False

    def update(self, task, data) -> None:
        for milestone in self.milestones:
            if not self.achieved[milestone.name] and milestone.predicate(task, data):
                self.achieved[milestone.name] = True
        self.points = points(self.milestones, self.achieved)
        self.success = is_success(self.milestones, self.achieved)

    def info(self) -> dict:
        """{"milestones": name -> achieved (a copy), "points": float, "is_success": bool}."""
        return {"milestones": dict(self.achieved), "points": self.points, "is_success": self.success}
