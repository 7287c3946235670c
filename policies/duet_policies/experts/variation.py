"""Per-episode diversity for the scripted experts, like a human teleoperator's.

`VariedExpert` wraps an expert whose parameters live in a `plan` dataclass (every expert here):
at each reset it draws, from a generator seeded by the episode's seed,
- a tempo: every time field of the plan (names ending in _start, _end, _earliest, _time) is
  multiplied by one factor in [1 - tempo, 1 + tempo], so the phases keep their order;
- waypoint offsets: every other float field (heights, reaches, clearances) is scaled by its own
  factor in [1 - waypoints, 1 + waypoints].
The same seed gives the same variation, so a recorded episode replays exactly.
"""

from __future__ import annotations

import dataclasses

import numpy as np

TIME_SUFFIXES = ("_start", "_end", "_earliest", "_time")


def vary_plan(plan, rng: np.random.Generator, tempo: float, waypoints: float):
    """A copy of `plan` with its times scaled by one tempo factor and its other floats jittered."""
    scale = rng.uniform(1.0 - tempo, 1.0 + tempo)
    changes = {}
    for field in dataclasses.fields(plan):
        value = getattr(plan, field.name)
        if not isinstance(value, float):
            continue
        if field.name.endswith(TIME_SUFFIXES):
            changes[field.name] = value * scale
        else:
            changes[field.name] = value * rng.uniform(1.0 - waypoints, 1.0 + waypoints)
    return dataclasses.replace(plan, **changes)


class VariedExpert:
    """An expert whose plan varies per episode (see the module docstring)."""

    def __init__(self, expert, tempo: float = 0.1, waypoints: float = 0.03):
        if not dataclasses.is_dataclass(getattr(expert, "plan", None)):
            raise TypeError(f"{type(expert).__name__} has no plan dataclass to vary")
        if not (0.0 <= tempo < 1.0 and 0.0 <= waypoints < 1.0):
            raise ValueError(f"tempo and waypoints are fractions in [0, 1), got {tempo}, {waypoints}")
        self.expert = expert
        self.base_plan = expert.plan
        self.tempo = tempo
        self.waypoints = waypoints

    def reset(self, *, env, seed=None) -> None:
        rng = np.random.default_rng([0x5EED, 0 if seed is None else int(seed)])
        self.expert.plan = vary_plan(self.base_plan, rng, self.tempo, self.waypoints)
        self.expert.reset(env=env, seed=seed)

    def __call__(self, observation):
        return self.expert(observation)
