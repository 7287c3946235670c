"""The milestone latch: sequential completion (a milestone counts only once its predecessors
have been achieved), latching, and a task's forfeit, on a stand-in task whose predicates read a
dict."""

import pytest

from duet_envs.tasks.milestones import Milestone, MilestoneLatch


class _Task:
    """Predicates read `state` (name -> bool); `lost` forfeits."""

    def __init__(self):
        self.state = {"first": False, "second": False, "third": False}
        self.lost = False
        self.calls: list[str] = []

    def forfeited(self, data) -> bool:
        return self.lost


def _milestone(name):
    def predicate(task, data):
        task.calls.append(name)
        return task.state[name]
    return Milestone(name, predicate, 0.5 if name != "third" else 0.0)


@pytest.fixture
def latch_and_task():
    task = _Task()
    return MilestoneLatch([_milestone("first"), _milestone("second"), _milestone("third")]), task


def test_a_later_milestone_waits_for_its_predecessors(latch_and_task):
    latch, task = latch_and_task
    task.state["second"] = True
    latch.update(task, None)
    assert latch.achieved == {"first": False, "second": False, "third": False} and latch.points == 0.0
    assert task.calls == ["first"]  # the second's predicate is not even evaluated
    task.state["first"] = True
    latch.update(task, None)  # both hold now: both count on this step, in order
    assert latch.achieved == {"first": True, "second": True, "third": False} and latch.points == 1.0


def test_achieved_milestones_stay_and_are_not_evaluated_again(latch_and_task):
    latch, task = latch_and_task
    task.state["first"] = True
    latch.update(task, None)
    task.state["first"] = False
    task.calls.clear()
    latch.update(task, None)
    assert latch.achieved["first"] and task.calls == ["second"]
    task.state.update(second=True, third=True)
    latch.update(task, None)
    assert latch.success and latch.points == 1.0


def test_a_forfeit_voids_every_point_for_good(latch_and_task):
    latch, task = latch_and_task
    task.state.update(first=True, second=True, third=True)
    latch.update(task, None)
    assert latch.success
    task.lost = True
    latch.update(task, None)
    assert latch.forfeited and latch.points == 0.0 and not latch.success
    assert not any(latch.achieved.values())
    task.lost = False  # the task recovering changes nothing
    latch.update(task, None)
    assert latch.info() == {"milestones": {"first": False, "second": False, "third": False}, "points": 0.0,
                            "is_success": False, "forfeited": True}
    latch.reset()
    assert not latch.forfeited and latch.points == 0.0
