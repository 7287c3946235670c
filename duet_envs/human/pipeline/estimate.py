"""A body estimate in SAM 3D Body's form, the converter from its output dict, and the
calibration of every person in a frame against one shared z-buffer.

SAM 3D Body (not pip-installable, gated weights, GPU-only) returns per person and frame:
`bbox` (4,) xyxy pixels, `focal_length`, `pred_keypoints_3d` (70, 3), `pred_keypoints_2d`
(70, 2) pixels, `pred_vertices` (V, 3), `pred_cam_t` (3,); metres, OpenCV camera axes, keypoints
and vertices body-centred. `from_sam3d_output` converts that dict; any estimator that fills
`BodyEstimate` (the simulated one, a test's) feeds the same pipeline.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

from duet_envs.human.pipeline.calibration import Intrinsics, ScaleFit, calibrate_person, zbuffer

N_KEYPOINTS = 70


@dataclasses.dataclass(frozen=True)
class BodyEstimate:
    bbox: np.ndarray          # (4,) x0, y0, x1, y1 (pixels)
    focal: float              # SAM's perspective focal length (pixels)
    keypoints_3d: np.ndarray  # (70, 3) body-centred (m)
    keypoints_2d: np.ndarray  # (70, 2) pixels
    vertices: np.ndarray      # (V, 3) body-centred (m)
    cam_t: np.ndarray         # (3,) camera translation (m)

    def __post_init__(self):
        shapes = {"bbox": (4,), "keypoints_3d": (N_KEYPOINTS, 3), "keypoints_2d": (N_KEYPOINTS, 2), "cam_t": (3,)}
        for name, shape in shapes.items():
            value = np.asarray(getattr(self, name))
            if value.shape != shape:
                raise ValueError(f"body estimate: {name} has shape {value.shape}, expected {shape}")
        if np.asarray(self.vertices).ndim != 2 or np.asarray(self.vertices).shape[1] != 3:
            raise ValueError(f"body estimate: vertices has shape {np.asarray(self.vertices).shape}, expected (V, 3)")
        if not np.isfinite(self.focal) or self.focal <= 0:
            raise ValueError(f"body estimate: focal length must be positive, got {self.focal}")


def from_sam3d_output(output: Mapping[str, np.ndarray]) -> BodyEstimate:
    """Convert one person's SAM 3D Body output dict."""
    keys = ("bbox", "focal_length", "pred_keypoints_3d", "pred_keypoints_2d", "pred_vertices", "pred_cam_t")
    missing = [k for k in keys if k not in output]
    if missing:
        raise ValueError(f"SAM 3D Body output lacks {missing}")
    return BodyEstimate(bbox=np.asarray(output["bbox"], float).reshape(4), focal=float(np.asarray(output["focal_length"])),
                        keypoints_3d=np.asarray(output["pred_keypoints_3d"], float),
                        keypoints_2d=np.asarray(output["pred_keypoints_2d"], float),
                        vertices=np.asarray(output["pred_vertices"], float),
                        cam_t=np.asarray(output["pred_cam_t"], float).reshape(3))


def calibrate_frame(estimates: Mapping[str, BodyEstimate], depth: np.ndarray, master: Intrinsics):
    """Calibrate every person of one frame: {role: ((70, 3) world keypoints or None, ScaleFit or
    None)}. Each person is compared with a z-buffer of both people's lifted meshes, so that the
    other person in front is not taken for an occluder and rejected by tau_front; each person's
    own focal length renders the shared buffer for that person."""
    out: dict[str, tuple[np.ndarray | None, ScaleFit | None]] = {}
    for role, est in estimates.items():
        everyone = np.concatenate([e.vertices + e.cam_t for e in estimates.values()])
        z_sam = zbuffer(everyone, est.focal, master.width, master.height)
        out[role] = calibrate_person(est.keypoints_3d, est.vertices, est.cam_t, est.focal, est.keypoints_2d,
                                     est.bbox, depth, master, z_sam=z_sam)
    return out
