"""Unitree G1 humanoid (29-DoF revision), upper body acting, standing in place.

The model is built from primitive geoms on the real joint origins, axes, limits and link masses
of Unitree's G1 description as published in MuJoCo Menagerie.

Simulation choices (and why):
- The pelvis is a mocap body: G1 stands in place. On the real robot the paper's learned
  whole-body controller (SONIC) keeps it balanced; a fixed pelvis is the usual stand-in in
  manipulation benchmarks, and it lets a reset place the robot anywhere without recompiling.
- The legs are rigid geometry in the standing posture (hip pitch frames kept for the keypoints);
  leg joints are therefore not part of the action (see `duet_envs.action`).
- Arms are 7-DoF (wrist pitch and yaw included) and the waist has yaw, roll and pitch: 17 joints.
- Hands: the Dex3 hand becomes a two-finger parallel gripper driven by one grasp command
  g in [0, 1], q = (1 - g) q_open + g q_close, as the paper drives Vega1's hand; 20 N per finger.
- Every link collides with the world and with Vega1 (contact bits `G1_CONTACT`), never with
  G1's own links: see `duet_envs.robots.base`. The legs and pelvis, welded to the mocap pelvis,
  meet free objects and Vega1 only (MuJoCo never collides them with static world geoms).
- No joint friction loss (Menagerie's G1 has 0.3 / 0.1 N m): every friction-loss joint adds a
  constraint row to every physics step (17 rows here, a sizeable share of the step's cost; see
  benchmarks/RESULTS.md), and the position servos hold the joints without it.

Frames: the root frame is the pelvis body (x forward, y left, z up), at PELVIS_HEIGHT above the
floor when standing.
"""

from __future__ import annotations

import mujoco
import numpy as np

from duet_envs.robots.base import (G1_CONTACT, GripperSpec, Link, add_capsule, add_link,
                                   add_parallel_gripper, add_position_actuator, mirror_link)
from duet_envs.robots.robot import Robot

NAME = "g1"
PELVIS_HEIGHT = 0.793  # m, the standing pelvis height of Unitree's description

WAIST = (
    Link("waist_yaw_link", "waist_yaw", (0.0, 0.0, 0.0), (0, 0, 1), (-2.618, 2.618), 88, 0.214),
    Link("waist_roll_link", "waist_roll", (-0.0039635, 0.0, 0.044), (1, 0, 0), (-0.52, 0.52), 50, 0.086),
    Link("torso_link", "waist_pitch", (0.0, 0.0, 0.0), (0, 1, 0), (-0.52, 0.52), 50, 7.818),
)

LEFT_ARM = (
    Link("left_shoulder_pitch_link", "left_shoulder_pitch", (0.0039563, 0.10022, 0.24778), (0, 1, 0),
         (-3.0892, 2.6704), 25, 0.718, quat=(0.990264, 0.139201, 0.0, 0.0)),
    Link("left_shoulder_roll_link", "left_shoulder_roll", (0.0, 0.038, -0.013831), (1, 0, 0),
         (-1.5882, 2.2515), 25, 0.643, quat=(0.990268, -0.139172, 0.0, 0.0)),
    Link("left_shoulder_yaw_link", "left_shoulder_yaw", (0.0, 0.00624, -0.1032), (0, 0, 1),
         (-2.618, 2.618), 25, 0.734),
    Link("left_elbow_link", "left_elbow", (0.015783, 0.0, -0.080518), (0, 1, 0), (-1.0472, 2.0944), 25, 0.6),
    Link("left_wrist_roll_link", "left_wrist_roll", (0.1, 0.00188791, -0.01), (1, 0, 0),
         (-1.97222, 1.97222), 25, 0.085),
    Link("left_wrist_pitch_link", "left_wrist_pitch", (0.038, 0.0, 0.0), (0, 1, 0), (-1.61443, 1.61443), 5, 0.484),
    Link("left_wrist_yaw_link", "left_wrist_yaw", (0.046, 0.0, 0.0), (0, 0, 1), (-1.61443, 1.61443), 5, 0.255),
)
RIGHT_ARM = tuple(mirror_link(link, left="left", right="right") for link in LEFT_ARM)

HIP_PITCH_POS = {"left": (0.0, 0.064452, -0.1027), "right": (0.0, -0.064452, -0.1027)}
PALM_OFFSET = 0.08  # m along the wrist-yaw link's x axis
HEAD_CAMERA_POS = (0.0576, 0.0175, 0.4299)  # on torso_link (m)
HEAD_CAMERA_PITCH_DEG = 47.6  # pitched down
HEAD_SITE_POS = (0.0576, 0.0, 0.4299)  # the "head" keypoint: the head camera's height, centred

GRIPPER = GripperSpec(q_open=0.04, q_close=0.0, force=20.0, kp=2000.0)

ARM_KP = {"shoulder": 300.0, "elbow": 200.0, "wrist_roll": 100.0, "wrist_pitch": 50.0, "wrist_yaw": 50.0}
WAIST_KP = 800.0

JOINTS = tuple(link.joint for link in WAIST + LEFT_ARM + RIGHT_ARM)
KEYPOINTS = (
    "head", "left_wrist_pitch", "right_wrist_pitch", "left_elbow", "right_elbow",
    "left_shoulder_pitch", "right_shoulder_pitch", "left_hip_pitch", "right_hip_pitch",
)
HOME = {
    "left_shoulder_pitch": 0.2, "right_shoulder_pitch": 0.2,
    "left_shoulder_roll": 0.2, "right_shoulder_roll": -0.2,
    "left_elbow": 1.28, "right_elbow": 1.28,
}

_BODY = (0.75, 0.75, 0.78, 1.0)
_DARK = (0.25, 0.25, 0.28, 1.0)


def _kp(joint: str) -> float:
    for key, kp in ARM_KP.items():
        if key in joint:
            return kp
    return WAIST_KP


def build(fixed_root: bool = False) -> mujoco.MjSpec:
    """Build the G1 model. `fixed_root=True` fixes the pelvis at the origin (the IK model)."""
    C = G1_CONTACT  # every geom's contact bits
    spec = mujoco.MjSpec()
    spec.modelname = NAME
    spec.compiler.degree = False  # every angle here is in radians
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    pelvis_pos = [0.0, 0.0, 0.0] if fixed_root else [0.0, 0.0, PELVIS_HEIGHT]
    pelvis = spec.worldbody.add_body(name="pelvis", pos=pelvis_pos, mocap=not fixed_root)
    pelvis.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.06, 0.1, 0.06], pos=[0, 0, -0.04],
                    mass=3.813, rgba=_DARK, contype=C.contype, conaffinity=C.conaffinity)
    # Legs: rigid, standing. The hip pitch frames carry the hip keypoints.
    for side, pos in HIP_PITCH_POS.items():
        hip = pelvis.add_body(name=f"{side}_hip_pitch_link", pos=list(pos))
        hip.add_site(name=f"{side}_hip_pitch", size=[0.01, 0, 0])
        add_capsule(hip, (0, 0, 0), (0.0, 0.0, -0.33), 0.045, 4.5, _BODY, contact=C)
        add_capsule(hip, (0.0, 0.0, -0.36), (0.0, 0.0, -0.66), 0.04, 2.5, _BODY, contact=C)
        hip.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.09, 0.035, 0.02],
                     pos=[0.03, 0.0, -0.68], mass=0.6, rgba=_DARK, contype=C.contype,
                     conaffinity=C.conaffinity)

    body = pelvis
    for link in WAIST[:-1]:
        body = add_link(body, link, armature=0.01, damping=2.0)
        add_capsule(body, (0, 0, 0), (0, 0, 0), 0.04, link.mass, _DARK, contact=C)
    torso = add_link(body, WAIST[-1], armature=0.01, damping=2.0)
    add_capsule(torso, (0.0, -0.08, 0.18), (0.0, 0.08, 0.18), 0.09, WAIST[-1].mass, _BODY, contact=C)
    add_capsule(torso, (0.0, 0.0, 0.05), (0.0, 0.0, 0.2), 0.08, 0.0, _BODY, contact=C)
    torso.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.055, 0, 0], pos=[0.0, 0.0, 0.41],
                   mass=0.0, rgba=_DARK, contype=C.contype, conaffinity=C.conaffinity)
    torso.add_site(name="head", pos=list(HEAD_SITE_POS), size=[0.01, 0, 0])
    s = np.sin(np.radians(HEAD_CAMERA_PITCH_DEG))
    c = np.cos(np.radians(HEAD_CAMERA_PITCH_DEG))
    # MuJoCo cameras look along their -z axis: x to the image's right, y up.
    cam = torso.add_camera(name="head_camera", pos=list(HEAD_CAMERA_POS), fovy=58.0)
    cam.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
    cam.alt.xyaxes = [0.0, -1.0, 0.0, s, 0.0, c]

    for side, arm in (("left", LEFT_ARM), ("right", RIGHT_ARM)):
        body = torso
        for i, link in enumerate(arm):
            body = add_link(body, link, armature=0.01, damping=1.0)
            if link.joint in {f"{side}_shoulder_pitch", f"{side}_elbow", f"{side}_wrist_pitch"}:
                body.add_site(name=link.joint, size=[0.01, 0, 0])
            nxt = arm[i + 1].pos if i + 1 < len(arm) else (PALM_OFFSET - 0.02, 0.0, 0.0)
            radius = 0.04 if i < 4 else 0.032
            add_capsule(body, (0, 0, 0), nxt, radius, link.mass, _BODY, contact=C)
        add_parallel_gripper(body, f"{side}_hand_", GRIPPER, origin=(PALM_OFFSET, 0.0, 0.0),
                             approach=(1.0, 0.0, 0.0), closing=(0.0, 0.0, 1.0), rgba=_DARK,
                             contact=C)

    for link in WAIST + LEFT_ARM + RIGHT_ARM:
        add_position_actuator(spec, link.joint, kp=_kp(link.joint), force=link.effort,
                              ctrlrange=link.range)
    for side in ("left", "right"):
        for tag in ("a", "b"):
            add_position_actuator(spec, f"{side}_hand_finger_{tag}", kp=GRIPPER.kp, force=GRIPPER.force,
                                  ctrlrange=(GRIPPER.q_close, GRIPPER.q_open))
    return spec


G1 = Robot(
    name=NAME,
    joints=JOINTS,
    joint_limits=np.array([link.range for link in WAIST + LEFT_ARM + RIGHT_ARM], dtype=float),
    grippers=("left", "right"),
    gripper=GRIPPER,
    finger_joints=(("left_hand_finger_a", "left_hand_finger_b"),
                   ("right_hand_finger_a", "right_hand_finger_b")),
    grasp_sites=("left_hand_grasp", "right_hand_grasp"),
    keypoints=KEYPOINTS,
    camera="head_camera",
    root_body="pelvis",
    build=build,
    arm_joints=tuple(link.joint for link in LEFT_ARM + RIGHT_ARM),
    ee_workspace=((-0.3, -0.8, -0.7), (0.8, 0.8, 0.8)),
    base_velocity_limits=None,
    home=HOME,
)
