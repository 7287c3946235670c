"""`duet retarget HUMAN.hdf5 --out ROBOT.hdf5`: a human dataset into a joint-space robot dataset.

Each frame's human keypoints (the dataset's nine joints, or the simulated demonstrators' ground
truth) drive both robots through `duet_envs.retarget` (mink frame tasks); the robot dataset holds
the joint targets and the robots' own pose, so a robot-only learner trains on it.
"""

from __future__ import annotations

from duet_envs.cli.args import add_parser, check_overwrite, existing_file, output_file, positive_float, standalone_main


def _cmd_retarget(args) -> int:
    from duet_envs.retarget.convert import retarget_human_dataset
    from duet_envs.robots import ROBOTS

    check_overwrite(args.out, args.overwrite)
    summary = retarget_human_dataset(args.human, args.out, source=args.source, time_scale=args.time_scale,
                                     overwrite=args.overwrite, progress=True)
    for name in ROBOTS:
        e = summary[f"{name}_hand_error_mm"]
        if e:
            print(f"{name}: {e['frames']} target error mean {e['mean']:.1f} mm, p95 {e['p95']:.1f}, max {e['max']:.1f}")
    print(f"wrote {args.out}")
    return 0


def register(subparsers) -> None:
    from duet_envs.retarget.convert import HUMAN_TIME_SCALE, SOURCES

    p = add_parser(subparsers, "retarget", "turn a human dataset into a joint-space robot dataset by retargeting")
    p.add_argument("human", type=existing_file, help="a human dataset (modality human)")
    p.add_argument("--out", required=True, type=output_file, help="the robot dataset to write")
    p.add_argument("--source", choices=SOURCES, default="pose",
                   help="pose: the dataset's nine joints; simulation: the simulated demonstrators' ground truth")
    p.add_argument("--time-scale", type=positive_float, default=HUMAN_TIME_SCALE,
                   help="robot time per human time (the paper's human clips are 1.5x faster)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.set_defaults(func=_cmd_retarget)


def main(argv: list[str] | None = None) -> int:
    """`duet retarget ARGV...` on its own (also `python -m duet_envs.retarget`)."""
    return standalone_main(register, "retarget", argv)
