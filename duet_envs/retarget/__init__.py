"""Human-to-robot motion retargeting in the spirit of General Motion Retargeting (GMR).

The paper retargets its Vega1 operator's upper body with GMR (G1 goes through SONIC, a learned
whole-body tracker, which has no place in a kinematic simulation; here G1 gets the same kinematic
retargeting of its upper body). As in GMR, each robot has a table matching its frames (sites or
bodies) to human frames, with a position and an orientation weight, a scale, a position and a
rotation offset per entry, and a human-height scale for the whole table; the targets are solved
with mink FrameTasks (differential IK, warm-started from the previous frame, joint limits, a
posture regulariser toward the home posture).

## Inputs

- mhr70 keypoints, (70, 3) per frame (SAM 3D Body's convention, `duet_envs.human`; world axes x
  forward, y left, z up; metres; any origin). Frames built from them (`human_frames`):

  | frame | origin | orientation |
  |---|---|---|
  | root | the ground point under the mid-hip (ground: the lowest foot point) | heading: y along the hips, z up |
  | torso | mid-shoulder | y along the shoulders, z from the mid-hip to the mid-shoulder |
  | head | mid-ear | y along the ears, x toward the nose |
  | left_hand / right_hand | centroid of wrist, index and pinky knuckles | x from the wrist to the knuckles, z from the pinky knuckle to the index knuckle |
  | left/right shoulder, elbow, wrist; neck | the keypoint | none |

- the nine joints of `duet_envs.human.pipeline.pose` (9, 3): neck-relative (the pose space, as in a human
  dataset's obs/pose). They carry no orientation but the heading of the hips; their ground is
  taken HIP_HEIGHT_RATIO x the human's height below the mid-hip, and the hands are placed
  HUMAN_HAND beyond the wrists along the forearms.

## Targets

For a table entry with scale s (per axis), offsets p_off (m, in the target frame) and R_off, and
the human root frame (o_h, R_h): with k = reference_height / human_height,

    R_target = R_h^T R_frame R_off
    p_target = root_offset + k s * (R_h^T (p_frame - o_h)) + R_target p_off

in the robot's root frame (G1 pelvis, Vega1 base). The robot's root follows its own controller
(G1 stands in place; Vega1's base is the operator's sticks or the human's base velocity), as in
the paper.

The default tables put the hands (and wrists) where the person's are, relative to the floor and
the hips (scale 1: the tables and objects do not scale with the operator; both robots reach the
simulated demonstrators' working hands within a millimetre, benchmarks/RESULTS.md), and scale
the shoulders and elbows by the robot's size, with low weights: they shape the arm, the hands
lead. `RetargetConfig` is a frozen
dataclass; `dataclasses.replace` it for another mapping (GMR's whole-body tables scale
everything by the height ratio, which suits locomotion more than reaching a table).
"""

from __future__ import annotations

import dataclasses

import mink
import mujoco
import numpy as np

from duet_envs.human.pipeline.pose import LEFT_HIP, NINE_JOINTS, RIGHT_HIP
from duet_envs.robots import ROBOTS, Robot

N_MHR70 = 70
N_NINE = 9
NINE_NAMES = ("neck", "left_wrist", "right_wrist", "left_elbow", "right_elbow", "left_shoulder",
              "right_shoulder", "left_hip", "right_hip")
# mhr70 indices (../shared/human_pipeline.md).
NOSE, LEFT_EAR, RIGHT_EAR = 0, 3, 4
LEFT_SHOULDER, RIGHT_SHOULDER, LEFT_ELBOW, RIGHT_ELBOW = 5, 6, 7, 8
FEET = tuple(range(15, 21))
RIGHT_WRIST, LEFT_WRIST, NECK = 41, 62, 69
# Knuckles (each finger's third joint): right hand 21-40, left 42-61, four points per finger.
RIGHT_INDEX_MCP, RIGHT_PINKY_MCP = 28, 40
LEFT_INDEX_MCP, LEFT_PINKY_MCP = 49, 61
ORIENTED = ("root", "torso", "head", "left_hand", "right_hand", "left_forearm", "right_forearm")
NECK_HEIGHT_RATIO = 0.84  # neck height / body height, standing (anthropometric tables: 0.82-0.85)
HIP_HEIGHT_RATIO = 0.526  # hip-joint height / body height, standing (tables: 0.52-0.53; the simulated people's 0.92 / 1.75)
REFERENCE_HEIGHT = 1.75   # m: the human the default tables are tuned for (GMR's height assumption)


# The human hand frame (module docstring) to a grasp site (x approach, z closing), and the grasp
# site's position in that frame: calibrated on the simulated demonstrators' hands
# (duet_envs.human.sim.body._hand_points, whose grasp sites follow the robots' convention), as GMR
# sets its offsets from a reference pose: about x by +-90 degrees, then 8 degrees about the
# approach-closing plane's normal (the knuckles sit 12 mm toward the closing side).
HAND_ROTATION = {"left": (0.70537, 0.70537, 0.04955, 0.04955), "right": (0.70537, -0.70537, 0.04955, -0.04955)}
HAND_OFFSET = (0.0383, 0.0, -0.008)
HUMAN_HAND = 0.095  # m from the wrist to the grasp site along the hand (duet_envs.human.sim.body: 0.05 + 0.045)


@dataclasses.dataclass(frozen=True)
class Match:
    """One row of a retargeting table.

    robot: site or body name in the robot's model (`frame_type`). human: a human frame (module
    docstring) or, for nine-joint input, one of NINE_NAMES. Weights are mink FrameTask costs
    (position per metre, orientation per radian). scale: per axis (x, y, z) of the human root
    frame. position_offset: m, in the target frame. rotation_offset: (w, x, y, z), R_target =
    R_human R_offset."""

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
        # the person's wrist instead would leave a sweeping hand out of G1's shorter reach (tried:
        # wrists 43 mm off on average, up to 0.37 m, on the Trash Collection demonstrators).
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


# ------------------------------------------------------------------------------------- human side
def _unit(v: np.ndarray, what: str) -> np.ndarray:
    n = np.linalg.norm(v)
    if n < 1e-6:
        raise ValueError(f"degenerate human keypoints: {what} has zero length")
    return v / n


def _frame_yz(y: np.ndarray, z_hint: np.ndarray, what: str) -> np.ndarray:
    """Rotation with y along `y` and z the part of `z_hint` orthogonal to it."""
    y = _unit(y, what)
    z = _unit(z_hint - (z_hint @ y) * y, what)
    return np.stack([np.cross(y, z), y, z], axis=1)


def _frame_xz(x: np.ndarray, z_hint: np.ndarray, what: str) -> np.ndarray:
    x = _unit(x, what)
    z = _unit(z_hint - (z_hint @ x) * x, what)
    return np.stack([x, np.cross(z, x), z], axis=1)


def human_frames(keypoints: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray | None]]:
    """{frame: (position (3,), rotation (3, 3) or None)} of one person's mhr70 keypoints (70, 3),
    in the keypoints' world axes (see the module docstring's table)."""
    k = keypoints
    mid_hip = (k[LEFT_HIP] + k[RIGHT_HIP]) / 2
    mid_sh = (k[LEFT_SHOULDER] + k[RIGHT_SHOULDER]) / 2
    across = k[LEFT_HIP] - k[RIGHT_HIP]
    up = np.array([0.0, 0.0, 1.0])
    heading = _frame_yz(np.array([across[0], across[1], 0.0]), up, "the hips' horizontal span")
    ground = float(k[list(FEET), 2].min())
    frames: dict[str, tuple[np.ndarray, np.ndarray | None]] = {
        "root": (np.array([mid_hip[0], mid_hip[1], ground]), heading),
        "torso": (mid_sh, _frame_yz(k[LEFT_SHOULDER] - k[RIGHT_SHOULDER], mid_sh - mid_hip, "the shoulders")),
        "neck": (k[NECK], None),
    }
    mid_ear = (k[LEFT_EAR] + k[RIGHT_EAR]) / 2
    head = _frame_yz(k[LEFT_EAR] - k[RIGHT_EAR], np.cross(k[NOSE] - mid_ear, k[LEFT_EAR] - k[RIGHT_EAR]), "the head")
    frames["head"] = (mid_ear, head)
    for side, sh, el, wr, idx, pky in (("left", LEFT_SHOULDER, LEFT_ELBOW, LEFT_WRIST, LEFT_INDEX_MCP, LEFT_PINKY_MCP),
                                       ("right", RIGHT_SHOULDER, RIGHT_ELBOW, RIGHT_WRIST, RIGHT_INDEX_MCP, RIGHT_PINKY_MCP)):
        frames[f"{side}_shoulder"] = (k[sh], None)
        frames[f"{side}_elbow"] = (k[el], None)
        frames[f"{side}_wrist"] = (k[wr], None)
        knuckles = (k[idx] + k[pky]) / 2
        frames[f"{side}_hand"] = ((k[wr] + k[idx] + k[pky]) / 3,
                                  _frame_xz(knuckles - k[wr], k[idx] - k[pky], f"the {side} hand"))
    return frames


def _frame_x(x: np.ndarray, what: str) -> np.ndarray:
    """A rotation with x along `x` (z as close to up as x allows)."""
    x = _unit(x, what)
    hint = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    return _frame_xz(x, hint, what)


def nine_joint_frames(joints: np.ndarray, human_height: float) -> dict[str, tuple[np.ndarray, np.ndarray | None]]:
    """Frames of the nine joints (9, 3; neck-relative, robot-aligned): the joints' positions, the
    root on the ground NECK_HEIGHT_RATIO x human_height below the neck, under the mid-hip, heading
    +x, and per arm a "forearm" frame at the wrist with x from the elbow to the wrist (the nine
    joints say nothing of the hand, so the tables continue the forearm by a position offset)."""
    mid_hip = (joints[7] + joints[8]) / 2
    across = joints[7] - joints[8]
    across[2] = 0.0
    # Heading from the hips, as for mhr70 (the pose space's R_role need not face the person along
    # +x); a robot's own pose with both hips on one point (Vega1) is taken as aligned already.
    heading = _frame_yz(across, np.array([0.0, 0.0, 1.0]), "the hips") if np.linalg.norm(across) > 0.01 else np.eye(3)
    frames = {name: (joints[i], None) for i, name in enumerate(NINE_NAMES)}
    for side in ("left", "right"):
        wrist, elbow = joints[NINE_NAMES.index(f"{side}_wrist")], joints[NINE_NAMES.index(f"{side}_elbow")]
        frames[f"{side}_forearm"] = (wrist, _frame_x(wrist - elbow, f"the {side} forearm"))
    # The ground from the hips, not the neck: a person leaning over a table lowers the neck far
    # more than the hips (tried: the neck put the simulated demonstrators' hands 0.1-0.2 m high).
    frames["root"] = (np.array([mid_hip[0], mid_hip[1], mid_hip[2] - HIP_HEIGHT_RATIO * human_height]), heading)
    return frames


def estimate_height(keypoints: np.ndarray) -> float:
    """A standing person's height (m) from mhr70 keypoints (70, 3) or (T, 70, 3): the neck's
    height above the lowest foot point over NECK_HEIGHT_RATIO (median over frames)."""
    k = np.asarray(keypoints, float).reshape(-1, N_MHR70, 3)
    neck = k[:, NECK, 2] - k[:, list(FEET), 2].min(axis=1)
    return float(np.median(neck) / NECK_HEIGHT_RATIO)


def check_keypoints(keypoints, *, sequence: bool = False) -> np.ndarray:
    """Validate human keypoints: (70, 3) or (9, 3) per frame, (T, ...) with `sequence`; finite.
    Raises ValueError naming the problem."""
    try:
        k = np.asarray(keypoints, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"human keypoints must be a numeric array: {err}") from None
    frame_shape = k.shape[1:] if sequence else k.shape
    if (sequence and k.ndim != 3) or frame_shape not in ((N_MHR70, 3), (N_NINE, 3)):
        want = "(T, 70, 3) or (T, 9, 3)" if sequence else "(70, 3) (mhr70) or (9, 3) (the nine joints)"
        raise ValueError(f"human keypoints have shape {k.shape}, expected {want}")
    bad = ~np.isfinite(k).all(axis=-1)
    if bad.any():
        where = np.argwhere(bad)[:5].tolist()
        raise ValueError(f"human keypoints contain NaN or inf at {'(frame, keypoint)' if sequence else 'keypoint'} "
                         f"{where if sequence else [w[0] for w in where]}")
    return k


# ------------------------------------------------------------------------------------- the solver
class Retargeter:
    """Retargets one person's keypoints, frame by frame, to one robot's joint targets.

    robot: "g1" or "vega1" (or a Robot). config: its RetargetConfig (default CONFIGS[robot]).
    human_height: the person's height (m); default the table's reference height (no scaling).
    Call it with (70, 3) or (9, 3) keypoints; it returns joint targets (rad) in the robot's joint
    order (`Robot.joints`, the action's joint block), warm-started from the previous call.
    """

    def __init__(self, robot: str | Robot, config: RetargetConfig | None = None, human_height: float | None = None):
        self.robot = ROBOTS[robot] if isinstance(robot, str) else robot
        self.config = config or CONFIGS[self.robot.name]
        if self.config.robot != self.robot.name:
            raise ValueError(f"config is for {self.config.robot!r}, not {self.robot.name!r}")
        self.human_height = float(human_height or self.config.reference_height)
        if not np.isfinite(self.human_height) or self.human_height <= 0.5:
            raise ValueError(f"human_height must be a height in metres above 0.5, got {human_height}")
        self.model = self.robot.build(fixed_root=True).compile()
        self.data = mujoco.MjData(self.model)
        self.configuration = mink.Configuration(self.model)
        self.joint_qpos = np.array([self.model.joint(j).qposadr[0] for j in self.robot.joints])
        self.home = self.robot.home_qpos()
        self.tasks = {}
        for kind in ("mhr70", "nine_joint"):
            tasks = []
            for m in getattr(self.config, kind):
                if m.frame_type not in ("site", "body"):
                    raise ValueError(f"{m.robot}: frame_type must be 'site' or 'body', not {m.frame_type!r}")
                tasks.append(mink.FrameTask(m.robot, m.frame_type, position_cost=m.position_weight,
                                            orientation_cost=m.orientation_weight, lm_damping=1e-2))
            self.tasks[kind] = tasks
        self.posture = mink.PostureTask(self.model, cost=self.config.posture_cost)
        self.limits = [mink.ConfigurationLimit(self.model)]
        fingers = [j for pair in self.robot.finger_joints for j in pair]
        frozen = [self.model.joint(j).dofadr[0] for j in (*self.config.frozen, *fingers)]
        self.constraints = [mink.DofFreezingTask(self.model, dof_indices=frozen)] if frozen else []
        self.last_targets: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.reset()

    def reset(self, joint_qpos: np.ndarray | None = None) -> None:
        """Start from `joint_qpos` (rad, the robot's joint order; default home). The posture
        task pulls toward home whatever the start."""
        q = np.zeros(self.model.nq)
        q[self.joint_qpos] = self.home
        self.configuration.update(q)
        self.posture.set_target_from_configuration(self.configuration)
        if joint_qpos is not None:
            q[self.joint_qpos] = np.asarray(joint_qpos, float)
            self.configuration.update(q)

    @property
    def scale_factor(self) -> float:
        return self.config.reference_height / self.human_height

    def targets(self, keypoints: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """{robot frame: (position (3,), rotation (3, 3))} targets in the robot's root frame."""
        k = check_keypoints(keypoints)
        kind = "mhr70" if k.shape[0] == N_MHR70 else "nine_joint"
        frames = human_frames(k) if kind == "mhr70" else nine_joint_frames(k, self.human_height)
        o_h, r_h = frames["root"]
        out = {}
        for m in getattr(self.config, kind):
            p, r = frames[m.human]
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, np.asarray(m.rotation_offset, float))
            # A frame without orientation (a joint's position) takes the root's: its offsets are
            # then in the human root frame's axes.
            r_target = r_h.T @ (r_h if r is None else r) @ rot.reshape(3, 3)
            p_target = (np.asarray(self.config.root_offset) + self.scale_factor * np.asarray(m.scale) * (r_h.T @ (p - o_h))
                        + r_target @ np.asarray(m.position_offset))
            out[m.robot] = (p_target, r_target)
        return out

    def __call__(self, keypoints: np.ndarray) -> np.ndarray:
        k = check_keypoints(keypoints)
        kind = "mhr70" if k.shape[0] == N_MHR70 else "nine_joint"
        targets = self.targets(k)
        tasks = self.tasks[kind]
        for task, m in zip(tasks, getattr(self.config, kind)):
            p, r = targets[m.robot]
            task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(r), p))
        dt = 0.1
        for _ in range(self.config.iterations):
            vel = mink.solve_ik(self.configuration, [*tasks, self.posture], dt, solver="daqp", damping=1e-3,
                                limits=self.limits, constraints=self.constraints)
            self.configuration.integrate_inplace(vel, dt)
            if np.abs(vel).max() * dt < self.config.tolerance:
                break
        self.last_targets = targets
        return self.configuration.q[self.joint_qpos].copy()

    def frame_pose(self, name: str, frame_type: str = "site") -> tuple[np.ndarray, np.ndarray]:
        """Position and rotation of a robot frame in the root frame, at the current solution."""
        t = self.configuration.get_transform_frame_to_world(name, frame_type)
        return t.translation(), t.rotation().as_matrix()

    def position_errors(self) -> dict[str, float]:
        """|reached - target| (m) of each position-weighted entry, for the last call."""
        kinds = {m.robot: m for kind in ("mhr70", "nine_joint") for m in getattr(self.config, kind)}
        return {name: float(np.linalg.norm(self.frame_pose(name, kinds[name].frame_type)[0] - p))
                for name, (p, _) in self.last_targets.items() if kinds[name].position_weight > 0}

    def retarget_sequence(self, keypoints: np.ndarray) -> np.ndarray:
        """(T, n_joints) joint targets for (T, 70, 3) or (T, 9, 3) keypoints, from the current state."""
        k = check_keypoints(keypoints, sequence=True)
        return np.stack([self(frame) for frame in k])

    def fk(self, joint_qpos: np.ndarray) -> mujoco.MjData:
        """Forward kinematics of the robot (fixed root) at `joint_qpos` (rad, joint order)."""
        self.data.qpos[:] = 0.0
        self.data.qpos[self.joint_qpos] = joint_qpos
        mujoco.mj_kinematics(self.model, self.data)
        return self.data

    def hand_positions(self, joint_qpos: np.ndarray) -> np.ndarray:
        """(2, 3) grasp-site positions (m, root frame) at `joint_qpos`."""
        d = self.fk(joint_qpos)
        return np.stack([d.site(s).xpos.copy() for s in self.robot.grasp_sites])


# ------------------------------------------------------------------------------------- robot as human
def robot_as_human(robot: str, joint_qpos: np.ndarray, *, form: str = "mhr70", config: RetargetConfig | None = None,
                   human_height: float | None = None) -> np.ndarray:
    """The human keypoints that the table maps exactly onto the robot at `joint_qpos`: (70, 3)
    mhr70 (world axes, the root at the origin heading +x) or (9, 3) nine joints (form "nine").

    The inverse of `Retargeter.targets`, for tests and for synthetic human motion made from robot
    motion. Exact for every entry whose human frame is not shared; the torso frame also depends on
    the hips, so it is exact only with G1's waist at home. Keypoints no entry uses get plausible
    human positions (face near the neck, fingers ahead of the knuckles, feet on the ground)."""
    r = Retargeter(robot, config, human_height)
    d = r.fk(np.asarray(joint_qpos, float))
    k_scale = r.scale_factor
    offset = np.asarray(r.config.root_offset)
    table = r.config.mhr70 if form == "mhr70" else r.config.nine_joint
    frames: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for m in table:
        obj = d.site(m.robot) if m.frame_type == "site" else d.body(m.robot)
        p_r, r_r = obj.xpos.copy(), obj.xmat.reshape(3, 3).copy()
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, np.asarray(m.rotation_offset, float))
        r_frame = r_r @ rot.reshape(3, 3).T
        # The target rotation the forward map gives: the frame's own, or the offset alone for a
        # frame without orientation (the root here is the identity).
        r_target = r_r if m.human in ORIENTED else rot.reshape(3, 3)
        p_frame = (p_r - r_target @ np.asarray(m.position_offset) - offset) / (k_scale * np.asarray(m.scale))
        frames[m.human] = (p_frame, r_frame)
    height = r.human_height
    hip_z = HIP_HEIGHT_RATIO * height
    if form == "nine":
        neck = np.array([0.0, 0.0, NECK_HEIGHT_RATIO * height])
        nine = np.zeros((N_NINE, 3))
        defaults = {"left_hip": (0.0, 0.09, hip_z), "right_hip": (0.0, -0.09, hip_z), "neck": tuple(neck)}
        for i, name in enumerate(NINE_NAMES):
            nine[i] = frames[name][0] if name in frames else defaults.get(name, neck)
        return nine - neck
    k = np.zeros((N_MHR70, 3))
    k[LEFT_HIP], k[RIGHT_HIP] = (0.0, 0.09, hip_z), (0.0, -0.09, hip_z)
    shoulder_z = 0.82 * height
    k[LEFT_SHOULDER] = frames["left_shoulder"][0] if "left_shoulder" in frames else (0.0, 0.18, shoulder_z)
    k[RIGHT_SHOULDER] = frames["right_shoulder"][0] if "right_shoulder" in frames else (0.0, -0.18, shoulder_z)
    mid_sh = (k[LEFT_SHOULDER] + k[RIGHT_SHOULDER]) / 2
    k[NECK] = mid_sh + (0, 0, 0.05)
    head_p, head_r = frames.get("head", (mid_sh + (0, 0, 0.17), np.eye(3)))
    k[LEFT_EAR], k[RIGHT_EAR] = head_p + 0.07 * head_r[:, 1], head_p - 0.07 * head_r[:, 1]
    k[NOSE] = head_p + 0.1 * head_r[:, 0]
    k[1], k[2] = k[NOSE] + 0.03 * head_r[:, 1] + 0.03 * head_r[:, 2], k[NOSE] - 0.03 * head_r[:, 1] + 0.03 * head_r[:, 2]
    for side, el, wr, base, idx, pky in (("left", LEFT_ELBOW, LEFT_WRIST, 42, LEFT_INDEX_MCP, LEFT_PINKY_MCP),
                                         ("right", RIGHT_ELBOW, RIGHT_WRIST, 21, RIGHT_INDEX_MCP, RIGHT_PINKY_MCP)):
        p, rot = frames[f"{side}_hand"] if f"{side}_hand" in frames else (frames[f"{side}_wrist"][0], np.eye(3))
        length, half_width = 0.09, 0.04
        # Inverse of human_frames' hand: the centroid of wrist and knuckles at p, x and z as rot's.
        k[wr] = p - (2 / 3) * length * rot[:, 0]
        k[idx] = p + (1 / 3) * length * rot[:, 0] + half_width * rot[:, 2]
        k[pky] = p + (1 / 3) * length * rot[:, 0] - half_width * rot[:, 2]
        if f"{side}_wrist" in frames and f"{side}_hand" not in frames:
            k[wr] = frames[f"{side}_wrist"][0]
        k[el] = frames[f"{side}_elbow"][0] if f"{side}_elbow" in frames else k[wr] - 0.25 * rot[:, 0]
        # The other finger points: four per finger, knuckle to tip, spread across the hand.
        for finger in range(5):
            across = half_width * (1 - finger / 2)  # thumb-most +, pinky -
            knuckle = p + (1 / 3) * length * rot[:, 0] + across * rot[:, 2]
            for j in range(4):  # tip, first, second, third joint
                point = knuckle + (3 - j) * 0.025 * rot[:, 0]
                idx_j = base + 4 * finger + j
                if idx_j not in (idx, pky):
                    k[idx_j] = point
    for i, side in ((63, LEFT_ELBOW), (64, RIGHT_ELBOW), (65, LEFT_ELBOW), (66, RIGHT_ELBOW)):
        k[i] = k[side]
    k[67], k[68] = k[LEFT_SHOULDER] + (0, 0, 0.03), k[RIGHT_SHOULDER] + (0, 0, 0.03)
    for i, y in ((11, 0.09), (12, -0.09)):
        k[i] = (0.0, y, hip_z / 2)
    for i, y in ((13, 0.09), (14, -0.09)):
        k[i] = (0.0, y, 0.08)
    for base_i, y in ((15, 0.09), (18, -0.09)):
        k[base_i], k[base_i + 1], k[base_i + 2] = (0.18, y, 0.0), (0.15, y * 1.4, 0.0), (-0.05, y, 0.0)
    return k


def nine_joints_of(keypoints: np.ndarray) -> np.ndarray:
    """(…, 9, 3) the nine joints (neck-relative) of mhr70 keypoints (…, 70, 3), unrotated."""
    k = np.asarray(keypoints, float)
    j = k[..., list(NINE_JOINTS), :]
    return j - j[..., :1, :]


# ------------------------------------------------------------------------------------- human datasets
HUMAN_TIME_SCALE = 1.5  # the paper: human clips run 1.5 x faster than the robots' ("Data Preprocessing")
SOURCES = ("pose", "simulation")


def _resample(values: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Linear interpolation of (T, ...) samples at fractional frame indices `times`."""
    lo = np.clip(np.floor(times).astype(int), 0, len(values) - 1)
    hi = np.clip(lo + 1, 0, len(values) - 1)
    w = (times - lo).reshape(-1, *([1] * (values.ndim - 1)))
    return (1 - w) * values[lo] + w * values[hi]


def retarget_human_dataset(path, out, *, source: str = "pose", time_scale: float = HUMAN_TIME_SCALE,
                           overwrite: bool = False, progress: bool = False) -> dict:
    """Turn a human dataset (modality "human") into a joint-space robot dataset: an extra baseline
    for the paper's experiment (retargeted human data, robot-only training), beside its pose-space
    pretraining. Returns a summary with the retargeting errors.

    source: "pose": the dataset's own pose (the nine joints per person, what a real human dataset
        holds); the pose space carries no hand state, so the grasp commands are 0 (open) and the
        hands continue the forearms by HUMAN_HAND. "simulation": the
        simulated demonstrators' ground truth for each episode's seed (duet_envs.human.sim.scene):
        all 70 mhr70 keypoints (hand orientations) and the plan's grip as grasp commands.
    time_scale: human clips are this much faster than the robots' (the paper's 1.5): episodes are
        resampled to this many times their length (keypoints and grasp linearly, images nearest)
        and base velocities divided by it, so the robots move at robot speed.

    Per episode: obs/pose is the robots' pose by forward kinematics of the retargeted joints (and
    the person's base velocity); action/joints[t] the joint targets of step t + 1 (the action
    leads to the next pose, as in the recorded datasets) with the grasp commands; the images and
    milestones are the human episode's. The result is not replayable in the simulator (the robots
    never ran it); meta["retarget"] says so and holds the errors, meta["recording"] the human
    dataset's collection effort.
    """
    from duet_envs.action import ActionLayout
    from duet_envs.datasets import DemoDataset
    from duet_envs.datasets.record import _versions
    from duet_envs.datasets.writer import DatasetWriter
    from duet_envs.pose import BASE_VELOCITY_SLICE, G1_SLICE, VEGA1_SLICE
    from duet_envs.registration import make_task

    if source not in SOURCES:
        raise ValueError(f"unknown source {source!r}; expected one of {SOURCES}")
    if not np.isfinite(time_scale) or time_scale <= 0:
        raise ValueError(f"time_scale must be positive, got {time_scale}")
    layout = ActionLayout(ROBOTS.values(), "joint")
    block = np.array([i for s in layout.segments if s.kind in ("joints", "grasp") for i in range(s.start, s.stop)])
    slices = {"g1": G1_SLICE, "vega1": VEGA1_SLICE}
    errors: dict[str, list[float]] = {"g1": [], "vega1": []}
    with DemoDataset(path) as human:
        if human.modality != "human":
            raise ValueError(f"{path}: modality {human.modality!r}, expected a human dataset")
        task = human.meta["task"]
        milestones = human.meta.get("milestones") or [m.name for m in make_task(task).milestones]
        size = human.meta["image_size"]
        meta = {"task": task, "fps": human.meta.get("fps", 10), "modality": "robot",
                "source": f"retargeted-human:{source}", "image_size": size, "milestones": milestones,
                "action_names": layout.names, "joint_block_names": [layout.names[i] for i in block],
                "features": {"obs/g1_rgb": [*size, 3], "obs/vega1_rgb": [*size, 3], "obs/pose": [57],
                             "action/joints": [len(block)], "action/base_velocity": [3],
                             "action/full": [layout.size], "milestones": [len(milestones)]},
                "versions": _versions(), "recording": human.meta.get("recording"),
                "retarget": {"human_dataset": str(path), "source": source, "time_scale": time_scale,
                             "replayable": False}}
        writer = DatasetWriter(out, meta, overwrite=overwrite)
        scene = None
        for e in range(len(human)):
            arrays = human.episode(e)
            attrs = human.episode_attrs(e)
            pose = arrays["obs/pose"].astype(np.float64)
            length = len(pose)
            people: dict[str, np.ndarray] = {}
            grasp = {name: np.zeros((length, 2)) for name in ROBOTS}
            if source == "pose":
                for name in ROBOTS:
                    people[name] = pose[:, slices[name]].reshape(length, N_NINE, 3)
            else:
                from duet_envs.human.sim.body import forward
                from duet_envs.human.sim.scene import HumanScene

                scene = scene or HumanScene(task, master_size=(48, 64), head_size=8)
                scene.reset(int(attrs["seed"]))
                for name in ROBOTS:
                    postures = [scene.plan.posture(name, k / meta["fps"]) for k in range(length)]
                    people[name] = np.stack([forward(p).keypoints for p in postures])
                    grasp[name] = np.array([[p.grip["left"], p.grip["right"]] for p in postures])
            n_out = round((length - 1) * time_scale) + 1
            times = np.arange(n_out) / time_scale
            nearest = np.clip(np.round(times).astype(int), 0, length - 1)
            base = _resample(pose[:, BASE_VELOCITY_SLICE], times) / time_scale
            robot_pose = np.zeros((n_out, 57))
            full = np.zeros((n_out, layout.size))
            parts: dict[str, dict[str, np.ndarray]] = {name: {} for name in ROBOTS}
            for seg in layout.segments:  # column views, per robot and kind
                parts[seg.robot][seg.kind] = full[:, seg.start:seg.stop]
            for name, robot in ROBOTS.items():
                retarget = Retargeter(name)
                seq = _resample(people[name], times)
                q = np.zeros((n_out, robot.n_joints))
                for t in range(n_out):
                    q[t] = retarget(seq[t])
                    kind = "mhr70" if seq.shape[1] == N_MHR70 else "nine_joint"
                    errors[name] += [v for k, v in retarget.position_errors().items() if k in REPORTED_FRAMES[kind][name]]
                    d = retarget.fk(q[t])
                    kp = np.stack([d.site(s).xpos for s in robot.keypoints])
                    robot_pose[t, slices[name]] = (kp - kp[0]).ravel()
                lead = np.minimum(np.arange(n_out) + 1, n_out - 1)
                parts[name]["joints"][:] = q[lead]
                parts[name]["grasp"][:] = np.clip(_resample(grasp[name], times)[lead], 0.0, 1.0)
                if "base" in parts[name]:
                    parts[name]["base"][:] = base[lead]
            robot_pose[:, BASE_VELOCITY_SLICE] = base
            marks = arrays.get("milestones")
            marks = marks[nearest] if marks is not None else np.zeros((n_out, len(milestones)), bool)
            writer.add_episode({"obs/g1_rgb": human.images(e, "g1_rgb", slice(None))[nearest],
                                "obs/vega1_rgb": human.images(e, "vega1_rgb", slice(None))[nearest],
                                "obs/pose": robot_pose.astype(np.float32), "action/full": full,
                                "action/joints": full[:, block].astype(np.float32),
                                "action/base_velocity": full[:, -3:].astype(np.float32), "milestones": marks},
                               {"seed": int(attrs.get("seed", e)), "task": task,
                                "success": bool(attrs.get("success", True)), "points": float(attrs.get("points", 0.0))})
            if progress:
                print(f"episode {e}: {length} human frames -> {n_out} robot steps")
        if scene is not None:
            scene.close()
    summary = {"episodes": len(human), "source": source, "time_scale": time_scale}
    for name, values in errors.items():
        v = np.asarray(values) * 1000
        frames = "hands" if source == "simulation" else "hands along the forearm"
        summary[f"{name}_hand_error_mm"] = ({"frames": frames, "mean": float(v.mean()), "p95": float(np.percentile(v, 95)),
                                             "max": float(v.max())} if len(v) else None)
    meta_retarget = dict(meta["retarget"], errors=summary)
    writer.finalize(retarget=meta_retarget)
    return summary


# The matched frames whose error a conversion reports: the hands (mhr70), or from the nine joints
# the hands placed along the forearms (the nine joints hold no hand).
REPORTED_FRAMES = {"mhr70": {"g1": ("left_hand_grasp", "right_hand_grasp"), "vega1": ("L_hand_grasp", "R_hand_grasp")},
                   "nine_joint": {"g1": ("left_hand_grasp", "right_hand_grasp"), "vega1": ("L_hand_grasp", "R_hand_grasp")}}


def main(argv: list[str] | None = None) -> int:
    """python -m duet_envs.retarget HUMAN.hdf5 --out ROBOT.hdf5 [--source pose|simulation]"""
    import argparse
    import sys

    parser = argparse.ArgumentParser(prog="python -m duet_envs.retarget",
                                     description="Turn a human dataset into a joint-space robot dataset by retargeting.")
    parser.add_argument("human", help="a human dataset (modality human)")
    parser.add_argument("--out", required=True, help="the robot dataset to write")
    parser.add_argument("--source", choices=SOURCES, default="pose",
                        help="pose: the dataset's nine joints; simulation: the simulated demonstrators' ground truth")
    parser.add_argument("--time-scale", type=float, default=HUMAN_TIME_SCALE)
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        summary = retarget_human_dataset(args.human, args.out, source=args.source, time_scale=args.time_scale,
                                         overwrite=args.overwrite, progress=True)
    except (ValueError, FileNotFoundError, FileExistsError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for name in ROBOTS:
        e = summary[f"{name}_hand_error_mm"]
        if e:
            print(f"{name}: {e['frames']} target error mean {e['mean']:.1f} mm, p95 {e['p95']:.1f}, max {e['max']:.1f}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
