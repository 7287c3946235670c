"""Scripted, coordinated experts: one per task, waypoints per robot, mink IK."""

from __future__ import annotations

import importlib

EXPERTS = {
    "BoardTilting": "duet_policies.experts.board_tilting:BoardTiltingExpert",
    "BoardTilting-OOD": "duet_policies.experts.board_tilting:BoardTiltingExpert",
    "TrashCollection": "duet_policies.experts.trash_collection:TrashCollectionExpert",
    "BoxOrganization": "duet_policies.experts.box_organization:BoxOrganizationExpert",
    "BoxOrganization-OOD": "duet_policies.experts.box_organization:BoxOrganizationExpert",
    "DollPassing": "duet_policies.experts.doll_passing:DollPassingExpert",
}


def make_expert(task: str, **kwargs):
    """The scripted expert for `task` (a canonical task name)."""
    if task not in EXPERTS:
        raise ValueError(f"no scripted expert for task {task!r}; experts exist for {sorted(EXPERTS)}")
    module, _, attr = EXPERTS[task].partition(":")
    return getattr(importlib.import_module(module), attr)(task=task, **kwargs)
