"""`duet eval` and `duet leaderboard`: policies scored with the paper's metric."""

from __future__ import annotations

import os

from duet_envs.cli.args import (
    add_parser,
    check_policy_name,
    non_negative_int,
    output_dir,
    positive_int,
    require_module,
    task_or_all,
)
from duet_envs.errors import DuetValueError

POLICY_HELP = ("'expert', 'zero', 'random', a `duet train` run directory (./expert for one named like a "
               "built-in), 'lerobot:PATH', 'sb3:RUN' or 'rllib:RUN' (benchmarks/rl), 'g1=SPEC,vega1=SPEC', or "
               "'module:factory' (called with task=NAME; "
               "the module is looked up in the current directory first; it is imported and run, so "
               "name only code you trust)")


def _cmd_eval(args) -> int:
    from duet_envs.evaluation.evaluator import evaluate, paper_table
    from duet_envs.registration import TASKS

    check_policy_name(args.policy)
    if args.video:
        if args.out is None:
            raise DuetValueError("--video needs --out (the videos go to OUT/videos/)")
        require_module("av", "video", "--video")
    if args.backend == "ray":
        require_module("ray", "ray", "--backend ray")
    tasks = list(TASKS) if args.task == ["all"] else args.task
    results = evaluate(tasks, args.policy, args.episodes, args.seed, out=args.out, workers=args.workers,
                       obs_mode=args.obs_mode, progress=not args.quiet, video=args.video,
                       backend=args.backend, ray_address=args.ray_address, allow_stale=args.allow_stale)
    print(f"policy: {args.policy}")
    print(paper_table(results))
    if args.out:
        print(f"wrote {os.path.join(args.out, 'results.json')}")
    return 0


def _cmd_leaderboard(args) -> int:
    from duet_envs.evaluation.leaderboard import markdown, run_leaderboard, written_files
    from duet_envs.registration import TASKS

    if args.entry is None:
        args.entry = ["expert", "random", "zero"]
    for entry in args.entry:
        check_policy_name(entry)
    tasks = list(TASKS) if args.task in (None, ["all"]) else args.task
    board = run_leaderboard(args.entry, tasks, args.episodes, args.seed, args.workers, args.out,
                            progress=not args.quiet)
    print(markdown(board))
    if args.out:
        print(written_files(args.out))
    return 0


def register(subparsers) -> None:
    p = add_parser(subparsers, "eval", "evaluate a policy with the paper's metric")
    p.add_argument("--task", nargs="+", required=True, type=task_or_all,
                   help="task names (or Gymnasium ids), or 'all'")
    p.add_argument("--policy", default="expert", help=POLICY_HELP)
    p.add_argument("--episodes", type=positive_int, default=10,
                   help="episodes per task (the paper: 10; more is better)")
    p.add_argument("--seed", type=non_negative_int, default=0, help="episode i is reset with seed + i")
    p.add_argument("--out", type=output_dir, default=None,
                   help="directory for results.json and results.md (default: write nothing)")
    p.add_argument("--workers", type=positive_int, default=1, help="parallel processes (or Ray tasks)")
    p.add_argument("--obs-mode", default="state", choices=("state", "pose", "rgb"),
                   help="the observation the policy gets (a learned policy's own setting wins)")
    p.add_argument("--video", action="store_true", help="film each task's first episode to OUT/videos/")
    p.add_argument("--backend", default="local", choices=("local", "ray"),
                   help="worker processes here, or Ray tasks (--workers chunks of seeds)")
    p.add_argument("--ray-address", default=None,
                   help="ray.init(address=...) (default: a local Ray that listens on loopback only; Ray has no "
                        "authentication, so a cluster named here is yours to secure)")
    p.add_argument("--allow-stale", action="store_true",
                   help="evaluate a trained run whose task fingerprint is not the current env's "
                        "(a warning, not an error)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_eval)

    p = add_parser(subparsers, "leaderboard", "several policies on every task, same seeds, one table and chart")
    p.add_argument("--entry", action="append", default=None,
                   help="a policy, named as for `duet eval --policy` (repeat the option for each; default: the "
                        "built-in baselines expert, random and zero)")
    p.add_argument("--task", nargs="+", type=task_or_all, default=None,
                   help="task names, or 'all' (default: every task)")
    p.add_argument("--episodes", type=positive_int, default=10, help="episodes per task and entry")
    p.add_argument("--seed", type=non_negative_int, default=0, help="episode i is reset with seed + i")
    p.add_argument("--workers", type=positive_int, default=1, help="parallel processes")
    p.add_argument("--out", type=output_dir, default=None,
                   help="directory for leaderboard.md, .json and .png (default: print only)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_leaderboard)

