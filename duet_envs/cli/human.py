"""`duet human ...`: the human pipeline on recordings.

    duet human process RECORDING_DIR --task BoardTilting --out demos/board_human.hdf5
    duet human process RECORDING_DIR --task BoardTilting --out OUT --detector yolo --weights yolov8n.pt
    duet human simulate --task BoardTilting --seed 0 --out recordings/board_0
    duet human import-realsense --master m.bag --g1-head a.bag --vega1-head b.bag --task BoardTilting --out REC

RECORDING_DIR has the layout of duet_envs.human.pipeline.recording; several recordings (directories holding
recording.json) under one directory are processed as the episodes of one dataset. `simulate`
writes a simulated recording in the same layout (ground truth included); `import-realsense`
fills the camera part of a real one (detections and SAM 3D Body outputs come next).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from duet_envs.cli.args import (
    add_parser,
    depth_filters,
    check_overwrite,
    existing_file,
    non_negative_int,
    output_dir,
    output_file,
    positive_float,
    positive_int,
    positive_odd_int,
    require_module,
    standalone_main,
    task_name,
)
from duet_envs.constants import HUMAN_DEMO_SEED
from duet_envs.human.pipeline.depth import FILTERS
from duet_envs.errors import DuetValueError


def _recording_dirs(root: Path) -> list[Path]:
    if (root / "recording.json").is_file():
        return [root]
    dirs = sorted(p.parent for p in root.glob("*/recording.json"))
    if not dirs:
        from duet_envs.human.pipeline.recording import RecordingError

        raise RecordingError(f"{root}: neither a recording (recording.json) nor a directory of recordings")
    return dirs


def _cmd_process(args) -> int:
    from duet_envs.human.pipeline.dataset import write_human_dataset
    from duet_envs.human.pipeline.depth import DepthFilters
    from duet_envs.human.pipeline.pose import role_rotation_deg
    from duet_envs.human.pipeline.process import run_pipeline
    from duet_envs.human.pipeline.recording import read_recording, track_people_yolo

    if args.detector == "yolo":
        if not args.weights:
            raise DuetValueError("--detector yolo needs --weights FILE (a local YOLO .pt)")
        require_module("ultralytics", "yolo", "--detector yolo")
    check_overwrite(args.out, args.overwrite)
    episodes, rotations = [], []
    for i, d in enumerate(_recording_dirs(Path(args.recording))):
        detections = None
        if args.detector == "yolo":
            with np.load(d / "master.npz") as m:
                detections = track_people_yolo(m["color"], args.weights)
        rec, _ = read_recording(d, task=args.task, detections=detections)
        result = run_pipeline(rec, smooth_window=args.smooth, depth_filters=DepthFilters.only(args.depth_filters))
        valid = {r: float(v.mean()) for r, v in result.valid.items()}
        stated = rec.role_rotation_deg is not None
        rotation = rec.role_rotation_deg if stated else role_rotation_deg(rec.task)
        rotations.append({"g1": list(rotation[0]), "vega1": list(rotation[1]),
                          "source": "recording" if stated else "paper default"})
        print(f"{d}: {len(rec.times)} master frames -> {len(result.pose)} poses at 10 Hz; "
              f"calibrated frames g1 {valid['g1']:.0%}, vega1 {valid['vega1']:.0%}; R_role "
              f"{'from the recording' if stated else 'the paper default (its camera placement)'}")
        episodes.append(dict(result.episode(), seed=i))
    n = write_human_dataset(args.out, args.task, episodes,
                            meta={"source": "human-pipeline:recordings", "role_rotation_deg": rotations},
                            overwrite=args.overwrite)
    print(f"wrote {n} episodes to {args.out}")
    return 0


def _cmd_simulate(args) -> int:
    from duet_envs.human.sim.estimator import EstimatorNoise
    from duet_envs.human.sim.record import FrameEstimates, simulated_recording
    from duet_envs.human.pipeline.recording import write_recording
    from duet_envs.human.sim.scene import HumanScene

    check_overwrite(args.out, args.overwrite)
    scene = HumanScene(args.task, master_size=(args.master_height, args.master_width), head_size=args.image_size,
                       depth_noise=args.depth_noise == "d435")
    frames = FrameEstimates(scene.master_size, EstimatorNoise.named(args.noise), args.seed)
    ep = scene.run(args.seed, max_seconds=args.seconds, keep_vertices=False, on_frame=frames)
    rec, _ = simulated_recording(ep, seed=args.seed, frames=frames)
    write_recording(args.out, rec, clip_seconds=scene.clip_seconds, head_intrinsics=ep.head_intrinsics,
                    ground_truth=ep.keypoints, overwrite=args.overwrite)
    print(f"{args.task} seed {args.seed}: milestones {ep.info['milestones']}; wrote {args.out}")
    scene.close()
    return 0


def _cmd_import_realsense(args) -> int:
    import json

    from duet_envs.human.pipeline.recording import (
        DEPTH_UNIT_M,
        FORMAT,
        VERSION,
        _intrinsics_dict,
        read_realsense_bag,
    )
    from duet_envs.registration import canonical_task_name

    require_module("pyrealsense2", "realsense", "duet human import-realsense")
    check_overwrite(args.out, args.overwrite)
    out = Path(args.out)
    master = read_realsense_bag(args.master, filters=args.depth_filters)
    heads = {"g1": read_realsense_bag(args.g1_head, filters=()), "vega1": read_realsense_bag(args.vega1_head, filters=())}
    out.mkdir(parents=True, exist_ok=True)
    t0 = master["times"][0]
    cameras = {"master": _intrinsics_dict(master["intrinsics"])}
    np.savez_compressed(out / "master.npz", times=master["times"] - t0, color=master["color"],
                        depth=np.clip(np.round(master["depth"] / DEPTH_UNIT_M), 0, 65535).astype(np.uint16))
    for role, h in heads.items():
        cameras[f"{role}_head"] = _intrinsics_dict(h["intrinsics"])
        np.savez_compressed(out / f"{role}_head.npz", times=h["times"] - t0, color=h["color"])
    meta = {"format": FORMAT, "version": VERSION, "task": canonical_task_name(args.task),
            "clip_seconds": float(master["times"][-1] - t0), "depth_unit_m": DEPTH_UNIT_M, "cameras": cameras,
            "depth_filtered": master["depth_filtered"]}
    if args.role_rotation_deg is not None:
        r = [float(a) for a in args.role_rotation_deg]
        meta["role_rotation_deg"] = {"g1": r[:3], "vega1": r[3:]}
    (out / "recording.json").write_text(json.dumps(meta, indent=1))
    (out / "sam3d").mkdir(exist_ok=True)
    print(f"wrote the cameras of {out}; add detections.npz (or use --detector yolo) and sam3d/ outputs")
    return 0


def register(subparsers) -> None:
    parser = add_parser(subparsers, "human", "human-human demonstrations: run the pose pipeline on recordings",
                        description=__doc__)
    sub = parser.add_subparsers(dest="human_command", required=True, metavar="COMMAND")
    p = add_parser(sub, "process", "run the pose pipeline on a recording directory into a human dataset")
    p.add_argument("recording", help="a recording directory (or a directory of them)")
    p.add_argument("--task", required=True, type=task_name, help="the task the recordings show")
    p.add_argument("--out", required=True, type=output_file, help="the human dataset (.hdf5) to write")
    p.add_argument("--detector", choices=("recorded", "yolo"), default="recorded",
                   help="the recording's detections.npz, or ultralytics YOLO + ByteTrack on its colour frames")
    p.add_argument("--weights", type=existing_file, default=None,
                   help="local YOLO weights file for --detector yolo (default: none); ultralytics loads it "
                        "with torch's pickle-based loader, which can run code: use only weights you trust")
    p.add_argument("--smooth", type=positive_odd_int, default=5, help="moving-average window (master frames, odd)")
    p.add_argument("--depth-filters", type=depth_filters, default=FILTERS, metavar="LIST",
                   help="the paper's depth filters to apply, those the recording has not been through yet "
                        "(comma-separated; default: spatial,temporal,hole_filling; 'none')")
    p.add_argument("--overwrite", action="store_true", help="replace an existing OUT")
    p.set_defaults(func=_cmd_process)

    p = add_parser(sub, "simulate", "write a simulated recording (two simulated people) in the recording layout")
    p.add_argument("--task", required=True, type=task_name, help="the task the simulated people do")
    p.add_argument("--seed", type=non_negative_int, default=HUMAN_DEMO_SEED,
                   help="the scene's and the estimator noise's seed (default: the human demonstrations' range)")
    p.add_argument("--out", required=True, type=output_dir, help="the recording directory to write")
    p.add_argument("--noise", default="default", choices=("default", "none"), help="simulated estimator noise")
    p.add_argument("--depth-noise", default="d435", choices=("d435", "none"),
                   help="the master depth's noise and dropouts, as a RealSense D435's (default), or exact")
    p.add_argument("--seconds", type=positive_float, default=None, help="cut the clip short (default: the whole clip)")
    p.add_argument("--image-size", type=positive_int, default=224, help="head camera images, square (pixels)")
    p.add_argument("--master-width", type=positive_int, default=640, help="the master camera's width (pixels)")
    p.add_argument("--master-height", type=positive_int, default=480, help="the master camera's height (pixels)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing OUT")
    p.set_defaults(func=_cmd_simulate)

    p = add_parser(sub, "import-realsense", "a recording's cameras from three RealSense .bag files")
    p.add_argument("--master", required=True, help="the master camera's .bag (colour and depth)")
    p.add_argument("--g1-head", required=True, help="the head camera .bag of the person standing in for G1")
    p.add_argument("--vega1-head", required=True, help="the head camera .bag of the person standing in for Vega1")
    p.add_argument("--task", required=True, type=task_name, help="the task the recording shows")
    p.add_argument("--out", required=True, type=output_dir, help="the recording directory to write")
    p.add_argument("--depth-filters", type=depth_filters, default=FILTERS, metavar="LIST",
                   help="librealsense's depth filters to apply to the master depth (default: spatial,temporal,"
                        "hole_filling, as the paper's recording did; 'none')")
    p.add_argument("--role-rotation-deg", type=float, nargs=6, default=None, metavar="DEG",
                   help="R_role of G1's person then Vega1's (intrinsic XYZ Euler angles, deg) from the master "
                        "camera's axes into each robot's working frame (default: the paper's, for its placement)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing OUT")
    p.set_defaults(func=_cmd_import_realsense)


def main(argv: list[str] | None = None) -> int:
    """`duet human ARGV...`, with the `duet` command's error handling."""
    return standalone_main(register, "human", argv)


if __name__ == "__main__":
    raise SystemExit(main())
