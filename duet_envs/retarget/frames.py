"""Human frames: the frames retargeting tables refer to, built from a person's keypoints.

- mhr70 keypoints, (70, 3) per frame (SAM 3D Body's convention, `duet_envs.human`; world axes x
  forward, y left, z up; metres; any origin). Frames built from them (`human_frames`):

  | frame | origin | orientation |
  |---|---|---|
  | root | the ground point under the mid-hip (ground: the lowest foot point) | heading: y along the hips, z up |
  | torso | mid-shoulder | y along the shoulders, z from the mid-hip to the mid-shoulder |
  | head | mid-ear | y along the ears, x toward the nose |
  | left_hand / right_hand | centroid of wrist, index and pinky knuckles | x from the wrist to the knuckles, z from the pinky knuckle to the index knuckle |
  | left/right shoulder, elbow, wrist; neck | the keypoint | none |

- the nine joints of `duet_envs.human.pipeline.pose` (9, 3): neck-relative (the pose space, as in a human
  dataset's obs/pose). They carry no orientation but the heading of the hips; their ground is
  taken HIP_HEIGHT_RATIO x the human's height below the mid-hip, and the hands are placed
  HUMAN_HAND (`duet_envs.retarget.tables`) beyond the wrists along the forearms.
"""

from __future__ import annotations

import numpy as np

from duet_envs.human.mhr70 import (FEET, LEFT_EAR, LEFT_ELBOW, LEFT_HIP, LEFT_SHOULDER, LEFT_WRIST,  # noqa: F401
                                   N_MHR70, NECK, NINE_JOINTS, NINE_NAMES, NOSE, RIGHT_EAR, RIGHT_ELBOW,
                                   RIGHT_HIP, RIGHT_SHOULDER, RIGHT_WRIST, INDEX_MCP, PINKY_MCP)

N_NINE = len(NINE_JOINTS)
# Knuckles (each finger's third joint) of the index and pinky fingers.
RIGHT_INDEX_MCP, RIGHT_PINKY_MCP = INDEX_MCP["right"], PINKY_MCP["right"]
LEFT_INDEX_MCP, LEFT_PINKY_MCP = INDEX_MCP["left"], PINKY_MCP["left"]
ORIENTED = ("root", "torso", "head", "left_hand", "right_hand", "left_forearm", "right_forearm")
NECK_HEIGHT_RATIO = 0.84  # neck height / body height, standing (anthropometric tables: 0.82-0.85)
HIP_HEIGHT_RATIO = 0.526  # hip-joint height / body height, standing (tables: 0.52-0.53; the simulated people's 0.92 / 1.75)


def _unit(v: np.ndarray, what: str) -> np.ndarray:
    n = np.linalg.norm(v)
    if n < 1e-6:
        raise ValueError(f"degenerate human keypoints: {what} has zero length")
    return v / n


def _frame_yz(y: np.ndarray, z_hint: np.ndarray, what: str) -> np.ndarray:
    """Rotation with y along `y` and z the part of `z_hint` orthogonal to it."""
    y = _unit(y, what)
    z = _unit(z_hint - (z_hint @ y) * y, what)
    return np.stack([np.cross(y, z), y, z], axis=1)


def _frame_xz(x: np.ndarray, z_hint: np.ndarray, what: str) -> np.ndarray:
    x = _unit(x, what)
    z = _unit(z_hint - (z_hint @ x) * x, what)
    return np.stack([x, np.cross(z, x), z], axis=1)


def human_frames(keypoints: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray | None]]:
    """{frame: (position (3,), rotation (3, 3) or None)} of one person's mhr70 keypoints (70, 3),
    in the keypoints' world axes (see the module docstring's table)."""
    k = keypoints
    mid_hip = (k[LEFT_HIP] + k[RIGHT_HIP]) / 2
    mid_sh = (k[LEFT_SHOULDER] + k[RIGHT_SHOULDER]) / 2
    across = k[LEFT_HIP] - k[RIGHT_HIP]
    up = np.array([0.0, 0.0, 1.0])
    heading = _frame_yz(np.array([across[0], across[1], 0.0]), up, "the hips' horizontal span")
    ground = float(k[list(FEET), 2].min())
    frames: dict[str, tuple[np.ndarray, np.ndarray | None]] = {
        "root": (np.array([mid_hip[0], mid_hip[1], ground]), heading),
        "torso": (mid_sh, _frame_yz(k[LEFT_SHOULDER] - k[RIGHT_SHOULDER], mid_sh - mid_hip, "the shoulders")),
        "neck": (k[NECK], None),
    }
    mid_ear = (k[LEFT_EAR] + k[RIGHT_EAR]) / 2
    head = _frame_yz(k[LEFT_EAR] - k[RIGHT_EAR], np.cross(k[NOSE] - mid_ear, k[LEFT_EAR] - k[RIGHT_EAR]), "the head")
    frames["head"] = (mid_ear, head)
    for side, sh, el, wr, idx, pky in (("left", LEFT_SHOULDER, LEFT_ELBOW, LEFT_WRIST, LEFT_INDEX_MCP, LEFT_PINKY_MCP),
                                       ("right", RIGHT_SHOULDER, RIGHT_ELBOW, RIGHT_WRIST, RIGHT_INDEX_MCP, RIGHT_PINKY_MCP)):
        frames[f"{side}_shoulder"] = (k[sh], None)
        frames[f"{side}_elbow"] = (k[el], None)
        frames[f"{side}_wrist"] = (k[wr], None)
        knuckles = (k[idx] + k[pky]) / 2
        frames[f"{side}_hand"] = ((k[wr] + k[idx] + k[pky]) / 3,
                                  _frame_xz(knuckles - k[wr], k[idx] - k[pky], f"the {side} hand"))
    return frames


def _frame_x(x: np.ndarray, what: str) -> np.ndarray:
    """A rotation with x along `x` (z as close to up as x allows)."""
    x = _unit(x, what)
    hint = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    return _frame_xz(x, hint, what)


def nine_joint_frames(joints: np.ndarray, human_height: float) -> dict[str, tuple[np.ndarray, np.ndarray | None]]:
    """Frames of the nine joints (9, 3; neck-relative, robot-aligned): the joints' positions, the
    root on the ground NECK_HEIGHT_RATIO x human_height below the neck, under the mid-hip, heading
    +x, and per arm a "forearm" frame at the wrist with x from the elbow to the wrist (the nine
    joints say nothing of the hand, so the tables continue the forearm by a position offset)."""
    mid_hip = (joints[7] + joints[8]) / 2
    across = joints[7] - joints[8]
    across[2] = 0.0
    # Heading from the hips, as for mhr70 (the pose space's R_role need not face the person along
    # +x); a robot's own pose with both hips on one point (Vega1) is taken as aligned already.
    heading = _frame_yz(across, np.array([0.0, 0.0, 1.0]), "the hips") if np.linalg.norm(across) > 0.01 else np.eye(3)
    frames = {name: (joints[i], None) for i, name in enumerate(NINE_NAMES)}
    for side in ("left", "right"):
        wrist, elbow = joints[NINE_NAMES.index(f"{side}_wrist")], joints[NINE_NAMES.index(f"{side}_elbow")]
        frames[f"{side}_forearm"] = (wrist, _frame_x(wrist - elbow, f"the {side} forearm"))
    # The ground from the hips, not the neck: a person leaning over a table lowers the neck far
    # more than the hips, so a ground taken from the neck would put the hands too high.
    frames["root"] = (np.array([mid_hip[0], mid_hip[1], mid_hip[2] - HIP_HEIGHT_RATIO * human_height]), heading)
    return frames


def estimate_height(keypoints: np.ndarray) -> float:
    """A standing person's height (m) from mhr70 keypoints (70, 3) or (T, 70, 3): the neck's
    height above the lowest foot point over NECK_HEIGHT_RATIO (median over frames)."""
    k = np.asarray(keypoints, float).reshape(-1, N_MHR70, 3)
    neck = k[:, NECK, 2] - k[:, list(FEET), 2].min(axis=1)
    return float(np.median(neck) / NECK_HEIGHT_RATIO)


def check_keypoints(keypoints, *, sequence: bool = False) -> np.ndarray:
    """Validate human keypoints: (70, 3) or (9, 3) per frame, (T, ...) with `sequence`; finite.
    Raises ValueError naming the problem."""
    try:
        k = np.asarray(keypoints, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"human keypoints must be a numeric array: {err}") from None
    frame_shape = k.shape[1:] if sequence else k.shape
    if (sequence and k.ndim != 3) or frame_shape not in ((N_MHR70, 3), (N_NINE, 3)):
        want = "(T, 70, 3) or (T, 9, 3)" if sequence else "(70, 3) (mhr70) or (9, 3) (the nine joints)"
        raise ValueError(f"human keypoints have shape {k.shape}, expected {want}")
    bad = ~np.isfinite(k).all(axis=-1)
    if bad.any():
        where = np.argwhere(bad)[:5].tolist()
        raise ValueError(f"human keypoints contain NaN or inf at {'(frame, keypoint)' if sequence else 'keypoint'} "
                         f"{where if sequence else [w[0] for w in where]}")
    return k


def nine_joints_of(keypoints: np.ndarray) -> np.ndarray:
    """(…, 9, 3) the nine joints (neck-relative) of mhr70 keypoints (…, 70, 3), unrotated."""
    k = np.asarray(keypoints, float)
    j = k[..., list(NINE_JOINTS), :]
    return j - j[..., :1, :]
