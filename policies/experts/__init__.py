"""Scripted, coordinated experts: one per task, waypoints per robot, mink IK."""

from __future__ import annotations

import importlib

EXPERTS = {
    "BoardTilting": "policies.experts.board_tilting:BoardTiltingExpert",
    "BoardTilting-OOD": "policies.experts.board_tilting:BoardTiltingExpert",
    "TrashCollection": "policies.experts.trash_collection:TrashCollectionExpert",
    "BoxOrganization": "policies.experts.box_organization:BoxOrganizationExpert",
    "BoxOrganization-OOD": "policies.experts.box_organization:BoxOrganizationExpert",
    "DollPassing": "policies.experts.doll_passing:DollPassingExpert",
}


def make_expert(task: str, **kwargs):
    """The scripted expert for `task` (a canonical task name)."""
    if task not in EXPERTS:
        raise ValueError(f"no scripted expert for task {task!r}; experts exist for {sorted(EXPERTS)}")
    module, _, attr = EXPERTS[task].partition(":")
    return getattr(importlib.import_module(module), attr)(task=task, **kwargs)
