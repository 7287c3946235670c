"""Scripted, coordinated experts: one per task, waypoints per robot, mink IK.

Each task's file names its expert (`Task.expert`, an import string), so a new task brings its
expert with it; `make_expert` resolves that string."""

from __future__ import annotations


def make_expert(task: str, **kwargs):
    """The scripted expert for `task` (a task name or id), built with `task=` and `kwargs`."""
    from duet_envs.registration import canonical_task_name, load, make_task

    name = canonical_task_name(task)
    entry = getattr(make_task(name), "expert", None)
    if not entry:
        raise ValueError(f"no scripted expert for task {name!r}")
    return load(entry)(task=name, **kwargs)
