"""Human-to-robot motion retargeting in the spirit of General Motion Retargeting (GMR).

The paper retargets its Vega1 operator's upper body with GMR (G1 goes through SONIC, a learned
whole-body tracker, which has no place in a kinematic simulation; here G1 gets the same kinematic
retargeting of its upper body). As in GMR, each robot has a table matching its frames (sites or
bodies) to human frames, with a position and an orientation weight, a scale, a position and a
rotation offset per entry, and a human-height scale for the whole table; the targets are solved
with mink FrameTasks (differential IK, warm-started from the previous frame, joint limits, a
posture regulariser toward the home posture).

Modules:
    frames: the human frames built from mhr70 keypoints (70, 3) or the pose space's nine joints
        (9, 3), keypoint indices and checks.
    tables: `Match` and `RetargetConfig` (a robot's table), the default `CONFIGS`, and how an
        entry maps a human frame to a target in the robot's root frame.
    solver: `Retargeter` (keypoints -> joint targets, rad) and its inverse `robot_as_human`.
    convert: `retarget_human_dataset`, a human dataset -> a joint-space robot dataset.
    cli: `main(argv)`, the command line (`python -m duet_envs.retarget HUMAN.hdf5 --out ROBOT.hdf5`).
"""

from duet_envs.retarget.cli import main
from duet_envs.retarget.convert import HUMAN_TIME_SCALE, REPORTED_FRAMES, SOURCES, retarget_human_dataset
from duet_envs.retarget.frames import (
    FEET,
    HIP_HEIGHT_RATIO,
    LEFT_EAR,
    LEFT_ELBOW,
    LEFT_HIP,
    LEFT_INDEX_MCP,
    LEFT_PINKY_MCP,
    LEFT_SHOULDER,
    LEFT_WRIST,
    N_MHR70,
    N_NINE,
    NECK,
    NECK_HEIGHT_RATIO,
    NINE_JOINTS,
    NINE_NAMES,
    NOSE,
    ORIENTED,
    RIGHT_EAR,
    RIGHT_ELBOW,
    RIGHT_HIP,
    RIGHT_INDEX_MCP,
    RIGHT_PINKY_MCP,
    RIGHT_SHOULDER,
    RIGHT_WRIST,
    check_keypoints,
    estimate_height,
    human_frames,
    nine_joint_frames,
    nine_joints_of,
)
from duet_envs.retarget.solver import Retargeter, robot_as_human
from duet_envs.retarget.tables import (
    CONFIGS,
    G1_CONFIG,
    G1_SIZE,
    HAND_OFFSET,
    HAND_ROTATION,
    HUMAN_HAND,
    REFERENCE_HEIGHT,
    VEGA1_CONFIG,
    VEGA1_SIZE,
    Match,
    RetargetConfig,
)

__all__ = [
    "CONFIGS",
    "FEET",
    "G1_CONFIG",
    "G1_SIZE",
    "HAND_OFFSET",
    "HAND_ROTATION",
    "HIP_HEIGHT_RATIO",
    "HUMAN_HAND",
    "HUMAN_TIME_SCALE",
    "LEFT_EAR",
    "LEFT_ELBOW",
    "LEFT_HIP",
    "LEFT_INDEX_MCP",
    "LEFT_PINKY_MCP",
    "LEFT_SHOULDER",
    "LEFT_WRIST",
    "Match",
    "N_MHR70",
    "N_NINE",
    "NECK",
    "NECK_HEIGHT_RATIO",
    "NINE_JOINTS",
    "NINE_NAMES",
    "NOSE",
    "ORIENTED",
    "REFERENCE_HEIGHT",
    "REPORTED_FRAMES",
    "RIGHT_EAR",
    "RIGHT_ELBOW",
    "RIGHT_HIP",
    "RIGHT_INDEX_MCP",
    "RIGHT_PINKY_MCP",
    "RIGHT_SHOULDER",
    "RIGHT_WRIST",
    "SOURCES",
    "Retargeter",
    "RetargetConfig",
    "VEGA1_CONFIG",
    "VEGA1_SIZE",
    "check_keypoints",
    "estimate_height",
    "human_frames",
    "main",
    "nine_joint_frames",
    "nine_joints_of",
    "retarget_human_dataset",
    "robot_as_human",
]
