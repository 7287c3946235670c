"""T2 Box Organization: G1 clears a workspace region; Vega1 brings a box and sets it down there.

Agents: G1 stands at the table's -x side, Vega1 starts beside a low stand off the table's -y side,
facing -x. G1 sweeps its object (a white box with a black band) sideways out of a taped workspace
region on the table while Vega1 picks the box off the stand with both grippers, carries it over
and sets it down at its perception boundary: against the region's -x edge (the boundary line), a
little past it. G1 then nudges the box back inside. The paper's focus: collaborative vision and
long-horizon execution.

Clip length: 60 s (600 steps at 10 Hz), the paper's robot clip length for T2.

Milestones (paper, "Detail Evaluation Metrics"), 0.5 points each:
- `clear_and_secure`: G1's object lies on the table entirely outside the workspace region, G1 having
  cleared it (see Collaboration), and Vega1 holds the box: at least one of its hands pinches it
  (both finger pads touching) and the box is lifted off its stand (not touching it, its lowest
  point above the stand's top).
- `in_bound_placement`: the box rests on the table (touching the table top, slower than
  SETTLED_SPEED), entirely inside the workspace region (every corner of every box geom, tabs
  included), and Vega1 has let go (no Vega1 geom touches it). Whoever put it there, a recovery by
  G1 counts.
"Entirely outside" means every corner of the object lies beyond one edge of the region.

Collaboration: the paper scores "G1 clears the workspace while Vega1 successfully secures the box",
and so does this task: the object counts as cleared only if G1 cleared it. Until the first control
step at which the object lies outside the region, no Vega1 geom and no box geom may touch the
object, and none may touch G1 (`vega1_interfered`, watched after every physics step, so a touch
that comes and goes within a 0.1 s step is seen); after it Vega1 may touch anything. Once Vega1 has
interfered the object can no longer count as cleared, and as the milestones are sequential the
episode scores nothing. Why a rule of attribution and not reach: Vega1 sets the box down where the
object stood, so it reaches the object's place by construction, and with its torso leaning it
reaches about 0.8 m over a table; any object it can reach it can push out with a hand, or with the
box it carries (`duet_policies.solo.box_organization.BoxBulldozer` did on most seeds before this
rule). The only bodies in the scene that move are the two robots, the box and the object, so
without touching the object or G1 Vega1 cannot move it. G1 alone never secures the box: the stand
stands off the table's -y side, about 0.9 m from G1's pelvis, out of its arms' reach (G1's pelvis
is held in place).

Variant `Duet/BoxOrganization-OOD-v0` (the paper's generalisation test): the box is a black foam
box, 0.35 kg instead of 0.7 kg (its shell 0.25 kg instead of 0.6 kg), sliding friction 1.2
instead of 0.8; G1's object is green and black, 0.35 kg instead of 0.25 kg, sliding friction 1.1
instead of 0.8. Scene layout and milestones are unchanged.

Scene: assets/scenes/box_organization.xml (table top 0.76 m high, x -0.31 .. 0.25,
y -0.45 .. 0.45; workspace region x -0.10 .. 0.20, y -0.18 .. 0.18, outlined in tape; box
0.16 x 0.24 x 0.12 m on a stand whose top is 0.60 m high; object 0.06 x 0.06 x 0.08 m).
Simulation choices:
- The box carries two handle tabs on the face toward Vega1 (4.5 cm deep, 4 cm wide, 2 cm thick,
  8 cm above its bottom). Vega1's grippers close on them with a finger above and a finger below,
  the way Board Tilting grips the board's overhanging end. Tabs on that face (rather than on the
  box's sides) let Vega1 set the box down 0.1 m farther from its base, at the line, with its
  chassis only just under the table; at 8 cm up they keep the grippers' palms (10 cm tall) clear of
  the table when the box stands on it. They are 2 cm thick so that the fingers, position-servoed
  toward touching pads, squeeze with their full 25 N (a 1.2 cm tab gets 15 N): the grip holds the
  box's weight and its pitching torque of about 0.65 N m (its centre of mass is 0.1 m beyond the
  tabs).
- The stand's top is 2 cm longer and 4 cm narrower than the box's bottom, so that no edges of
  the two faces coincide (a degenerate box-box contact: the box would jump).
- G1's hands push: the sweep uses the side of one palm, the nudge the closed fingertips of both
  hands, one either side of the box's centre so that it does not turn.
"""

from __future__ import annotations

import numpy as np

from duet_envs.tasks.contacts import body_geoms, finger_pad_geoms, hand_holds, robot_geoms, touching
from duet_envs.tasks.milestones import Milestone
from duet_envs.tasks.shaping import at_least, mean, near, pad_distance
from duet_envs.tasks.base import (RootPose, Task, UniformBox, free_dof, home_with_arm_noise, perturbed,
                                  set_free_body, yaw_quat)

TABLE_TOP_Z = 0.76
TABLE_CENTER_XY = (-0.03, 0.0)
TABLE_HALF_XY = (0.28, 0.45)
# The workspace region on the table (world x, y, m): low and high corners. Its -x edge is the
# boundary line.
REGION_LOW = (-0.10, -0.18)
REGION_HIGH = (0.20, 0.18)
BOX_HALF = (0.08, 0.12, 0.06)
# The handle tabs in the box's frame (m): centres and half-sizes (depth along x, width, thickness).
TAB_CENTERS = ((0.1025, 0.07, 0.02), (0.1025, -0.07, 0.02))
TAB_HALF = (0.0225, 0.02, 0.01)
OBJECT_HALF = (0.03, 0.03, 0.04)
STAND_TOP_Z = 0.60
SETTLED_SPEED = 0.05  # m/s: the box counts as placed once it rests, not while it slides
LIFT_CLEARANCE = 0.02  # m: the box's lowest point above the stand's top when lifted off it

# Nominal poses (world, m and rad) and the reset distributions around them. All draws come from
# the seeded generator `initialize_episode` receives.
# The stand sits off the table's -y side, close enough for Vega1 to carry the box over in a few
# seconds, far enough (20 cm) that the box on it clears the table.
STAND_NOMINAL_XY = (0.10, -0.78)
STAND_OFFSET = UniformBox((-0.04, -0.04), (0.04, 0.04))
# The box on the stand's top: dx, dy (m), dyaw (rad). |dx| stays under 1 cm (the stand's top is
# 1 cm longer at each end) so that the box's +x and -x edges never coincide with the stand's.
BOX_ON_STAND_OFFSET = UniformBox((-0.008, -0.015, -0.08), (0.008, 0.015, 0.08))
# G1's object: x, y (m, world) and yaw (rad), inside the workspace region near its -x edge (within
# G1's reach) and away from its y edges, so that clearing it takes a sweep of 0.2 m or more.
OBJECT_POSE = UniformBox((-0.05, -0.06, -0.25), (-0.01, 0.06, 0.25))
G1_NOMINAL = RootPose(-0.38, 0.0, 0.0)
G1_OFFSET = UniformBox((-0.02, -0.03, -0.05), (0.02, 0.03, 0.05))
# Vega1 starts facing the stand from +x, 0.7-0.9 m from its centre (its hands 0.15-0.35 m short of
# the box's tabs): dx, dy (m) from the stand's centre, and yaw (rad).
VEGA1_START_FROM_STAND = UniformBox((0.70, -0.10, np.pi - 0.15), (0.90, 0.10, np.pi + 0.15))
JOINT_NOISE = 0.05  # rad, uniform, on each arm joint around the home posture


# The eight corners of a unit box, (8, 3): every combination of -1 and +1 per axis.
_CORNER_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)


SWEEP_HANDS = ("left", "right", "nearer")


def sweep_sign(sweep_hand: str, object_y: float) -> float:
    """The side G1's sweep pushes the object to (+1: +y, with the left hand; -1: -y, with the
    right), by the rule the expert and the simulated people share: "left", "right", or "nearer"
    (the hand on the side of the region's nearer edge, by the object's world y)."""
    if sweep_hand not in SWEEP_HANDS:
        raise ValueError(f"sweep_hand must be one of {list(SWEEP_HANDS)}, not {sweep_hand!r}")
    return 1.0 if sweep_hand == "left" or (sweep_hand == "nearer" and object_y >= 0.0) else -1.0


def box_corners(model, data, geom: int) -> np.ndarray:
    """The eight corners (m, world) of box geom `geom`, (8, 3)."""
    rot = data.geom_xmat[geom].reshape(3, 3)
    return data.geom_xpos[geom] + (_CORNER_SIGNS * model.geom_size[geom]) @ rot.T


def _corners_of(task: "BoxOrganization", data, geoms) -> np.ndarray:
    """The corners (m, world) of every box geom in `geoms` (ids), (8 n, 3)."""
    geoms = np.asarray(geoms)
    rot = data.geom_xmat[geoms].reshape(-1, 3, 3)
    local = _CORNER_SIGNS[None] * task.model.geom_size[geoms][:, None, :]
    return (data.geom_xpos[geoms][:, None, :] + local @ rot.transpose(0, 2, 1)).reshape(-1, 3)


def object_cleared(task: "BoxOrganization", data) -> bool:
    """G1's object is on the table top and every corner of it lies beyond one edge of the region."""
    x, y, z = data.xpos[task.object_id]
    on_table = (abs(x - TABLE_CENTER_XY[0]) < TABLE_HALF_XY[0] and abs(y - TABLE_CENTER_XY[1]) < TABLE_HALF_XY[1]
                and z > TABLE_TOP_Z)
    c = _corners_of(task, data, task.object_geoms)
    beyond = (np.all(c[:, 0] < REGION_LOW[0]) or np.all(c[:, 0] > REGION_HIGH[0])
              or np.all(c[:, 1] < REGION_LOW[1]) or np.all(c[:, 1] > REGION_HIGH[1]))
    return bool(on_table and beyond)


def vega1_holds_box(task: "BoxOrganization", data) -> bool:
    """A Vega1 hand pinches the box, and the box is off its stand, its lowest point LIFT_CLEARANCE
    above the stand's top."""
    held = any(hand_holds(data, pads, task.box_geom_set) for pads in task.vega1_pads)
    lowest = _corners_of(task, data, task.box_geoms)[:, 2].min()
    lifted = lowest > STAND_TOP_Z + LIFT_CLEARANCE and not touching(data, task.box_geom_set, task.stand_geoms)
    return bool(held and lifted)


def box_inside_region(task: "BoxOrganization", data) -> bool:
    """Every corner of every box geom (tabs included) lies inside the region's footprint."""
    c = _corners_of(task, data, task.box_geoms)
    return bool(np.all(c[:, 0] > REGION_LOW[0]) and np.all(c[:, 0] < REGION_HIGH[0])
                and np.all(c[:, 1] > REGION_LOW[1]) and np.all(c[:, 1] < REGION_HIGH[1]))


def clear_and_secure(task: "BoxOrganization", data) -> bool:
    """G1 has cleared its object (`BoxOrganization.g1_cleared`), the object is still out of the
    region, and Vega1 holds the box up."""
    return task.g1_cleared and object_cleared(task, data) and vega1_holds_box(task, data)


def in_bound_placement(task: "BoxOrganization", data) -> bool:
    dof = task.box_dof
    settled = np.linalg.norm(data.qvel[dof:dof + 3]) < SETTLED_SPEED
    on_table = touching(data, task.box_geom_set, {task.table_top})
    released = not touching(data, task.box_geom_set, task.vega1_geoms)
    return bool(on_table and settled and released and box_inside_region(task, data))


class BoxOrganization(Task):
    name = "BoxOrganization"
    scene_file = "scenes/box_organization.xml"
    description = "G1 clears the workspace, Vega1 places the box on the table, G1 nudges it inside the line."
    episode_seconds = 60.0
    human_episode_seconds = 40.0  # the paper's human clip: the robots' divided by 1.5
    paper_act = (32, 3, 40)  # (B, K, H), the paper's training table
    paper_amortised_seconds = (284.2, 64.4)  # (robot, human) AT, the paper's effort table
    # The paper's R_role (intrinsic XYZ, deg) for (G1's person, Vega1's person).
    role_rotation_deg = ((0, 0, 90), (0, 0, 180))
    working_yaw = (G1_NOMINAL.yaw, np.pi)  # Vega1 sets the box down facing -x
    # The simulated master camera: the table between the two people (G1's at -x, Vega1's at +x),
    # the stand on the -y side.
    master_camera = ((0.05, -3.0, 1.5), (0.05, -0.4, 0.9))
    overview_camera = ((1.05, -2.36, 1.85), (0.54, -0.46, 0.48))  # third-person view: both robots, table, stand
    expert = "duet_policies.experts.box_organization:BoxOrganizationExpert"
    human_plan = "duet_envs.human.sim.plans:BoxOrganizationHumans"
    milestones = (
        Milestone("clear_and_secure", clear_and_secure, 0.5,
                  "G1's object out of the workspace region and the box held up by Vega1"),
        Milestone("in_bound_placement", in_bound_placement, 0.5,
                  "the box resting on the table entirely inside the region, released by Vega1"),
    )
    object_names = ("box", "object", "stand")
    revision = 2  # 2: the object counts as cleared only if G1 cleared it
    watches_physics_steps = True

    def __init__(self, model):
        super().__init__(model)
        self.box_id = model.body("box").id
        self.object_id = model.body("object").id
        self.box_dof = free_dof(model, "box")
        self.box_geom_set = body_geoms(model, self.box_id)
        self.box_geoms = sorted(self.box_geom_set)
        # The object's collision geom only: its black band is a slightly larger visual shell.
        self.object_geoms = [model.geom("object").id]
        self.stand_geoms = body_geoms(model, model.body("stand").id)
        self.stand_mocap = int(model.body_mocapid[model.body("stand").id])
        self.table_top = model.geom("table_top").id
        self.vega1_geoms = robot_geoms(model, "vega1")
        self.vega1_pads = finger_pad_geoms(model, "vega1")
        # Per geom, for the watch at every physics step: 1 for the object's and G1's (what Vega1 may
        # not touch before the clear), 2 for Vega1's and the box's, 0 for the rest; a contact pair
        # whose classes multiply to 2 is Vega1 interfering. A plain list: the loop over a few dozen
        # pairs beats numpy's per-call overhead.
        classes = np.zeros(model.ngeom, int)
        classes[list(set(self.object_geoms) | robot_geoms(model, "g1"))] = 1
        classes[list(self.vega1_geoms | self.box_geom_set)] = 2
        self._watch_class = classes.tolist()
        self.g1_cleared = False
        self.vega1_interfered = False

    def initialize_episode(self, physics, rng: np.random.Generator) -> None:
        model, data = physics.model, physics.data
        stand_xy = np.array(STAND_NOMINAL_XY) + STAND_OFFSET.sample(rng)
        data.mocap_pos[self.stand_mocap] = [*stand_xy, 0.0]
        dx, dy, dyaw = BOX_ON_STAND_OFFSET.sample(rng)
        box_pos = np.array([stand_xy[0] + dx, stand_xy[1] + dy, STAND_TOP_Z + BOX_HALF[2]])
        set_free_body(model, data, "box", box_pos, yaw_quat(dyaw))
        ox, oy, oyaw = OBJECT_POSE.sample(rng)
        set_free_body(model, data, "object", np.array([ox, oy, TABLE_TOP_Z + OBJECT_HALF[2]]), yaw_quat(oyaw))

        physics.place_robot("g1", perturbed(G1_NOMINAL, G1_OFFSET, rng))
        physics.place_robot("vega1", perturbed(RootPose(*stand_xy, 0.0), VEGA1_START_FROM_STAND, rng))
        for name, handles in physics.robots.items():
            physics.set_robot_joints(name, home_with_arm_noise(handles.robot, rng, JOINT_NOISE))
        self.g1_cleared = False
        self.vega1_interfered = False

    def physics_step(self, data) -> None:
        """Until G1 has cleared its object: whether a Vega1 or box geom touched the object or G1."""
        if self.g1_cleared or self.vega1_interfered or data.ncon == 0:
            return
        classes = self._watch_class
        for a, b in data.contact.geom.tolist():
            if classes[a] * classes[b] == 2:
                self.vega1_interfered = True
                return

    def update(self, data) -> None:
        if not self.g1_cleared and not self.vega1_interfered and object_cleared(self, data):
            self.g1_cleared = True

    def progress(self, data, stage: int) -> float:
        """| stage | term | weight |
        |---|---|---|
        | 0 (to clear and secure) | G1's object's distance out of the region (its centre beyond the nearest edge): 1 from 6 cm, tail over 0.15 m | 1/3 |
        | | Vega1's nearer hand to the box: tail over 0.5 m | 1/3 |
        | | the box's height above its rest: 1 from LIFT_CLEARANCE + 6 cm, tail over 0.1 m | 1/3 |
        | 1 (to in-bound placement) | the box's horizontal distance to the region's centre: 1 within 2 cm, tail over 0.6 m | 1 |"""
        low, high = np.asarray(REGION_LOW), np.asarray(REGION_HIGH)
        box = data.xpos[self.box_id]
        if stage >= 1:
            return near(float(np.linalg.norm(box[:2] - (low + high) / 2)), margin=0.6, within=0.02)
        obj = data.xpos[self.object_id][:2]
        inside_by = np.minimum(obj - low, high - obj)  # > 0 on both axes when inside
        out = -float(inside_by.min())  # how far the centre is beyond the nearest edge (< 0 inside)
        lowest = _corners_of(self, data, self.box_geoms)[:, 2].min()
        return mean([at_least(out, 0.06, margin=0.15), near(pad_distance(data, self.vega1_pads, box), margin=0.5),
                     at_least(lowest - STAND_TOP_Z, LIFT_CLEARANCE + 0.06, margin=0.1)])

    def diagnostics(self, data) -> dict:
        lowest_x = _corners_of(self, data, self.box_geoms)[:, 0].min()
        return {"object_cleared": object_cleared(self, data),
                "g1_cleared": self.g1_cleared,
                "vega1_interfered": self.vega1_interfered,
                "box_held": vega1_holds_box(self, data),
                "box_inside_region": box_inside_region(self, data),
                "box_past_boundary_m": float(REGION_LOW[0] - lowest_x)}


class BoxOrganizationOOD(BoxOrganization):
    """The paper's out-of-distribution T2: a black foam box and a green-and-black object.

    Foam box: shell 0.25 kg (0.35 kg with its tabs, against 0.7 kg), sliding friction 1.2 (against
    0.8). Object: 0.35 kg (against 0.25 kg), sliding friction 1.1 (against 0.8)."""

    name = "BoxOrganization-OOD"
    variant_of = "BoxOrganization"

    @classmethod
    def edit_scene(cls, spec) -> None:
        spec.material("cardboard").rgba = [0.04, 0.04, 0.045, 1.0]
        spec.material("object_light").rgba = [0.15, 0.65, 0.25, 1.0]
        spec.geom("box").mass = 0.25
        for name in ("box", "box_tab_left", "box_tab_right"):
            spec.geom(name).friction = [1.2, 0.005, 0.0001]
        spec.geom("object").mass = 0.35
        spec.geom("object").friction = [1.1, 0.005, 0.0001]
