"""A simulated human demonstrator: kinematic skeleton, the 70 mhr70 keypoints, a closed body mesh.

The body is an adult of 1.75 m (mid-hip 0.92 m, shoulders 0.36 m apart, arm 0.29 + 0.26 m, leg
0.43 + 0.42 m), taller and longer-armed than G1 (1.32 m, 0.38 m shoulder to wrist) and built
unlike Vega1 (a torso on a wheeled base): the human-to-robot gap the paper's pose space bridges.

Frames. The person frame has its origin on the floor under the mid-hip, x forward, y left, z up;
a `Posture` places it in the world by (x, y, yaw) and bends it: `drop` lowers the pelvis by
bending the knees (feet stay on the floor), `lean` pitches the torso forward about the hips,
`head_pitch` tilts the head down. Each hand is a pose in the world (its grasp site: the point
between its finger pads, axes approach / side / closing as the robots' grasp sites), and the arm
reaches it by analytic two-link IK (shoulder -> elbow -> wrist, the elbow in the plane of a fixed
pole direction, down, out and back). The legs use the same IK (knee forward).

Mesh. Every segment carries one closed triangle mesh: a capsule or ellipsoid, tessellated with a
vertex spacing of `MESH_SPACING` (m). The same vertices are the estimator's `pred_vertices` and the
geometry the cameras render (MuJoCo mesh geoms, visual only), so that a noise-free estimate is
consistent with the rendered depth. The spacing is finer than SAM 3D Body's 18439-vertex mesh:
the paper's z-buffer keeps the nearest *vertex* per pixel, and where the mesh is sparser than the
pixels a back-face vertex can be the only one landing on a pixel; this bias of the method is
measured in benchmarks/human_accuracy.py rather than hidden.

Hands. Each hand is a mocap body (its skin) with a two-finger parallel grip (the robots' gripper,
duet_envs.robots.base.add_parallel_gripper) on a free body welded to it, whose palm and pads
collide: a grasp holds by friction, through real contacts, as a robot's does. The grip's geoms are in geom group
`GRIP_GROUP`, which the cameras do not draw (they see the hand's skin mesh instead). Every other
segment is visual only: the people's plans keep their bodies clear of the props, and the task's
predicates look only at hands and objects.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from duet_envs.tasks.motion import rot_y, rot_z
from duet_envs.human.mhr70 import (ACROMION, ANKLE, CUBITAL_FOSSA, ELBOW, FOOT_FIRST, HAND_FIRST,  # noqa: F401
                                    HIP, KNEE, LEFT_EAR, LEFT_EYE, N_MHR70, NECK, NOSE, OLECRANON,
                                    RIGHT_EAR, RIGHT_EYE, SHOULDER, WRIST)
from duet_envs.robots.base import (
    CONTACT_BIT,
    GripperSpec,
    add_parallel_gripper,
    add_position_actuator,
)

# --- proportions (m) ---------------------------------------------------------------------------
HIP_HEIGHT = 0.92         # mid-hip above the floor, standing
HIP_HALF_WIDTH = 0.09
SPINE = 0.52              # mid-hip to neck along the torso
SHOULDER_DROP = 0.04      # shoulder joints below the neck
SHOULDER_HALF_WIDTH = 0.18
UPPER_ARM = 0.29
FOREARM = 0.26
WRIST_TO_PALM = 0.05      # wrist to the palm's centre along the approach
THIGH = 0.43
SHIN = 0.42
ANKLE_HEIGHT = 0.08
FOOT_HALF_WIDTH = 0.10    # ankles this far either side of the mid-hip line
HEAD_ABOVE_NECK = 0.13    # head centre above the neck along the torso
MESH_SPACING = 0.006      # m between neighbouring mesh vertices

GRIP = GripperSpec(q_open=0.04, q_close=0.0, force=25.0, kp=2500.0)
GRIP_GROUP = 3
SIDES = ("left", "right")
SKIN = (0.86, 0.68, 0.56, 1.0)
TROUSERS = (0.2, 0.22, 0.3, 1.0)
SHIRT = {"g1": (0.2, 0.45, 0.8, 1.0), "vega1": (0.8, 0.3, 0.25, 1.0)}



def two_link(root: np.ndarray, goal: np.ndarray, l1: float, l2: float, pole: np.ndarray):
    """Analytic two-link IK: the middle joint (elbow, knee) for a chain root -> goal of lengths
    l1, l2, bent toward `pole` (a world direction). Returns (middle joint, reached goal): the goal
    is pulled onto the reachable shell when it lies out of reach."""
    d_vec = goal - root
    dist = float(np.linalg.norm(d_vec))
    u = d_vec / max(dist, 1e-9)
    d = float(np.clip(dist, abs(l1 - l2) + 1e-6, l1 + l2 - 1e-6))
    along = (l1 * l1 - l2 * l2 + d * d) / (2 * d)
    radius = np.sqrt(max(l1 * l1 - along * along, 0.0))
    perp = pole - np.dot(pole, u) * u
    n = np.linalg.norm(perp)
    perp = perp / n if n > 1e-9 else np.cross(u, [0.0, 0.0, 1.0]) / max(np.linalg.norm(np.cross(u, [0, 0, 1.0])), 1e-9)
    return root + along * u + radius * perp, root + d * u


@dataclasses.dataclass
class Posture:
    """One instant of a person. x, y (m, world), yaw (rad); drop (m), lean, head_pitch (rad);
    hands: per side, the grasp site's world position (3,) and rotation (3, 3) whose columns are
    (approach, side, closing); grip: per side, the grip command 0 open .. 1 closed."""

    x: float
    y: float
    yaw: float
    hands: dict[str, tuple[np.ndarray, np.ndarray]]
    drop: float = 0.0
    lean: float = 0.0
    head_pitch: float = 0.3
    grip: dict[str, float] = dataclasses.field(default_factory=lambda: {"left": 0.0, "right": 0.0})


def rest_hands(x: float, y: float, yaw: float, drop: float = 0.0, lean: float = 0.0):
    """Hands hanging beside the thighs: a relaxed standing posture's grasp-site targets (the
    approach points at the floor, the fingers close front to back)."""
    base = np.array([x, y, 0.0])
    rot = rot_z(yaw)
    # Columns (approach, side, closing), right-handed: side = closing x approach.
    hand_rot = rot @ np.column_stack([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    hands = {}
    for side, sign in (("left", 1.0), ("right", -1.0)):
        site = base + rot @ np.array([0.05 + 0.45 * np.sin(lean), sign * 0.25, HIP_HEIGHT - drop - 0.15])
        hands[side] = (site, hand_rot)
    return hands


@dataclasses.dataclass
class Skeleton:
    """The joints and segment frames of one posture (world, m)."""

    joints: dict[str, np.ndarray]
    frames: dict[str, tuple[np.ndarray, np.ndarray]]  # segment -> (origin, rotation)
    keypoints: np.ndarray                               # (70, 3) mhr70
    reach_error: float                                  # m: how far a hand target lay out of reach


def forward(posture: Posture) -> Skeleton:
    """The skeleton, segment frames and mhr70 keypoints of a posture."""
    base = np.array([posture.x, posture.y, 0.0])
    r_yaw = rot_z(posture.yaw)
    r_torso = r_yaw @ rot_y(posture.lean)
    r_head = r_torso @ rot_y(posture.head_pitch)
    fwd, left = r_yaw[:, 0], r_yaw[:, 1]
    j: dict[str, np.ndarray] = {}
    frames: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    pelvis = base + np.array([0.0, 0.0, HIP_HEIGHT - posture.drop])
    j["pelvis"] = pelvis
    j["neck"] = pelvis + r_torso @ np.array([0.0, 0.0, SPINE])
    j["head"] = j["neck"] + r_torso @ np.array([0.0, 0.0, HEAD_ABOVE_NECK])
    frames["pelvis"] = (pelvis, r_yaw)
    frames["torso"] = (pelvis, r_torso)
    frames["head"] = (j["head"], r_head)
    reach_error = 0.0
    kp = np.zeros((N_MHR70, 3))
    for side, sign in (("left", 1.0), ("right", -1.0)):
        hip = pelvis + r_yaw @ np.array([0.0, sign * HIP_HALF_WIDTH, 0.0])
        ankle = base + r_yaw @ np.array([0.0, sign * FOOT_HALF_WIDTH, ANKLE_HEIGHT])
        knee, ankle = two_link(hip, ankle, THIGH, SHIN, fwd)
        shoulder = pelvis + r_torso @ np.array([0.0, sign * SHOULDER_HALF_WIDTH, SPINE - SHOULDER_DROP])
        site, rot = posture.hands[side]
        palm = site - rot[:, 0] * GRIP.site_ahead_of_palm
        wrist_goal = palm - rot[:, 0] * WRIST_TO_PALM
        pole = -0.4 * fwd + 0.5 * sign * left - np.array([0.0, 0.0, 1.0])
        elbow, wrist = two_link(shoulder, wrist_goal, UPPER_ARM, FOREARM, pole)
        reach_error = max(reach_error, float(np.linalg.norm(wrist - wrist_goal)))
        j.update({f"{side}_hip": hip, f"{side}_knee": knee, f"{side}_ankle": ankle, f"{side}_shoulder": shoulder,
                  f"{side}_elbow": elbow, f"{side}_wrist": wrist})
        frames[f"{side}_thigh"] = (hip, _bone_frame(hip, knee, fwd))
        frames[f"{side}_shin"] = (knee, _bone_frame(knee, ankle, fwd))
        frames[f"{side}_foot"] = (ankle, r_yaw)
        frames[f"{side}_upper_arm"] = (shoulder, _bone_frame(shoulder, elbow, fwd))
        frames[f"{side}_forearm"] = (elbow, _bone_frame(elbow, wrist, fwd))
        # The hand is placed by its target (the contacts happen there); the wrist keypoint is
        # where the arm reached, equal to the target's wrist whenever it is in reach.
        frames[f"{side}_hand"] = (palm, rot)
        kp[SHOULDER[side]], kp[ELBOW[side]], kp[HIP[side]] = shoulder, elbow, hip
        kp[KNEE[side]], kp[ANKLE[side]], kp[WRIST[side]] = knee, ankle, wrist
        back = (elbow - shoulder) / UPPER_ARM + (elbow - wrist) / FOREARM
        back /= max(np.linalg.norm(back), 1e-9)
        kp[OLECRANON[side]] = elbow + 0.03 * back
        kp[CUBITAL_FOSSA[side]] = elbow - 0.03 * back
        kp[ACROMION[side]] = shoulder + r_torso @ np.array([0.0, sign * 0.02, 0.04])
        inward = -sign * left
        f0 = FOOT_FIRST[side]
        kp[f0] = ankle + 0.19 * fwd + 0.02 * inward - np.array([0, 0, ANKLE_HEIGHT - 0.02])
        kp[f0 + 1] = ankle + 0.15 * fwd - 0.04 * inward - np.array([0, 0, ANKLE_HEIGHT - 0.02])
        kp[f0 + 2] = ankle - 0.06 * fwd - np.array([0, 0, ANKLE_HEIGHT - 0.02])
        kp[HAND_FIRST[side]:HAND_FIRST[side] + 20] = _hand_points(palm, rot, sign)
    head = j["head"]
    kp[NOSE] = head + r_head @ np.array([0.10, 0.0, -0.01])
    kp[LEFT_EYE] = head + r_head @ np.array([0.085, 0.032, 0.03])
    kp[RIGHT_EYE] = head + r_head @ np.array([0.085, -0.032, 0.03])
    kp[LEFT_EAR] = head + r_head @ np.array([0.0, 0.078, 0.0])
    kp[RIGHT_EAR] = head + r_head @ np.array([0.0, -0.078, 0.0])
    kp[NECK] = j["neck"]
    return Skeleton(j, frames, kp, reach_error)


def _bone_frame(start: np.ndarray, end: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """A rotation whose z axis runs along the bone and whose x axis is as close to `forward` as
    the bone allows."""
    z = end - start
    z = z / max(np.linalg.norm(z), 1e-9)
    x = forward - np.dot(forward, z) * z
    if np.linalg.norm(x) < 1e-6:
        x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _hand_points(palm: np.ndarray, rot: np.ndarray, sign: float) -> np.ndarray:
    """(20, 3) mhr70 hand points (thumb, index, middle, ring, pinky; each tip, first, second,
    third joint) of a hand curled around its grasp site: fingers on the +closing side, the thumb
    on the -closing side, both reaching along the approach."""
    a, s, c = rot[:, 0], rot[:, 1], rot[:, 2]
    out = []
    thumb_base = palm - 0.015 * a + sign * 0.03 * s - 0.02 * c
    thumb = [thumb_base + 0.09 * a - 0.01 * c, thumb_base + 0.065 * a - 0.012 * c,
             thumb_base + 0.035 * a - 0.01 * c, thumb_base]
    out.extend(thumb)
    for offset, length in ((0.03, 0.085), (0.01, 0.095), (-0.01, 0.09), (-0.03, 0.07)):
        knuckle = palm + 0.035 * a + sign * offset * s + 0.012 * c
        out.extend([knuckle + length * a + 0.005 * c, knuckle + 0.72 * length * a + 0.008 * c,
                     knuckle + 0.42 * length * a + 0.008 * c, knuckle])
    return np.array(out)


# --- mesh ---------------------------------------------------------------------------------------
def capsule_mesh(half_length: float, radius: float, scale: tuple[float, float] = (1.0, 1.0),
                 spacing: float = MESH_SPACING) -> tuple[np.ndarray, np.ndarray]:
    """A closed capsule along z (centre at the origin; half_length of the cylinder, 0 for an
    ellipsoid), its cross-section scaled by `scale` in x and y. Returns (V, 3) vertices and
    (F, 3) faces, counter-clockwise seen from outside."""
    rx, ry = radius * scale[0], radius * scale[1]
    n_around = max(8, int(np.ceil(2 * np.pi * max(rx, ry) / spacing)))
    n_cap = max(3, int(np.ceil(0.5 * np.pi * radius / spacing)))
    n_cyl = max(1, int(np.ceil(2 * half_length / spacing))) if half_length > 0 else 0
    rings = []  # (z, ring radius factor)
    for i in range(1, n_cap + 1):
        phi = 0.5 * np.pi * i / n_cap
        rings.append((-half_length - radius * np.cos(phi), np.sin(phi)))
    for i in range(1, n_cyl):
        rings.append((-half_length + 2 * half_length * i / n_cyl, 1.0))
    if half_length > 0:
        rings.append((half_length, 1.0))
    for i in range(n_cap - 1, 0, -1):
        phi = 0.5 * np.pi * i / n_cap
        rings.append((half_length + radius * np.cos(phi), np.sin(phi)))
    theta = 2 * np.pi * np.arange(n_around) / n_around
    verts = [np.array([[0.0, 0.0, -half_length - radius]])]
    for z, f in rings:
        verts.append(np.stack([rx * f * np.cos(theta), ry * f * np.sin(theta), np.full(n_around, z)], axis=1))
    verts.append(np.array([[0.0, 0.0, half_length + radius]]))
    verts = np.concatenate(verts)
    faces = []
    k = np.arange(n_around)
    k1 = (k + 1) % n_around
    first = 1
    faces.append(np.stack([np.zeros(n_around, int), first + k1, first + k], axis=1))
    for r in range(len(rings) - 1):
        a0, b0 = first + r * n_around, first + (r + 1) * n_around
        faces.append(np.stack([a0 + k, a0 + k1, b0 + k1], axis=1))
        faces.append(np.stack([a0 + k, b0 + k1, b0 + k], axis=1))
    top = len(verts) - 1
    last = first + (len(rings) - 1) * n_around
    faces.append(np.stack([np.full(n_around, top), last + k, last + k1], axis=1))
    return verts, np.concatenate(faces).astype(np.int64)


def _segment_shapes() -> dict[str, list[tuple[np.ndarray, np.ndarray, tuple]]]:
    """Per segment, its meshes in the segment frame, with colours: (vertices, faces, rgba)."""
    def capsule(start, end, radius, scale=(1.0, 1.0), rgba=SKIN, roll=0.0):
        start, end = np.asarray(start, float), np.asarray(end, float)
        axis = end - start
        length = float(np.linalg.norm(axis))
        v, f = capsule_mesh(length / 2, radius, scale)
        z = axis / length
        x = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = x - np.dot(x, z) * z
        x /= np.linalg.norm(x)
        rot = np.column_stack([x, np.cross(z, x), z]) @ rot_z(roll)
        return (v @ rot.T + (start + end) / 2, f)

    shapes: dict[str, list] = {
        "pelvis": [(*capsule([0, -0.085, -0.02], [0, 0.085, -0.02], 0.11, (0.75, 1.0)), "trousers")],
        "torso": [(*capsule([0, 0, 0.1], [0, 0, SPINE - 0.09], 0.15, (0.65, 1.0)), "shirt"),
                  (*capsule([0, 0, SPINE - 0.06], [0, 0, SPINE + 0.05], 0.05), "skin")],
        "head": [(*capsule([0, 0, -0.02], [0, 0, 0.02], 0.092, (1.0, 0.85)), "skin")],
    }
    for side in SIDES:
        shapes[f"{side}_thigh"] = [(*capsule([0, 0, 0], [0, 0, THIGH], 0.07), "trousers")]
        shapes[f"{side}_shin"] = [(*capsule([0, 0, 0], [0, 0, SHIN], 0.052), "trousers")]
        shapes[f"{side}_foot"] = [(*capsule([-0.05, 0, -0.045], [0.17, 0, -0.045], 0.04, (1.0, 0.9)), "trousers")]
        shapes[f"{side}_upper_arm"] = [(*capsule([0, 0, 0], [0, 0, UPPER_ARM], 0.047), "shirt")]
        shapes[f"{side}_forearm"] = [(*capsule([0, 0, 0], [0, 0, FOREARM], 0.038), "skin")]
        # The palm and curled fingers around the grasp site: a flat ellipsoid, palm to fingertips.
        shapes[f"{side}_hand"] = [(*capsule([-0.045, 0, 0.0], [0.055, 0, 0.0], 0.028, (1.0, 0.55)), "skin")]
    return shapes


SEGMENTS = ("pelvis", "torso", "head") + tuple(f"{s}_{p}" for s in SIDES
                                               for p in ("thigh", "shin", "foot", "upper_arm", "forearm", "hand"))


class BodyMesh:
    """The closed body mesh of one person: per-segment local vertices, all faces, and the world
    vertices of a skeleton."""

    def __init__(self):
        shapes = _segment_shapes()
        self.parts = []  # (segment, local vertices, faces, colour name)
        self.segment_of_vertex = []
        locals_, faces, offset = [], [], 0
        for segment in SEGMENTS:
            for verts, f, colour in shapes[segment]:
                self.parts.append((segment, verts, f, colour))
                locals_.append(verts)
                faces.append(f + offset)
                offset += len(verts)
        self.faces = np.concatenate(faces)
        self._local = locals_
        self._segments = [p[0] for p in self.parts]

    @property
    def n_vertices(self) -> int:
        return sum(len(v) for v in self._local)

    def vertices(self, skeleton: Skeleton) -> np.ndarray:
        """(V, 3) world vertices of the mesh for a skeleton."""
        out = []
        for segment, local in zip(self._segments, self._local):
            origin, rot = skeleton.frames[segment]
            out.append(local @ rot.T + origin)
        return np.concatenate(out)


def build_person(role: str, mesh: BodyMesh, finger_names: tuple[tuple[str, str], ...]) -> mujoco.MjSpec:
    """An MjSpec of one person: a mocap body per segment carrying its mesh (visual only), hands
    with a colliding parallel grip whose finger bodies (and joints and actuators) are named
    `finger_names` (the robot's, so that the tasks' contact queries find them), a head camera
    `head_camera` (x right, y up, looking along -z: forward and 20 degrees down)."""
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    colours = {"skin": SKIN, "shirt": SHIRT[role], "trousers": TROUSERS}
    bodies = {}
    for segment in SEGMENTS:
        body = spec.worldbody.add_body(name=segment, mocap=True)
        bodies[segment] = body
    for i, (segment, verts, faces, colour) in enumerate(mesh.parts):
        name = f"{segment}_mesh{i}"
        m = spec.add_mesh(name=name)
        m.uservert = verts.ravel().tolist()
        m.userface = faces.ravel().tolist()
        g = bodies[segment].add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name, rgba=list(colours[colour]))
        g.contype, g.conaffinity = 0, 0
    # Head camera between the eyes, looking forward and 20 degrees down (the head itself tilts
    # down while working). MuJoCo cameras look
    # along their -z axis with x to the image's right and y up.
    pitch = np.radians(20.0)
    look = np.array([np.cos(pitch), 0.0, -np.sin(pitch)])
    right = np.array([0.0, -1.0, 0.0])
    up = np.cross(-look, right)
    bodies["head"].add_camera(name="head_camera", pos=[0.095, 0.0, 0.03], fovy=58.0,
                              xyaxes=list(right) + list(up))
    for hand, side in enumerate(SIDES):
        # The grip is a free body welded to the hand's mocap target: mocap bodies move without a
        # velocity, so contacts with them carry no friction; a welded dynamic body does (the
        # pads then lift what they pinch). The skin mesh stays on the target (what is rendered
        # and estimated is the planned hand); the grip follows it within a millimetre or so.
        grip = spec.worldbody.add_body(name=f"{side}_grip")
        grip.gravcomp = 1.0
        grip.add_freejoint(name=f"{side}_grip")
        prefix = finger_names[hand][0].rsplit("finger_", 1)[0]
        joints, _ = add_parallel_gripper(grip, prefix, GRIP, origin=(0.0, 0.0, 0.0), approach=(1.0, 0.0, 0.0),
                                         closing=(0.0, 0.0, 1.0), rgba=SKIN)
        for g in _geoms_under(grip):
            g.group = GRIP_GROUP
            g.contype, g.conaffinity = CONTACT_BIT, CONTACT_BIT
        for jn in joints:
            add_position_actuator(spec, jn, kp=GRIP.kp, force=GRIP.force, ctrlrange=(min(GRIP.q_close, 0.0), GRIP.q_open))
        weld = spec.add_equality(name=f"{side}_grip_weld", type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY,
                                 name1=f"{side}_hand", name2=f"{side}_grip")
        weld.data = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        weld.solref = [0.02, 1.0]  # as stiff as the 10 ms physics step allows (2 steps)
    return spec


def _geoms_under(body: mujoco.MjsBody):
    out = []
    stack = [body]
    while stack:
        b = stack.pop()
        g = b.first_geom()
        while g is not None:
            if g.type != mujoco.mjtGeom.mjGEOM_MESH:
                out.append(g)
            g = b.next_geom(g)
        c = b.first_body()
        while c is not None:
            stack.append(c)
            c = b.next_body(c)
    return out
