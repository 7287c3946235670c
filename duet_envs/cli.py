"""The `duet` command line: one entry point, subcommands.

    duet tasks                                   list tasks, ids, milestones
    duet eval --task BoardTilting --policy expert --episodes 50 --seed 0 --out results/
    duet action-table [--write docs/action.md]   the action's index table
"""

from __future__ import annotations

import argparse
import os
import sys


def _cmd_tasks(args) -> int:
    from duet_envs.registration import ENV_IDS, TASKS, make_task

    for name in TASKS:
        task = make_task(name)
        milestones = ", ".join(f"{m.name} ({m.points:g})" for m in task.milestones)
        print(f"{ENV_IDS[name]:28s} {name:16s} {task.episode_seconds:g} s  milestones: {milestones}")
    return 0


def _cmd_eval(args) -> int:
    from duet_envs.evaluation import evaluate, paper_table
    from duet_envs.registration import TASKS

    tasks = list(TASKS) if args.task == ["all"] else args.task
    results = evaluate(tasks, args.policy, args.episodes, args.seed, out=args.out, workers=args.workers,
                       obs_mode=args.obs_mode, progress=not args.quiet)
    print(f"policy: {args.policy}")
    print(paper_table(results))
    if args.out:
        print(f"wrote {os.path.join(args.out, 'results.json')}")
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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="duet", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("tasks", help="list the registered tasks")
    p.set_defaults(func=_cmd_tasks)

    p = sub.add_parser("eval", help="evaluate a policy with the paper's metric")
    p.add_argument("--task", nargs="+", required=True, help="task names, or 'all'")
    p.add_argument("--policy", default="expert", help="'expert', 'zero' or 'package.module:factory'")
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--seed", type=int, default=0, help="episode i is reset with seed + i")
    p.add_argument("--out", default=None, help="directory for results.json and results.md")
    p.add_argument("--workers", type=int, default=1, help="parallel processes")
    p.add_argument("--obs-mode", default="state", choices=("state", "pose", "rgb"))
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_eval)

    p = sub.add_parser("action-table", help="print (or write) the action's index table")
    p.add_argument("--write", default=None, metavar="PATH")
    p.set_defaults(func=_cmd_action_table)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, TypeError) as err:
        print(f"duet: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
