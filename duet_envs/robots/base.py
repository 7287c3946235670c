"""Shared pieces of the robot models: a kinematic link table, capsule links, parallel grippers.

Both robots are built with `mujoco.MjSpec` from tables of joint origins, axes, limits and masses
taken from their public descriptions (see `duet_envs.robots.g1` and `duet_envs.robots.vega1` for
the sources). The right side of each robot is the left side mirrored through the robot's
x-z plane, computed here rather than copied, so the two sides cannot drift apart.

Frames: every position is in metres in the parent body's frame; quaternions are (w, x, y, z).
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import mujoco
import numpy as np

# Contact groups. Props, tables, the robots' hands and Vega1's base collide on bit 0; the robots'
# other links are visual only, which keeps the contact count small and removes self-collision that
# the real robots avoid in their controllers.
CONTACT_BIT = 1
VISUAL_ONLY = dict(contype=0, conaffinity=0)


@dataclasses.dataclass(frozen=True)
class Link:
    """One revolute link: the body `name` carrying joint `joint` (or no joint when `joint` is None).

    pos:   body origin in the parent body's frame (m).
    quat:  body orientation in the parent frame (w, x, y, z).
    axis:  joint axis in the body frame.
    range: joint limits (rad).
    effort: torque limit (N m), applied as the actuator's force range.
    mass:  link mass (kg); inertia comes from the link's primitive geoms.
    """

    name: str
    joint: str | None
    pos: tuple[float, float, float]
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    range: tuple[float, float] = (0.0, 0.0)
    effort: float = 0.0
    mass: float = 0.1
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


def mirror_link(link: Link, *, left: str, right: str, flip_axis_y: bool = False) -> Link:
    """Mirror a left link through the x-z plane into its right twin.

    Positions flip y. A rotation about x or z changes sense under the mirror, so the range of an
    x- or z-axis joint is negated and swapped; a y-axis joint keeps its range, and its axis is
    flipped only where the robot's description says so (`flip_axis_y`).
    """
    x, y, z = link.pos
    w, qx, qy, qz = link.quat
    ax = np.asarray(link.axis, dtype=float)
    lo, hi = link.range
    is_y_axis = abs(ax[1]) > 0.5
    if is_y_axis:
        new_axis = tuple(-ax) if flip_axis_y else tuple(ax)
        new_range = (lo, hi)
        if flip_axis_y:
            # A flipped axis with the same physical motion limits negates the range.
            new_range = (-hi, -lo)
    else:
        new_axis = tuple(ax)
        new_range = (-hi, -lo)
    return dataclasses.replace(
        link,
        name=link.name.replace(left, right),
        joint=None if link.joint is None else link.joint.replace(left, right),
        pos=(x, -y, z),
        quat=(w, -qx, qy, -qz),
        axis=tuple(float(a) + 0.0 for a in new_axis),
        range=new_range,
    )


def add_link(parent: mujoco.MjsBody, link: Link, *, armature: float, damping: float,
             frictionloss: float = 0.0, gravcomp: bool = True) -> mujoco.MjsBody:
    """Add `link` under `parent` with its hinge joint. Returns the new body."""
    body = parent.add_body(name=link.name, pos=list(link.pos), quat=list(link.quat))
    # Gravity compensation stands in for the feed-forward term of the real robots' joint
    # controllers; without it, position actuators sag under the arms' own weight.
    body.gravcomp = 1.0 if gravcomp else 0.0
    if link.joint is not None:
        body.add_joint(name=link.joint, type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(link.axis),
                       range=list(link.range), limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                       armature=armature, damping=damping, frictionloss=frictionloss)
    return body


def add_capsule(body: mujoco.MjsBody, start: Sequence[float], end: Sequence[float], radius: float,
                mass: float, rgba: Sequence[float], collide: bool = False) -> mujoco.MjsGeom:
    """A capsule from `start` to `end` (body frame, m) carrying `mass` (kg)."""
    start = np.asarray(start, float)
    end = np.asarray(end, float)
    if np.linalg.norm(end - start) < 1e-4:
        geom = body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0],
                             pos=list(start), mass=mass, rgba=list(rgba))
    else:
        geom = body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[radius, 0, 0],
                             fromto=list(start) + list(end), mass=mass, rgba=list(rgba))
    if not collide:
        geom.contype, geom.conaffinity = 0, 0
    return geom


@dataclasses.dataclass(frozen=True)
class GripperSpec:
    """A two-finger parallel gripper driven by one grasp command g in [0, 1].

    Each finger is a slide joint whose position q is the half-gap between the pads (m): the pads
    touch at q = 0. The command maps to q = (1 - g) q_open + g q_close, the paper's interpolation.
    `force` is the squeezing force limit of each finger (N).
    """

    q_open: float
    q_close: float
    force: float
    kp: float
    finger_length: float = 0.05
    pad_width: float = 0.024
    pad_thickness: float = 0.012
    friction: float = 1.5
    palm_depth: float = 0.02  # half-length of the palm box along the approach (m)

    @property
    def palm_half(self) -> tuple[float, float, float]:
        """Half-sizes of the palm box (m) along (approach, side, closing)."""
        return (self.palm_depth, 1.2 * self.pad_width, self.q_open + self.pad_thickness)

    @property
    def site_ahead_of_palm(self) -> float:
        """Distance (m) along the approach from the palm's centre to the grasp site (the pads' centre)."""
        return self.palm_depth + self.finger_length / 2

    def joint_target(self, grasp: np.ndarray) -> np.ndarray:
        g = np.minimum(np.maximum(grasp, 0.0), 1.0)  # np.clip's dispatch costs more than the clipping
        return (1.0 - g) * self.q_open + g * self.q_close


def add_parallel_gripper(body: mujoco.MjsBody, prefix: str, gripper: GripperSpec, *,
                         origin: Sequence[float], approach: Sequence[float],
                         closing: Sequence[float], rgba: Sequence[float]) -> tuple[list[str], str]:
    """Attach a palm and two fingers to `body`.

    origin:   palm centre in the body frame (m).
    approach: unit vector from the palm toward the fingertips (body frame).
    closing:  unit vector along which the fingers open (body frame); the first finger opens along
              +closing, the second along -closing.
    Returns the two finger joint names and the grasp site name (between the pads).
    """
    origin = np.asarray(origin, float)
    approach = np.asarray(approach, float)
    closing = np.asarray(closing, float)
    side = np.cross(closing, approach)  # right-handed (approach, side, closing)
    palm_half = list(gripper.palm_half)
    # Palm box axes: approach, side, closing.
    rot = np.stack([approach, side, closing], axis=1)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.flatten())
    palm = body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=palm_half, pos=list(origin),
                         quat=list(quat), mass=0.15, rgba=list(rgba))
    palm.contype, palm.conaffinity = CONTACT_BIT, CONTACT_BIT
    joints = []
    finger_centre = origin + approach * gripper.site_ahead_of_palm
    for sign, tag in ((1.0, "a"), (-1.0, "b")):
        finger = body.add_body(name=f"{prefix}finger_{tag}", pos=list(finger_centre), quat=list(quat))
        finger.gravcomp = 1.0
        jname = f"{prefix}finger_{tag}"
        # In the finger frame the axes are (approach, side, closing); the finger slides along
        # sign * closing, its pad's inner face sitting at the joint position q.
        finger.add_joint(name=jname, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, sign],
                         range=[min(gripper.q_close, 0.0), gripper.q_open],
                         limited=mujoco.mjtLimited.mjLIMITED_TRUE, armature=0.05, damping=2.0)
        pad = finger.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX,
                              size=[gripper.finger_length / 2, gripper.pad_width / 2,
                                    gripper.pad_thickness / 2],
                              pos=[0, 0, sign * gripper.pad_thickness / 2], mass=0.05,
                              rgba=[0.15, 0.15, 0.15, 1])
        pad.contype, pad.conaffinity = CONTACT_BIT, CONTACT_BIT
        # Sliding friction only (condim 3): a box pad on a flat face makes a patch of up to four
        # contacts, whose spread resists twisting in the grip; the torsional term (condim 4)
        # adds a constraint row per contact, costs physics time and changes no expert's result
        # (benchmarks/RESULTS.md).
        pad.condim = 3
        pad.friction = [gripper.friction, 0.01, 0.001]
        pad.priority = 1
        joints.append(jname)
    site = f"{prefix}grasp"
    body.add_site(name=site, pos=list(finger_centre), quat=list(quat), size=[0.01, 0, 0],
                  rgba=[1, 0, 0, 0.0])
    return joints, site


def add_position_actuator(spec: mujoco.MjSpec, joint: str, *, kp: float, force: float,
                          ctrlrange: Sequence[float], timeconst: float = -1.0,
                          dampratio: float = 1.0) -> None:
    """A position actuator on `joint`; `timeconst` > 0 adds a first-order (EMA) command filter."""
    act = spec.add_actuator(name=joint, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_position(kp=kp, dampratio=dampratio, timeconst=timeconst)
    act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.forcerange = [-force, force]
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.ctrlrange = list(ctrlrange)


def ema_time_constant(alpha: float, tick: float) -> float:
    """Time constant (s) of the paper's EMA S_t = a x_t + (1 - a) S_{t-1} run every `tick` seconds.

    The discrete filter decays by (1 - a) per tick, i.e. exp(-tick / tau) = 1 - a. MuJoCo's
    `filterexact` actuator dynamics integrate d act/dt = (ctrl - act) / tau exactly, so with this
    tau the smoothing is the paper's at any physics time step.
    """
    return -tick / float(np.log1p(-alpha))
