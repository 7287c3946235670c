"""Roles for the two demonstrators (paper, "Mesh Extraction"), and time alignment of streams.

Identity is assigned once per clip and frozen: at the first frame where at least two tracks are
active, the tracks are sorted by bounding-box centre x (ascending) and bound to the roles in that
order; afterwards each role follows its track id. Where a role's track has no detection in a
frame, its last box is reused (optional, as in the paper) and the frame is marked as reused.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

Detection = tuple[int, np.ndarray]  # (track id, box x0 y0 x1 y1 in pixels)


def bind_roles(frames: Sequence[Sequence[Detection]], roles: Sequence[str] = ("g1", "vega1")) -> dict[str, int] | None:
    """The frozen role -> track id binding: at the first frame with at least len(roles) tracks,
    tracks sorted by box centre x (ascending) are bound to the roles in order; None if no frame
    has that many."""
    for detections in frames:
        by_id = {int(tid): np.asarray(box, float) for tid, box in detections}
        if len(by_id) >= len(roles):
            centre_x = sorted(by_id, key=lambda tid: (by_id[tid][0] + by_id[tid][2]) / 2)
            return dict(zip(roles, centre_x[:len(roles)]))
    return None


def assign_roles(frames: Sequence[Sequence[Detection]], roles: Sequence[str] = ("g1", "vega1"),
                 reuse_missing: bool = True) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Per role, a (T, 4) box per frame (NaN where unknown) and a (T,) bool "box is this frame's
    detection" (False where reused or missing).

    frames: per frame, the tracker's detections (track id, xyxy box)."""
    n = len(frames)
    boxes = {r: np.full((n, 4), np.nan) for r in roles}
    detected = {r: np.zeros(n, bool) for r in roles}
    binding: dict[str, int] | None = None
    for t, detections in enumerate(frames):
        by_id = {int(tid): np.asarray(box, float) for tid, box in detections}
        if binding is None and len(by_id) >= len(roles):
            centre_x = sorted(by_id, key=lambda tid: (by_id[tid][0] + by_id[tid][2]) / 2)
            binding = dict(zip(roles, centre_x[:len(roles)]))
        if binding is None:
            continue
        for role, tid in binding.items():
            if tid in by_id:
                boxes[role][t] = by_id[tid]
                detected[role][t] = True
            elif reuse_missing and t > 0 and np.isfinite(boxes[role][t - 1]).all():
                boxes[role][t] = boxes[role][t - 1]
    return boxes, detected


def nearest_frames(reference_times: np.ndarray, stream_times: np.ndarray) -> np.ndarray:
    """For each reference timestamp, the index of the stream's nearest frame in time (the
    paper's nearest-neighbour alignment of the three cameras). Both sorted, seconds."""
    stream_times = np.asarray(stream_times, float)
    idx = np.searchsorted(stream_times, reference_times)
    idx = np.clip(idx, 1, len(stream_times) - 1)
    left, right = stream_times[idx - 1], stream_times[idx]
    return np.where(np.abs(reference_times - left) <= np.abs(right - reference_times), idx - 1, idx)


def resample(times: np.ndarray, values: np.ndarray, rate_hz: float, duration: float | None = None):
    """Linear resampling of (T, ...) values sampled at `times` (s) onto a `rate_hz` grid from the
    first timestamp; returns (grid times, values on the grid). NaN samples are skipped per
    column (a gap is bridged linearly)."""
    times = np.asarray(times, float)
    end = times[-1] if duration is None else times[0] + duration
    grid = times[0] + np.arange(int(np.floor((end - times[0]) * rate_hz + 1e-9)) + 1) / rate_hz
    flat = values.reshape(len(times), -1)
    out = np.empty((len(grid), flat.shape[1]))
    for j in range(flat.shape[1]):
        ok = np.isfinite(flat[:, j])
        out[:, j] = np.interp(grid, times[ok], flat[ok, j]) if ok.any() else np.nan
    return grid, out.reshape((len(grid),) + values.shape[1:])
