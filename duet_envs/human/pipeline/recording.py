"""The recording directory `duet human process` reads, and adapters that fill it.

Layout (format "duet-human-recording", version 1):

    RECORDING/
      recording.json    {"format": "duet-human-recording", "version": 1, "task": "BoardTilting",
                         "clip_seconds": 13.0, "depth_unit_m": 0.001,
                         "cameras": {"master" | "g1_head" | "vega1_head":
                                     {"fx", "fy", "cx", "cy", "width", "height"}},
                         "role_rotation_deg": {"g1": [a, b, c], "vega1": [a, b, c]}}
                        (optional: R_role per person, intrinsic XYZ Euler angles in degrees,
                        from the master camera's world-convention axes into the robot's
                        working frame; absent: the paper's angles for the task, right only for
                        the paper's camera placement; simulated recordings always state it),
                         "depth_filtered": ["spatial", "temporal", "hole_filling"]}
                        (optional: the depth filters the stored depth has been through already;
                        `duet human process` applies the others; absent: none)
      master.npz        times (T,) float64 s; color (T, H, W, 3) uint8; depth (T, H, W) uint16
                        (depth_unit_m per unit, 0 = invalid, aligned to colour)
      g1_head.npz       times (T1,); color (T1, h, w, 3) uint8    (the person standing in for G1)
      vega1_head.npz    times (T2,); color (T2, h, w, 3) uint8
      detections.npz    frame (N,) int, track (N,) int, box (N, 4) float xyxy pixels: the person
                        tracker's output per master frame (optional: `--detector yolo` makes it)
      sam3d/            one file per master frame, frame_000000.npz ...: SAM 3D Body's output
                        dict per tracked person, keys "t<track>_<field>" for the fields bbox,
                        focal_length, pred_keypoints_3d, pred_keypoints_2d, pred_vertices,
                        pred_cam_t (SAM 3D Body is GPU-only with gated weights: run it on the
                        tracked boxes elsewhere and save its outputs here)
      ground_truth.npz  (simulated recordings only) g1, vega1: (T, 70, 3) world keypoints

Pixel coordinates put pixel i's centre at i. Timestamps of all three cameras share one clock.

Adapters (optional extras, clear errors when absent): `read_realsense_bag` (pyrealsense2, extra
`realsense`): colour, depth aligned to colour, intrinsics and timestamps of a RealSense .bag;
`track_people_yolo` (ultralytics, extra `yolo`): YOLO person detections with ByteTrack ids, from
a local weights file (no weights are downloaded).
"""

from __future__ import annotations

import json
import shutil
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from duet_envs.errors import DuetError
from duet_envs.human.pipeline.calibration import Intrinsics
from duet_envs.human.pipeline.depth import DEPTH_UNIT_M, FILTERS
from duet_envs.human.pipeline.estimate import from_sam3d_output
from duet_envs.human.pipeline.process import ROLES, Recording

FORMAT = "duet-human-recording"
VERSION = 1
SAM_FIELDS = ("bbox", "focal_length", "pred_keypoints_3d", "pred_keypoints_2d", "pred_vertices", "pred_cam_t")


class RecordingError(DuetError, ValueError):
    """A recording directory that is missing parts, corrupt, or inconsistent."""


def _intrinsics_dict(k: Intrinsics) -> dict[str, Any]:
    return {"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy, "width": k.width, "height": k.height}


def write_recording(path: str | Path, rec: Recording, *, clip_seconds: float, head_intrinsics: Intrinsics | None = None,
                    ground_truth: dict[str, np.ndarray] | None = None, overwrite: bool = False) -> Path:
    """Write a Recording in the layout above (into a temporary sibling, renamed at the end, so
    that an interrupted write leaves no half recording)."""
    from duet_envs.human.sim.estimator import to_sam3d_output

    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists; pass overwrite=True (--overwrite) to replace it")
    tmp = path.with_name(path.name + ".partial")
    if tmp.exists():
        shutil.rmtree(tmp)
    (tmp / "sam3d").mkdir(parents=True)
    cameras = {"master": _intrinsics_dict(rec.master)}
    for role in ROLES:
        h, w = np.asarray(rec.heads[role][1]).shape[1:3]
        k = head_intrinsics or Intrinsics(fx=float(w), fy=float(w), cx=(w - 1) / 2, cy=(h - 1) / 2, width=w, height=h)
        cameras[f"{role}_head"] = _intrinsics_dict(k)
    meta = {"format": FORMAT, "version": VERSION, "task": rec.task, "clip_seconds": float(clip_seconds),
            "depth_unit_m": DEPTH_UNIT_M, "cameras": cameras}
    if rec.role_rotation_deg is not None:
        meta["role_rotation_deg"] = dict(zip(ROLES, (list(r) for r in rec.role_rotation_deg)))
    meta["depth_filtered"] = list(rec.depth_filtered)
    (tmp / "recording.json").write_text(json.dumps(meta, indent=1))
    depth = np.round(np.asarray(rec.depth, np.float64) / DEPTH_UNIT_M)
    color = rec.color if rec.color is not None else np.zeros((*depth.shape, 3), np.uint8)
    np.savez_compressed(tmp / "master.npz", times=np.asarray(rec.times, np.float64), color=np.asarray(color, np.uint8),
                        depth=np.clip(depth, 0, 65535).astype(np.uint16))
    for role in ROLES:
        times, frames = rec.heads[role]
        np.savez_compressed(tmp / f"{role}_head.npz", times=np.asarray(times, np.float64), color=np.asarray(frames, np.uint8))
    rows = [(i, tid, box) for i, dets in enumerate(rec.detections) for tid, box in dets]
    np.savez(tmp / "detections.npz", frame=np.array([r[0] for r in rows], np.int64),
             track=np.array([r[1] for r in rows], np.int64),
             box=np.array([r[2] for r in rows], np.float64).reshape(len(rows), 4))
    for i, frame in enumerate(rec.estimates):
        arrays = {f"t{tid}_{k}": v for tid, est in frame.items() for k, v in to_sam3d_output(est).items()}
        np.savez_compressed(tmp / "sam3d" / f"frame_{i:06d}.npz", **arrays)
    if ground_truth is not None:
        np.savez_compressed(tmp / "ground_truth.npz", **{r: np.asarray(ground_truth[r]) for r in ROLES})
    if path.exists():
        shutil.rmtree(path)
    tmp.rename(path)
    return path


def _intrinsics(d: dict, where: str) -> Intrinsics:
    try:
        return Intrinsics(float(d["fx"]), float(d["fy"]), float(d["cx"]), float(d["cy"]), int(d["width"]), int(d["height"]))
    except (KeyError, TypeError, ValueError) as err:
        raise RecordingError(f"{where}: bad intrinsics {d!r} ({err})") from None


def _load_npz(path: Path, keys: tuple[str, ...]) -> dict[str, np.ndarray]:
    if not path.is_file():
        raise RecordingError(f"{path}: missing")
    try:
        with np.load(path) as f:
            missing = [k for k in keys if k not in f]
            if missing:
                raise RecordingError(f"{path}: lacks {missing}")
            return {k: f[k] for k in keys}
    except RecordingError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:  # a corrupt file
        raise RecordingError(f"{path}: unreadable ({err})") from None


def read_recording(path: str | Path, task: str | None = None,
                   detections: list[list[tuple[int, np.ndarray]]] | None = None) -> tuple[Recording, dict[str, Any]]:
    """Read a recording directory; returns (Recording, its recording.json). `detections`
    replaces detections.npz (a tracker run on the colour frames, e.g. track_people_yolo)."""
    path = Path(path)
    if not path.is_dir():
        raise RecordingError(f"{path}: no such recording directory")
    meta_path = path / "recording.json"
    if not meta_path.is_file():
        raise RecordingError(f"{path}: no recording.json (see duet_envs.human.pipeline.recording for the layout)")
    try:
        meta = json.loads(meta_path.read_text())
    except json.JSONDecodeError as err:
        raise RecordingError(f"{meta_path}: not JSON ({err})") from None
    if meta.get("format") != FORMAT or int(meta.get("version", -1)) != VERSION:
        raise RecordingError(f"{meta_path}: format {meta.get('format')!r} version {meta.get('version')!r}, "
                             f"this reader reads {FORMAT!r} version {VERSION}")
    from duet_envs.registration import canonical_task_name

    rec_task = canonical_task_name(meta.get("task", task or ""))
    if task is not None and canonical_task_name(task) != rec_task:
        raise RecordingError(f"{path}: a recording of {rec_task!r}, not {task!r}")
    cams = meta.get("cameras", {})
    if "master" not in cams:
        raise RecordingError(f"{meta_path}: no master camera intrinsics")
    master = _intrinsics(cams["master"], f"{meta_path} master")
    m = _load_npz(path / "master.npz", ("times", "color", "depth"))
    depth = m["depth"].astype(np.float32) * float(meta.get("depth_unit_m", DEPTH_UNIT_M))
    heads = {}
    for role in ROLES:
        h = _load_npz(path / f"{role}_head.npz", ("times", "color"))
        heads[role] = (h["times"], h["color"])
    t = len(m["times"])
    if detections is None:
        d = _load_npz(path / "detections.npz", ("frame", "track", "box")) if (path / "detections.npz").is_file() else None
        if d is None:
            raise RecordingError(f"{path}: no detections.npz; run a person tracker (--detector yolo --weights FILE)")
        detections = [[] for _ in range(t)]
        for i, tid, box in zip(d["frame"], d["track"], d["box"]):
            if not 0 <= int(i) < t:
                raise RecordingError(f"{path}/detections.npz: frame {int(i)} outside the {t} master frames")
            detections[int(i)].append((int(tid), np.asarray(box, float)))
    estimates = []
    for i in range(t):
        f = path / "sam3d" / f"frame_{i:06d}.npz"
        if not f.is_file():
            raise RecordingError(f"{f}: missing; every master frame needs SAM 3D Body's outputs (sam3d/)")
        try:
            with np.load(f) as z:
                arrays = {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
            raise RecordingError(f"{f}: unreadable ({err})") from None
        frame = {}
        for tid in sorted({int(k.split("_", 1)[0][1:]) for k in arrays}):
            out = {field: arrays.get(f"t{tid}_{field}") for field in SAM_FIELDS if f"t{tid}_{field}" in arrays}
            try:
                frame[tid] = from_sam3d_output(out)
            except ValueError as err:
                raise RecordingError(f"{f}: track {tid}: {err}") from None
        estimates.append(frame)
    try:
        rotation = meta.get("role_rotation_deg")
        if rotation is not None:
            if not isinstance(rotation, dict) or set(rotation) != set(ROLES):
                raise RecordingError(f"{meta_path}: role_rotation_deg must map {list(ROLES)} to three angles each")
            rotation = [rotation[r] for r in ROLES]
        filtered = meta.get("depth_filtered", [])
        if not isinstance(filtered, list):
            raise RecordingError(f"{meta_path}: depth_filtered must be a list of filter names")
        rec = Recording(task=rec_task, master=master, times=m["times"], depth=depth, color=m["color"], heads=heads,
                        detections=detections, estimates=estimates, role_rotation_deg=rotation,
                        depth_filtered=tuple(filtered))
    except ValueError as err:
        raise RecordingError(f"{path}: {err}") from None
    return rec, meta


def read_ground_truth(path: str | Path) -> dict[str, np.ndarray]:
    """A simulated recording's true world keypoints per person, (T, 70, 3)."""
    return _load_npz(Path(path) / "ground_truth.npz", ROLES)


# --- adapters for real recordings ---------------------------------------------------------------
def read_realsense_bag(path: str | Path, max_frames: int | None = None,
                       filters: tuple[str, ...] = FILTERS) -> dict[str, Any]:
    """Colour, depth aligned to colour (m, 0 invalid), timestamps (s), colour intrinsics and the
    depth filters applied ("depth_filtered") of a RealSense .bag recording (pyrealsense2; the
    `realsense` extra). filters: librealsense's own spatial, temporal and hole-filling filters,
    with its defaults, applied to the depth before it is aligned to colour, as the paper's
    recording did; name fewer (or none) to keep the depth as recorded."""
    try:
        import pyrealsense2 as rs
    except ImportError:
        raise ImportError("reading RealSense recordings needs pyrealsense2: pip install 'duet-envs[realsense]'") from None
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: no such RealSense recording")
    pipeline, config = rs.pipeline(), rs.config()
    rs.config.enable_device_from_file(config, str(path), repeat_playback=False)
    profile = pipeline.start(config)
    profile.get_device().as_playback().set_real_time(False)
    depth_scale = profile.get_device().first_depth_sensor().get_depth_scale()
    unknown = [f for f in filters if f not in FILTERS]
    if unknown:
        raise RecordingError(f"unknown depth filter(s) {unknown}; expected some of {list(FILTERS)}")
    blocks = {"spatial": rs.spatial_filter, "temporal": rs.temporal_filter, "hole_filling": rs.hole_filling_filter}
    chain = [blocks[name]() for name in FILTERS if name in filters]
    align = rs.align(rs.stream.color)
    colors, depths, times, intr = [], [], [], None
    try:
        while max_frames is None or len(colors) < max_frames:
            ok, frames = pipeline.try_wait_for_frames(1000)
            if not ok:
                break
            for block in chain:  # processing blocks take a frameset and filter its depth frame
                frames = block.process(frames).as_frameset()
            frames = align.process(frames)
            c, d = frames.get_color_frame(), frames.get_depth_frame()
            if not c or not d:
                continue
            if intr is None:
                k = c.profile.as_video_stream_profile().intrinsics
                intr = Intrinsics(k.fx, k.fy, k.ppx, k.ppy, k.width, k.height)
            colors.append(np.asanyarray(c.get_data()).copy())
            depths.append(np.asanyarray(d.get_data()).astype(np.float32) * depth_scale)
            times.append(c.get_timestamp() / 1000.0)
    finally:
        pipeline.stop()
    if not colors:
        raise RecordingError(f"{path}: no colour + depth frames")
    return {"color": np.asarray(colors), "depth": np.asarray(depths), "times": np.asarray(times), "intrinsics": intr,
            "depth_filtered": [name for name in FILTERS if name in filters]}


def track_people_yolo(colors: np.ndarray, weights: str | Path, tracker: str = "bytetrack.yaml",
                      conf: float = 0.25) -> list[list[tuple[int, np.ndarray]]]:
    """Per frame, [(track id, xyxy box)] of COCO persons by ultralytics YOLO with ByteTrack
    (the `yolo` extra), from a local weights file (e.g. yolov8n.pt)."""
    try:
        from ultralytics import YOLO
    except ImportError:
        raise ImportError("person tracking needs ultralytics (and lap): pip install 'duet-envs[yolo]'") from None
    weights = Path(weights)
    if not weights.is_file():
        raise FileNotFoundError(f"{weights}: no YOLO weights file (none is downloaded; pass a local .pt)")
    model = YOLO(str(weights))
    out = []
    for frame in colors:
        # ultralytics takes BGR numpy images.
        result = model.track(frame[..., ::-1], persist=True, tracker=tracker, classes=[0], conf=conf, verbose=False)[0]
        boxes = result.boxes
        if boxes is None or boxes.id is None:
            out.append([])
            continue
        ids = boxes.id.cpu().numpy().astype(int)
        xyxy = boxes.xyxy.cpu().numpy().astype(float)
        out.append([(int(i), b) for i, b in zip(ids, xyxy)])
    return out
