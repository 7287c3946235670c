"""Milestones: the paper's scoring ("Detail Evaluation Metrics"), as named predicates.

Each task declares an ordered tuple of `Milestone`s worth 0.5 points each. The paper scores
"sequential milestone completion": a milestone counts only once its predecessors have been
achieved, so its predicate is evaluated only then (a later milestone whose state happens to hold
first earns nothing until the earlier ones are in). A milestone is achieved the first time its
predicate holds in that order and stays achieved (the paper scores what a trial accomplished).
The points of an episode are the sum over achieved milestones, so a trial scores 0, 0.5 or 1; it
is a success when every milestone is achieved.

A task may also forfeit an episode (`Task.forfeited`): Board Tilting's board must stay on the
table to the end of the episode for any point. From the step on which the task forfeits, every
milestone counts as not achieved and the points are 0 for the rest of the episode (the step's
reward is minus the points held until then, so a return is still the episode's final points).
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
    """One episode's milestones, in order: each achieved the first time its predicate holds once
    its predecessors are achieved, then latched; all of them lost for good when the task forfeits.

    `reset()` at the episode's start; `update(task, data)` after every physics step (only the
    first pending predicate, and the ones after it while they hold, are evaluated); `points` and
    `success` are the score so far, `info()` the part of an env's `info` that reports it.
    """

    def __init__(self, milestones: Sequence[Milestone]):
        self.milestones = tuple(milestones)
        self.reset()

    def reset(self) -> None:
        self.achieved = {m.name: False for m in self.milestones}
        self.points, self.success, self.forfeited = 0.0, False, False

    def update(self, task, data) -> None:
        if self.forfeited:
            return
        if task.forfeited(data):
            self.forfeited = True
            self.achieved = dict.fromkeys(self.achieved, False)
        else:
            for milestone in self.milestones:
                if self.achieved[milestone.name]:
                    continue
                if not milestone.predicate(task, data):
                    break  # its successors wait for it
                self.achieved[milestone.name] = True
        self.points = points(self.milestones, self.achieved)
        self.success = is_success(self.milestones, self.achieved)

    def info(self) -> dict:
        """{"milestones": name -> achieved (a copy), "points": float, "is_success": bool,
        "forfeited": bool (the task has voided the episode's points)}."""
        return {"milestones": dict(self.achieved), "points": self.points, "is_success": self.success,
                "forfeited": self.forfeited}
