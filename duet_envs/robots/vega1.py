"""Dexmate Vega1 wheeled mobile manipulator: holonomic base, 3-joint torso, 3-joint head, two 7-DoF
arms, grippers.

Built from primitive geoms on the real joint origins, axes, limits and link masses of Dexmate's
description as published in `dexmate-urdf` 0.8.4.

Simulation choices (and why):
- Base: the real robot steers two drive wheels and a caster; the paper commands it as a planar
  velocity (vx, vy, wz) in the base frame. Here the base rides on slide x, slide y and hinge yaw
  joints, driven by three velocity actuators on a base site, so the command is in the base frame
  (MuJoCo projects it through the site's orientation every physics step).
- EMA smoothing: the paper's Vega1 low-level controller smooths its command stream with
  S_t = a x_t + (1 - a) S_{t-1}, a = 0.01 per 500 Hz tick. The joint-target and base-velocity
  actuators carry MuJoCo's exact first-order filter with the same time constant,
  tau = -0.002 / ln(1 - 0.01) = 0.199 s, so the smoothing is the paper's at our physics rate.
  The grasp command is not smoothed (the paper's grasp is a button press).
- Hands: the F5D6 hand becomes a two-finger parallel gripper, q = (1 - g) q_open + g q_close, with
  a 25 N force limit per finger (the URDF's effort 0 would mean unlimited in MuJoCo).
- Every link collides with the world and with G1 (contact bits `VEGA1_CONTACT`), never with
  Vega1's own links (see `duet_envs.robots.base`). The wheels collide through slightly smaller
  invisible cylinders that clear the floor by 1 cm: the base rides on its planar joints, and
  wheels grazing the floor would only drag on it.

Frames: the root frame is the base body (x forward, y left, z up), BASE_HEIGHT above the floor.
"""

from __future__ import annotations

import mujoco
import numpy as np

from duet_envs.robots.base import (COLLISION_GROUP, VEGA1_CONTACT, GripperSpec, Link, add_capsule,
                                   add_link, add_parallel_gripper, add_position_actuator,
                                   ema_time_constant, mirror_link)
from duet_envs.robots.robot import Robot

NAME = "vega1"
# Base origin height: puts arm_center at 0.93 m with the torso folded (q = 0), as on the robot.
BASE_HEIGHT = 0.057
EMA_ALPHA = 0.01
EMA_TICK = 0.002  # s, the paper's 500 Hz controller
EMA_TIME_CONSTANT = ema_time_constant(EMA_ALPHA, EMA_TICK)

TORSO = (
    Link("torso_l1", "torso_j1", (-0.235, 0.0, 0.248), (0, -1, 0), (0.0, 1.57), 700, 8.83),
    Link("torso_l2", "torso_j2", (0.396, 0.0, 0.082), (0, 1, 0), (0.0, 3.141), 380, 14.59),
    Link("torso_l3", "torso_j3", (-0.40718, 0.0, 0.09764), (0, -1, 0), (-1.57, 1.57), 380, 5.33),
)
ARM_CENTER = (-0.05908, 0.0, 0.44528)  # fixed, from torso_l3
HEAD = (
    Link("head_l1", "head_j1", (-0.0735, -0.0725, 0.014), (0, 1, 0), (-1.483, 1.483), 6, 0.44),
    Link("head_l2", "head_j2", (0.0, 0.0725, -0.0035), (0, 0, 1), (-2.792, 2.792), 2.5, 0.61),
    Link("head_l3", "head_j3", (0.0, 0.002, 0.0495), (0, -1, 0), (-1.378, 1.483), 6, 0.63),
)
ZED_LEFT_EYE = (0.0365, 0.023, 0.0489)  # on head_l3 (m)

LEFT_ARM = (
    Link("L_arm_l1", "L_arm_j1", (0.0, 0.16946, 0.0), (0, 1, 0), (-3.071, 3.071), 150, 1.41),
    Link("L_arm_l2", "L_arm_j2", (0.04, 0.06, 0.0454), (0, 0, 1), (-0.453, 1.553), 150, 1.41),
    Link("L_arm_l3", "L_arm_j3", (0.1644, 0.0, -0.043), (1, 0, 0), (-3.071, 3.071), 80, 1.16),
    Link("L_arm_l4", "L_arm_j4", (0.113, 0.0433, 0.06), (0, 1, 0), (-3.071, 0.244), 80, 0.93),
    Link("L_arm_l5", "L_arm_j5", (0.1938, -0.0434, -0.04), (1, 0, 0), (-3.071, 3.071), 25, 0.65),
    Link("L_arm_l6", "L_arm_j6", (0.0762, 0.0319, 0.0), (0, 1, 0), (-1.396, 1.396), 25, 0.55),
    Link("L_arm_l7", "L_arm_j7", (0.065, -0.032, 0.0319), (0, 0, 1), (-1.378, 1.117), 25, 0.36),
)
# The right arm is the left mirrored; its j1 and j6 axes are -y on the robot.
RIGHT_ARM = tuple(
    mirror_link(link, left="L_", right="R_", flip_axis_y=link.joint in ("L_arm_j1", "L_arm_j6"))
    for link in LEFT_ARM
)
L8_OFFSET = (0.11597, 0.0, -0.032)  # fixed from arm_l7, rpy (0, pi/2, 0)
GRIPPER_BASE_OFFSET = 0.0825  # along the end-effector frame's z (m)

GRIPPER = GripperSpec(q_open=0.04, q_close=0.0, force=25.0, kp=2500.0)
BASE_VELOCITY_LIMITS = (0.6, 0.6, 1.0)  # vx, vy (m/s), wz (rad/s)
BASE_KV = (1500.0, 1500.0, 200.0)
BASE_FORCE = (800.0, 800.0, 300.0)
WHEEL_RADIUS = 0.087  # m; the wheels' axles sit at the base origin's height + 3 cm
WHEEL_FLOOR_CLEARANCE = 0.01  # m between the floor and a wheel's collision cylinder

JOINTS = tuple(link.joint for link in TORSO + HEAD + LEFT_ARM + RIGHT_ARM)
KEYPOINTS = ("head_j3", "L_arm_j7", "R_arm_j7", "L_arm_j4", "R_arm_j4", "L_arm_j1", "R_arm_j1",
             "torso_j3", "torso_j3")
BASE_JOINTS = ("base_x", "base_y", "base_yaw")
# Home: elbows bent and hands tucked in front of the chest, clear of the table.
HOME = {
    "L_arm_j1": 1.0, "R_arm_j1": -1.0,
    "L_arm_j4": -2.2, "R_arm_j4": -2.2,
}
_KP = {"torso": 4000.0, "head": 20.0, "j1": 400.0, "j2": 400.0, "j3": 250.0, "j4": 250.0,
       "j5": 60.0, "j6": 60.0, "j7": 60.0}

_WHITE = (0.92, 0.92, 0.9, 1.0)
_GREY = (0.35, 0.36, 0.4, 1.0)


def _quat_from_rpy(roll: float, pitch: float, yaw: float) -> list[float]:
    """URDF rpy (fixed-axis x, y, z) as a MuJoCo quaternion (w, x, y, z)."""
    q = np.zeros(4)
    mujoco.mju_euler2Quat(q, np.array([roll, pitch, yaw]), "XYZ")
    return q.tolist()


def _kp(joint: str) -> float:
    if joint.startswith("torso"):
        return _KP["torso"]
    if joint.startswith("head"):
        return _KP["head"]
    return _KP[joint[-2:]]


def build(fixed_root: bool = False) -> mujoco.MjSpec:
    """Build the Vega1 model. `fixed_root=True` drops the base joints (the IK model)."""
    C = VEGA1_CONTACT  # every geom's contact bits
    spec = mujoco.MjSpec()
    spec.modelname = NAME
    spec.compiler.degree = False  # every angle here is in radians
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    base = spec.worldbody.add_body(name="base", pos=[0.0, 0.0, 0.0 if fixed_root else BASE_HEIGHT])
    if not fixed_root:
        base.add_joint(name="base_x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0], damping=5.0)
        base.add_joint(name="base_y", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0], damping=5.0)
        base.add_joint(name="base_yaw", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1], damping=2.0)
    chassis = base.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.3, 0.25, 0.12], pos=[0, 0, 0.14],
                            mass=88.43, rgba=_GREY)
    C.apply(chassis)
    for x, y in ((0.2, 0.26), (0.2, -0.26), (-0.2, 0.26), (-0.2, -0.26)):
        # Drawn wheel (touching the floor, visual only) and its massless collision twin, 1 cm
        # smaller in radius so that it never touches the floor.
        base.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[WHEEL_RADIUS, 0.02, 0], pos=[x, y, 0.03],
                      quat=[0.7071068, 0.7071068, 0, 0], mass=0.0, rgba=(0.1, 0.1, 0.1, 1),
                      contype=0, conaffinity=0)
        base.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[WHEEL_RADIUS - WHEEL_FLOOR_CLEARANCE, 0.02, 0],
                      pos=[x, y, 0.03], quat=[0.7071068, 0.7071068, 0, 0], mass=0.0,
                      rgba=(0.1, 0.1, 0.1, 1), group=COLLISION_GROUP, contype=C.contype,
                      conaffinity=C.conaffinity)
    base.add_site(name="base_site", size=[0.02, 0, 0])

    body = base
    for i, link in enumerate(TORSO):
        body = add_link(body, link, armature=0.5, damping=50.0)
        nxt = TORSO[i + 1].pos if i + 1 < len(TORSO) else ARM_CENTER
        add_capsule(body, (0, 0, 0), nxt, 0.07, link.mass, _WHITE, contact=C)
    body.add_site(name="torso_j3", size=[0.01, 0, 0])
    arm_center = body.add_body(name="arm_center", pos=list(ARM_CENTER))
    arm_center.gravcomp = 1.0
    add_capsule(arm_center, (0.0, -0.13, 0.0), (0.0, 0.13, 0.0), 0.06, 1.0, _WHITE, contact=C)

    head = arm_center
    for link in HEAD:
        head = add_link(head, link, armature=0.01, damping=0.5)
        add_capsule(head, (0, 0, 0), (0, 0, 0.03), 0.025, link.mass, _GREY, contact=C)
    head.add_site(name="head_j3", size=[0.01, 0, 0])
    head.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.02, 0.09, 0.02], pos=[0.01, 0.0, 0.049],
                  mass=0.0, rgba=(0.05, 0.05, 0.05, 1), contype=C.contype, conaffinity=C.conaffinity)
    cam = head.add_camera(name="zed_left", pos=[ZED_LEFT_EYE[0] + 0.002, ZED_LEFT_EYE[1], ZED_LEFT_EYE[2]],
                          fovy=70.0)
    # Looking along head_l3's +x (the optical frame's z): image x = -y, image up = +z.
    cam.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
    cam.alt.xyaxes = [0.0, -1.0, 0.0, 0.0, 0.0, 1.0]

    for side, arm in (("L", LEFT_ARM), ("R", RIGHT_ARM)):
        body = arm_center
        for i, link in enumerate(arm):
            body = add_link(body, link, armature=0.05, damping=2.0)
            if link.joint in (f"{side}_arm_j1", f"{side}_arm_j4", f"{side}_arm_j7"):
                body.add_site(name=link.joint, size=[0.01, 0, 0])
            nxt = arm[i + 1].pos if i + 1 < len(arm) else L8_OFFSET
            add_capsule(body, (0, 0, 0), nxt, 0.045 if i < 4 else 0.035, link.mass, _WHITE, contact=C)
        l8 = body.add_body(name=f"{side}_arm_l8", pos=list(L8_OFFSET), quat=_quat_from_rpy(0, np.pi / 2, 0))
        l8.gravcomp = 1.0
        ee = l8.add_body(name=f"{side}_ee", quat=_quat_from_rpy(0, 0, -np.pi / 2), mass=0.2)
        ee.gravcomp = 1.0
        add_capsule(ee, (0, 0, 0), (0, 0, GRIPPER_BASE_OFFSET - 0.02), 0.035, 0.22, _GREY, contact=C)
        add_parallel_gripper(ee, f"{side}_hand_", GRIPPER, origin=(0.0, 0.0, GRIPPER_BASE_OFFSET),
                             approach=(0.0, 0.0, 1.0), closing=(0.0, 1.0, 0.0), rgba=_GREY,
                             contact=C)

    tau = EMA_TIME_CONSTANT
    for link in TORSO + HEAD + LEFT_ARM + RIGHT_ARM:
        add_position_actuator(spec, link.joint, kp=_kp(link.joint), force=link.effort,
                              ctrlrange=link.range, timeconst=tau)
    for side in ("L", "R"):
        for tag in ("a", "b"):
            add_position_actuator(spec, f"{side}_hand_finger_{tag}", kp=GRIPPER.kp, force=GRIPPER.force,
                                  ctrlrange=(GRIPPER.q_close, GRIPPER.q_open))
    if not fixed_root:
        for name, gear, kv, force, limit in zip(
                ("base_vx", "base_vy", "base_wz"),
                ([1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0], [0, 0, 0, 0, 0, 1]),
                BASE_KV, BASE_FORCE, BASE_VELOCITY_LIMITS):
            act = spec.add_actuator(name=name, target="base_site", trntype=mujoco.mjtTrn.mjTRN_SITE)
            act.gear = gear
            act.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT
            act.dynprm[0] = tau
            act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
            act.gainprm[0] = kv
            act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
            act.biasprm[:3] = [0.0, 0.0, -kv]
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [-limit, limit]
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.forcerange = [-force, force]
    return spec


VEGA1 = Robot(
    name=NAME,
    joints=JOINTS,
    joint_limits=np.array([link.range for link in TORSO + HEAD + LEFT_ARM + RIGHT_ARM], dtype=float),
    grippers=("left", "right"),
    gripper=GRIPPER,
    finger_joints=(("L_hand_finger_a", "L_hand_finger_b"), ("R_hand_finger_a", "R_hand_finger_b")),
    grasp_sites=("L_hand_grasp", "R_hand_grasp"),
    keypoints=KEYPOINTS,
    camera="zed_left",
    root_body="base",
    build=build,
    arm_joints=tuple(link.joint for link in LEFT_ARM + RIGHT_ARM),
    ee_workspace=((-0.6, -1.1, 0.0), (1.4, 1.1, 2.0)),
    base_velocity_limits=BASE_VELOCITY_LIMITS,
    home=HOME,
)
