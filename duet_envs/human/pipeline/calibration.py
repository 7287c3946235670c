"""Depth-based calibration (paper, appendix "Depth-based Calibration"), per person and frame.

Inputs are a SAM 3D Body estimate (body-centred keypoints (70, 3) and mesh vertices (V, 3) in
metres, the predicted camera translation, focal length and 2-D keypoints (70, 2) in pixels, in
the OpenCV camera convention x right, y down, z forward), the master camera's metric depth image
(0 = invalid, aligned to colour) and its intrinsics. Steps, with the paper's constants:

1. lift: K~ = K + c, V~ = V + c;
2. z-buffer of V~ through SAM's own intrinsics (f, f, W/2, H/2): nearest vertex per pixel,
   in bounds, z > 1e-6; +inf where nothing projects;
3. the person's box, eroded by a 5 x 5 kernel for one iteration; valid pixels: in the mask,
   1e-6 < z_sam < inf and depth > 0; fewer than 500 -> the un-eroded box;
4. s0 = median(z_obs / max(z_sam, 1e-8)); inliers with z_obs >= s0 z_sam - 0.10 and
   |z_obs - s0 z_sam| < 0.30; with at least 20 inliers s = sum(z_obs z_sam) / max(sum z_sam^2,
   1e-12), else s = s0;
5. z_j = s * z~_j; back-project the 2-D keypoints through the master intrinsics;
6. relabel RealSense optical (x right, y down, z forward) to world (x forward, y left, z up).
"""

from __future__ import annotations

import dataclasses

import numpy as np

EPS_PROJECTION = 1e-9
MIN_Z = 1e-6
MIN_VALID_PIXELS = 500
MIN_INLIERS = 20
TAU_FRONT = 0.10  # m: observed depth may lie this far in front of the rendered surface
TAU_ABS = 0.30    # m: and never disagree by more than this
ERODE_KERNEL = 5

# Optical (x right, y down, z forward) -> world (x forward, y left, z up): X = z, Y = -x, Z = -y.
OPTICAL_TO_WORLD = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclasses.dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int


def zbuffer(vertices: np.ndarray, focal: float, width: int, height: int) -> np.ndarray:
    """(H, W) depth of the nearest vertex per pixel through SAM's intrinsics (f, f, W/2, H/2);
    +inf where no in-bounds vertex with z > 1e-6 projects."""
    x, y, z = vertices[:, 0], vertices[:, 1], vertices[:, 2]
    u = np.round(focal * x / (z + EPS_PROJECTION) + width / 2).astype(np.int64)
    v = np.round(focal * y / (z + EPS_PROJECTION) + height / 2).astype(np.int64)
    ok = (z > MIN_Z) & (u >= 0) & (u < width) & (v >= 0) & (v < height)
    buffer = np.full(height * width, np.inf)
    np.minimum.at(buffer, v[ok] * width + u[ok], z[ok])
    return buffer.reshape(height, width)


def box_mask(bbox: np.ndarray, height: int, width: int) -> np.ndarray:
    """(H, W) bool: the pixels whose centres lie inside the box (x0, y0, x1, y1), in pixels."""
    x0, y0, x1, y1 = np.asarray(bbox, float)
    us = np.arange(width) + 0.5
    vs = np.arange(height) + 0.5
    return ((vs >= y0) & (vs <= y1))[:, None] & ((us >= x0) & (us <= x1))[None, :]


def erode(mask: np.ndarray, kernel: int = ERODE_KERNEL) -> np.ndarray:
    """Binary erosion with a kernel x kernel square, one iteration; outside the image counts as
    set (OpenCV's default border for erosion)."""
    r = kernel // 2
    padded = np.pad(mask.astype(np.int64), r, constant_values=1)
    integral = np.pad(padded.cumsum(0).cumsum(1), ((1, 0), (1, 0)))
    h, w = mask.shape
    total = (integral[kernel:kernel + h, kernel:kernel + w] - integral[:h, kernel:kernel + w]
             - integral[kernel:kernel + h, :w] + integral[:h, :w])
    return total == kernel * kernel


@dataclasses.dataclass(frozen=True)
class ScaleFit:
    """scale: the metric scale s; initial: s0; pixels: |P|; inliers: |I| (0 if not refitted);
    eroded: whether the eroded mask was used."""

    scale: float
    initial: float
    pixels: int
    inliers: int
    eroded: bool


def depth_scale(z_sam: np.ndarray, z_obs: np.ndarray, bbox: np.ndarray) -> ScaleFit | None:
    """The scale that maps rendered depth to observed depth for one person, or None when fewer
    than 500 valid pixels remain even in the un-eroded box."""
    height, width = z_sam.shape
    full = box_mask(bbox, height, width)
    renderable = (z_sam > MIN_Z) & np.isfinite(z_sam) & (z_obs > 0)
    for eroded, mask in ((True, erode(full)), (False, full)):
        valid = mask & renderable
        if valid.sum() >= MIN_VALID_PIXELS:
            break
    else:
        return None
    zs, zo = z_sam[valid], z_obs[valid]
    s0 = float(np.median(zo / np.maximum(zs, 1e-8)))
    predicted = s0 * zs
    inliers = (zo >= predicted - TAU_FRONT) & (np.abs(zo - predicted) < TAU_ABS)
    n_in = int(inliers.sum())
    if n_in >= MIN_INLIERS:
        s = float(np.sum(zo[inliers] * zs[inliers]) / max(float(np.sum(zs[inliers] ** 2)), 1e-12))
        return ScaleFit(s, s0, int(valid.sum()), n_in, eroded)
    return ScaleFit(s0, s0, int(valid.sum()), 0, eroded)


def back_project(pixels: np.ndarray, depth: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """(N, 3) optical-frame points from pixels (N, 2) and metric depths (N,)."""
    u, v = pixels[:, 0], pixels[:, 1]
    return np.stack([(u - intrinsics.cx) * depth / intrinsics.fx,
                     (v - intrinsics.cy) * depth / intrinsics.fy, depth], axis=1)


def optical_to_world(points: np.ndarray) -> np.ndarray:
    """RealSense optical (x right, y down, z forward) to world (x forward, y left, z up)."""
    return points @ OPTICAL_TO_WORLD.T


def calibrate_person(keypoints_3d: np.ndarray, vertices: np.ndarray, cam_t: np.ndarray, focal: float,
                     keypoints_2d: np.ndarray, bbox: np.ndarray, depth: np.ndarray,
                     master: Intrinsics, z_sam: np.ndarray | None = None):
    """Metric keypoints (70, 3) in the world convention of the master camera for one person and
    frame, and the ScaleFit; (None, None) when the frame cannot be calibrated.

    z_sam: the z-buffer to compare against; by default this person's mesh alone. Pass one
    rendered from both people's lifted meshes (`zbuffer(np.concatenate(...))`), so that the other
    person is not an occluder that tau_front rejects."""
    lifted_kp = keypoints_3d + cam_t
    if z_sam is None:
        z_sam = zbuffer(vertices + cam_t, focal, master.width, master.height)
    fit = depth_scale(z_sam, depth, bbox)
    if fit is None:
        return None, None
    z = fit.scale * lifted_kp[:, 2]
    return optical_to_world(back_project(keypoints_2d, z, master)), fit


def smooth_valid(trajectory: np.ndarray, valid: np.ndarray, window: int) -> np.ndarray:
    """Validity-aware centred moving average over time, per joint and axis.

    trajectory: (T, J, 3); valid: (T, J) bool. Each output is the mean of the valid samples in
    the window around it; NaN where the window holds none."""
    if window < 1 or window % 2 == 0:
        raise ValueError(f"window must be a positive odd number of frames, got {window}")
    values = np.where(valid[..., None], trajectory, 0.0)
    counts = valid.astype(float)[..., None].repeat(3, axis=-1)
    r = window // 2
    pad = ((r, r), (0, 0), (0, 0))
    csum = np.pad(np.pad(values, pad).cumsum(0), ((1, 0), (0, 0), (0, 0)))
    ccount = np.pad(np.pad(counts, pad).cumsum(0), ((1, 0), (0, 0), (0, 0)))
    t = trajectory.shape[0]
    total = csum[window:window + t] - csum[:t]
    n = ccount[window:window + t] - ccount[:t]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, total / n, np.nan)
