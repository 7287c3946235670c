"""Depth as a RealSense D435 gives it, and the paper's three depth filters.

The paper's master camera is a RealSense D-series camera whose depth "passes through a spatial, a
temporal, and a hole filling filter" while it records. Here:

- `D435Noise`: what a simulated depth image lacks next to a D435's. Axial noise that grows with
  the square of the depth, as stereo depth does: sigma(z) = z^2 * subpixel / (fx * baseline), with
  the D435's 50 mm baseline and a typical 0.08 px subpixel error, and fx the camera's own focal
  length in pixels (derived for the simulated camera rather than copied: the simulated master's
  fx = 615 px at 640 x 480 gives 1.0 cm at 2 m, 2.3 cm at 3 m). Dropouts: pixels beside a
  depth edge (a jump of more than `edge_jump` of the depth between neighbours) are invalid with
  probability `edge_dropout`, as stereo matching fails there; and holes, `hole_seeds` of the
  pixels growing into 3 x 3 blobs of invalid depth (textureless patches). Depth is then quantised
  to the stream's 1 mm unit. Seeded: the same seed gives the same noise.
- `DepthFilters`: the three filters with librealsense's default settings, in the paper's order
  (spatial, temporal, hole filling), each switchable. Spatial: librealsense's edge-preserving
  recursive filter (alpha 0.5, delta 20 mm, 2 iterations; left-right, right-left, top-bottom,
  bottom-top passes, smoothing only across steps smaller than delta). Temporal: exponential
  smoothing across frames (alpha 0.4, delta 20 mm) and persistence "valid in 2 of the last 3"
  (an invalid pixel takes its last value if it was valid in two of the last three frames).
  Hole filling: mode "farthest from around": an invalid pixel takes the farthest of its valid
  neighbours (left, right, up, down), repeated until no hole has a valid neighbour left.
  With pyrealsense2 the real reader (`read_realsense_bag`) uses librealsense's own filters
  instead of these.

Depth arrays are metres, float32, 0 = invalid.
"""

from __future__ import annotations

import collections
import dataclasses

import numpy as np

FILTERS = ("spatial", "temporal", "hole_filling")
D435_BASELINE_M = 0.050
D435_SUBPIXEL_PX = 0.08
DEPTH_UNIT_M = 0.001  # m per unit of a stored depth image (RealSense's 1 mm; recording.json's depth_unit_m)
# Pixels around a region of interest filtered with it: the spatial filter's reach (alpha 0.5
# halves a pixel's weight per pixel; 2^-24 of 5 m is under a micrometre) plus hole filling's.
ROI_MARGIN = 32


@dataclasses.dataclass(frozen=True)
class D435Noise:
    """Depth noise and dropouts of a D435 (module docstring). fx: the camera's focal length (px)."""

    fx: float
    baseline_m: float = D435_BASELINE_M
    subpixel_px: float = D435_SUBPIXEL_PX
    edge_jump: float = 0.04     # relative depth step between neighbours that counts as an edge
    edge_dropout: float = 0.5   # probability that a pixel beside an edge is invalid
    hole_seeds: float = 0.002   # fraction of pixels that start a 3 x 3 hole

    def sigma(self, depth: np.ndarray) -> np.ndarray:
        """Axial noise standard deviation (m) at `depth` (m)."""
        return np.asarray(depth) ** 2 * self.subpixel_px / (self.fx * self.baseline_m)

    def apply(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """One (H, W) frame as the D435 would give it (a new array)."""
        z = np.asarray(depth, np.float32)
        valid = z > 0
        noisy = z + (rng.standard_normal(z.shape) * self.sigma(z)).astype(np.float32)
        edge = np.zeros(z.shape, bool)
        for axis in (0, 1):
            a, b = (z[1:], z[:-1]) if axis == 0 else (z[:, 1:], z[:, :-1])
            jump = np.abs(a - b) > self.edge_jump * np.maximum(a, b)
            if axis == 0:
                edge[1:] |= jump
                edge[:-1] |= jump
            else:
                edge[:, 1:] |= jump
                edge[:, :-1] |= jump
        drop = edge & (rng.random(z.shape) < self.edge_dropout)
        seeds = rng.random(z.shape) < self.hole_seeds
        holes = seeds.copy()
        holes[1:] |= seeds[:-1]
        holes[:-1] |= seeds[1:]
        grown = holes.copy()
        grown[:, 1:] |= holes[:, :-1]
        grown[:, :-1] |= holes[:, 1:]
        out = np.where(valid & ~drop & ~grown & (noisy > 0), noisy, 0.0)
        return (np.round(out / DEPTH_UNIT_M) * DEPTH_UNIT_M).astype(np.float32)


def _recursive_forward(z: np.ndarray, alpha: float, delta: float) -> np.ndarray:
    """The edge-preserving recursive filter along axis 1 of z (H, W), left to right:
    y_u = alpha z_u + (1 - alpha) y_(u-1) across a step smaller than `delta` between valid
    neighbours, y_u = z_u elsewhere (edges are decided on the unfiltered neighbours). Vectorised
    as a weighted cumulative sum restarted at each edge, in chunks short enough for float64."""
    x = np.asarray(z, np.float64)
    h, w = x.shape
    beta = 1.0 - alpha
    chunk = w if beta >= 1.0 else max(1, min(w, int(600.0 / -np.log(max(beta, 1e-12)))))
    out = np.empty_like(x)
    carry_y = carry_x = None
    for lo in range(0, w, chunk):
        xs = x[:, lo:lo + chunk]
        prev_x = np.concatenate([x[:, :1] * 0.0 if carry_x is None else carry_x, xs[:, :-1]], axis=1)
        valid = xs > 0
        smooth = valid & (prev_x > 0) & (np.abs(xs - prev_x) < delta)
        if carry_y is None:
            smooth[:, 0] = False
        # Column 0 of the extended block is the previous chunk's last filtered value (a start).
        ext_x = np.concatenate([np.zeros((h, 1)) if carry_y is None else carry_y, xs], axis=1)
        ext_start = np.concatenate([np.ones((h, 1), bool), ~smooth], axis=1)
        k = np.arange(ext_x.shape[1])
        c = np.where(ext_start, 1.0, alpha)
        total = np.cumsum(c * ext_x * beta ** (-k.astype(np.float64)), axis=1)
        last_start = np.maximum.accumulate(np.where(ext_start, k, 0), axis=1)
        before = np.where(last_start > 0, np.take_along_axis(total, np.maximum(last_start - 1, 0), axis=1), 0.0)
        y = ((total - before) * beta ** k)[:, 1:]
        out[:, lo:lo + chunk] = np.where(valid, y, 0.0)
        carry_y, carry_x = out[:, lo + xs.shape[1] - 1:lo + xs.shape[1]], xs[:, -1:]
    return out


def _recursive_both(z: np.ndarray, alpha: float, delta: float) -> np.ndarray:
    """Left to right, then right to left."""
    return _recursive_forward(_recursive_forward(z, alpha, delta)[:, ::-1], alpha, delta)[:, ::-1]


@dataclasses.dataclass(frozen=True)
class DepthFilters:
    """The paper's depth filters (module docstring), each switchable, librealsense's defaults."""

    spatial: bool = True
    temporal: bool = True
    hole_filling: bool = True
    spatial_alpha: float = 0.5
    spatial_delta_m: float = 0.020
    spatial_iterations: int = 2
    temporal_alpha: float = 0.4
    temporal_delta_m: float = 0.020

    @classmethod
    def only(cls, names) -> "DepthFilters":
        """The filters named in `names` (a subset of FILTERS), the others off."""
        names = tuple(names)
        unknown = [n for n in names if n not in FILTERS]
        if unknown:
            raise ValueError(f"unknown depth filter(s) {unknown}; expected some of {list(FILTERS)}")
        return cls(**{n: n in names for n in FILTERS})

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n for n in FILTERS if getattr(self, n))

    def spatial_frame(self, frame: np.ndarray) -> np.ndarray:
        z = np.asarray(frame, np.float64)
        for _ in range(self.spatial_iterations):
            z = _recursive_both(z, self.spatial_alpha, self.spatial_delta_m)  # along rows
            z = _recursive_both(z.T, self.spatial_alpha, self.spatial_delta_m).T  # along columns
        return z.astype(np.float32)

    @staticmethod
    def fill_holes(frame: np.ndarray) -> np.ndarray:
        """Hole filling, "farthest from around", repeated: in each round every invalid pixel with
        a valid 4-neighbour takes the farthest of them (all at once, from the previous round's
        values), until no hole has a valid neighbour. Only the front moves after the first round,
        so each round looks only at the holes beside the pixels the previous one filled (a wide
        hole would otherwise cost a whole-frame pass per pixel of its width)."""
        z = np.asarray(frame, np.float32)
        h, w = z.shape
        # A border of zeros that is never a hole, so that neighbours need no bounds checks.
        padded = np.zeros((h + 2, w + 2), np.float32)
        padded[1:-1, 1:-1] = z
        values = padded.ravel()
        hole = np.zeros(padded.shape, bool)
        hole[1:-1, 1:-1] = z <= 0
        hole = hole.ravel()
        around = np.array([-(w + 2), w + 2, -1, 1])
        candidates = np.flatnonzero(hole)
        while candidates.size:
            best = values[candidates[:, None] + around].max(axis=1)
            filled = candidates[best > 0]
            if not filled.size:
                break
            values[filled] = best[best > 0]
            hole[filled] = False
            beside = (filled[:, None] + around).ravel()
            candidates = np.unique(beside[hole[beside]])
        return padded[1:-1, 1:-1].copy()

    def __call__(self, depth: np.ndarray, roi: tuple[int, int, int, int] | None = None) -> np.ndarray:
        """(T, H, W) frames filtered in the paper's order (a new array). roi: (row0, row1, col0,
        col1), filter only that rectangle and ROI_MARGIN pixels around it (inside it the result is
        the whole frame's, but for holes wider than the margin); the rest stays as it was."""
        full = np.array(depth, np.float32)
        if roi is None:
            return self._filter(full)
        r0, r1, c0, c1 = roi
        h, w = full.shape[1:]
        a0, a1, b0, b1 = max(0, r0 - ROI_MARGIN), min(h, r1 + ROI_MARGIN), max(0, c0 - ROI_MARGIN), min(w, c1 + ROI_MARGIN)
        full[:, a0:a1, b0:b1] = self._filter(full[:, a0:a1, b0:b1])
        return full

    def _filter(self, depth: np.ndarray) -> np.ndarray:
        frames = np.array(depth, np.float32)
        if self.spatial:
            frames = np.stack([self.spatial_frame(f) for f in frames]) if len(frames) else frames
        if self.temporal and len(frames):
            out = frames.copy()
            state = frames[0].copy()
            history = collections.deque([frames[0] > 0], maxlen=3)
            for t in range(1, len(frames)):
                cur = frames[t]
                ok = (cur > 0) & (state > 0) & (np.abs(cur - state) < self.temporal_delta_m)
                smoothed = np.where(ok, self.temporal_alpha * cur + (1 - self.temporal_alpha) * state, cur)
                # Persistence "valid in 2 of the last 3": a hole keeps the last value.
                recent = np.sum(history, axis=0)
                keep = (cur <= 0) & (state > 0) & (recent >= 2)
                smoothed = np.where(keep, state, smoothed)
                out[t] = smoothed
                history.append(cur > 0)
                state = np.where(smoothed > 0, smoothed, state)
            frames = out
        if self.hole_filling:
            frames = np.stack([self.fill_holes(f) for f in frames]) if len(frames) else frames
        return frames.astype(np.float32)
