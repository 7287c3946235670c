"""Retargeting tables: which robot frame follows which human frame, with what weight and offsets.

As in GMR, each robot has a table matching its frames (sites or bodies) to human frames
(`duet_envs.retarget.frames`), with a position and an orientation weight, a scale, a position and
a rotation offset per entry, and a human-height scale for the whole table.

## Targets

For a table entry with scale s (per axis), offsets p_off (m, in the target frame) and R_off, and
the human root frame (o_h, R_h): with k = reference_height / human_height,

    R_target = R_h^T R_frame R_off
    p_target = root_offset + k s * (R_h^T (p_frame - o_h)) + R_target p_off

in the robot's root frame (G1 pelvis, Vega1 base). The robot's root follows its own controller
(G1 stands in place; Vega1's base is the operator's sticks or the human's base velocity), as in
the paper.

The default tables put the hands (and wrists) where the person's are, relative to the floor and
the hips (scale 1: the tables and objects do not scale with the operator; benchmarks/retarget.py
measures how closely the robots reach the hands), and scale the shoulders and elbows by the
robot's size, with low weights: they shape the arm, the hands lead. `RetargetConfig` is a frozen
dataclass; `dataclasses.replace` it for another mapping (GMR's whole-body tables scale
everything by the height ratio, which suits locomotion more than reaching a table).
"""

from __future__ import annotations

import dataclasses

REFERENCE_HEIGHT = 1.75   # m: the human the default tables are tuned for (GMR's height assumption)


# The human hand frame (duet_envs.retarget.frames) to a grasp site (x approach, z closing), and
# the grasp site's position in that frame: calibrated on the simulated demonstrators' hands
# (duet_envs.human.sim.body._hand_points, whose grasp sites follow the robots' convention), as GMR
# sets its offsets from a reference pose: about x by +-90 degrees, then 8 degrees about the
# approach-closing plane's normal (the knuckles sit 12 mm toward the closing side).
HAND_ROTATION = {"left": (0.70537, 0.70537, 0.04955, 0.04955), "right": (0.70537, -0.70537, 0.04955, -0.04955)}
HAND_OFFSET = (0.0383, 0.0, -0.008)
HUMAN_HAND = 0.095  # m from the wrist to the grasp site along the hand (duet_envs.human.sim.body: 0.05 + 0.045)


@dataclasses.dataclass(frozen=True)
class Match:
    """One row of a retargeting table.

    robot: site or body name in the robot's model (`frame_type`). human: a human frame
    (`duet_envs.retarget.frames`) or, for nine-joint input, one of NINE_NAMES. Weights are mink
    FrameTask costs (position per metre, orientation per radian). scale: per axis (x, y, z) of
    the human root frame. position_offset: m, in the target frame. rotation_offset: (w, x, y, z),
    R_target = R_human R_offset."""

    robot: str
    human: str
    position_weight: float
    orientation_weight: float = 0.0
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    position_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation_offset: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    frame_type: str = "site"


@dataclasses.dataclass(frozen=True)
class RetargetConfig:
    """A robot's retargeting configuration.

    root_offset: where the human root (the ground point under the mid-hip) sits in the robot's
        root frame (m). reference_height: the human height (m) the table is tuned for.
    mhr70, nine_joint: the tables for the two input kinds. frozen: joints held at home.
    posture_cost: mink PostureTask cost toward the home posture. iterations: IK steps per frame
    at most (stopping early when the step is below `tolerance` rad)."""

    robot: str
    root_offset: tuple[float, float, float]
    mhr70: tuple[Match, ...]
    nine_joint: tuple[Match, ...]
    reference_height: float = REFERENCE_HEIGHT
    frozen: tuple[str, ...] = ()
    posture_cost: float = 1e-3
    iterations: int = 30
    tolerance: float = 1e-5


G1_SIZE = 0.75   # G1 (1.32 m) over the reference human (1.75 m)
VEGA1_SIZE = 0.64  # Vega1's shoulder height (0.93 m) over the reference human's (1.45 m)

G1_CONFIG = RetargetConfig(
    robot="g1",
    root_offset=(0.0, 0.0, -0.793),  # the floor under G1's pelvis
    mhr70=(
        Match("torso_link", "torso", 0.0, 0.3, frame_type="body"),
        Match("left_shoulder_pitch", "left_shoulder", 0.1, scale=(G1_SIZE,) * 3),
        Match("right_shoulder_pitch", "right_shoulder", 0.1, scale=(G1_SIZE,) * 3),
        Match("left_elbow", "left_elbow", 0.2, scale=(G1_SIZE,) * 3),
        Match("right_elbow", "right_elbow", 0.2, scale=(G1_SIZE,) * 3),
        Match("left_hand_grasp", "left_hand", 5.0, 0.5, position_offset=HAND_OFFSET,
              rotation_offset=HAND_ROTATION["left"]),
        Match("right_hand_grasp", "right_hand", 5.0, 0.5, position_offset=HAND_OFFSET,
              rotation_offset=HAND_ROTATION["right"]),
    ),
    nine_joint=(
        Match("left_shoulder_pitch", "left_shoulder", 0.1, scale=(G1_SIZE,) * 3),
        Match("right_shoulder_pitch", "right_shoulder", 0.1, scale=(G1_SIZE,) * 3),
        Match("left_elbow", "left_elbow", 0.5, scale=(G1_SIZE,) * 3),
        Match("right_elbow", "right_elbow", 0.5, scale=(G1_SIZE,) * 3),
        Match("left_wrist_pitch", "left_wrist", 0.5),
        Match("right_wrist_pitch", "right_wrist", 0.5),
        # G1's hand leads: its grasp site goes where the person's would be, HUMAN_HAND along the
        # forearm beyond the wrist; its own wrist sits 0.171 m behind its grasp site, so matching
        # the person's wrist instead would leave a sweeping hand out of G1's shorter reach.
        Match("left_hand_grasp", "left_forearm", 5.0, position_offset=(HUMAN_HAND, 0, 0)),
        Match("right_hand_grasp", "right_forearm", 5.0, position_offset=(HUMAN_HAND, 0, 0)),
    ),
)

VEGA1_CONFIG = RetargetConfig(
    robot="vega1",
    root_offset=(-0.30, 0.0, -0.057),  # the floor under Vega1's shoulders (base frame)
    mhr70=(
        Match("head_l3", "head", 0.0, 0.2, frame_type="body"),
        Match("L_arm_j4", "left_elbow", 0.1, scale=(VEGA1_SIZE,) * 3),
        Match("R_arm_j4", "right_elbow", 0.1, scale=(VEGA1_SIZE,) * 3),
        Match("L_hand_grasp", "left_hand", 5.0, 0.5, position_offset=HAND_OFFSET, rotation_offset=HAND_ROTATION["left"]),
        Match("R_hand_grasp", "right_hand", 5.0, 0.5, position_offset=HAND_OFFSET, rotation_offset=HAND_ROTATION["right"]),
    ),
    nine_joint=(
        Match("L_arm_j4", "left_elbow", 0.3, scale=(VEGA1_SIZE,) * 3),
        Match("R_arm_j4", "right_elbow", 0.3, scale=(VEGA1_SIZE,) * 3),
        Match("L_arm_j7", "left_wrist", 0.5),
        Match("R_arm_j7", "right_wrist", 0.5),
        # The hand leads, as for G1: Vega1's grasp site is 0.246 m beyond its arm_j7 joint, so
        # matching the person's wrist with j7 would put the hand a hand's length too far.
        Match("L_hand_grasp", "left_forearm", 5.0, position_offset=(HUMAN_HAND, 0, 0)),
        Match("R_hand_grasp", "right_forearm", 5.0, position_offset=(HUMAN_HAND, 0, 0)),
    ),
    # The torso is a lift with no human counterpart in this table: it holds its home posture.
    frozen=("torso_j1", "torso_j2", "torso_j3"),
)

CONFIGS = {"g1": G1_CONFIG, "vega1": VEGA1_CONFIG}
