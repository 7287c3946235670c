"""T3 Board Tilting: G1 and Vega1 tilt a shared whiteboard so that three items slide into a bin.

Agents: G1 stands at the board's -x end, Vega1 at its +x end (facing -x). The whiteboard lies on
a table that stands against a wall, its -y edge just over the table's -y edge, with three items
on it: one near each end and one in the middle. An open bin stands on the floor along the
table's -y side. Together the robots grasp the board's far (+y) corners and lift them: the board
turns about the table's -y edge, the items slide off into the bin, and the board must stay on the
table. The paper's focus: collaborative manipulation and collective balance.

Clip length: 20 s (200 steps at 10 Hz), the paper's robot clip length for T3.

Milestones (paper, "Detail Evaluation Metrics"), 0.5 points each:
- `partial_containment`: the board remains on the table and at least one item is in the bin.
- `full_containment`: the board remains on the table and all three items are in the bin.
"The board remains on the table" is false from the first step on which the board's centre leaves
the table top's footprint or drops below its surface, for the rest of the episode; the board must
stay on the table to the end of the episode for any point (`forfeited`: a board lost after the
items went in takes the points back).

Collaboration: the board is light and flexible (a dry-erase sheet, not a framed panel): it twists
about its long axis and bends along it. Lifted at one end only, by one hand or both, even turned
to vertical, it twists: the lifted end tilts, the middle follows part of the way and the far end
stays nearly flat on the table, so the item near the far end never slides (the most one robot
scores is partial containment, 0.5 points). Lifted at both ends together, it tilts along its whole
length and all three items slide. Each robot reaches only its own end: the wall keeps Vega1 from
the far edge, G1 stands in place, and neither arm reaches the item near the other robot's end
(benchmarks/RESULTS.md has the single-robot strategies written to break this and their scores).

Variant `Duet/BoardTilting-OOD-v0` (the paper's generalisation test): the whiteboard is covered in
black; physics and milestones are unchanged.

Scene: assets/scenes/board_tilting.xml (table top 0.76 m high, board 1.4 x 0.5 m, bin inner
1.2 x 0.5 x 0.4 m). Simulation choices:
- The board is five rigid panels along its length joined by torsion and bending springs (about
  its long axis and about its width) with the stiffness of a thin foam-core sheet: MuJoCo's rigid
  bodies cannot twist, and its flex shells would cost far more contacts per step. The panels keep
  an 18 mm collision thickness so that a parallel gripper closes on them.
- The board is longer than the table so that its ends overhang and a parallel gripper can close
  on them (the real board is lifted by its edge).
- The board is slick (friction 0.2 against the items, as a whiteboard is), so the items slide at
  a tilt of about 11 degrees; the experts lift the ends to TILT_DEG so that the middle, which
  sags in the twist, passes that by a margin.
"""

from __future__ import annotations

import math

import numpy as np

from duet_envs.tasks.milestones import Milestone
from duet_envs.tasks.contacts import finger_pad_geoms
from duet_envs.tasks.shaping import at_least, mean, near, pad_distance
from duet_envs.tasks.motion import axis_angle, rot_z
from duet_envs.tasks.base import (RootPose, Task, UniformBox, free_dof, home_with_arm_noise, perturbed,
                                  set_free_body, yaw_quat)

TABLE_TOP_Z = 0.76
TABLE_HALF_XY = (0.6, 0.35)
BOARD_HALF = (0.7, 0.25, 0.009)
BIN_INNER_HALF_XY = (0.6, 0.25)
BIN_RIM_Z = 0.40
SETTLED_SPEED = 0.2  # m/s: an item counts as in the bin once it rests there, not while bouncing
ITEMS = ("item_eraser", "item_notepad", "item_block")
ITEM_HALF_HEIGHT = {"item_eraser": 0.015, "item_notepad": 0.01, "item_block": 0.025}

# Nominal poses (world, m and rad) and the reset distributions around them. All draws come from
# the seeded generator `initialize_episode` receives.
# The board's -y edge overhangs the table's -y edge by 2-4 cm: the board pivots on the table's edge.
# (An edge that coincides with the table's is a degenerate box-box contact in MuJoCo: the board
# would jump.)
BOARD_NOMINAL_XY = (0.0, -0.13)
BOARD_OFFSET = UniformBox((-0.03, -0.01, -0.015), (0.03, 0.01, 0.015))  # dx, dy (m), dyaw (rad)
# Items in the board's frame: one in each of ITEM_BANDS (x ranges; which item goes where is drawn
# per episode), within ITEM_Y of the long axis, never closer than ITEM_MIN_GAP. The end bands lie
# beyond the other robot's reach and where a board lifted at the other end stays flat; the bin
# (1.2 m long) lies under every item's path off the board.
ITEM_BANDS = ((-0.50, -0.40), (-0.08, 0.08), (0.40, 0.50))
ITEM_Y = (-0.15, 0.14)
ITEM_MIN_GAP = 0.13
BIN_NOMINAL_XY = (0.0, -0.63)
BIN_OFFSET = UniformBox((-0.05, -0.01), (0.05, 0.01))
G1_NOMINAL = RootPose(-0.93, 0.0, 0.0)
G1_OFFSET = UniformBox((-0.02, -0.03, -0.05), (0.02, 0.03, 0.05))
# Vega1 starts a little back from its working spot at the +x end and drives in.
VEGA1_WORK = RootPose(1.16, -0.13, np.pi)

# The two-handed tilt, shared by the scripted expert and the simulated people: each pinches one
# far (+y) corner of the board (G1 with its left hand at the -x end, Vega1 with its right at the
# +x end), and both lift the far edge along the same arc about the table's -y edge.
TILT_DEG = 40.0        # deg: how far the far edge turns up about the hinge
GRASP_INSET = 0.05     # m: grasp points inside the board's far edge
# m: the dense reward's full lift of an end's far corner, about what TILT_DEG gives it with the
# twist's sag (the board is 0.5 m wide: 0.32 m at 40 degrees, rigid)
END_LIFT_M = 0.25
PREGRASP_BACK = 0.10   # m: how far outside the board's end a hand waits before sliding in
GRASP_HAND = {"g1": "left", "vega1": "right"}
VEGA1_START_OFFSET = UniformBox((0.05, -0.10, -0.15), (0.30, 0.10, 0.15))
JOINT_NOISE = 0.05  # rad, uniform, on each arm joint around the home posture


def board_on_table(task: "BoardTilting", data) -> bool:
    """The board's centre is above the table top's footprint and not below its surface."""
    x, y, z = data.xpos[task.board_id]
    return bool(abs(x) < TABLE_HALF_XY[0] and abs(y) < TABLE_HALF_XY[1] and z > TABLE_TOP_Z)


def items_in_bin(task: "BoardTilting", data) -> int:
    """How many items rest inside the bin: within its walls, below its rim, slower than
    SETTLED_SPEED (so an item bouncing through the bin on its way out does not count)."""
    # Plain floats: on three items numpy's per-call overhead outweighs its arithmetic, and this
    # runs several times per env step (both predicates and the diagnostics).
    cx, cy, _ = data.mocap_pos[task.bin_mocap].tolist()
    half_x, half_y = BIN_INNER_HALF_XY
    count = 0
    for dof, (x, y, z) in zip(task.item_dofs, data.xpos[task.item_ids].tolist()):
        if abs(x - cx) < half_x and abs(y - cy) < half_y and 0.0 < z < BIN_RIM_Z:
            vx, vy, vz = data.qvel[dof:dof + 3].tolist()  # a free joint's linear velocity (world)
            count += vx * vx + vy * vy + vz * vz < SETTLED_SPEED ** 2
    return count


def partial_containment(task: "BoardTilting", data) -> bool:
    return task.board_stayed_on_table and board_on_table(task, data) and items_in_bin(task, data) >= 1


def full_containment(task: "BoardTilting", data) -> bool:
    return task.board_stayed_on_table and board_on_table(task, data) and items_in_bin(task, data) == len(ITEMS)


class BoardTilting(Task):
    name = "BoardTilting"
    scene_file = "scenes/board_tilting.xml"
    description = "G1 and Vega1 tilt the whiteboard together so that the three items slide into the bin."
    episode_seconds = 20.0
    human_episode_seconds = 13.0  # the paper's human clip: the robots' divided by 1.5
    paper_act = (32, 3, 40)  # (B, K, H), the paper's training table
    paper_amortised_seconds = (167.9, 27.7)  # (robot, human) AT, the paper's effort table
    # The paper's R_role (intrinsic XYZ, deg) for (G1's person, Vega1's person).
    role_rotation_deg = ((0, 0, -90), (0, 0, 90))
    working_yaw = (G1_NOMINAL.yaw, VEGA1_WORK.yaw)
    # The simulated master camera: both people in view, the G1 person left of the Vega1 person.
    master_camera = ((0.0, -3.5, 1.4), (0.0, 0.0, 0.95))
    overview_camera = ((1.15, -2.28, 2.09), (0.61, -0.24, 0.61))  # third-person view: both robots, table, bin
    expert = "duet_policies.experts.board_tilting:BoardTiltingExpert"
    human_plan = "duet_envs.human.sim.plans:BoardTiltingHumans"
    milestones = (
        Milestone("partial_containment", partial_containment, 0.5,
                  "board on the table and at least one item in the bin"),
        Milestone("full_containment", full_containment, 0.5,
                  "board on the table and all three items in the bin"),
    )
    object_names = ("board",) + ITEMS + ("container",)
    revision = 2  # 2: the flexible board, wall, longer bin and banded items

    def __init__(self, model):
        super().__init__(model)
        self.board_id = model.body("board").id
        self.item_ids = [model.body(n).id for n in ITEMS]
        self.item_dofs = [free_dof(model, n) for n in ITEMS]
        self.bin_mocap = int(model.body_mocapid[model.body("container").id])
        # For the dense reward, per robot: its end panel (G1's at -x, Vega1's at +x), that panel's far
        # (+y) corner in the panel's frame, GRASP_INSET inside its end and far edges as the experts
        # grasp (the panel's half sizes from the scene), and the robot's finger pads.
        self.end_panels = {}
        for name, body, outward in (("g1", "board_l2", -1.0), ("vega1", "board_r2", 1.0)):
            half = model.geom_size[model.geom(body).id]
            corner = np.array([outward * (half[0] - GRASP_INSET), half[1] - GRASP_INSET, 0.0])
            self.end_panels[name] = (model.body(body).id, corner)
        self.pads = {name: finger_pad_geoms(model, name) for name in self.end_panels}
        self.board_stayed_on_table = True

    def initialize_episode(self, physics, rng: np.random.Generator) -> None:
        model, data = physics.model, physics.data
        dx, dy, dyaw = BOARD_OFFSET.sample(rng)
        board_xy = np.array(BOARD_NOMINAL_XY) + (dx, dy)
        set_free_body(model, data, "board", np.array([*board_xy, TABLE_TOP_Z + BOARD_HALF[2]]), yaw_quat(dyaw))
        c, s = np.cos(dyaw), np.sin(dyaw)
        placed: list[np.ndarray] = []
        bands = rng.permutation(len(ITEMS))
        for name, band in zip(ITEMS, bands):
            region = UniformBox((ITEM_BANDS[band][0], ITEM_Y[0]), (ITEM_BANDS[band][1], ITEM_Y[1]))
            for _ in range(100):
                local = region.sample(rng)
                if all(np.linalg.norm(local - p) >= ITEM_MIN_GAP for p in placed):
                    break
            placed.append(local)
            xy = board_xy + np.array([c * local[0] - s * local[1], s * local[0] + c * local[1]])
            z = TABLE_TOP_Z + 2 * BOARD_HALF[2] + ITEM_HALF_HEIGHT[name]
            set_free_body(model, data, name, np.array([*xy, z]), yaw_quat(rng.uniform(-np.pi, np.pi)))
        bx, by = BIN_OFFSET.sample(rng)
        data.mocap_pos[self.bin_mocap] = [BIN_NOMINAL_XY[0] + bx, BIN_NOMINAL_XY[1] + by, 0.0]

        physics.place_robot("g1", perturbed(G1_NOMINAL, G1_OFFSET, rng))
        physics.place_robot("vega1", perturbed(VEGA1_WORK, VEGA1_START_OFFSET, rng))
        for name, handles in physics.robots.items():
            physics.set_robot_joints(name, home_with_arm_noise(handles.robot, rng, JOINT_NOISE))
        self.board_stayed_on_table = True

    def update(self, data) -> None:
        if not board_on_table(self, data):
            self.board_stayed_on_table = False

    def forfeited(self, data) -> bool:
        """The board must stay on the table to the end of the episode for any point."""
        return not self.board_stayed_on_table

    def progress(self, data, stage: int) -> float:
        """| stage | term | weight |
        |---|---|---|
        | 0 (to partial containment) | per robot, its nearer hand to its end's far corner (the experts' grasp point): tail over 0.5 m | 1/8 each |
        | | per robot, its end's far corner above its rest height: 1 from END_LIFT_M, tail over 0.25 m | 1/8 each |
        | | the nearest item's horizontal distance to the bin: 1 within 5 cm, tail over 0.8 m | 1/2 |
        | 1 (to full containment) | the same four reach and lift terms | 1/8 each |
        | | each item's horizontal distance to the bin, as above | 1/6 each |

        0 once the board has left the table (it can score nothing more). The reach and lift terms
        give the arms a gradient before any item moves; one end lifted alone earns its own two."""
        if not self.board_stayed_on_table:
            return 0.0
        centre = data.mocap_pos[self.bin_mocap][:2]
        terms = [near(float(np.linalg.norm(p[:2] - centre)), margin=0.8, within=0.05) for p in data.xpos[self.item_ids]]
        arms = []
        for name, (panel, local) in self.end_panels.items():
            corner = data.xpos[panel] + data.xmat[panel].reshape(3, 3) @ local
            arms.append(near(pad_distance(data, self.pads[name], corner), margin=0.5))
            arms.append(at_least(float(corner[2]) - (TABLE_TOP_Z + BOARD_HALF[2]), END_LIFT_M, margin=0.25))
        return 0.5 * mean(arms) + 0.5 * (max(terms) if stage == 0 else mean(terms))

    def diagnostics(self, data) -> dict:
        # The angle between the board's normal and the vertical: acos of its rotation's (z, z) entry.
        zz = float(data.xmat[self.board_id, 8])
        tilt = math.degrees(math.acos(min(1.0, max(-1.0, zz))))
        return {"items_in_container": items_in_bin(self, data),
                "board_on_table": board_on_table(self, data) and self.board_stayed_on_table,
                "board_tilt_deg": tilt}


class BoardTiltingOOD(BoardTilting):
    """The paper's out-of-distribution T3: the white board entirely covered by a black cover."""

    name = "BoardTilting-OOD"
    variant_of = "BoardTilting"

    @classmethod
    def edit_scene(cls, spec) -> None:
        spec.material("whiteboard").rgba = [0.04, 0.04, 0.045, 1.0]


def corner_grasps(board_pos: np.ndarray, board_rot: np.ndarray, depth: float,
                  inset: float = GRASP_INSET) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per role ("g1", "vega1"), the world grasp-site pose (position (3,) m, rotation (3, 3)) that
    pinches the board's far corner: `depth` m inside the board's end, `inset` m inside its far
    edge, for the board at `board_pos`, `board_rot` (world). Grasp-site axes: approach along the
    board toward its middle, closing vertical (a finger above and one below the board's end)."""
    hx = BOARD_HALF[0] - depth
    hy = BOARD_HALF[1] - inset
    yaw = np.arctan2(board_rot[1, 0], board_rot[0, 0])
    return {"g1": (board_pos + board_rot @ np.array([-hx, hy, 0.0]), rot_z(yaw)),
            "vega1": (board_pos + board_rot @ np.array([hx, hy, 0.0]), rot_z(yaw) @ np.diag([-1.0, 1.0, -1.0]))}


def tilt_hinge(board_pos: np.ndarray, board_rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(pivot (3,), axis (3,)) of the tilt, world: the table's -y edge under the board's centre,
    along the board's long axis."""
    return np.array([board_pos[0], -TABLE_HALF_XY[1], TABLE_TOP_Z]), board_rot[:, 0]


def tilted(pivot: np.ndarray, axis: np.ndarray, angle: float, pos: np.ndarray,
           rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A pose (position, rotation; world) turned by `angle` rad about the hinge (pivot, axis)."""
    turn = axis_angle(axis, angle)
    return pivot + turn @ (pos - pivot), turn @ rot
