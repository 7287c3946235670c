"""The teleoperation session: the paper's operator workflow as a state machine over the env.

Two operators, one per robot, each with a virtual PICO controller pair (`devices.ControllerState`)
read through the paper's mapping (`mapping`). Per operator: active (teleoperating) or paused,
camera zoom, and for Vega1 the stick layer (drive / arms). For the pair: one take (recording) at
a time and a dataset of kept takes.

| event | effect |
|---|---|
| toggle (Menu / X) | this operator starts or pauses; a paused robot holds its targets, hands and a still base |
| record (Right Grip + A / Y) | starts a take. A take always starts from a scene reset: if the scene has run since its last reset, it is reset first (the next seed), so that the dataset's seed and actions replay the take exactly (`duet demos replay`) |
| reset (A + X / A) | ends the take if one is running (it waits for keep), resets the scene (next seed: robots at their initial pose, objects re-placed), pauses both operators |
| keep (Left Grip + X / Left Axis Click) | writes the running or last ended take to the dataset (source "teleop"); a take not kept is dropped by the next record |
| zoom (B) | this operator's view zooms in (ZOOM x) or back out; the dataset's images are never zoomed |
| the clip ends (the task's length) | the take ends, both operators pause; reset or record goes on |

Simulation choices (and why):
- One scene for both robots: a reset by either operator resets the scene and both robots (in the
  paper each operator returns their own robot and an assistant resets the workspace; the
  simulated workspace is reset with the robots, and a robot teleported home must not jump to its
  operator's live targets, so both pause).
- The simulation advances one env step (0.1 s) per tick while an operator is active or a take is
  running, and stands still otherwise (nothing moves while both are paused anyway).
- Time: a live session's clock is the wall clock at 10 Hz; a replay uses the log's times, so the
  amortised collection time a replay stores is the live session's, and replays are bit for bit.

Dataset (the robot format of `duet_envs.datasets`, source "teleop"): per kept take the egocentric
images, the pose, `action/full` in the joint control mode (44: the joint targets the env's IK sent
to the robots, the grasp commands, the base command; what `duet demos replay` re-simulates),
`action/joints`, `action/base_velocity`, milestones, and with the end-effector devices
`action/ee` (the operators' 35-number end-effector action). Metadata: `duet_envs.datasets.meta`'s
robot metadata with `teleop` (device, control, seed, ee_action_names) and `recording`: takes,
kept, successes (kept takes with every milestone), session time (s), the amortised collection time
per kept episode and per success (s; the paper's AT: the time per successfully acquired trajectory).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from duet_envs.datasets.meta import action_arrays, recording_summary
from duet_envs.teleop import mapping
from duet_envs.teleop.devices import NEUTRAL, ControllerState

OPERATORS = ("g1", "vega1")
ZOOM = 2.0
LEASH = 0.08  # m: the farthest a jogged hand target may lead the hand
CONTROLS = ("ee", "pose-stream")


class Operator:
    """One operator's state: active, zoom, stick layer, and the commands for their robot."""

    def __init__(self, name: str):
        self.name = name
        self.active = False
        self.zoom = False
        self.layer = "arms" if name == "g1" else "drive"
        self.previous: ControllerState | None = None
        self.targets = np.zeros((2, 7))     # per hand: position (m, root frame), quaternion (w, x, y, z)
        self.joints: np.ndarray | None = None  # joint targets (pose-stream control)
        self.grasp = np.zeros(2)
        self.base = np.zeros(3)


class TeleopSession:
    """Drives a DuetEnv from both operators' controller states, one `tick` per 0.1 s.

    task: task name. out: the dataset to write (robot format, source "teleop").
    control: "ee" (devices jog the hands; env in end-effector mode) or "pose-stream" (the hands
        follow retargeted human keypoints; env in joint mode, `duet_envs.retarget`).
    seed: scene k (the k-th reset of the session, from 0) uses seed + k.
    image_size: the dataset's egocentric images (square, pixels).
    """

    def __init__(self, task: str, out: str | Path, *, control: str = "ee", seed: int = 0, image_size: int = 224,
                 overwrite: bool = False, device: str = "log"):
        from duet_envs.action import ActionLayout
        from duet_envs.datasets.meta import robot_meta
        from duet_envs.datasets.writer import DatasetWriter
        from duet_envs.env import DuetEnv
        from duet_envs.registration import canonical_task_name
        from duet_envs.robots import ROBOTS

        if control not in CONTROLS:
            raise ValueError(f"unknown control {control!r}; expected one of {CONTROLS}")
        self.task = canonical_task_name(task)
        self.control = control
        self.seed = int(seed)
        self.env = DuetEnv(task=self.task, obs_mode="rgb", image_size=image_size,
                           control_mode="ee" if control == "ee" else "joint")
        self.robots = ROBOTS
        # The dataset's action/full is always the joint-mode action (what a replay re-simulates),
        # whatever the devices command.
        self.joint_layout = ActionLayout(ROBOTS.values(), "joint")
        self.milestone_names = [m.name for m in self.env.task.milestones]
        ee = control == "ee"
        meta = robot_meta(self.task, "teleop", self.env.image_size, self.milestone_names, self.joint_layout,
                          ee_size=self.env.action_space.shape[0] if ee else None, extra={
                              "teleop": {"device": device, "control": control, "seed": self.seed,
                                         "ee_action_names": self.env.layout.names if ee else None}})
        self.writer = DatasetWriter(out, meta, overwrite=overwrite)
        self.operators = {name: Operator(name) for name in OPERATORS}
        self.retargeters: dict[str, Any] = {}
        if control == "pose-stream":
            from duet_envs.retarget import Retargeter

            self.retargeters = {name: Retargeter(name) for name in OPERATORS}
        self.events: list[str] = []
        self.take: dict[str, list] | None = None     # the running take's buffers
        self.pending: dict[str, Any] | None = None   # the last ended take, until kept or dropped
        self.takes = self.kept = self.successes = 0
        self.scene = -1
        self.t = 0.0
        self._obs: dict[str, np.ndarray] = {}
        self._info: dict[str, Any] = {}
        self._over = False
        self._closed = False
        self._reset_scene(pause=True)

    # ------------------------------------------------------------------ scene
    @property
    def scene_seed(self) -> int:
        return self.seed + self.scene

    def _reset_scene(self, pause: bool) -> None:
        self.scene += 1
        self._obs, self._info = self.env.reset(seed=self.scene_seed)
        self._steps_since_reset = 0
        self._over = False
        for name, op in self.operators.items():
            if pause:
                op.active = False
            op.targets = self.env.hand_poses(name)
            h = self.env.robots[name]
            op.joints = self.env.data.qpos[h.joint_qpos].copy()
            op.grasp = np.zeros(2)
            op.base = np.zeros(3)
            if name in self.retargeters:
                self.retargeters[name].reset(op.joints)

    # ------------------------------------------------------------------ takes
    def _start_take(self) -> None:
        if self._steps_since_reset > 0 or self._over:
            self._reset_scene(pause=False)
        if self.pending is not None:
            self._event("take dropped (not kept)")
        self.pending = None
        self.take = {k: [] for k in ("g1_rgb", "vega1_rgb", "pose", "full", "ee", "milestones")}
        self.take_seed = self.scene_seed
        self.take_start = self.t
        self.takes += 1

    def _end_take(self) -> None:
        if self.take is None:
            return
        if self.take["pose"]:
            self.pending = {"buffers": self.take, "seed": self.take_seed, "start": self.take_start,
                            "end": self.t, "success": bool(self._info["is_success"]),
                            "points": float(self._info["points"])}
        self.take = None

    def _keep(self) -> None:
        if self.take is not None:
            self._end_take()
        if self.pending is None:
            self._event("nothing to keep")
            return
        p, b = self.pending, self.pending["buffers"]
        arrays = {"obs/g1_rgb": np.asarray(b["g1_rgb"]), "obs/vega1_rgb": np.asarray(b["vega1_rgb"]),
                  "obs/pose": np.asarray(b["pose"], dtype=np.float32),
                  **action_arrays(b["full"], self.joint_layout),
                  "milestones": np.asarray(b["milestones"], dtype=bool)}
        if self.control == "ee":
            arrays["action/ee"] = np.asarray(b["ee"], dtype=np.float64)
        index = self.writer.add_episode(arrays, {"seed": p["seed"], "task": self.task, "success": p["success"],
                                                 "points": p["points"], "take_start_s": p["start"],
                                                 "take_end_s": p["end"], "kept_at_s": self.t})
        self.kept += 1
        self.successes += p["success"]
        self.pending = None
        self._event(f"kept episode {index} ({'success' if p['success'] else 'not a success'}, {p['points']:g} points)")

    def _event(self, text: str) -> None:
        self.events.append(f"{self.t:.1f}s {text}")

    # ------------------------------------------------------------------ one tick
    def tick(self, t: float, states: Mapping[str, ControllerState],
             keypoints: Mapping[str, np.ndarray] | None = None) -> list[str]:
        """Apply one tick of both operators' inputs at session time `t` (s); returns the events."""
        if self._closed:
            raise RuntimeError("session is closed")
        self.t = float(t)
        start = len(self.events)
        for name in OPERATORS:
            self._system(name, states.get(name, NEUTRAL))
        for name in OPERATORS:
            op = self.operators[name]
            if op.active:
                self._continuous(name, states.get(name, NEUTRAL), None if keypoints is None else keypoints.get(name))
            else:
                op.base[:] = 0.0
        if (self.take is not None or any(op.active for op in self.operators.values())) and not self._over:
            self._step()
        for name in OPERATORS:
            self.operators[name].previous = states.get(name, NEUTRAL)
        return self.events[start:]

    def _system(self, name: str, state: ControllerState) -> None:
        op = self.operators[name]
        if name == "vega1" and "view" in state.buttons and not (op.previous and "view" in op.previous.buttons):
            op.layer = "arms" if op.layer == "drive" else "drive"
            self._event(f"{name}: sticks {op.layer}")
        action = mapping.fired(name, op.previous, state)
        if action is None:
            return
        if action == "toggle_teleop":
            op.active = not op.active
            self._event(f"{name}: teleop {'on' if op.active else 'paused'}")
        elif action == "zoom":
            op.zoom = not op.zoom
            self._event(f"{name}: zoom {'in' if op.zoom else 'out'}")
        elif action == "record":
            if self.take is not None:
                self._event(f"{name}: already recording")
            else:
                self._start_take()
                self._event(f"{name}: recording take {self.takes} (seed {self.take_seed})")
        elif action == "reset":
            self._end_take()
            self._reset_scene(pause=True)
            self._event(f"{name}: reset to initial pose (seed {self.scene_seed}), paused")
        elif action == "keep":
            self._keep()

    def _continuous(self, name: str, state: ControllerState, keypoints) -> None:
        op = self.operators[name]
        robot = self.robots[name]
        lt, rt, lg, rg = state.analog
        for hand, (trigger, grip) in enumerate(((lt, lg), (rt, rg))):
            if grip > mapping.GRIP_HELD:
                op.grasp[hand] = 0.0
            else:
                op.grasp[hand] = max(op.grasp[hand], float(np.clip(trigger, 0.0, 1.0)))
        dt = self.env.dt
        if robot.base_velocity_limits is not None:
            drive = op.layer == "drive" or self.control == "pose-stream"
            op.base[:] = mapping.base_command(state, robot.base_velocity_limits) if drive else 0.0
        if self.control == "pose-stream":
            if keypoints is not None:
                op.joints = self.retargeters[name](keypoints)
            return
        if op.layer == "arms":
            lo, hi = (np.asarray(v) for v in robot.ee_workspace)
            lift = state.axes[2][1] * mapping.LIFT_SPEED * dt
            angle = state.axes[2][0] * mapping.WRIST_SPEED * dt
            if angle:
                c, s = np.cos(angle), np.sin(angle)
                if mapping.YAW_MODIFIER[name] in state.buttons:  # held: about the root's z axis, left = +
                    c, s = np.cos(-angle), np.sin(-angle)
                    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
                elif "right_axis_click" in state.buttons:  # held: about the root's x axis (roll)
                    turn = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
                else:                                     # about the root's y axis (pitch)
                    turn = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
                rot = np.zeros(9)
                for hand in range(2):
                    mujoco.mju_quat2Mat(rot, op.targets[hand, 3:])
                    mujoco.mju_mat2Quat(op.targets[hand, 3:], (turn @ rot.reshape(3, 3)).ravel())
            for hand in range(2):
                sx, sy = mapping.deadzone(*state.axes[hand])
                delta = np.array([sy * mapping.JOG_SPEED * dt, -sx * mapping.JOG_SPEED * dt, lift])
                target = op.targets[hand, :3] + delta
                # A leash: the target stays within LEASH of where the hand is, so a blocked or
                # unreachable hand does not leave its target running away from the operator.
                here = self.env.hand_poses(name)[hand, :3]
                offset = target - here
                dist = np.linalg.norm(offset)
                if dist > LEASH:
                    target = here + offset * (LEASH / dist)
                op.targets[hand, :3] = np.clip(target, lo, hi)

    def _action(self) -> np.ndarray:
        action = np.zeros(self.env.action_space.shape)
        parts = self.env.layout.split(action)
        for name, op in self.operators.items():
            if "ee" in parts[name]:
                parts[name]["ee"][:] = op.targets.ravel()
            else:
                parts[name]["joints"][:] = op.joints
            parts[name]["grasp"][:] = op.grasp
            if "base" in parts[name]:
                parts[name]["base"][:] = op.base
        return action

    def _step(self) -> None:
        action = self.env.validate_action(self._action())
        obs = self._obs
        obs_next, _, terminated, truncated, info = self.env.step(action)
        full = action.copy() if self.control != "ee" else self._joint_action(action)
        if self.take is not None:
            b = self.take
            b["g1_rgb"].append(obs["g1_rgb"])
            b["vega1_rgb"].append(obs["vega1_rgb"])
            b["pose"].append(obs["pose"])
            b["full"].append(full)
            b["ee"].append(action)
            b["milestones"].append([info["milestones"][n] for n in self.milestone_names])
        self._obs, self._info = obs_next, info
        self._steps_since_reset += 1
        if terminated or truncated:
            self._over = True
            self._end_take()
            for op in self.operators.values():
                op.active = False
            self._event(f"clip over ({info['points']:g} points), paused")

    def _joint_action(self, ee_action: np.ndarray) -> np.ndarray:
        """The joint-mode action equal to what the ee-mode env just sent: its IK's joint targets
        (the actuators' ctrl), the grasp commands and the base command."""
        full = np.zeros(self.joint_layout.size)
        parts = self.joint_layout.split(full)
        ee_parts = self.env.layout.split(ee_action)
        for name, h in self.env.robots.items():
            parts[name]["joints"][:] = self.env.data.ctrl[h.joint_act]
            parts[name]["grasp"][:] = ee_parts[name]["grasp"]
            if "base" in parts[name]:
                parts[name]["base"][:] = ee_parts[name]["base"]
        return full

    # ------------------------------------------------------------------ status and end
    @property
    def recording(self) -> bool:
        return self.take is not None

    @property
    def info(self) -> dict[str, Any]:
        return self._info

    def summary(self) -> dict[str, Any]:
        wall = self.t
        # The paper's AT counts successfully acquired trajectories: kept takes that reached every
        # milestone (as `duet demos record` does); the time per kept take is stored beside it.
        return {"takes": self.takes, **recording_summary(self.takes, self.successes, self.kept, wall),
                "amortised_time_per_kept_s": wall / self.kept if self.kept else None}

    def close(self, t_end: float | None = None) -> dict[str, Any]:
        """End the session at time `t_end` (s; default the last tick's); a running or ended take
        not kept is dropped. Stores the recording summary in the dataset; returns it."""
        if self._closed:
            return self.summary()
        if t_end is not None:
            self.t = max(self.t, float(t_end))
        summary = self.summary()
        self.writer.finalize(recording=summary)
        self.env.close()
        self._closed = True
        return summary


def replay_log(log, out: str | Path, *, overwrite: bool = False, task: str | None = None,
               progress: bool = False) -> dict[str, Any]:
    """Replay an input log (path or `devices.InputLog`) headless into the dataset `out`."""
    from duet_envs.registration import canonical_task_name
    from duet_envs.teleop.devices import InputLog

    log = log if isinstance(log, InputLog) else InputLog(log)
    h = log.header
    if task is not None and canonical_task_name(task) != h["task"]:
        raise ValueError(f"{log.path}: recorded on task {h['task']!r}, not {canonical_task_name(task)!r}")
    session = TeleopSession(h["task"], out, control=h.get("control", "ee"), seed=int(h.get("seed", 0)),
                            image_size=int(h.get("image_size", 224)), overwrite=overwrite,
                            device=f"log:{h.get('device', 'unknown')}")
    started = time.perf_counter()
    for tick in log:
        session.tick(tick.t, tick.states, tick.keypoints)
    end = log.end_time if log.end_time is not None else (log.ticks[-1].t if log.ticks else 0.0)
    summary = session.close(end)
    summary["events"] = session.events
    summary["replay_wall_s"] = time.perf_counter() - started
    return summary
