"""A simulated person detector and body estimator standing in for YOLO + ByteTrack and SAM 3D Body.

Detector: each person's box is the bounding box of the pixels the master camera's segmentation
render assigns to that person (what is visible, occlusions included), with a fixed track id per
person (TRACK_IDS: deliberately not in role order, so that the pipeline's role binding by box
centre does the work).

Estimator: from the true body (keypoints and mesh vertices in the world) and the master camera it
builds what SAM 3D Body returns, in its conventions (OpenCV camera axes, metres, keypoints and
vertices body-centred, `pred_cam_t`, its own focal length f = sqrt(W^2 + H^2) and the image centre
as principal point):

- the pseudo-camera frame is the truth seen through SAM's camera at an unknown global scale: each
  true point P (master optical frame) maps to z' = P_z / s_true and x', y' such that SAM's own
  projection of (x', y', z') is P's pixel in the master image. A single-image estimator cannot
  tell size from distance, which is this ambiguity; s_true is drawn per person and frame from
  `scale_range`;
- cam_t is the pseudo mid-hip; keypoints and vertices are given relative to it;
- noise (EstimatorNoise, Gaussian, per coordinate): `keypoints_3d` and `vertices` (m, in the
  pseudo frame), `cam_t` (m, per axis), `keypoints_2d` (pixels).

With zero noise the paper's calibration recovers the truth exactly (up to the depth render and
the mesh's sampling), which benchmarks/human_accuracy.py measures.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from duet_envs.errors import DuetValueError
from duet_envs.human.pipeline.calibration import Intrinsics
from duet_envs.human.pipeline.estimate import BodyEstimate

TRACK_IDS = {"g1": 7, "vega1": 3}
MIN_BOX_PIXELS = 50  # fewer visible pixels: the detector misses the person


@dataclasses.dataclass(frozen=True)
class EstimatorNoise:
    """Standard deviations of the simulated estimator's errors."""

    keypoints_3d: float = 0.01                          # m, pseudo frame
    keypoints_2d: float = 1.5                           # pixels
    vertices: float = 0.003                             # m, pseudo frame
    cam_t: tuple[float, float, float] = (0.01, 0.01, 0.03)  # m, x y z
    scale_range: tuple[float, float] = (0.7, 1.4)      # true size / pseudo size

    @classmethod
    def named(cls, name: str) -> EstimatorNoise:
        if name == "default":
            return cls()
        if name in ("none", "noise-free", "zero"):
            return cls(0.0, 0.0, 0.0, (0.0, 0.0, 0.0))
        raise DuetValueError(f"unknown estimator noise {name!r}; expected 'default' or 'none'")


def world_to_optical(points: np.ndarray, camera_pos: np.ndarray, camera_rot: np.ndarray) -> np.ndarray:
    """World points (N, 3) into a camera's optical frame (x right, y down, z forward);
    camera_rot's columns are the optical axes in the world."""
    # einsum's own loop, not a BLAS matrix product: a mesh's (V, 3) @ (3, 3) starts BLAS threads,
    # which oversubscribe the cores beside other recorders and trainers.
    return np.einsum("ni,ij->nj", np.asarray(points, np.float64) - camera_pos, camera_rot)


def project(points: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """(N, 2) pixels of optical-frame points."""
    return np.stack([intr.fx * points[:, 0] / points[:, 2] + intr.cx,
                     intr.fy * points[:, 1] / points[:, 2] + intr.cy], axis=1)


def detect(segmentation: np.ndarray) -> list[tuple[int, np.ndarray]]:
    """The simulated detector + tracker on one frame: (track id, x0 y0 x1 y1 box) per visible person;
    segmentation holds 1 for the G1 person's pixels, 2 for the Vega1 person's."""
    out = []
    for k, role in enumerate(("g1", "vega1")):
        vs, us = np.nonzero(segmentation == k + 1)
        if len(us) >= MIN_BOX_PIXELS:
            out.append((TRACK_IDS[role], np.array([us.min(), vs.min(), us.max() + 1.0, vs.max() + 1.0])))
    return out


class SimulatedBodyEstimator:
    """SAM 3D Body's output for a simulated person, with configurable noise (see module docstring).

    image_size: (height, width) of the master image; seed: the noise and scale draws."""

    def __init__(self, image_size: tuple[int, int], noise: EstimatorNoise | None = None, seed: int = 0):
        self.height, self.width = (int(v) for v in image_size)
        self.focal = float(np.hypot(self.width, self.height))  # SAM's default without intrinsics
        self.noise = noise or EstimatorNoise()
        self.rng = np.random.default_rng([0x5A3D, int(seed)])

    def estimate(self, keypoints: np.ndarray, vertices: np.ndarray, bbox: np.ndarray, camera_pos: np.ndarray,
                 camera_rot: np.ndarray, master: Intrinsics) -> tuple[BodyEstimate, float]:
        """(estimate, s_true) for one person and frame; keypoints (70, 3) and vertices (V, 3) in the world."""
        n = self.noise
        scale = float(self.rng.uniform(*n.scale_range))
        kp_opt = world_to_optical(keypoints, camera_pos, camera_rot)
        v_opt = world_to_optical(vertices, camera_pos, camera_rot)
        kp_px = project(kp_opt, master)

        def pseudo(points, pixels):
            z = points[:, 2] / scale
            return np.stack([(pixels[:, 0] - self.width / 2) / self.focal * z,
                             (pixels[:, 1] - self.height / 2) / self.focal * z, z], axis=1)

        kp_pseudo = pseudo(kp_opt, kp_px)
        v_pseudo = pseudo(v_opt, project(v_opt, master))
        cam_t = kp_pseudo[[9, 10]].mean(axis=0)
        rng = self.rng
        kp3d = kp_pseudo - cam_t + rng.normal(0.0, 1.0, kp_pseudo.shape) * n.keypoints_3d
        verts = v_pseudo - cam_t + rng.normal(0.0, 1.0, v_pseudo.shape) * n.vertices
        cam_t_est = cam_t + rng.normal(0.0, 1.0, 3) * np.asarray(n.cam_t)
        kp2d = kp_px + rng.normal(0.0, 1.0, kp_px.shape) * n.keypoints_2d
        est = BodyEstimate(bbox=np.asarray(bbox, float), focal=self.focal, keypoints_3d=kp3d, keypoints_2d=kp2d,
                           vertices=verts.astype(np.float32), cam_t=cam_t_est)
        return est, scale


def to_sam3d_output(est: BodyEstimate) -> dict[str, np.ndarray]:
    """A BodyEstimate as SAM 3D Body's output dict (the inverse of estimate.from_sam3d_output)."""
    return {"bbox": np.asarray(est.bbox, np.float32), "focal_length": np.float32(est.focal),
            "pred_keypoints_3d": np.asarray(est.keypoints_3d, np.float32),
            "pred_keypoints_2d": np.asarray(est.keypoints_2d, np.float32),
            "pred_vertices": np.asarray(est.vertices, np.float32), "pred_cam_t": np.asarray(est.cam_t, np.float32)}
