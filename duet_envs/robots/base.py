"""Shared pieces of the robot models: a kinematic link table, capsule links, parallel grippers.

Both robots are built with `mujoco.MjSpec` from tables of joint origins, axes, limits and masses
taken from their public descriptions (see `duet_envs.robots.g1` and `duet_envs.robots.vega1` for
the sources). The right side of each robot is the left side mirrored through the robot's
x-z plane, computed here rather than copied, so the two sides cannot drift apart.

Frames: every position is in metres in the parent body's frame; quaternions are (w, x, y, z).

Contacts: every robot geom with volume collides with the world (tables, props, boards, bins, the
floor) and with the other robot, through MuJoCo's contact bitmasks (a pair of geoms collides
when (contype1 & conaffinity2) or (contype2 & conaffinity1) is nonzero):

    world geoms   contype 1  conaffinity 1      (MuJoCo's default: the scenes set nothing)
    G1's geoms    contype 2  conaffinity 1|4=5  (`G1_CONTACT`)
    Vega1's geoms contype 4  conaffinity 1|2=3  (`VEGA1_CONTACT`)

so robot-world and G1-Vega1 pairs collide, and G1-G1 and Vega1-Vega1 pairs never do: there is no
self-collision, hands included (a palm does not catch its own forearm). Self-collision stays off
because the real robots' controllers keep their own links apart (the paper's policies never rely
on a link resting against another of the same robot), and because it would add many near-
permanent contacts between neighbouring links (the contact count, hence the physics cost) and
make IK, which knows nothing of collisions, fight contacts its targets cannot see.
G1's legs and pelvis hang rigidly from its mocap pelvis: MuJoCo treats geoms on a mocap body
(and its jointless children) as static and never collides two static geoms, so they cost nothing
against the tables and the floor; they still meet free objects and Vega1.
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import mujoco
import numpy as np

# Contact bitmasks (see the module docstring). CONTACT_BIT is the world's bit: tables and props
# carry MuJoCo's default contype = conaffinity = 1.
CONTACT_BIT = 1
G1_BIT = 2
VEGA1_BIT = 4
VISUAL_ONLY = dict(contype=0, conaffinity=0)


@dataclasses.dataclass(frozen=True)
class ContactBits:
    """A geom's contact bitmasks (MuJoCo's contype and conaffinity)."""

    contype: int
    conaffinity: int

    def apply(self, geom: mujoco.MjsGeom) -> mujoco.MjsGeom:
        geom.contype, geom.conaffinity = self.contype, self.conaffinity
        return geom

    def collides_with(self, other: "ContactBits") -> bool:
        return bool((self.contype & other.conaffinity) or (other.contype & self.conaffinity))


WORLD_CONTACT = ContactBits(CONTACT_BIT, CONTACT_BIT)  # tables, props, the people's grips
G1_CONTACT = ContactBits(G1_BIT, CONTACT_BIT | VEGA1_BIT)
VEGA1_CONTACT = ContactBits(VEGA1_BIT, CONTACT_BIT | G1_BIT)
NO_CONTACT = ContactBits(0, 0)
# Geom group of collision-only geoms (not drawn: the renderers show groups 0-2).
COLLISION_GROUP = 3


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
                mass: float, rgba: Sequence[float], contact: ContactBits = NO_CONTACT) -> mujoco.MjsGeom:
    """A capsule from `start` to `end` (body frame, m) carrying `mass` (kg), with the contact
    bitmasks `contact` (the robot's; `NO_CONTACT` for a visual-only capsule)."""
    start = np.asarray(start, float)
    end = np.asarray(end, float)
    if np.linalg.norm(end - start) < 1e-4:
        geom = body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0],
                             pos=list(start), mass=mass, rgba=list(rgba))
    else:
        geom = body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[radius, 0, 0],
                             fromto=list(start) + list(end), mass=mass, rgba=list(rgba))
    return contact.apply(geom)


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
                         closing: Sequence[float], rgba: Sequence[float],
                         contact: ContactBits = WORLD_CONTACT) -> tuple[list[str], str]:
    """Attach a palm and two fingers to `body`.

    contact:  the palm's and pads' contact bitmasks: the robot's own (`G1_CONTACT`,
              `VEGA1_CONTACT`), so that a hand never collides with its own arm; the default, the
              world's bits, is for the simulated people's grips (duet_envs.human.sim.body).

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
    contact.apply(palm)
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
        contact.apply(pad)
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
