"""The paper's shared pose space (appendix "Data Preprocessing").

57 numbers: G1's 9 keypoints (27), Vega1's 9 keypoints (27), Vega1's base velocity command (3).
Each robot's keypoints are recentred at its head keypoint and expressed in its root frame
(G1 pelvis, Vega1 base: x forward, y left, z up), in metres, in the paper's keypoint order:

- G1: head, left wrist pitch, right wrist pitch, left elbow, right elbow, left shoulder pitch,
  right shoulder pitch, left hip pitch, right hip pitch.
- Vega1: head_j3, left arm j7, right arm j7, left arm j4, right arm j4, left arm j1, right arm j1,
  torso_j3, torso_j3 (repeated to match the human's two hips).

The keypoints are the origins of those joints' frames, by MuJoCo's forward kinematics.
"""

from __future__ import annotations

import numpy as np

from duet_envs.constants import BASE_VELOCITY_SLICE, G1_SLICE, N_KEYPOINTS, POSE_SIZE, VEGA1_SLICE

__all__ = ["BASE_VELOCITY_SLICE", "G1_SLICE", "N_KEYPOINTS", "POSE_SIZE", "VEGA1_SLICE",
           "keypoints_head_relative", "pose_vector"]


def keypoints_head_relative(data, handles) -> np.ndarray:
    """(9, 3) keypoints of one robot, minus its head keypoint, in its root frame (m)."""
    world = data.site_xpos[handles.keypoint_sites]
    rot = data.xmat[handles.root_body].reshape(3, 3)
    return (world - world[0]) @ rot


def pose_vector(data, g1_handles, vega1_handles, base_command: np.ndarray) -> np.ndarray:
    return np.concatenate([
        keypoints_head_relative(data, g1_handles).ravel(),
        keypoints_head_relative(data, vega1_handles).ravel(),
        np.asarray(base_command, float),
    ])
