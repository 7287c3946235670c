"""T1 Trash Collection: Vega1 brings a bin to the table's edge and holds it there while G1 sweeps
two pieces of trash off the table top into it.

Agents: G1 stands at the table's -x end facing +x; two pieces of crumpled paper lie on the table in
front of it. Vega1 starts away from the table carrying a light bin in both grippers (by two side
tabs), drives to the table's -y edge and holds the bin under the edge in front of G1. G1 sweeps its
open right hand across the table toward -y and the pieces fall off the edge. The paper's focus:
asymmetric spatial-temporal coordination and time synchronisation: the bin must be there when the
trash falls.

Clip length: 30 s (300 steps at 10 Hz), the paper's robot clip length for T1.

Milestones (paper, "Detail Evaluation Metrics"), 0.5 points each:
- `single_item`: at least one piece of trash is in the bin.
- `both_items`: both pieces are in the bin.
A piece is in the bin when it rests inside the bin's walls, below its rim, with the bin upright
and held by Vega1 (each of its hands pinches a tab: the paper's Vega1 holds the bag); "rests"
means it moves with the bin (relative speed below SETTLED_SPEED), so a piece bouncing through the
bin does not count.

Why one robot cannot do it: G1 stands in place and cannot reach the bin, which starts away from
the table in Vega1's hands, so G1 alone sweeps the trash onto the floor. Vega1 needs both hands to
hold the bin (the milestones count only a held bin), so it has no hand left to sweep with, and
the trash lies at G1's end of the table.

Scene: assets/scenes/trash_collection.xml (table top 0.76 m high, legs inset so that the bin fits
under the edge; bin inner 0.3 x 0.25 x 0.2 m). Simulation choices: the episode starts with the bin
already in Vega1's grippers (the paper's Vega1 carries the bag from its start); the bin has tabs
that the parallel grippers close on, a grasp aid a real basket's handles give; the paper's trash
bag becomes a rigid open bin.
"""

from __future__ import annotations

import mujoco
import numpy as np

from duet_envs.tasks.contacts import body_geoms, finger_pad_geoms, hand_holds
from duet_envs.tasks.milestones import Milestone
from duet_envs.tasks.shaping import mean, near, pad_distance
from duet_envs.robots.vega1 import VEGA1
from duet_envs.tasks.base import (RootPose, Task, UniformBox, free_dof, home_with_arm_noise, perturbed,
                                  set_free_body, yaw_quat)

TABLE_TOP_Z = 0.76
TABLE_HALF_XY = (0.6, 0.35)
TRASH = ("trash_0", "trash_1")
TRASH_HALF = (0.05, 0.035, 0.03)
BIN_INNER_HALF = (0.14, 0.115)
BIN_FLOOR_TOP = 0.03      # in the bin frame (m)
BIN_RIM = 0.23            # in the bin frame (m)
BIN_TAB_CENTRE = (0.19, 0.0, 0.224)  # +-x tab centres in the bin frame (m)
BIN_TAB_HALF_THICKNESS = 0.006
SETTLED_SPEED = 0.2       # m/s relative to the bin
UPRIGHT_COS = 0.8         # the bin's z axis within ~37 degrees of vertical

# Vega1 holds the bin with both hands: grasp sites in its base frame (m), fingers above and below
# each tab. The site sits 1 cm behind the tab's centre so that the palm clears the tab.
VEGA1_HOLD_SITE = (0.45, 0.19, 0.557)
HOLD_SITE_BEHIND_TAB = 0.01

# Where the bin goes: under the table's -y edge, its far wall 3 cm under the table top.
BIN_GOAL_XY = (-0.53, -0.455)
# Nominal poses (world, m and rad) and the reset distributions. All draws come from the seeded
# generator `initialize_episode` receives.
# G1 stands off-centre toward the -y edge: its right hand's sweep (0.13 m left of the pelvis to
# 0.14 m right of it, fingers down) then ends past the edge. G1's arms are short (0.38 m from
# shoulder to wrist): a longer sweep at table height leaves the arm's reach.
G1_NOMINAL = RootPose(-0.75, -0.26, 0.0)
G1_OFFSET = UniformBox((-0.015, -0.02, -0.04), (0.015, 0.02, 0.04))
# Vega1's working spot puts the bin at BIN_GOAL_XY; it starts 1.2-1.8 m back and to either side.
VEGA1_WORK = RootPose(BIN_GOAL_XY[0], BIN_GOAL_XY[1] - (VEGA1_HOLD_SITE[0] + HOLD_SITE_BEHIND_TAB), np.pi / 2)
VEGA1_START_OFFSET = UniformBox((-0.4, -1.8, -0.35), (0.4, -1.2, 0.35))
SWEEP_LINE_X = -0.53
# The trash lies on G1's sweep line (x), one piece behind the other across y, at least
# TRASH_GAP_Y apart (centre to centre) so that they never overlap.
TRASH_DX = UniformBox((-0.025, -0.25), (0.025, 0.25))  # dx (m), yaw (rad), per piece
TRASH_Y_RANGE = (-0.31, -0.205)
TRASH_GAP_Y = 0.085
JOINT_NOISE = 0.05  # rad on G1's arm joints around the home posture


def bin_upright(task: "TrashCollection", data) -> bool:
    return bool(data.xmat[task.bin_id][8] > UPRIGHT_COS)


def vega1_holds_bin(task: "TrashCollection", data) -> bool:
    """Both of Vega1's hands pinch the bin (both pads of each hand touch one of its geoms)."""
    return all(hand_holds(data, pads, task.bin_geoms) for pads in task.vega1_pads)


def trash_in_bin(task: "TrashCollection", data) -> int:
    """How many pieces rest inside the upright bin that Vega1 holds."""
    if not bin_upright(task, data) or not vega1_holds_bin(task, data):
        return 0
    origin = data.xpos[task.bin_id]
    rot = data.xmat[task.bin_id].reshape(3, 3)
    bin_vel = data.qvel[task.bin_dof:task.bin_dof + 3]
    count = 0
    for body, dof in zip(task.trash_ids, task.trash_dofs):
        x, y, z = rot.T @ (data.xpos[body] - origin)
        inside = abs(x) < BIN_INNER_HALF[0] and abs(y) < BIN_INNER_HALF[1] and BIN_FLOOR_TOP < z < BIN_RIM
        if inside and np.linalg.norm(data.qvel[dof:dof + 3] - bin_vel) < SETTLED_SPEED:
            count += 1
    return count


def single_item(task: "TrashCollection", data) -> bool:
    return trash_in_bin(task, data) >= 1


def both_items(task: "TrashCollection", data) -> bool:
    return trash_in_bin(task, data) == len(TRASH)


class TrashCollection(Task):
    name = "TrashCollection"
    scene_file = "scenes/trash_collection.xml"
    description = "Vega1 holds the bin at the table's edge while G1 sweeps two pieces of trash into it."
    episode_seconds = 30.0
    human_episode_seconds = 20.0  # the paper's human clip: the robots' divided by 1.5
    paper_act = (32, 5, 400)  # (B, K, H), the paper's training table
    paper_amortised_seconds = (322.1, 39.9)  # (robot, human) AT, the paper's effort table
    # The paper's R_role (intrinsic XYZ, deg) for (G1's person, Vega1's person).
    role_rotation_deg = ((0, 0, 180), (0, 0, -90))
    working_yaw = (G1_NOMINAL.yaw, VEGA1_WORK.yaw)
    # The simulated master camera: from behind G1's person (at the -x end), Vega1's person walking in
    # from the -y side on the right.
    master_camera = ((-4.2, -2.2, 1.7), (-0.5, -1.3, 0.8))
    overview_camera = ((1.5, -3.53, 2.22), (-0.37, -1.66, 0.37))  # third-person view: Vega1's drive, G1, table
    expert = "duet_policies.experts.trash_collection:TrashCollectionExpert"
    human_plan = "duet_envs.human.sim.plans:TrashCollectionHumans"
    milestones = (
        Milestone("single_item", single_item, 0.5, "one piece of trash in the bin"),
        Milestone("both_items", both_items, 0.5, "both pieces of trash in the bin"),
    )
    object_names = TRASH + ("bin",)

    def __init__(self, model):
        super().__init__(model)
        self.bin_id = model.body("bin").id
        self.bin_dof = free_dof(model, "bin")
        self.trash_ids = [model.body(n).id for n in TRASH]
        self.trash_dofs = [free_dof(model, n) for n in TRASH]
        self.bin_geoms = body_geoms(model, self.bin_id)
        self.vega1_pads = finger_pad_geoms(model, "vega1")
        self.g1_pads = finger_pad_geoms(model, "g1")
        # Vega1's holding posture, solved once: both grasp sites on the tabs, fingers level. (mink
        # is imported here, not at module level: registering the ids imports every task module.)
        from duet_envs.robots.ik import ArmIK

        ik = ArmIK(VEGA1, frozen=tuple(j for j in VEGA1.joints if j not in VEGA1.arm_joints))
        ik.reset(VEGA1.home_qpos())
        x, y, z = VEGA1_HOLD_SITE
        level = np.diag([1.0, -1.0, -1.0])  # approach forward, fingers opening vertically
        ik.set_target(0, np.array([x, y, z]), level)
        ik.set_target(1, np.array([x, -y, z]), level)
        for _ in range(60):
            q = ik.solve(0.1, iterations=2)
        self.vega1_hold_qpos = q

    def initialize_episode(self, physics, rng: np.random.Generator) -> None:
        model, data = physics.model, physics.data
        physics.place_robot("g1", perturbed(G1_NOMINAL, G1_OFFSET, rng))
        physics.set_robot_joints("g1", home_with_arm_noise(physics.robots["g1"].robot, rng, JOINT_NOISE))

        start = perturbed(VEGA1_WORK, VEGA1_START_OFFSET, rng)
        physics.place_robot("vega1", start)
        physics.set_robot_joints("vega1", self.vega1_hold_qpos, grasp=np.ones(2))
        h = physics.robots["vega1"]
        # Fingers resting on the tab faces; the closed command then squeezes at the force limit.
        data.qpos[h.finger_qpos.ravel()] = BIN_TAB_HALF_THICKNESS
        mujoco.mj_kinematics(model, data)
        sites = data.site_xpos[h.grasp_sites]
        forward = np.array([np.cos(start.yaw), np.sin(start.yaw), 0.0])
        bin_yaw = start.yaw - np.pi / 2
        centre = sites.mean(axis=0) + forward * HOLD_SITE_BEHIND_TAB - np.array([0, 0, BIN_TAB_CENTRE[2]])
        set_free_body(model, data, "bin", centre, yaw_quat(bin_yaw))

        lo, hi = TRASH_Y_RANGE
        near = rng.uniform(lo, hi - TRASH_GAP_Y)      # the piece nearer the -y edge
        far = rng.uniform(near + TRASH_GAP_Y, hi)
        ys = (near, far) if rng.random() < 0.5 else (far, near)
        for name, y in zip(TRASH, ys):
            dx, yaw = TRASH_DX.sample(rng)
            pos = np.array([SWEEP_LINE_X + dx, y, TABLE_TOP_Z + TRASH_HALF[2]])
            set_free_body(model, data, name, pos, yaw_quat(yaw))

    def progress(self, data, stage: int) -> float:
        """| stage | term | weight |
        |---|---|---|
        | 0 (to one piece in the bin) | Vega1's nearer hand to the bin: tail over 0.5 m | 1/3 |
        | | G1's nearer hand to the nearest piece of trash: 1 within 5 cm, tail over 0.5 m | 1/3 |
        | | the nearest piece of trash to the bin: 1 within 5 cm, tail over 0.6 m | 1/3 |
        | 1 (to both pieces) | Vega1's nearer hand to the bin | 1/3 |
        | | G1's nearer hand to the piece farther from the bin, as above | 1/3 |
        | | each piece to the bin, as above | 1/6 each |

        The reach term gives G1's arm a gradient before any piece moves (without it the reward
        is flat until the sweep has begun)."""
        centre = data.xpos[self.bin_id]
        hold = near(pad_distance(data, self.vega1_pads, centre), margin=0.5)
        to_bin = [float(np.linalg.norm(data.xpos[b] - centre)) for b in self.trash_ids]
        trash = [near(d, margin=0.6, within=0.05) for d in to_bin]
        reach = [near(pad_distance(data, self.g1_pads, data.xpos[b]), margin=0.5, within=0.05) for b in self.trash_ids]
        if stage == 0:
            return mean([hold, max(reach), max(trash)])
        return mean([hold, reach[int(np.argmax(to_bin))], mean(trash)])

    def diagnostics(self, data) -> dict:
        return {"items_in_bin": trash_in_bin(self, data), "bin_upright": bin_upright(self, data),
                "bin_held": vega1_holds_bin(self, data)}
