"""The `duet` command line: one entry point, subcommands.

    duet tasks                                   list tasks, ids, milestones
    duet eval --task BoardTilting --policy expert --episodes 50 --seed 0 --out results/
    duet action-table [--write docs/action.md]   the action's index table
    duet demos record --task BoardTilting --episodes 10 --seed 0 --out demos/board.hdf5
    duet demos info demos/board.hdf5
    duet demos replay demos/board.hdf5 --episode 0
    duet demos video demos/board.hdf5 --episode 0 --out board.mp4
    duet demos export demos/board.hdf5 --format lerobot --out lerobot/board   (extra: lerobot)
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
    from duet_envs.evaluation.evaluator import evaluate, paper_table
    from duet_envs.registration import TASKS

    tasks = list(TASKS) if args.task == ["all"] else args.task
    results = evaluate(tasks, args.policy, args.episodes, args.seed, out=args.out, workers=args.workers,
                       obs_mode=args.obs_mode, progress=not args.quiet, video=args.video,
                       backend=args.backend, ray_address=args.ray_address)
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


def _cmd_demos_record(args) -> int:
    if args.source == "human":
        # Simulated human demonstrators through the human pipeline (duet_envs.human.sim.record).
        from duet_envs.human.sim.record import record_human

        summary = record_human(args.task, args.episodes, args.seed, args.out, image_size=args.image_size,
                               noise=args.human_noise, keep_failures=args.keep_failures,
                               max_attempts=args.max_attempts, overwrite=args.overwrite, progress=not args.quiet,
                               recording_dir=args.recording_dir)
        at = summary["amortised_time_per_success_s"]
        print(f"attempts {summary['attempts']}, successes {summary['successes']}, kept {summary['episodes_kept']}, "
              f"wall {summary['wall_time_s']:.1f} s, AT {'n/a' if at is None else f'{at:.2f} s'} per success")
        print(f"wrote {args.out}")
        return 0 if summary["episodes_kept"] == args.episodes else 1
    from duet_envs.datasets.record import record

    summary = record(args.task, args.episodes, args.seed, args.out, policy=args.policy,
                     image_size=args.image_size, keep_failures=args.keep_failures,
                     max_attempts=args.max_attempts, overwrite=args.overwrite, progress=not args.quiet,
                     vary_tempo=args.vary_tempo, vary_waypoints=args.vary_waypoints, perturb=args.perturb)
    at = summary["amortised_time_per_success_s"]
    print(f"attempts {summary['attempts']}, successes {summary['successes']}, kept {summary['episodes_kept']}, "
          f"wall {summary['wall_time_s']:.1f} s, AT {'n/a' if at is None else f'{at:.2f} s'} per success")
    print(f"wrote {args.out}")
    return 0 if summary["episodes_kept"] == args.episodes else 1


def _cmd_demos_info(args) -> int:
    from duet_envs.datasets import DemoDataset

    with DemoDataset(args.path) as ds:
        meta = ds.meta
        rec = meta.get("recording", {})
        print(f"{args.path}: task {meta['task']}, modality {meta['modality']}, {meta['fps']} Hz, "
              f"source {meta.get('source')}")
        print(f"episodes {len(ds)}, steps {int(ds.lengths.sum())} (lengths {ds.lengths.min()}-{ds.lengths.max()}), "
              f"successes {sum(bool(ds.episode_attrs(i)['success']) for i in range(len(ds)))}")
        if rec:
            at = rec.get("amortised_time_per_success_s")
            print(f"recording: attempts {rec['attempts']}, successes {rec['successes']}, "
                  f"AT {'n/a' if at is None else f'{at:.2f} s'}")
        for name, shape in meta["features"].items():
            print(f"  {name}: {shape}")
    return 0


def _cmd_demos_replay(args) -> int:
    from duet_envs.datasets.record import replay

    result = replay(args.path, args.episode)
    print(f"episode {result['episode']} (seed {result['seed']}, {result['steps']} steps): recorded "
          f"{result['recorded_final']}, replayed {result['replayed_final']}: "
          f"{'same milestones at every step' if result['match'] else 'MISMATCH'}")
    return 0 if result["match"] else 1


def _cmd_demos_video(args) -> int:
    from duet_envs.datasets.video import episode_video

    print(f"wrote {episode_video(args.path, args.episode, args.out)}")
    return 0


def _cmd_demos_export(args) -> int:
    from duet_envs.registration import load

    # Through an import string: the exporter imports lerobot (and torch), duet_envs never does.
    export = load("duet_policies.lerobot_export:export_lerobot")
    print(f"wrote {export(args.path, args.out, use_videos=not args.images)}")
    return 0


def _cmd_leaderboard(args) -> int:
    from duet_envs.evaluation.leaderboard import markdown, run_leaderboard
    from duet_envs.registration import TASKS

    tasks = list(TASKS) if args.task in (None, ["all"]) else args.task
    board = run_leaderboard(args.entry, tasks, args.episodes, args.seed, args.workers, args.out,
                            progress=not args.quiet)
    print(markdown(board))
    if args.out:
        print(f"wrote {os.path.join(args.out, 'leaderboard.md')} (.json, .png)")
    return 0


def _cmd_effort(args) -> int:
    from duet_envs.evaluation import effort

    if args.paper:
        at_robot, at_human = effort.PAPER_AT_ROBOT_S, effort.PAPER_AT_HUMAN_S
    else:
        from duet_envs.datasets import DemoDataset

        if not (args.robot and args.human):
            raise ValueError("give --paper, or --robot DATASET and --human DATASET (or --human-at SECONDS)")
        with DemoDataset(args.robot) as ds:
            task = ds.meta["task"]
            at_r = ds.meta.get("recording", {}).get("amortised_time_per_success_s")
        if at_r is None:
            raise ValueError(f"{args.robot} stores no amortised time (no successful recording)")
        at_robot = {task: float(at_r)}
        at_human = {task: float(args.human)}
    print(effort.markdown(effort.effort_table(at_robot, at_human)))
    print(f"average speedup (mean robot AT / mean human AT): {effort.average_speedup(at_robot, at_human):.1f}x")
    return 0


# Commands whose parser lives with their code: `duet NAME ARGS...` calls `main(ARGS)` of the module
# named here, imported only when the command runs (`train` imports torch; duet_envs never does).
DELEGATED_COMMANDS = {
    "train": ("duet_policies.act.train:main", "train the dual-head ACT (pretrain / finetune / robot-only)"),
    "teleop": ("duet_envs.cli.teleop:main", "two operators drive the two robots; records robot demos"),
    "human": ("duet_envs.cli.human:main", "human-human demonstrations: run the pose pipeline on recordings"),
}


def _cmd_delegated(args) -> int:
    from duet_envs.registration import load

    return int(load(DELEGATED_COMMANDS[args.command][0])(args.rest) or 0)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="duet", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("tasks", help="list the registered tasks")
    p.set_defaults(func=_cmd_tasks)

    p = sub.add_parser("eval", help="evaluate a policy with the paper's metric")
    p.add_argument("--task", nargs="+", required=True, help="task names, or 'all'")
    p.add_argument("--policy", default="expert",
                   help="'expert', 'zero', 'random' or 'package.module:factory' (called with task=NAME)")
    p.add_argument("--episodes", type=int, default=10, help="per task (the paper: 10; more is better)")
    p.add_argument("--seed", type=int, default=0, help="episode i is reset with seed + i")
    p.add_argument("--out", default=None, help="directory for results.json and results.md")
    p.add_argument("--workers", type=int, default=1, help="parallel processes")
    p.add_argument("--obs-mode", default="state", choices=("state", "pose", "rgb"))
    p.add_argument("--video", action="store_true", help="film each task's first episode to OUT/videos/")
    p.add_argument("--backend", default="local", choices=("local", "ray"),
                   help="worker processes here, or Ray tasks (--workers chunks of seeds)")
    p.add_argument("--ray-address", default=None, help="ray.init(address=...); default: a local Ray")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_eval)

    demos = sub.add_parser("demos", help="record, inspect and replay demonstration datasets")
    dsub = demos.add_subparsers(dest="demos_command", required=True)
    p = dsub.add_parser("record", help="record episodes of a policy (the expert) into an HDF5 dataset")
    p.add_argument("--task", required=True)
    p.add_argument("--episodes", type=int, required=True, help="episodes to keep")
    p.add_argument("--seed", type=int, default=0, help="attempt i uses seed + i")
    p.add_argument("--out", required=True)
    p.add_argument("--policy", default="expert")
    p.add_argument("--image-size", type=int, default=224)
    p.add_argument("--keep-failures", action="store_true", help="keep unsuccessful episodes too")
    p.add_argument("--max-attempts", type=int, default=None, help="default: 3 x episodes")
    p.add_argument("--overwrite", action="store_true")
    p.add_argument("--vary-tempo", type=float, default=0.1,
                   help="per-episode tempo variation of the expert's plan (fraction; 0 for none)")
    p.add_argument("--vary-waypoints", type=float, default=0.03,
                   help="per-episode variation of the expert's waypoint parameters (fraction)")
    p.add_argument("--perturb", type=float, default=0.0,
                   help="DART noise (std, rad) added to the executed joint block; the expert's action is recorded")
    p.add_argument("--source", choices=("robot", "human"), default="robot",
                   help="robot: the policy drives the robots; human: two simulated people, through the human pipeline")
    p.add_argument("--human-noise", default="default", choices=("default", "none"),
                   help="--source human: the simulated body estimator's noise")
    p.add_argument("--recording-dir", default=None,
                   help="--source human: also write each episode's raw recording here (for `duet human process`)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cmd_demos_record)
    p = dsub.add_parser("info", help="summarise a dataset")
    p.add_argument("path")
    p.set_defaults(func=_cmd_demos_info)
    p = dsub.add_parser("replay", help="re-simulate an episode's actions and check its milestones")
    p.add_argument("path")
    p.add_argument("--episode", type=int, default=0)
    p.set_defaults(func=_cmd_demos_replay)
    p = dsub.add_parser("video", help="both cameras of an episode, side by side, as an MP4")
    p.add_argument("path")
    p.add_argument("--episode", type=int, default=0)
    p.add_argument("--out", required=True)
    p.set_defaults(func=_cmd_demos_video)
    p = dsub.add_parser("export", help="export a dataset to another format (LeRobotDataset v3.0)")
    p.add_argument("path")
    p.add_argument("--format", choices=("lerobot",), default="lerobot")
    p.add_argument("--out", required=True)
    p.add_argument("--images", action="store_true", help="store frames as images instead of videos")
    p.set_defaults(func=_cmd_demos_export)

    p = sub.add_parser("leaderboard", help="several policies on every task, same seeds, one table and chart")
    p.add_argument("--entry", action="append", required=True, help="a policy (repeat): expert, random, module:attr")
    p.add_argument("--task", nargs="+", default=None, help="default: every task")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--out", default=None)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cmd_leaderboard)

    p = sub.add_parser("effort", help="collection effort E = N_H AT_H + N_R AT_R (minutes)")
    p.add_argument("--paper", action="store_true", help="the paper's amortised times")
    p.add_argument("--robot", help="a robot dataset whose stored AT to use")
    p.add_argument("--human", type=float, help="the human demonstrations' AT (s)")
    p.set_defaults(func=_cmd_effort)

    p = sub.add_parser("action-table", help="print (or write) the action's index table")
    p.add_argument("--write", default=None, metavar="PATH")
    p.set_defaults(func=_cmd_action_table)

    for name, (_, help_text) in DELEGATED_COMMANDS.items():
        p = sub.add_parser(name, help=help_text, add_help=False)
        p.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
        p.set_defaults(func=_cmd_delegated)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in DELEGATED_COMMANDS:
        # Their own parsers see everything after the command, `--help` included (argparse's
        # REMAINDER drops a leading option).
        args = argparse.Namespace(command=argv[0], rest=argv[1:], func=_cmd_delegated)
    else:
        args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, FileExistsError, IndexError, TypeError, ImportError) as err:
        print(f"duet: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
