"""Explicit registration: every task by name. A new task is its task file (duet_envs/tasks/, its
facts as class variables), its scene, and one line here; its expert and human plan are named by
import strings in the task file. A test over this registry checks that every task has them."""

from __future__ import annotations

import importlib

import gymnasium as gym

from duet_envs.errors import DuetValueError

# name -> entry point "module:Class".
TASKS: dict[str, str] = {
    "BoardTilting": "duet_envs.tasks.board_tilting:BoardTilting",
    "BoardTilting-OOD": "duet_envs.tasks.board_tilting:BoardTiltingOOD",
    "TrashCollection": "duet_envs.tasks.trash_collection:TrashCollection",
    "BoxOrganization": "duet_envs.tasks.box_organization:BoxOrganization",
    "BoxOrganization-OOD": "duet_envs.tasks.box_organization:BoxOrganizationOOD",
    "DollPassing": "duet_envs.tasks.doll_passing:DollPassing",
}
ENV_IDS = {name: f"Duet/{name}-v0" for name in TASKS}


def load(entry_point: str):
    """Import `module:attr` and return the attribute.

    Raises `DuetValueError` when the string is not of that form, when the module itself is not
    found, or when it has no such attribute. An exception raised while the module runs, an
    ImportError of one of its own imports included, propagates unchanged: that is the module's
    bug or missing dependency, and its traceback says where."""
    module, _, attr = entry_point.partition(":")
    if not module or not attr:
        raise DuetValueError(f"entry point {entry_point!r} must look like 'package.module:Name'")
    try:
        imported = importlib.import_module(module)
    except ModuleNotFoundError as err:
        if err.name is None or not (module == err.name or module.startswith(err.name + ".")):
            raise
        raise DuetValueError(f"{entry_point!r}: no module named {err.name!r}") from err
    try:
        return getattr(imported, attr)
    except AttributeError:
        where = getattr(imported, "__file__", None)
        raise DuetValueError(f"{entry_point!r}: module {module!r}{f' ({where})' if where else ''} "
                             f"has no attribute {attr!r}") from None


def canonical_task_name(task: str) -> str:
    """"BoardTilting", "Duet/BoardTilting-v0" and "board_tilting" all name the same task."""
    if task in TASKS:
        return task
    for name, env_id in ENV_IDS.items():
        if task == env_id or task.replace("_", "").lower() == name.lower().replace("-", ""):
            return name
    known = ", ".join(f"{n} ({ENV_IDS[n]})" for n in TASKS)
    raise DuetValueError(f"unknown task {task!r}; known tasks: {known}")


def make_task(task: str):
    return load(TASKS[canonical_task_name(task)])


def register_envs() -> None:
    for name, env_id in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        # No vector entry point: gym.make_vec gives gymnasium's own sync / async vector envs, with
        # every argument (wrappers=) they take; duet_envs.make_vec gives a DuetVectorEnv.
        gym.register(id=env_id, entry_point="duet_envs.env:DuetEnv", kwargs={"task": name},
                     max_episode_steps=make_task(name).clip_steps())
