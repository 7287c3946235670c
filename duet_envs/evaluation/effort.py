"""Collection effort (paper, "DUET Performance"): E = N_H * AT_H + N_R * AT_R.

AT is the amortised collection time: total elapsed collection time / successful trajectories (s).
The paper's AT per task ("Data Collection Efficiency Comparison": teleoperation and human
demonstration) is each task class's `paper_amortised_seconds`; PAPER_AT_ROBOT_S and
PAPER_AT_HUMAN_S gather them over the four base tasks. The paper's effort table (minutes), which
compares DUET (60 human + 30 robot demonstrations) with robot-only policies on 50 and 30, is kept
here as published, to check the formula against.
"""

from __future__ import annotations

from typing import Mapping

from duet_envs.registration import make_task

# The paper's tasks T1-T4, in its order.
PAPER_TASKS = ("TrashCollection", "BoxOrganization", "BoardTilting", "DollPassing")
# Amortised time per successful demonstration (s), per task: teleoperation, human demonstration.
PAPER_AT_ROBOT_S = {task: make_task(task).paper_amortised_seconds[0] for task in PAPER_TASKS}
PAPER_AT_HUMAN_S = {task: make_task(task).paper_amortised_seconds[1] for task in PAPER_TASKS}
# The paper's table "Data Collection Effort in Minutes", for the check.
PAPER_EFFORT_MIN = {
    "DUET (60 human + 30 robot)": {"TrashCollection": 200.95, "BoxOrganization": 206.5, "BoardTilting": 111.65,
                                   "DollPassing": 106.2},
    "Robot-only (50)": {"TrashCollection": 268.42, "BoxOrganization": 236.83, "BoardTilting": 139.92,
                        "DollPassing": 116.0},
    "Robot-only (30)": {"TrashCollection": 161.05, "BoxOrganization": 142.1, "BoardTilting": 83.95,
                        "DollPassing": 69.6},
}
RECIPES = {"DUET (60 human + 30 robot)": (60, 30), "Robot-only (50)": (0, 50), "Robot-only (30)": (0, 30)}


def effort_seconds(n_human: int, at_human_s: float, n_robot: int, at_robot_s: float) -> float:
    """E = N_H * AT_H + N_R * AT_R, in seconds."""
    if min(n_human, n_robot) < 0 or min(at_human_s, at_robot_s) < 0:
        raise ValueError("counts and amortised times must be non-negative")
    return n_human * at_human_s + n_robot * at_robot_s


def effort_table(at_robot_s: Mapping[str, float], at_human_s: Mapping[str, float]) -> dict[str, dict[str, float]]:
    """Effort in minutes per recipe and task."""
    return {recipe: {task: effort_seconds(nh, at_human_s[task], nr, at_robot_s[task]) / 60.0
                     for task in at_robot_s}
            for recipe, (nh, nr) in RECIPES.items()}


def average_speedup(at_robot_s: Mapping[str, float], at_human_s: Mapping[str, float]) -> float:
    """Mean teleoperation AT over mean human AT (the paper's "5.4x on average")."""
    return (sum(at_robot_s.values()) / len(at_robot_s)) / (sum(at_human_s.values()) / len(at_human_s))


def markdown(table: Mapping[str, Mapping[str, float]]) -> str:
    tasks = list(next(iter(table.values())))
    lines = ["| method | " + " | ".join(tasks) + " |", "|---|" + "---|" * len(tasks)]
    for recipe, row in table.items():
        lines.append(f"| {recipe} | " + " | ".join(f"{row[t]:.2f}" for t in tasks) + " |")
    return "\n".join(lines)
