"""T4 Doll Passing: Vega1 picks a plush doll up from a stool and hands it to G1 in mid-air.

Agents: G1 stands at the origin's -x side facing +x; Vega1 starts a little back from the stool,
which stands 0.4 m ahead of G1 and 0.5 m to its right. Vega1 drives up, grasps the sitting doll by its hips with
one hand, lifts it, drives to face G1 and holds it out; G1 closes a hand on the doll's chest, Vega1
lets go. The paper: "Vega1 secures and transfers a doll directly to G1, requiring synchronized
release and capture maneuvers"; its focus: coordinated handovers and grasp transfer.

Clip length: 30 s (300 steps at 10 Hz), the paper's robot clip length for T4.

Milestones (paper, "Detail Evaluation Metrics"), 0.5 points each:
- `initial_grasp`: Vega1 holds the doll (both finger pads of one hand touch it), and the doll is
  lifted off the stool (touches no stool geom, torso at least LIFT_HEIGHT above its resting height).
- `successful_handover`: G1 holds the doll (both pads of one hand touch it), no Vega1 geom touches
  it, and it is in the air (touches neither the floor nor the stool, torso above HELD_MIN_Z).

Why one robot cannot do it: the milestones are sequential and name the robots. The first is
Vega1's grasp, so G1 alone (even reaching the doll on the stool) scores nothing; the second is G1
holding the doll with no Vega1 geom touching it, which Vega1 alone cannot bring about.

Scene: assets/scenes/doll_passing.xml (stool top 0.72 m high, 0.24 x 0.24 m). The doll is a
compound body of about 0.3 kg: a box torso 5 cm thick (front to back, the dimension both robots
grasp; the grippers open to 8 cm), 6 cm wide and 15 cm tall, a rigid head sphere, and arms and
legs as capsules on damped hinges. It sits on the stool facing -y, legs forward on the seat.

Simulation choices (and why):
- The torso is a box, not a capsule: flat faces under flat pads give a patch of contacts that
  resists twisting in the grasp, as a plush torso squashed between fingers does.
- Both robots grasp across the torso's thickness from its sides, Vega1 low (hips) and G1 high
  (chest), so that the two hands never meet; the arms are held out forward above both grasp
  heights and the legs hang below, so no limb lies in a hand's way.
- The limbs' hinges are damped at least critically, with tiny armature: they flop and settle
  without ringing. The arms rest on their lower joint limit (held out), the legs on the seat, so the doll
  is at rest at reset; everything starts exactly at contact height.
- Vega1 grasps the hips 4.5 cm above the seat so that its palm (wider than its pads) passes 1.6 cm
  above the seat; the seat is 24 cm square so that it carries the doll's legs at any drawn yaw.
"""

from __future__ import annotations

import numpy as np

from duet_envs.tasks.contacts import body_geoms, finger_pad_geoms, hand_holds, robot_geoms, touching
from duet_envs.tasks.milestones import Milestone
from duet_envs.tasks.shaping import at_least, mean, near, pad_distance
from duet_envs.robots import ROBOTS
from duet_envs.tasks.base import RootPose, Task, UniformBox, home_with_arm_noise, perturbed, set_free_body, yaw_quat

STAND_TOP_Z = 0.72
TORSO_HALF = (0.025, 0.03, 0.075)  # thickness (front-back), width, height (m, doll frame)
DOLL_REST_Z = STAND_TOP_Z + TORSO_HALF[2]  # torso centre height when sitting on the stool
LIFT_HEIGHT = 0.03   # m: the doll counts as lifted once its torso is this far above its rest
HELD_MIN_Z = 0.5     # m: the torso height above which a held doll is clearly in the air
DOLL_PARTS = ("doll", "doll_arm_left", "doll_arm_right", "doll_leg_left", "doll_leg_right")

# Nominal poses (world, m and rad) and the reset distributions around them. All draws come from
# the seeded generator `initialize_episode` receives.
STAND_NOMINAL_XY = (0.0, -0.5)
STAND_OFFSET = UniformBox((-0.03, -0.03), (0.03, 0.03))  # dx, dy (m)
# The doll sits 4 cm behind the seat's centre (its legs reach 11 cm forward, toward -y), facing -y
# (the overview camera sees its face). The offset keeps the whole doll on the 24 cm seat.
DOLL_ON_STAND = (0.0, 0.04)
DOLL_NOMINAL_YAW = -np.pi / 2
DOLL_OFFSET = UniformBox((-0.015, -0.015, -0.25), (0.015, 0.015, 0.25))  # dx, dy (m), dyaw (rad)
G1_NOMINAL = RootPose(-0.42, 0.0, 0.0)
G1_OFFSET = UniformBox((-0.02, -0.03, -0.05), (0.02, 0.03, 0.05))
# Vega1 starts back from the stool, facing -x, and drives in to pick the doll up; the range keeps
# its chassis clear of the stool's post and of G1.
VEGA1_START = RootPose(0.62, -0.34, np.pi)
VEGA1_START_OFFSET = UniformBox((0.0, -0.08, -0.15), (0.25, 0.08, 0.15))
JOINT_NOISE = 0.05  # rad, uniform, on each arm joint around the home posture


def _holds(data, pads, doll_geoms) -> bool:
    return any(hand_holds(data, hand_pads, doll_geoms) for hand_pads in pads)


def initial_grasp(task: "DollPassing", data) -> bool:
    """Both pads of one Vega1 hand touch the doll, and the doll is lifted clear of the stool."""
    lifted = data.xpos[task.doll_id][2] > DOLL_REST_Z + LIFT_HEIGHT
    return bool(lifted and not touching(data, task.doll_geoms, task.stand_geoms)
                and _holds(data, task.finger_pads["vega1"], task.doll_geoms))


def successful_handover(task: "DollPassing", data) -> bool:
    """Both pads of one G1 hand touch the doll, no Vega1 geom does, and it touches no support."""
    airborne = data.xpos[task.doll_id][2] > HELD_MIN_Z and not touching(data, task.doll_geoms, task.support_geoms)
    return bool(airborne and not touching(data, task.doll_geoms, task.robot_geoms["vega1"])
                and _holds(data, task.finger_pads["g1"], task.doll_geoms))


class DollPassing(Task):
    name = "DollPassing"
    scene_file = "scenes/doll_passing.xml"
    description = "Vega1 grasps the doll and hands it to G1."
    episode_seconds = 30.0
    human_episode_seconds = 20.0  # the paper's human clip: the robots' divided by 1.5
    paper_act = (32, 5, 400)  # (B, K, H), the paper's training table
    paper_amortised_seconds = (139.2, 36.6)  # (robot, human) AT, the paper's effort table
    # The paper's R_role (intrinsic XYZ, deg) for (G1's person, Vega1's person).
    role_rotation_deg = ((0, 0, 90), (0, 0, 180))
    working_yaw = (G1_NOMINAL.yaw, VEGA1_START.yaw)
    # The simulated master camera: G1's person at x = -0.42 facing +x, the stool at (0, -0.5),
    # Vega1's person on the +x side.
    master_camera = ((0.15, -3.1, 1.4), (0.15, -0.2, 0.95))
    overview_camera = ((0.9, -1.85, 1.75), (0.46, -0.19, 0.54))  # third-person view: both robots, the stand
    expert = "duet_policies.experts.doll_passing:DollPassingExpert"
    human_plan = "duet_envs.human.sim.plans:DollPassingHumans"
    milestones = (
        Milestone("initial_grasp", initial_grasp, 0.5, "Vega1 holds the doll, lifted off the stool"),
        Milestone("successful_handover", successful_handover, 0.5,
                  "G1 holds the doll in the air and Vega1 has let go"),
    )
    object_names = ("doll", "stand")

    def __init__(self, model):
        super().__init__(model)
        self.doll_id = model.body("doll").id
        self.doll_geoms = body_geoms(model, [model.body(n).id for n in DOLL_PARTS])
        self.stand_geoms = body_geoms(model, model.body("stand").id)
        self.support_geoms = self.stand_geoms | {model.geom("floor").id}
        self.stand_mocap = int(model.body_mocapid[model.body("stand").id])
        self.finger_pads = {name: finger_pad_geoms(model, name) for name in ROBOTS}
        self.robot_geoms = {name: robot_geoms(model, name) for name in ROBOTS}

    def initialize_episode(self, physics, rng: np.random.Generator) -> None:
        model, data = physics.model, physics.data
        stand_xy = np.array(STAND_NOMINAL_XY) + STAND_OFFSET.sample(rng)
        data.mocap_pos[self.stand_mocap] = [*stand_xy, 0.0]
        dx, dy, dyaw = DOLL_OFFSET.sample(rng)
        doll_xy = stand_xy + DOLL_ON_STAND + (dx, dy)
        # The limbs keep their model pose (arms on their limits, legs on the seat): mj_resetData
        # has put them there, at rest.
        set_free_body(model, data, "doll", np.array([*doll_xy, DOLL_REST_Z]), yaw_quat(DOLL_NOMINAL_YAW + dyaw))

        physics.place_robot("g1", perturbed(G1_NOMINAL, G1_OFFSET, rng))
        physics.place_robot("vega1", perturbed(VEGA1_START, VEGA1_START_OFFSET, rng))
        for name, handles in physics.robots.items():
            physics.set_robot_joints(name, home_with_arm_noise(handles.robot, rng, JOINT_NOISE))

    def progress(self, data, stage: int) -> float:
        """| stage | term | weight |
        |---|---|---|
        | 0 (to the initial grasp) | Vega1's nearer hand to the doll's torso: tail over 0.5 m | 1/2 |
        | | the torso's height: 1 from LIFT_HEIGHT + 5 cm above its rest, tail over 0.1 m | 1/2 |
        | 1 (to the handover) | G1's nearer hand to the torso: tail over 0.5 m | 1/2 |
        | | the torso's height: 1 from HELD_MIN_Z, tail over 0.2 m | 1/2 |"""
        doll = data.xpos[self.doll_id]
        if stage == 0:
            return mean([near(pad_distance(data, self.finger_pads["vega1"], doll), margin=0.5),
                         at_least(float(doll[2]), DOLL_REST_Z + LIFT_HEIGHT + 0.05, margin=0.1)])
        return mean([near(pad_distance(data, self.finger_pads["g1"], doll), margin=0.5),
                     at_least(float(doll[2]), HELD_MIN_Z, margin=0.2)])

    def diagnostics(self, data) -> dict:
        return {"doll_height": float(data.xpos[self.doll_id][2]),
                "vega1_holds_doll": _holds(data, self.finger_pads["vega1"], self.doll_geoms),
                "g1_holds_doll": _holds(data, self.finger_pads["g1"], self.doll_geoms)}
