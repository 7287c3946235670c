"""The centralised Gymnasium env: both robots, one Dict observation, one action.

    env = gym.make("Duet/BoardTilting-v0", obs_mode="rgb")

This is the view the paper's policy has: both egocentric cameras, the 57-number pose, one action
for both robots. `duet_envs.parallel_env(...)` wraps it as a PettingZoo ParallelEnv.

## Timing

| quantity | value |
|---|---|
| env step (policy, recording) | 0.1 s (10 Hz, the paper's rate) |
| physics time step | 10 ms (100 Hz), `implicitfast` integrator, elliptic friction cones (impratio 3) |
| substeps per env step | 10 |
| Vega1 command smoothing | MuJoCo `filterexact` actuator dynamics, tau = 0.199 s: exactly the paper's EMA, a = 0.01 per 2 ms tick |

The paper's low-level loops run at 500 Hz; the physics here runs at 100 Hz, and the EMA is
converted by its time constant (`duet_envs.robots.base.ema_time_constant`), so the smoothing a
command sees is the same. Objects at rest stay at rest at this step (tests check it).

## Action

The action is a flat float32 vector: G1's part, then Vega1's (see `duet_envs.action` for every
index, units and limits). Targets out of range are clipped to the joint limits, grasp commands to
[0, 1], base velocities to their limits. An action of the wrong shape, or with NaN or inf, raises
`ValueError`.

## Observation (`obs_mode`)

| key | shape | modes | meaning |
|---|---|---|---|
| `g1_qpos`, `vega1_qpos` | (17,), (20,) | all | joint positions (rad), action order |
| `g1_qvel`, `vega1_qvel` | (17,), (20,) | all | joint velocities (rad/s) |
| `g1_grasp`, `vega1_grasp` | (2,) | all | measured closure of each hand, 0 open .. 1 closed |
| `vega1_base` | (6,) | all | base x, y (m, world), yaw (rad); vx, vy (m/s), wz (rad/s) in the base frame |
| `g1_root` | (3,) | all | G1's pelvis x, y (m, world) and yaw (rad): where it was placed at reset (it stands still) |
| `g1_hands`, `vega1_hands` | (14,) | all | each hand's grasp site (between the pads; left, right): position (m, world) and quaternion (w, x, y, z) |
| `pose` | (57,) | all | the paper's pose: 9 keypoints per robot, head-relative, then Vega1's base velocity command |
| `objects` | (7 n,) | `state` | each task object's position (m, world) and quaternion (w, x, y, z) |
| `g1_rgb`, `vega1_rgb` | (H, W, 3) uint8 | `rgb` | G1 head RealSense, Vega1 ZED left eye; 224 x 224 by default (`image_size`) |

Every Box is finite: joint positions within their limits widened by 0.2 rad, keypoints within
2.5 m of the head, the base command within its limits, quaternions within [-1, 1], and the rest
far beyond what a stable episode reaches (`duet_envs.constants`' `OBS_*`: world positions 20 m,
yaw 100 rad, speeds 50 rad/s and 10 m/s); each observation is clipped to its bounds.

`pose` frames: for each robot, the keypoints minus its head keypoint, expressed in the robot's
root frame (G1 pelvis, Vega1 base; x forward, y left, z up), in metres. The head entry is
therefore zero. The last three numbers are the base velocity command (vx, vy, wz) last sent to
Vega1, in its base frame (the paper's velocity pseudo-joint).

## Reward, termination, info

Reward is the points gained this step (the paper's metric: 0.5 per milestone), so the return of an
episode is its points. Episodes end by truncation at the task's clip length (T3: 20 s, 200
steps); `terminate_on_success=True` ends them once every milestone is achieved. A physics
instability (non-finite state or a MuJoCo bad-acceleration warning) ends the episode with
`truncated=True` and `info["physics_unstable"] = True`.

`info`: `milestones` (name -> achieved so far), `points`, `is_success`, `physics_unstable`, and
the task's diagnostics.

## Version history
- v0: first release.
- This revision (the ids stay -v0; datasets and runs made before it have no task fingerprint and
  are refused as stale, see `duet_envs.fingerprint`):
  - milestones are sequential: a milestone counts only once its predecessors are achieved;
  - Board Tilting forfeits every point when the board leaves the table; its board is flexible
    (five panels joined by torsion and bending springs), its table stands against a wall, its bin
    is 1.2 m long and one item lies near each end and one in the middle, so that one robot lifting
    its end alone leaves the far item on the board (the task file's collaboration note); the
    experts tilt to 40 degrees (was 32);
  - Box Organization counts G1's object as cleared only if G1 cleared it: a Vega1 or box contact
    with the object or with G1 before then voids the episode's points (the task file's
    collaboration note);
  - every robot link collides with the world (before: only the hands and Vega1's base);
  - task fingerprints (`env.fingerprint`: the task's name, revision and compiled physics) are
    stored in datasets, ACT runs and results.json, and checked when a dataset is replayed or
    trained on and when a run is evaluated (`--allow-stale` to use an older one anyway);
  - the third-person view (`render_mode="rgb_array"`) frames both robots in every task (a
    camera pose per task, `Task.overview_camera`).
- Later, for learners, with the physics and so the fingerprints unchanged: `reward_mode="dense"`,
  the normalised control modes `joint_delta` and `ee_delta`, and finite observation bounds (each
  observation clipped to them; before, every Box but the images was unbounded).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from duet_envs.errors import DuetResetNeeded, DuetValueError, is_whole_number
from duet_envs.fingerprint import task_fingerprint
from duet_envs.action import ActionLayout
from duet_envs.constants import (CONTROL_HZ, CONTROL_MODES, EE_DELTA_M, EE_DELTA_RAD, JOINT_DELTA_RAD, OBS_BASE_SPEED,
                                 OBS_JOINT_MARGIN_RAD, OBS_JOINT_SPEED, OBS_KEYPOINT_M, OBS_MODES, OBS_WORLD_M,
                                 OBS_YAW_RAD, REWARD_MODES)
from duet_envs.robots.ik import ArmIK
from duet_envs.pose import POSE_SIZE, pose_vector
from duet_envs.registration import make_task
from duet_envs.robots import ROBOTS
from duet_envs.robots.handles import RobotHandles
from duet_envs.scene import compile_task_scene
from duet_envs.tasks.base import Physics, RootPose, Task
from duet_envs.tasks.milestones import MilestoneLatch
from duet_envs.tasks.shaping import staged

RENDER_SIZE = (480, 640)  # (height, width) of the third-person view
MAX_IMAGE_SIDE = 2048  # px: a 2048 x 2048 frame is 12 MB per camera and step


class DuetEnv(gym.Env):
    """Centralised two-robot env for one DUET task. Keyword arguments are the configuration.

    Args:
        task: task name ("BoardTilting") or a registered id ("Duet/BoardTilting-v0").
        obs_mode: "state", "pose" or "rgb" (see the module docstring).
        render_mode: None or "rgb_array" (a third-person view, 480 x 640).
        image_size: egocentric image size, an int (square) or (height, width). Default 224.
        control_mode: "joint" (joint targets, the paper's action), "ee" (hand poses in each
            robot's root frame, solved to joint targets by mink IK; see docs/action.md), or
            "joint_delta" (for learners: every number in [-1, 1]; the joint targets move by at
            most `JOINT_DELTA_RAD` a step from the held ones, grasps and base command are their
            ranges mapped onto [-1, 1]; out-of-range values are clipped), or "ee_delta" (for
            learners too: per hand a change of the ee mode's target pose, at most `EE_DELTA_M`
            and `EE_DELTA_RAD` a step, grasps and base as in joint_delta). docs/action.md has
            every index of every mode.
        terminate_on_success: end the episode once every milestone is achieved.
        reward_mode: "sparse" (the points gained at the step: the paper's score, summed over an
            episode) or "dense" (a staged, shaped reward in [0, 1] per step, each milestone
            raising its floor; `duet_envs.tasks.shaping`, terms in each task's `progress`).
            `info["points"]` is the paper's score in both.

    Episode length: made directly (`DuetEnv(...)`, `duet_envs.make`), the env truncates after
    `max_episode_steps`, the task's clip; made by `gym.make`, gymnasium's TimeLimit does, at the
    spec's `max_episode_steps` (the clip by default, `gym.make(id, max_episode_steps=N)` else).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_HZ}

    def __init__(self, task: str = "BoardTilting", obs_mode: str = "state",
                 render_mode: str | None = None, image_size: int | tuple[int, int] = 224,
                 control_mode: str = "joint", terminate_on_success: bool = False, reward_mode: str = "sparse"):
        if obs_mode not in OBS_MODES:
            raise DuetValueError(f"unknown obs_mode {obs_mode!r}; expected one of {OBS_MODES}")
        if control_mode not in CONTROL_MODES:
            raise DuetValueError(f"unknown control_mode {control_mode!r}; expected one of {CONTROL_MODES}")
        if reward_mode not in REWARD_MODES:
            raise DuetValueError(f"unknown reward_mode {reward_mode!r}; expected one of {REWARD_MODES}")
        if render_mode not in (None, "rgb_array"):
            raise DuetValueError(f"unknown render_mode {render_mode!r}; expected None or 'rgb_array'")
        image_size = _image_size(image_size)
        if not isinstance(terminate_on_success, (bool, np.bool_)):
            raise DuetValueError(f"terminate_on_success must be True or False, got {terminate_on_success!r}")
        self.obs_mode = obs_mode
        self.render_mode = render_mode
        self.image_size = image_size
        self.control_mode = control_mode
        self.terminate_on_success = bool(terminate_on_success)
        self.reward_mode = reward_mode

        task_cls = make_task(task)
        self.model = compile_task_scene(
            task_cls, offscreen_size=(max(image_size[0], RENDER_SIZE[0]), max(image_size[1], RENDER_SIZE[1])))
        self._fingerprint = task_fingerprint(self.model, task_cls)
        self.data = mujoco.MjData(self.model)
        self.task: Task = task_cls(self.model)
        self.task_name = task_cls.name
        self.n_substeps = int(round(1.0 / CONTROL_HZ / self.model.opt.timestep))
        self.dt = self.n_substeps * self.model.opt.timestep
        self.max_episode_steps = self.task.max_episode_steps

        self.robots = {name: RobotHandles(self.model, name) for name in ROBOTS}
        self.physics = Physics(self.model, self.data, self.robots)
        self._latch = MilestoneLatch(self.task.milestones)
        # The normalised modes command the absolute ones: joint_delta the joint mode (same layout,
        # [-1, 1] bounds), ee_delta the ee mode (its own layout, a pose change per hand).
        self._absolute_mode = {"joint_delta": "joint", "ee_delta": "ee"}.get(control_mode, control_mode)
        self.layout = ActionLayout.from_robots(ROBOTS.values(), "joint" if control_mode == "joint_delta" else control_mode)
        self._absolute_layout = (self.layout if control_mode != "ee_delta" else
                                 ActionLayout.from_robots(ROBOTS.values(), "ee"))
        # End-effector modes: one IK per robot on the arms; waist, torso and head hold still.
        self._ik = ({name: ArmIK(r, frozen=tuple(j for j in r.joints if j not in r.arm_joints))
                     for name, r in ROBOTS.items()} if self._absolute_mode == "ee" else {})
        low, high = self._absolute_layout.bounds()
        self._target_low, self._target_high = low, high  # the absolute mode's limits
        if control_mode in ("joint_delta", "ee_delta"):
            low, high = -np.ones(self.layout.size), np.ones(self.layout.size)
        self.action_space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self._action_low, self._action_high = low, high
        self._targets = np.zeros(self._absolute_layout.size)  # delta modes: the absolute action held
        self.observation_space = self._make_observation_space()

        self._ego_renderer: mujoco.Renderer | None = None
        self._view_renderer: mujoco.Renderer | None = None
        self._base_command = np.zeros(3)
        self._steps = 0
        self._unstable = False
        self._episode = "new"  # "new" (never reset), "running" or "ended" (terminated or truncated)

    @property
    def fingerprint(self) -> str:
        """The task fingerprint (`duet_envs.fingerprint`): 16 hex characters of the task's name,
        revision and compiled physics, computed once when the env is made. Datasets, trained runs
        and results store it; their consumers refuse a file whose fingerprint is not this one."""
        return self._fingerprint

    # ------------------------------------------------------------------ spaces
    def _make_observation_space(self) -> spaces.Dict:
        """The Dict space, every Box finite (the bounds' reasons are in duet_envs.constants);
        `_observation` clips to them."""
        def box(low, high):
            low, high = np.asarray(low, float), np.asarray(high, float)
            return spaces.Box(low, high, shape=low.shape, dtype=np.float64)

        entries: dict[str, spaces.Space] = {}
        for name, h in self.robots.items():
            r, n = h.robot, h.robot.n_joints
            entries[f"{name}_qpos"] = box(r.joint_limits[:, 0] - OBS_JOINT_MARGIN_RAD, r.joint_limits[:, 1] + OBS_JOINT_MARGIN_RAD)
            entries[f"{name}_qvel"] = box(np.full(n, -OBS_JOINT_SPEED), np.full(n, OBS_JOINT_SPEED))
            entries[f"{name}_grasp"] = box(np.zeros(r.n_grasp), np.ones(r.n_grasp))
            entries[f"{name}_hands"] = box(*(np.tile(np.array([sign * OBS_WORLD_M] * 3 + [sign] * 4), r.n_grasp)
                                              for sign in (-1.0, 1.0)))
            if r.base_velocity_limits is not None:
                limit = np.array([OBS_WORLD_M, OBS_WORLD_M, OBS_YAW_RAD] + [OBS_BASE_SPEED] * 3)
                entries[f"{name}_base"] = box(-limit, limit)
            else:
                limit = np.array([OBS_WORLD_M, OBS_WORLD_M, OBS_YAW_RAD])
                entries[f"{name}_root"] = box(-limit, limit)
        command = np.asarray(ROBOTS["vega1"].base_velocity_limits, float)
        pose_limit = np.concatenate([np.full(POSE_SIZE - 3, OBS_KEYPOINT_M), command])
        entries["pose"] = box(-pose_limit, pose_limit)
        if self.obs_mode == "state":
            per_object = np.array([OBS_WORLD_M] * 3 + [1.0] * 4)
            limit = np.tile(per_object, self.task.object_observation_size // 7)
            entries["objects"] = box(-limit, limit)
        # The numeric entries' bounds, for the clip in _observation.
        self._obs_bounds = {key: (space.low, space.high) for key, space in entries.items()}
        if self.obs_mode == "rgb":
            for name in self.robots:
                entries[f"{name}_rgb"] = spaces.Box(0, 255, shape=(*self.image_size, 3), dtype=np.uint8)
        return spaces.Dict(entries)

    # ------------------------------------------------------------------ placement helpers
    def place_robot(self, name: str, pose: RootPose) -> None:
        """Put a robot's root at `pose` (world). G1 stands with its pelvis at PELVIS_HEIGHT."""
        self.robots[name].place(self.data, pose)

    def set_robot_joints(self, name: str, qpos: np.ndarray, grasp: np.ndarray | None = None) -> None:
        """Set a robot's joint positions (rad, action order), and hold them: the joint targets
        (and the EMA filter state) start equal to them, so nothing moves at reset."""
        self.robots[name].set_joints(self.data, qpos, grasp)

    def root_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """World position (m) and rotation matrix of a robot's root frame."""
        return self.robots[name].root_pose(self.data)

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode. seed: a non-negative int (the same seed, the same episode), or None.
        options: none are defined; None or {}."""
        if seed is not None and (not is_whole_number(seed) or seed < 0):
            raise DuetValueError(f"seed must be a non-negative int or None, got {seed!r}")
        if options:
            raise DuetValueError(f"DuetEnv.reset takes no options, got {options!r}; the env's configuration goes "
                                 "to its constructor (gym.make kwargs)")
        super().reset(seed=None if seed is None else int(seed))  # gymnasium takes Python ints only
        self._episode = "running"
        mujoco.mj_resetData(self.model, self.data)
        for name, h in self.robots.items():
            self.set_robot_joints(name, h.robot.home_qpos())
        self._base_command[:] = 0.0
        self.task.initialize_episode(self.physics, self.np_random)
        mujoco.mj_forward(self.model, self.data)
        if self.control_mode in ("joint_delta", "ee_delta"):
            self._targets = self._hold_in(self._absolute_layout)
        for name, ik in self._ik.items():
            ik.reset(self.data.qpos[self.robots[name].joint_qpos])
        self._steps = 0
        self._unstable = False
        self.task.update(self.data)
        self._latch.reset()
        self._latch.update(self.task, self.data)
        return self._observation(), self._info()

    def step(self, action):
        if self._episode != "running":
            raise DuetResetNeeded("call reset() before step()" if self._episode == "new" else
                                  "the episode has ended (terminated or truncated); call reset() to start another")
        action = self.validate_action(action)
        self._apply_action(self._from_delta(action) if self.control_mode in ("joint_delta", "ee_delta") else action)
        before = self._bad_warnings()
        if self.task.watches_physics_steps:
            for _ in range(self.n_substeps):
                mujoco.mj_step(self.model, self.data)
                self.task.physics_step(self.data)
        else:
            mujoco.mj_step(self.model, self.data, nstep=self.n_substeps)
        self._steps += 1
        unstable = self._bad_warnings() > before or not (
            np.isfinite(self.data.qpos).all() and np.isfinite(self.data.qvel).all())
        points_before = self._latch.points
        if unstable:
            self._unstable = True
            # MuJoCo may already have reset the state; leave a finite state behind for rendering.
            if not np.isfinite(self.data.qpos).all():
                mujoco.mj_resetData(self.model, self.data)
                mujoco.mj_forward(self.model, self.data)
        else:
            self.task.update(self.data)
            self._latch.update(self.task, self.data)
        reward = self._latch.points - points_before
        if self.reward_mode == "dense":
            achieved = sum(self._latch.achieved.values())
            reward = 0.0 if unstable else staged(achieved, len(self.task.milestones),
                                                 self.task.progress(self.data, achieved))
        success = self._latch.success
        terminated = bool(self.terminate_on_success and success and not unstable)
        # Made by gym.make (it sets the spec), the env leaves truncation to gymnasium's TimeLimit,
        # so that gym.make(id, max_episode_steps=N) is honoured; made directly, it ends its
        # episodes after `max_episode_steps` (the task's clip).
        out_of_time = self.spec is None and self._steps >= self.max_episode_steps
        truncated = bool(unstable or out_of_time)
        if terminated or truncated:
            self._episode = "ended"
        return self._observation(), float(reward), terminated, truncated, self._info()

    def validate_action(self, action) -> np.ndarray:
        """The action as the robots receive it: checked (shape, finite: else ValueError), clipped
        to its limits, quaternions normalised (ee mode). `step` applies exactly this."""
        action = np.asarray(action)
        if action.dtype.kind not in "iuf":  # bool, complex, strings and objects are not actions
            raise ValueError(f"action must be a real-valued numeric array of shape {self.action_space.shape}, got "
                             f"dtype {action.dtype}")
        action = action.astype(np.float64, copy=False)
        if action.shape != self.action_space.shape:
            raise ValueError(f"action has shape {action.shape}, expected {self.action_space.shape} "
                             f"(see duet_envs.action for the layout)")
        bad = ~np.isfinite(action)
        if bad.any():
            names = [self.layout.names[i] for i in np.flatnonzero(bad)[:5]]
            raise ValueError(f"action contains NaN or inf at indices {np.flatnonzero(bad).tolist()} ({', '.join(names)})")
        action = np.minimum(np.maximum(action, self._action_low), self._action_high)  # finite: as np.clip
        if self.control_mode == "ee":
            for name, part in self.layout.split(action).items():
                poses = part["ee"].reshape(-1, 7)  # view: normalising writes into `action`
                for hand, pose in zip(ROBOTS[name].grippers, poses):
                    norm = np.linalg.norm(pose[3:])
                    if norm < 1e-6:
                        raise ValueError(f"{name} {hand} hand target has a zero quaternion; expected a unit (w, x, y, z)")
                    pose[3:] /= norm
        return action

    def _from_delta(self, action: np.ndarray) -> np.ndarray:
        """The delta modes: the normalised action -> the absolute action it commands, held for the
        next step. joint_delta: the joint targets moved by action x JOINT_DELTA_RAD within the joint
        limits. ee_delta: each hand's target moved by EE_DELTA_M x (dx, dy, dz) within the
        workspace box and turned by EE_DELTA_RAD x (drx, dry, drz) (a rotation vector, root frame).
        Both: grasps and base command mapped from [-1, 1] onto their ranges."""
        low, high = self._target_low, self._target_high
        target = self._targets.copy()
        for s, a in zip(self.layout.segments, self._absolute_layout.segments):
            part, held = action[s.start:s.stop], slice(a.start, a.stop)
            if s.kind == "joints":
                target[held] = np.clip(target[held] + JOINT_DELTA_RAD * part, low[held], high[held])
            elif s.kind == "ee_delta":
                poses = target[held].reshape(-1, 7)  # view: written in place
                for pose, change in zip(poses, part.reshape(-1, 6)):
                    _move_pose(pose, EE_DELTA_M * change[:3], EE_DELTA_RAD * change[3:],
                               low[held][:3], high[held][:3])
            else:
                target[held] = low[held] + (part + 1.0) * 0.5 * (high[held] - low[held])
        self._targets = target
        return target

    def _apply_action(self, action: np.ndarray) -> None:
        """Command an action of the absolute mode (joint targets, or ee poses)."""
        parts = self._absolute_layout.split(action)
        for name, h in self.robots.items():
            part = parts[name]
            self.data.ctrl[h.joint_act] = part["joints"] if "joints" in part else self._solve_ik(name, part["ee"])
            q_finger = h.robot.gripper.joint_target(part["grasp"])
            self.data.ctrl[h.finger_act] = q_finger[:, None]
            if "base" in part:
                self.data.ctrl[h.base_act] = part["base"]
                self._base_command[:] = part["base"]

    def _solve_ik(self, name: str, ee: np.ndarray) -> np.ndarray:
        ik = self._ik[name]
        rot = np.zeros(9)
        for hand, pose in enumerate(ee.reshape(-1, 7)):
            mujoco.mju_quat2Mat(rot, pose[3:])
            ik.set_target(hand, pose[:3], rot.reshape(3, 3))
        return ik.solve(self.dt, iterations=3)

    def hand_poses(self, name: str) -> np.ndarray:
        """Each hand's grasp-site pose in the robot's root frame, (hands, 7): x, y, z (m), then a
        quaternion (w, x, y, z): the end-effector action that holds the hands where they are."""
        h = self.robots[name]
        root_pos, root_rot = self.root_pose(name)
        out = np.zeros((len(h.grasp_sites), 7))
        for i, site in enumerate(h.grasp_sites):
            out[i, :3] = root_rot.T @ (self.data.site_xpos[site] - root_pos)
            rel = root_rot.T @ self.data.site_xmat[site].reshape(3, 3)
            mujoco.mju_mat2Quat(out[i, 3:], rel.ravel())
        return out

    def hold_action(self) -> np.ndarray:
        """The action (in this env's control mode) that holds both robots where they are, hands
        as they are, base still."""
        held = self._hold_in(self._absolute_layout)
        if self.control_mode not in ("joint_delta", "ee_delta"):
            return held
        # Delta modes: no joint or pose change; grasps as they are and base 0, normalised.
        low, high = self._target_low, self._target_high
        action = np.zeros(self.layout.size)
        for s, a in zip(self.layout.segments, self._absolute_layout.segments):
            if s.kind in ("grasp", "base"):
                part = slice(a.start, a.stop)
                action[s.start:s.stop] = 2.0 * (held[part] - low[part]) / (high[part] - low[part]) - 1.0
        return action

    def _hold_in(self, layout: ActionLayout) -> np.ndarray:
        """The hold action in an absolute layout (joint targets, or ee poses)."""
        action = np.zeros(layout.size)
        parts = layout.split(action)
        for name, h in self.robots.items():
            if "joints" in parts[name]:
                parts[name]["joints"][:] = self.data.qpos[h.joint_qpos]
            else:
                parts[name]["ee"][:] = self.hand_poses(name).ravel()
            parts[name]["grasp"][:] = self.proprioception(name)[f"{name}_grasp"]
        return action

    _BAD_WARNINGS = (int(mujoco.mjtWarning.mjWARN_BADQACC), int(mujoco.mjtWarning.mjWARN_BADQPOS),
                     int(mujoco.mjtWarning.mjWARN_BADQVEL))

    def _bad_warnings(self) -> int:
        count = self.data.warning.number  # all warning counters at once (one call, not three)
        qacc, qpos, qvel = self._BAD_WARNINGS
        return int(count[qacc] + count[qpos] + count[qvel])

    # ------------------------------------------------------------------ observation
    def proprioception(self, name: str) -> dict[str, np.ndarray]:
        h = self.robots[name]
        r = h.robot
        d = self.data
        fingers = d.qpos[h.finger_qpos]
        finger = np.add.reduce(fingers, axis=1) / fingers.shape[1]  # the mean, without np.mean's overhead
        closed = (r.gripper.q_open - finger) / (r.gripper.q_open - r.gripper.q_close)
        out = {
            f"{name}_qpos": d.qpos[h.joint_qpos],  # fancy indexing: already copies
            f"{name}_qvel": d.qvel[h.joint_dof],
            f"{name}_grasp": np.minimum(np.maximum(closed, 0.0), 1.0),
        }
        # The hands' end-effector frames (robosuite's eef_pos and eef_quat, per hand).
        quat = np.empty((len(h.grasp_sites), 4))
        for i, site in enumerate(h.grasp_sites):
            mujoco.mju_mat2Quat(quat[i], d.site_xmat[site])
        out[f"{name}_hands"] = np.concatenate([d.site_xpos[h.grasp_sites], quat], axis=1).ravel()
        if r.base_velocity_limits is not None:
            yaw = d.qpos[h.base_qpos[2]]
            c, s = np.cos(yaw), np.sin(yaw)
            vw = d.qvel[h.base_dof]
            out[f"{name}_base"] = np.array([d.qpos[h.base_qpos[0]], d.qpos[h.base_qpos[1]], yaw,
                                            c * vw[0] + s * vw[1], -s * vw[0] + c * vw[1], vw[2]])
        else:
            # A fixed root (G1 on its mocap): where the task placed it. The state track needs it,
            # since the tasks draw it at reset and the partner's reach depends on it.
            pos, rot = h.root_pose(d)
            out[f"{name}_root"] = np.array([pos[0], pos[1], np.arctan2(rot[1, 0], rot[0, 0])])
        return out

    def pose(self) -> np.ndarray:
        """The paper's 57-number pose (see the module docstring for frames and order)."""
        return pose_vector(self.data, self.robots["g1"], self.robots["vega1"], self._base_command)

    def egocentric_image(self, name: str) -> np.ndarray:
        if self._ego_renderer is None:
            self._ego_renderer = mujoco.Renderer(self.model, *self.image_size)
        self._ego_renderer.update_scene(self.data, camera=self.robots[name].camera)
        return self._ego_renderer.render()

    def _observation(self) -> dict[str, np.ndarray]:
        obs: dict[str, np.ndarray] = {}
        for name in self.robots:
            obs.update(self.proprioception(name))
        obs["pose"] = self.pose()
        if self.obs_mode == "state":
            obs["objects"] = self.task.object_observation(self.data)
        for key, (low, high) in self._obs_bounds.items():  # in place: every entry is a fresh array
            np.minimum(np.maximum(obs[key], low, out=obs[key]), high, out=obs[key])
        if self.obs_mode == "rgb":
            for name in self.robots:
                obs[f"{name}_rgb"] = self.egocentric_image(name)
        return obs

    def state(self) -> np.ndarray:
        """The centralised state: qpos, qvel, actuator activations (the EMA filter) and mocap poses."""
        d = self.data
        return np.concatenate([d.qpos, d.qvel, d.act, d.mocap_pos.ravel(), d.mocap_quat.ravel()])

    def _info(self) -> dict[str, Any]:
        info: dict[str, Any] = self._latch.info()
        info["physics_unstable"] = self._unstable
        info["steps"] = self._steps
        info.update(self.task.diagnostics(self.data))
        return info

    # ------------------------------------------------------------------ render
    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._view_renderer is None:
            self._view_renderer = mujoco.Renderer(self.model, *RENDER_SIZE)
        self._view_renderer.update_scene(self.data, camera="overview")
        return self._view_renderer.render()

    def close(self):
        for r in (self._ego_renderer, self._view_renderer):
            if r is not None:
                r.close()
        self._ego_renderer = self._view_renderer = None


def _image_size(image_size) -> tuple[int, int]:
    """(height, width) from an int (square) or a pair of ints, each 8 to MAX_IMAGE_SIDE px."""
    if is_whole_number(image_size):
        image_size = (image_size, image_size)
    if (isinstance(image_size, (str, bytes)) or not hasattr(image_size, "__len__") or len(image_size) != 2
            or not all(is_whole_number(v) for v in image_size)):
        raise DuetValueError(f"image_size must be an int or (height, width) of ints, got {image_size!r}")
    height, width = int(image_size[0]), int(image_size[1])
    if not (8 <= height <= MAX_IMAGE_SIDE and 8 <= width <= MAX_IMAGE_SIDE):
        raise DuetValueError(f"image_size must be 8 to {MAX_IMAGE_SIDE} px per side, got {(height, width)}")
    return height, width


def _move_pose(pose: np.ndarray, shift: np.ndarray, turn: np.ndarray, low: np.ndarray, high: np.ndarray) -> None:
    """Move a target pose (x, y, z, qw, qx, qy, qz; written in place) by `shift` (m), clipped to
    the box [low, high], and turn it by the rotation vector `turn` (rad) about its own position;
    both in the pose's frame (the robot's root frame)."""
    pose[:3] = np.clip(pose[:3] + shift, low, high)
    angle = float(np.linalg.norm(turn))
    if angle > 0.0:
        change = np.zeros(4)
        mujoco.mju_axisAngle2Quat(change, turn / angle, angle)
        turned = np.zeros(4)
        mujoco.mju_mulQuat(turned, change, pose[3:])  # change first in the root frame: left-multiplied
        pose[3:] = turned / np.linalg.norm(turned)
