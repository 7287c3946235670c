"""`duet demos ...`: record, inspect, replay, film and export demonstration datasets."""

from __future__ import annotations

from pathlib import Path

from duet_envs.cli.args import (
    add_parser,
    check_overwrite,
    check_policy_name,
    non_negative_float,
    non_negative_int,
    output_dir,
    output_file,
    positive_int,
    require_module,
    task_name,
)
from duet_envs.constants import HUMAN_DEMO_SEED, ROBOT_DEMO_SEED
from duet_envs.errors import DuetValueError


def _print_summary(summary: dict, out: str) -> None:
    at = summary["amortised_time_per_success_s"]
    print(f"attempts {summary['attempts']}, successes {summary['successes']}, kept {summary['episodes_kept']}, "
          f"wall {summary['wall_time_s']:.1f} s, AT {'n/a' if at is None else f'{at:.2f} s'} per success")
    print(f"wrote {out}")


def _cmd_record(args) -> int:
    if args.resume and args.overwrite:
        raise DuetValueError("--resume continues OUT and --overwrite replaces it: pass one of them")
    if not args.resume:
        check_overwrite(args.out, args.overwrite)
    if args.seed is None:
        args.seed = HUMAN_DEMO_SEED if args.source == "human" else ROBOT_DEMO_SEED
    if args.source == "human":
        if args.image_size == 0 and args.recording_dir is not None:
            raise DuetValueError("--recording-dir writes the head cameras' frames, which --image-size 0 does not "
                                 "render: give an image size above 0")
        # Simulated human demonstrators through the human pipeline (duet_envs.human.sim.record).
        from duet_envs.human.sim.record import record_human

        summary = record_human(args.task, args.episodes, args.seed, args.out, image_size=args.image_size,
                               noise=args.human_noise, keep_failures=args.keep_failures,
                               max_attempts=args.max_attempts, overwrite=args.overwrite, progress=not args.quiet,
                               recording_dir=args.recording_dir, depth_noise=args.depth_noise, resume=args.resume)
        _print_summary(summary, args.out)
        return 0 if summary["episodes_kept"] == args.episodes else 1
    from duet_envs.datasets.record import record

    check_policy_name(args.policy)
    summary = record(args.task, args.episodes, args.seed, args.out, policy=args.policy,
                     image_size=args.image_size, keep_failures=args.keep_failures,
                     max_attempts=args.max_attempts, overwrite=args.overwrite, progress=not args.quiet,
                     vary_tempo=args.vary_tempo, vary_waypoints=args.vary_waypoints, perturb=args.perturb,
                     perturb_base=args.perturb_base, resume=args.resume)
    _print_summary(summary, args.out)
    return 0 if summary["episodes_kept"] == args.episodes else 1


def _check_episode(path: str, episode: int) -> None:
    from duet_envs.datasets import DemoDataset

    with DemoDataset(path) as ds:
        if episode >= len(ds):
            raise DuetValueError(f"--episode {episode}: {path} has episodes 0 to {len(ds) - 1}")


def _cmd_info(args) -> int:
    from duet_envs.datasets import DemoDataset

    with DemoDataset(args.path) as ds:
        meta = ds.meta
        rec = meta.get("recording", {})
        print(f"{args.path}: task {meta['task']}, modality {ds.modality}, {meta.get('fps')} Hz, "
              f"source {meta.get('source')}")
        if len(ds):
            print(f"episodes {len(ds)}, steps {int(ds.lengths.sum())} (lengths {ds.lengths.min()}-"
                  f"{ds.lengths.max()}), successes {sum(bool(ds.episode_attrs(i)['success']) for i in range(len(ds)))}")
        else:
            print("episodes 0: no complete episode (an interrupted recording? `duet demos record --resume` continues it)")
        if rec:
            at = rec.get("amortised_time_per_success_s")
            print(f"recording: attempts {rec['attempts']}, successes {rec['successes']}, "
                  f"AT {'n/a' if at is None else f'{at:.2f} s'}")
        print(_fingerprint_line(ds))
        for name, shape in (meta.get("features") or {}).items():
            print(f"  {name}: {shape}")
    return 0


def _fingerprint_line(ds) -> str:
    """`duet demos info`'s line on the task fingerprint: stored, and whether it is the current env's."""
    from duet_envs.fingerprint import fingerprint_of

    current = fingerprint_of(ds.meta["task"])
    if ds.fingerprint is None:
        return f"fingerprint: none (the file predates fingerprints: stale); the current env's is {current}"
    if ds.fingerprint == current:
        return f"fingerprint: {ds.fingerprint} (matches the current env)"
    return f"fingerprint: {ds.fingerprint} (STALE: the current env's is {current}; re-record it)"


def _cmd_replay(args) -> int:
    from duet_envs.datasets.record import replay

    _check_episode(args.path, args.episode)
    result = replay(args.path, args.episode, allow_stale=args.allow_stale)
    print(f"episode {result['episode']} (seed {result['seed']}, {result['steps']} steps): recorded "
          f"{result['recorded_final']}, replayed {result['replayed_final']}: "
          f"{'same milestones at every step' if result['match'] else 'MISMATCH'}")
    return 0 if result["match"] else 1


def _cmd_video(args) -> int:
    require_module("av", "video", "duet demos video")
    _check_episode(args.path, args.episode)
    from duet_envs.datasets.video import episode_video

    print(f"wrote {episode_video(args.path, args.episode, args.out)}")
    return 0


def _cmd_export(args) -> int:
    from duet_envs.registration import load

    if args.format == "minari":
        require_module("minari", "minari", "the Minari export")
        from duet_envs.datasets.minari_export import export_minari

        dataset_id = export_minari(args.path, args.out, args.dataset_id)
        print(f"wrote Minari dataset {dataset_id} under {args.out} (load it with MINARI_DATASETS_PATH={args.out} "
              f"and minari.load_dataset({dataset_id!r}))")
        return 0
    if Path(args.out).exists():
        raise DuetValueError(f"--out: {args.out} exists; give a new directory (the LeRobot export creates it)")
    require_module("lerobot", "lerobot", "the LeRobot export")
    # Through an import string: the exporter imports lerobot (and torch), duet_envs never does.
    export = load("duet_policies.lerobot_export:export_lerobot")
    print(f"wrote {export(args.path, args.out, use_videos=not args.images)}")
    return 0


def register(subparsers) -> None:
    demos = add_parser(subparsers, "demos", "record, inspect and replay demonstration datasets")
    dsub = demos.add_subparsers(dest="demos_command", required=True, metavar="COMMAND")

    p = add_parser(dsub, "record", "record episodes of a policy (the expert) into an HDF5 dataset")
    p.add_argument("--task", required=True, type=task_name, help="the task to record")
    p.add_argument("--episodes", type=positive_int, required=True, help="episodes to keep")
    p.add_argument("--seed", type=non_negative_int, default=None,
                   help=f"attempt i uses seed + i (default: {ROBOT_DEMO_SEED} for robots, {HUMAN_DEMO_SEED} for "
                        "--source human: the seed ranges of duet_envs.constants)")
    p.add_argument("--out", required=True, type=output_file, help="the dataset file (.hdf5) to write")
    p.add_argument("--policy", default="expert", help="the policy that drives the robots, named as for `duet eval`")
    p.add_argument("--image-size", type=non_negative_int, default=224,
                   help="egocentric images, square (pixels); 0: no images (a state-only dataset: for robots nothing "
                        "is rendered, for people only the master camera)")
    p.add_argument("--keep-failures", action="store_true", help="keep unsuccessful episodes too")
    p.add_argument("--max-attempts", type=positive_int, default=None,
                   help="give up after this many (default: 3 x episodes)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing OUT")
    p.add_argument("--resume", action="store_true",
                   help="continue OUT, an interrupted or shorter recording with the same settings, up to --episodes")
    p.add_argument("--vary-tempo", type=non_negative_float, default=0.1,
                   help="per-episode tempo variation of the expert's plan (fraction; 0 for none)")
    p.add_argument("--vary-waypoints", type=non_negative_float, default=0.03,
                   help="per-episode variation of the expert's waypoint parameters (fraction)")
    p.add_argument("--perturb", type=non_negative_float, default=0.0,
                   help="DART noise (std, rad) added to the executed joint block; the expert's action is recorded")
    p.add_argument("--perturb-base", type=non_negative_float, default=0.0,
                   help="DART noise (std; m/s on vx, vy, rad/s on wz) added to Vega1's executed base command; "
                        "the expert's command is recorded")
    p.add_argument("--source", choices=("robot", "human"), default="robot",
                   help="robot: the policy drives the robots; human: two simulated people, through the human pipeline")
    p.add_argument("--human-noise", default="default", choices=("default", "none"),
                   help="--source human: the simulated body estimator's noise")
    p.add_argument("--depth-noise", default="d435", choices=("d435", "none"),
                   help="--source human: the master depth as a RealSense D435 gives it (default), or exact")
    p.add_argument("--recording-dir", type=output_dir, default=None,
                   help="--source human: also write each episode's raw recording here, for `duet human process` "
                        "(default: none)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_record)

    p = add_parser(dsub, "info", "summarise a dataset")
    p.add_argument("path", help="the dataset file")
    p.set_defaults(func=_cmd_info)

    p = add_parser(dsub, "replay", "re-simulate an episode's actions and check its milestones")
    p.add_argument("path", help="the dataset file")
    p.add_argument("--episode", type=non_negative_int, default=0, help="the episode's index")
    p.add_argument("--allow-stale", action="store_true",
                   help="replay a dataset whose task fingerprint is not the current env's (a warning, not an error)")
    p.set_defaults(func=_cmd_replay)

    p = add_parser(dsub, "video", "both cameras of an episode, side by side, as an MP4")
    p.add_argument("path", help="the dataset file")
    p.add_argument("--episode", type=non_negative_int, default=0, help="the episode's index")
    p.add_argument("--out", required=True, type=output_file, help="the MP4 file to write")
    p.set_defaults(func=_cmd_video)

    p = add_parser(dsub, "export", "export a dataset to another format (LeRobotDataset v3.0, Minari)")
    p.add_argument("path", help="the dataset file")
    p.add_argument("--format", choices=("lerobot", "minari"), default="lerobot", help="the format to write")
    p.add_argument("--out", required=True, type=output_dir,
                   help="lerobot: the new dataset directory (must not exist); minari: the Minari datasets root "
                        "to write under (MINARI_DATASETS_PATH)")
    p.add_argument("--dataset-id", default=None,
                   help="minari: the dataset id (default duet/<Task>-<source>-v0, e.g. duet/BoardTilting-expert-v0)")
    p.add_argument("--images", action="store_true", help="store frames as images instead of videos")
    p.set_defaults(func=_cmd_export)
