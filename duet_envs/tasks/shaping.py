"""Dense rewards: a staged, shaped reward per task (`reward_mode="dense"`), bounded per step.

    r_t = (k + PROGRESS_SHARE * progress_k) / n        with k milestones achieved so far of n

k is the milestone latch's count (the paper's sequential milestones), so each milestone raises
the reward's floor: in stage k the reward is at least k / n, more than any reward of stage k - 1
(at most (k - 1 + PROGRESS_SHARE) / n). progress_k in [0, 1] is the task's shaped progress
toward milestone k + 1 (`Task.progress`), the mean of its terms, each a dm_control
`rewards.tolerance` of a distance: 1 inside `bounds`, falling off over `margin` with a long tail
(so that the gradient reaches from far away). Every step's reward lies in [0, 1]; once every
milestone is achieved it is 1. The terms of each task are tabled in its `progress` docstring.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from dm_control.utils import rewards

PROGRESS_SHARE = 0.9  # of a stage's 1 / n: below 1, so a later stage never pays less


def near(distance: float, margin: float, within: float = 0.0) -> float:
    """1 for distance <= within (m), a long tail over `margin` (m) beyond: dm_control's
    tolerance (value 0.1 at `margin` past the bound)."""
    return float(rewards.tolerance(float(distance), bounds=(0.0, within), margin=margin, sigmoid="long_tail"))


def at_least(value: float, low: float, margin: float) -> float:
    """1 for value >= low, a long tail below over `margin`."""
    return float(rewards.tolerance(float(value), bounds=(low, np.inf), margin=margin, sigmoid="long_tail"))


def pad_distance(data, pads: Sequence[Sequence[int]], point: np.ndarray) -> float:
    """The distance (m) from `point` (world) to the nearest hand's pad midpoint."""
    return min(float(np.linalg.norm(data.geom_xpos[list(hand)].mean(axis=0) - point)) for hand in pads)


def staged(achieved: int, n: int, progress: float) -> float:
    """The staged reward of a step: `achieved` milestones of `n`, `progress` toward the next."""
    if achieved >= n:
        return 1.0
    return (achieved + PROGRESS_SHARE * float(np.clip(progress, 0.0, 1.0))) / n


def mean(terms: Iterable[float]) -> float:
    values = list(terms)
    return float(sum(values) / len(values))
