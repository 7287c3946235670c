"""The retargeting solver: mink differential IK from a table's targets to a robot's joints.

`Retargeter` solves each frame's targets (`duet_envs.retarget.tables`, Targets) with mink
FrameTasks, warm-started from the previous frame, within the joint limits and with a posture
regulariser toward the home posture; `robot_as_human` is its inverse, the human keypoints a table
maps exactly onto a robot configuration.
"""

from __future__ import annotations

import mink
import mujoco
import numpy as np

from duet_envs.human.pipeline.pose import LEFT_HIP, RIGHT_HIP
from duet_envs.retarget.frames import (
    HIP_HEIGHT_RATIO,
    LEFT_EAR,
    LEFT_ELBOW,
    LEFT_INDEX_MCP,
    LEFT_PINKY_MCP,
    LEFT_SHOULDER,
    LEFT_WRIST,
    N_MHR70,
    N_NINE,
    NECK,
    NECK_HEIGHT_RATIO,
    NINE_NAMES,
    NOSE,
    ORIENTED,
    RIGHT_EAR,
    RIGHT_ELBOW,
    RIGHT_INDEX_MCP,
    RIGHT_PINKY_MCP,
    RIGHT_SHOULDER,
    RIGHT_WRIST,
    check_keypoints,
    human_frames,
    nine_joint_frames,
)
from duet_envs.retarget.tables import CONFIGS, RetargetConfig
from duet_envs.robots import ROBOTS, Robot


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
