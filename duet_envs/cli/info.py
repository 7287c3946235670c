"""`duet tasks`, `duet effort` and `duet action-table`: facts about the benchmark."""

from __future__ import annotations

from duet_envs.cli.args import add_parser, output_file, positive_float
from duet_envs.errors import DuetValueError


def _cmd_tasks(args) -> int:
    from duet_envs.registration import ENV_IDS, TASKS, make_task

    for name in TASKS:
        task = make_task(name)
        milestones = ", ".join(f"{m.name} ({m.points:g})" for m in task.milestones)
        print(f"{ENV_IDS[name]:28s} {name:16s} {task.episode_seconds:g} s  milestones: {milestones}")
    return 0


def _cmd_effort(args) -> int:
    from duet_envs.evaluation import effort

    if args.paper:
        at_robot, at_human = effort.PAPER_AT_ROBOT_S, effort.PAPER_AT_HUMAN_S
    else:
        from duet_envs.datasets import DemoDataset

        if args.robot is None or args.human is None:
            raise DuetValueError("give --paper, or --robot DATASET and --human SECONDS")
        with DemoDataset(args.robot) as ds:
            task = ds.meta["task"]
            at_r = ds.meta.get("recording", {}).get("amortised_time_per_success_s")
        if at_r is None:
            raise DuetValueError(f"{args.robot} stores no amortised time (no successful recording)")
        at_robot = {task: float(at_r)}
        at_human = {task: float(args.human)}
    print(effort.markdown(effort.effort_table(at_robot, at_human)))
    print(f"average speedup (mean robot AT / mean human AT): {effort.average_speedup(at_robot, at_human):.1f}x")
    return 0


def _cmd_action_table(args) -> int:
    from duet_envs.action import action_doc
    from duet_envs.io import write_text_atomic
    from duet_envs.robots import ROBOTS

    text = action_doc(ROBOTS.values())
    if args.write:
        write_text_atomic(args.write, text)
        print(f"wrote {args.write}")
    else:
        print(text)
    return 0


def register(subparsers) -> None:
    p = add_parser(subparsers, "tasks", "list the registered tasks")
    p.set_defaults(func=_cmd_tasks)

    p = add_parser(subparsers, "effort", "collection effort E = N_H AT_H + N_R AT_R (minutes)")
    p.add_argument("--paper", action="store_true", help="use the paper's amortised times")
    p.add_argument("--robot", default=None, metavar="DATASET",
                   help="a recorded robot dataset whose stored amortised time (AT) to use (default: none)")
    p.add_argument("--human", type=positive_float, default=None, metavar="SECONDS",
                   help="the human demonstrations' amortised time per success, s (default: none)")
    p.set_defaults(func=_cmd_effort)

    p = add_parser(subparsers, "action-table", "print (or write) the action's index table")
    p.add_argument("--write", type=output_file, default=None, metavar="PATH",
                   help="write the table to this file (default: print it)")
    p.set_defaults(func=_cmd_action_table)
