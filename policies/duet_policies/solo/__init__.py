"""Single-robot strategies: what one robot can do on a task with the other holding still.

The suite's claim is that every task needs both robots. These policies try to break it: for each
task and robot, the strongest single-robot strategy written so far (`strategy(task, robot)`), the
other robot holding its reset posture. `duet eval --policy duet_policies.solo:g1` (or `:vega1`)
runs them; `benchmarks/collaboration.py` tables them beside both experts and each expert alone.

Per task, the strongest strategy written so far is the robot's part of the scripted expert,
acting alone (`ExpertAlone`); each task file's collaboration note says why that is the most one
robot does:
- Board Tilting: the expert's half lifts the robot's corner of the board; on the current scene
  that alone often succeeds (the task is not yet collaborative by design: its task file).
- Trash Collection, Doll Passing: the milestones need the other robot (a bin held by Vega1's two
  hands; Vega1's grasp, then G1's).
- Box Organization: G1 cannot reach the box; Vega1 alone does not clear G1's object (a Vega1 that
  pushes the object out with the carried box is not written yet).
"""

from __future__ import annotations

from duet_envs.registration import canonical_task_name

ROBOTS = ("g1", "vega1")


def strategy(task: str, robot: str):
    """The strongest single-robot strategy for `robot` ("g1" or "vega1") on `task`: a
    centralised policy (`reset(env=, seed=)`, `__call__(obs)`) whose other robot holds still."""
    if robot not in ROBOTS:
        raise ValueError(f"unknown robot {robot!r}; expected one of {ROBOTS}")
    return ExpertAlone(canonical_task_name(task), robot)


def g1(task: str):
    """`--policy duet_policies.solo:g1`: G1 alone."""
    return strategy(task, "g1")


def vega1(task: str):
    """`--policy duet_policies.solo:vega1`: Vega1 alone."""
    return strategy(task, "vega1")


class ExpertAlone:
    """The robot's part of the task's scripted expert; the other robot holds its reset posture."""

    def __init__(self, task: str, robot: str):
        from duet_envs.policy import DecentralisedPolicy

        other = "vega1" if robot == "g1" else "g1"
        self.task, self.robot = task, robot
        self._policy = DecentralisedPolicy(task, {robot: "expert", other: "zero"})

    def reset(self, *, env, seed) -> None:
        self._policy.reset(env=env, seed=seed)

    def __call__(self, observation):
        return self._policy(observation)
