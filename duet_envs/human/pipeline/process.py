"""The whole human pipeline on one recording: roles, calibration, smoothing, pose space, 10 Hz.

    result = run_pipeline(recording)          # a Recording (duet_envs.human.pipeline.recording reads one)
    result.pose                                # (N, 57) at 10 Hz, the robots' layout
    result.episode()                           # {"pose", "g1_rgb", "vega1_rgb"} for the dataset

Steps (paper, "Human Data Collection Pipeline" and appendix): the tracker's detections bind the
roles once per clip by box centre x (duet_envs.human.pipeline.tracking); the master depth goes
through the paper's spatial, temporal and hole-filling filters, those the recording has not been
through yet (duet_envs.human.pipeline.depth; over the rectangle that holds every person box of the
clip, the only depth the calibration reads); per master frame, the body
estimates of the bound tracks are calibrated against the master depth with one shared z-buffer
(duet_envs.human.pipeline.estimate.calibrate_frame); the metric keypoints (master camera, world axes: x
forward, y left, z up) are smoothed by the validity-aware moving average per person, joint and
axis; resampled from the master's 15 Hz to 10 Hz; mapped into the pose space (nine joints, R_role,
base velocity; duet_envs.human.pipeline.pose); the head cameras' frames nearest to each 10 Hz instant are
the egocentric images.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from duet_envs.errors import DuetValueError
from duet_envs.human.pipeline.calibration import Intrinsics, ScaleFit, smooth_valid
from duet_envs.human.pipeline.depth import FILTERS, DepthFilters
from duet_envs.human.pipeline.estimate import BodyEstimate, calibrate_frame
from duet_envs.human.pipeline.pose import human_pose
from duet_envs.human.pipeline.tracking import assign_roles, bind_roles, nearest_frames, resample

ROLES = ("g1", "vega1")
DATA_HZ = 10.0
SMOOTH_WINDOW = 5  # master frames (1/3 s at 15 Hz)


@dataclasses.dataclass
class Recording:
    """One clip of two people, as the pipeline takes it.

    master: intrinsics of the master colour camera (depth aligned to it);
    times: (T,) master timestamps (s); depth: (T, H, W) metres, 0 invalid; color: (T, H, W, 3)
    uint8 or None; heads: {role: (times (T_r,), images (T_r, h, w, 3) uint8)}, for both roles, or
    {} for a recording without head cameras (its episodes have no images);
    detections: per master frame, [(track id, xyxy box)]; estimates: per master frame,
    {track id: BodyEstimate} (SAM 3D Body run on the tracked boxes); role_rotation_deg: R_role of
    (G1's person, Vega1's person), intrinsic XYZ Euler angles (deg) from the master camera's
    world-convention axes into each robot's working frame (duet_envs.human.pipeline.pose); None:
    the paper's angles for the task, right for the paper's camera placement only;
    depth_filtered: the depth filters (duet_envs.human.pipeline.depth.FILTERS) its depth has been
    through already (a real reader's, while recording); the pipeline applies the others."""

    task: str
    master: Intrinsics
    times: np.ndarray
    depth: np.ndarray
    heads: dict[str, tuple[np.ndarray, np.ndarray]]
    detections: list[list[tuple[int, np.ndarray]]]
    estimates: list[dict[int, BodyEstimate]]
    color: np.ndarray | None = None
    role_rotation_deg: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    depth_filtered: tuple[str, ...] = ()

    def __post_init__(self):
        if self.role_rotation_deg is not None:
            angles = np.asarray(self.role_rotation_deg, float)
            if angles.shape != (2, 3) or not np.isfinite(angles).all():
                raise DuetValueError(f"recording: role_rotation_deg must be two triples of finite angles (G1's "
                                     f"person, Vega1's), got {self.role_rotation_deg!r}")
            self.role_rotation_deg = tuple(tuple(float(a) for a in row) for row in angles)
        unknown = [f for f in self.depth_filtered if f not in FILTERS]
        if unknown:
            raise DuetValueError(f"recording: unknown depth filter(s) {unknown} in depth_filtered; expected some "
                                 f"of {list(FILTERS)}")
        self.depth_filtered = tuple(self.depth_filtered)
        t = len(self.times)
        if self.depth.ndim != 3 or len(self.depth) != t:
            raise DuetValueError(f"recording: depth has shape {self.depth.shape}, expected ({t}, H, W)")
        if self.depth.shape[1:] != (self.master.height, self.master.width):
            raise DuetValueError(f"recording: depth frames are {self.depth.shape[1:]}, the master intrinsics say "
                             f"{(self.master.height, self.master.width)}")
        if len(self.detections) != t or len(self.estimates) != t:
            raise DuetValueError(f"recording: {len(self.detections)} detection frames and {len(self.estimates)} "
                             f"estimate frames for {t} master frames")
        if np.any(np.diff(self.times) <= 0):
            raise DuetValueError("recording: master timestamps must increase")
        missing = [r for r in ROLES if r not in self.heads]
        if missing and self.heads:
            raise DuetValueError(f"recording: no head camera for {missing}")


@dataclasses.dataclass
class PipelineResult:
    """times: (N,) 10 Hz grid (s); pose: (N, 57); images: {role: (N, h, w, 3)} ({} without head cameras);
    keypoints: {role: (T, 70, 3)} calibrated, before smoothing (master frame, world axes);
    smoothed: the same after smoothing; valid: {role: (T,) bool}; fits: {role: [ScaleFit | None]};
    binding: role -> track id."""

    task: str
    times: np.ndarray
    pose: np.ndarray
    images: dict[str, np.ndarray]
    keypoints: dict[str, np.ndarray]
    smoothed: dict[str, np.ndarray]
    valid: dict[str, np.ndarray]
    fits: dict[str, list[ScaleFit | None]]
    binding: dict[str, int]

    def episode(self) -> dict[str, np.ndarray]:
        return {"pose": self.pose, **{f"{role}_rgb": frames for role, frames in self.images.items()}}


def _people_region(boxes: dict[str, np.ndarray], shape: tuple[int, int]) -> tuple[int, int, int, int]:
    """(row0, row1, col0, col1): the smallest rectangle holding every person box of the clip (the
    only depth the calibration reads)."""
    rows, cols = shape
    every = np.concatenate([b[np.isfinite(b).all(axis=1)] for b in boxes.values()])
    if not len(every):
        return 0, rows, 0, cols
    x0, y0 = np.floor(every[:, :2].min(axis=0)).astype(int)
    x1, y1 = np.ceil(every[:, 2:].max(axis=0)).astype(int) + 1
    return max(0, y0), min(rows, y1), max(0, x0), min(cols, x1)


def run_pipeline(rec: Recording, smooth_window: int = SMOOTH_WINDOW, reuse_missing: bool = True,
                 depth_filters: DepthFilters | None = DepthFilters()) -> PipelineResult:
    """Run the pipeline on a recording (see the module docstring). depth_filters: the paper's depth
    filters to apply first, those the recording has not been through already (`depth_filtered`);
    None: none."""
    binding = bind_roles(rec.detections, ROLES)
    if binding is None:
        raise DuetValueError("recording: no frame shows both people; the roles cannot be bound")
    boxes, _ = assign_roles(rec.detections, ROLES, reuse_missing=reuse_missing)
    depth = rec.depth
    if depth_filters is not None:
        todo = DepthFilters.only(n for n in depth_filters.names if n not in rec.depth_filtered)
        if todo.names:
            depth = todo(depth, roi=_people_region(boxes, depth.shape[1:]))
    t = len(rec.times)
    keypoints = {r: np.full((t, 70, 3), np.nan) for r in ROLES}
    valid = {r: np.zeros(t, bool) for r in ROLES}
    fits: dict[str, list] = {r: [None] * t for r in ROLES}
    for i in range(t):
        people = {}
        for role in ROLES:
            est = rec.estimates[i].get(binding[role])
            if est is None or not np.isfinite(boxes[role][i]).all():
                continue
            people[role] = dataclasses.replace(est, bbox=boxes[role][i])
        if not people:
            continue
        for role, (points, fit) in calibrate_frame(people, depth[i], rec.master).items():
            if points is not None:
                keypoints[role][i] = points
                valid[role][i] = True
                fits[role][i] = fit
    for role in ROLES:
        if not valid[role].any():
            raise DuetValueError(f"recording: the {role} person could not be calibrated in any frame "
                             "(too few valid depth pixels in the box?)")
    smoothed = {r: smooth_valid(keypoints[r], np.repeat(valid[r][:, None], 70, axis=1), smooth_window)
                for r in ROLES}
    grid = None
    resampled = {}
    for role in ROLES:
        grid, resampled[role] = resample(rec.times, smoothed[role], DATA_HZ)
    pose = human_pose(resampled["g1"], resampled["vega1"], rec.task, 1.0 / DATA_HZ, rec.role_rotation_deg)
    images = {}
    for role in ROLES if rec.heads else ():
        head_times, frames = rec.heads[role]
        images[role] = np.asarray(frames)[nearest_frames(grid, np.asarray(head_times))]
    return PipelineResult(rec.task, grid, pose, images, keypoints, smoothed, valid, fits, binding)
