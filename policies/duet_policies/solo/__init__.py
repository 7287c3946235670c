"""Single-robot strategies: what one robot can do on a task with the other holding still.

The suite's claim is that every task needs both robots. These policies try to break it: for each
task and robot, the strongest single-robot strategy written so far (`strategy(task, robot)`), the
other robot holding its reset posture. `duet eval --policy duet_policies.solo:g1` (or `:vega1`)
runs them; `benchmarks/collaboration.py` tables them beside both experts and each expert alone.

Per task, the strongest strategy written so far; each task file's collaboration note says why
one robot cannot do the task:
- Board Tilting: `duet_policies.solo.board_tilting.TwoHandedTilt`, both hands on the robot's own
  end of the board, turned up to vertical (that module also has a far-edge lever and a sweep that
  pushes the items off by hand, both weaker).
- Trash Collection, Doll Passing: the robot's part of the scripted expert acting alone
  (`ExpertAlone`): the milestones need the other robot (a bin held by Vega1's two hands; Vega1's
  grasp, then G1's).
- Box Organization: G1 cannot reach the box (its part of the expert, `ExpertAlone`); Vega1 runs
  `duet_policies.solo.box_organization.BoxBulldozer`, which pushes G1's object out of the region
  with the box it carries and then places the box inside: it succeeds on most seeds (the task is
  not yet collaborative against it: its task file).
"""

from __future__ import annotations

from duet_envs.registration import canonical_task_name

ROBOTS = ("g1", "vega1")


def strategy(task: str, robot: str):
    """The strongest single-robot strategy for `robot` ("g1" or "vega1") on `task`: a
    centralised policy (`reset(env=, seed=)`, `__call__(obs)`) whose other robot holds still."""
    if robot not in ROBOTS:
        raise ValueError(f"unknown robot {robot!r}; expected one of {ROBOTS}")
    task = canonical_task_name(task)
    if task.startswith("BoardTilting"):
        from duet_policies.solo.board_tilting import TwoHandedTilt

        return TwoHandedTilt(task, robot)
    if task.startswith("BoxOrganization") and robot == "vega1":
        from duet_policies.solo.box_organization import BoxBulldozer

        return BoxBulldozer(task)
    return ExpertAlone(task, robot)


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
