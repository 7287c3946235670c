"""Explicit registration: every task by name, with a string entry point imported on first use."""

from __future__ import annotations

import importlib

import gymnasium as gym

# name -> entry point "module:Class". Add a task here and nowhere else.
TASKS: dict[str, str] = {
    "BoardTilting": "duet_envs.tasks.board_tilting:BoardTilting",
    "BoardTilting-OOD": "duet_envs.tasks.board_tilting:BoardTiltingOOD",
    "TrashCollection": "duet_envs.tasks.trash_collection:TrashCollection",
    "BoxOrganization": "duet_envs.tasks.box_organization:BoxOrganization",
    "BoxOrganization-OOD": "duet_envs.tasks.box_organization:BoxOrganizationOOD",
    "DollPassing": "duet_envs.tasks.doll_passing:DollPassing",
}
# The paper's robot clip lengths (s), kept here so that registration imports no task module; a test
# checks them against each task's `episode_seconds`.
CLIP_SECONDS: dict[str, float] = {
    "BoardTilting": 20.0, "BoardTilting-OOD": 20.0, "TrashCollection": 30.0,
    "BoxOrganization": 60.0, "BoxOrganization-OOD": 60.0, "DollPassing": 30.0,
}
ENV_IDS = {name: f"Duet/{name}-v0" for name in TASKS}


def load(entry_point: str):
    """Import `module:attr` and return the attribute."""
    module, _, attr = entry_point.partition(":")
    if not module or not attr:
        raise ValueError(f"entry point {entry_point!r} must look like 'package.module:Name'")
    return getattr(importlib.import_module(module), attr)


def canonical_task_name(task: str) -> str:
    """"BoardTilting", "Duet/BoardTilting-v0" and "board_tilting" all name the same task."""
    if task in TASKS:
        return task
    for name, env_id in ENV_IDS.items():
        if task == env_id or task.replace("_", "").lower() == name.lower().replace("-", ""):
            return name
    known = ", ".join(f"{n} ({ENV_IDS[n]})" for n in TASKS)
    raise ValueError(f"unknown task {task!r}; known tasks: {known}")


def make_task(task: str):
    return load(TASKS[canonical_task_name(task)])


def register_envs() -> None:
    for name, env_id in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(id=env_id, entry_point="duet_envs.env:DuetEnv", kwargs={"task": name},
                     vector_entry_point="duet_envs.vector:make_vector_env",
                     max_episode_steps=int(round(CLIP_SECONDS[name] * 10)))
