"""Dataset metadata: the one place that says what a dataset's `meta` holds and builds it.

Every writer of the dataset format (`duet demos record`, the teleoperation session, the human
pipeline and its simulated demonstrators, the retargeting converter) builds its `meta` here, so
that the keys, their order and their units are defined once.

Keys of a robot dataset's meta (`robot_meta`), in this order:
    task:              canonical task name (`duet_envs.registration.TASKS`).
    fps:               the recording rate (Hz); the env's control rate, `CONTROL_HZ`.
    modality:          "robot".
    source:            who made the episodes: "policy:<name>", "teleop", "retargeted-human:<source>".
    image_size:        [height, width] of the egocentric images (px).
    milestones:        the task's milestone names, the columns of each episode's `milestones`.
    action_names:      the joint-mode action layout's names (`action/full`'s columns).
    joint_block_names: the names of `action/joints`'s columns (joint targets in rad, grasp
                       commands 0 open .. 1 closed), in action order.
    features:          per-frame shape of every episode array (`robot_features`).
    versions:          the package versions that wrote the file (`duet_envs.provenance.versions`).
    provenance:        versions, the git commit of the code (when run from a checkout), Python,
                       platform and time of writing (`duet_envs.provenance.provenance`).
    fingerprint:       the task fingerprint of the env the episodes were made in
                       (`duet_envs.fingerprint`, `DuetEnv.fingerprint`): 16 hex characters. Replay
                       and training refuse a dataset whose fingerprint is not the current env's.
    ...                then the writer's own keys (`extra`), e.g. "diversity", "teleop", "retarget".

Keys of a human dataset's meta (`human_meta`), in this order: task, fps, modality ("human"),
source ("human-pipeline", "simulated-humans", ...), image_size, features (`human_features`),
milestones, versions, provenance, fingerprint (the robots' env fingerprint of the task: human data
is consumed beside robot data), then the writer's own keys.

Both get "recording" (`recording_summary`: the collection's counts and its amortised time) when
the writer finalises the file.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from duet_envs.constants import CONTROL_HZ, POSE_SIZE
from duet_envs.provenance import provenance, versions

# The env's proprioceptive observation keys a robot dataset stores per step as obs/<key>
# (`duet demos record`), in this order.
STATE_OBS_KEYS = ("g1_qpos", "g1_qvel", "g1_grasp", "g1_hands", "g1_root", "vega1_qpos", "vega1_qvel",
                  "vega1_grasp", "vega1_hands", "vega1_base")

# The proprioception the state-track ACT reads at the current step, concatenated in this order
# (the joint positions, the hands' measured closure and Vega1's base pose and velocity; no joint
# velocities: the pose history carries the motion). A human dataset has none of them.
PROPRIO_KEYS = ("g1_qpos", "g1_grasp", "vega1_qpos", "vega1_grasp", "vega1_base")


def proprio_size() -> int:
    """The width of `PROPRIO_KEYS` concatenated: each robot's joint positions and hand closures,
    and for a mobile base its pose (x, y, yaw) and velocity (vx, vy, wz), 2 x 3 numbers."""
    from duet_envs.robots import ROBOTS

    return sum(r.n_joints + r.n_grasp + 2 * r.n_base for r in ROBOTS.values())


def proprio_slice(key: str) -> slice:
    """Where `key` (one of `PROPRIO_KEYS`) lies in the concatenated proprioception."""
    from duet_envs.robots import ROBOTS

    start = 0
    for name in PROPRIO_KEYS:
        robot, part = name.split("_", 1)
        r = ROBOTS[robot]
        width = {"qpos": r.n_joints, "grasp": r.n_grasp, "base": 2 * r.n_base}[part]
        if name == key:
            return slice(start, start + width)
        start += width
    raise KeyError(f"{key!r} is not one of {PROPRIO_KEYS}")


# The env's hand frames (each grasp site's position and quaternion), concatenated in this order.
HAND_KEYS = ("g1_hands", "vega1_hands")


def _rows(arrays: dict[str, np.ndarray], keys: tuple[str, ...]) -> np.ndarray | None:
    if not all(f"obs/{k}" in arrays for k in keys):
        return None
    return np.concatenate([np.asarray(arrays[f"obs/{k}"]) for k in keys], axis=-1)


def proprio_rows(arrays: dict[str, np.ndarray]) -> np.ndarray | None:
    """(T, proprio_size()) `PROPRIO_KEYS` of an episode's arrays (keyed "obs/<key>", as a dataset
    stores them), concatenated per step; None where the episode lacks any of them (human data)."""
    return _rows(arrays, PROPRIO_KEYS)


def hand_rows(arrays: dict[str, np.ndarray]) -> np.ndarray | None:
    """(T, 28) `HAND_KEYS` of an episode's arrays, concatenated per step; None where the episode
    lacks them (human data, and robot data recorded before the env observed them)."""
    return _rows(arrays, HAND_KEYS)


IMAGE_FEATURES = ("obs/g1_rgb", "obs/vega1_rgb")


def joint_block_indices(layout) -> np.ndarray:
    """Indices into the action of `layout` (an `ActionLayout`) of its joint block: the joint
    targets and grasp commands, in action order (`action/joints`'s columns)."""
    idx = [np.arange(s.start, s.stop) for s in layout.segments if s.kind in ("joints", "grasp")]
    return np.concatenate(idx)


def base_velocity_indices(layout) -> np.ndarray:
    """Indices into the action of `layout` of Vega1's base command (vx, vy m/s, wz rad/s;
    `action/base_velocity`'s columns)."""
    return np.concatenate([np.arange(s.start, s.stop) for s in layout.segments if s.kind == "base"])


def action_arrays(full: np.ndarray, layout) -> dict[str, np.ndarray]:
    """The action arrays of a robot episode from its (T, A) joint-mode actions `full`:
    "action/full" float64 (what a replay re-simulates, kept at full precision), and the training
    views "action/joints" and "action/base_velocity" in float32."""
    full = np.asarray(full, dtype=np.float64)
    return {"action/full": full,
            "action/joints": full[:, joint_block_indices(layout)].astype(np.float32),
            "action/base_velocity": full[:, base_velocity_indices(layout)].astype(np.float32)}


def human_features(image_size: Sequence[int], objects_size: int | None = None) -> dict[str, list[int]]:
    """Per-frame shapes of a human episode's arrays: the two egocentric images
    (height, width, 3; none when image_size is (0, 0)), the pose (POSE_SIZE), and obs/objects
    (objects_size) for a simulated recording, which knows its objects' poses."""
    height, width = (int(v) for v in image_size)
    images = {"obs/g1_rgb": [height, width, 3], "obs/vega1_rgb": [height, width, 3]} if height and width else {}
    return {**images, "obs/pose": [POSE_SIZE], **({"obs/objects": [int(objects_size)]} if objects_size else {})}


def robot_features(image_size: Sequence[int], layout, n_milestones: int, *,
                   ee_size: int | None = None, state_sizes: Mapping[str, int] | None = None) -> dict[str, list[int]]:
    """Per-frame shapes of a robot episode's arrays: `human_features`, then action/joints (the
    joint block of the joint-mode `layout`), action/base_velocity (3), action/full (the layout's
    size), milestones (n_milestones), action/ee (ee_size) for a dataset that also stores the
    end-effector action, and, for a dataset that stores them (`state_sizes`: key -> size), the
    per-step state arrays (obs/<robot>_qpos ..., obs/objects, states) with robomimic's actions
    (the layout's size), rewards and dones (scalars)."""
    features = human_features(image_size)
    features.update({"action/joints": [len(joint_block_indices(layout))],
                     "action/base_velocity": [len(base_velocity_indices(layout))],
                     "action/full": [layout.size], "milestones": [int(n_milestones)]})
    if ee_size is not None:
        features["action/ee"] = [int(ee_size)]
    if state_sizes:
        features.update({k: [int(v)] for k, v in state_sizes.items()})
        features.update({"actions": [layout.size], "rewards": [], "dones": []})
    return features


def robot_meta(task: str, source: str, image_size: Sequence[int], milestones: Sequence[str], layout, *,
               fps: float = CONTROL_HZ, ee_size: int | None = None, fingerprint: str | None = None,
               state_sizes: Mapping[str, int] | None = None, extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The metadata of a robot dataset (keys in the module docstring).

    task: canonical name. source: see the module docstring. image_size: (height, width) px;
    (0, 0) for a dataset recorded without images.
    milestones: the milestone names. layout: the joint-mode `ActionLayout` of `action/full`.
    fps: recording rate (Hz). ee_size: the size of `action/ee` where the dataset stores it.
    fingerprint: the recording env's `fingerprint` (default: the current one of `task`,
    `duet_envs.fingerprint.fingerprint_of`). extra: the writer's own keys, appended after the
    common ones."""
    height, width = (int(v) for v in image_size)
    joints = joint_block_indices(layout)
    meta = {"task": task, "fps": fps, "modality": "robot", "source": source, "image_size": [height, width],
            "milestones": list(milestones), "action_names": list(layout.names),
            "joint_block_names": [layout.names[i] for i in joints],
            "features": robot_features((height, width), layout, len(milestones), ee_size=ee_size,
                                       state_sizes=state_sizes),
            "versions": versions(), "provenance": provenance(),
            "fingerprint": fingerprint or _current_fingerprint(task)}
    meta.update(extra or {})
    return meta


def human_meta(task: str, image_size: Sequence[int], milestones: Sequence[str] | None = None, *,
               source: str = "human-pipeline", fps: float = CONTROL_HZ, fingerprint: str | None = None,
               objects_size: int | None = None, extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The metadata of a human dataset (modality "human", no joint block; keys in the module
    docstring). image_size: (height, width) px. fingerprint: the robots' env fingerprint of
    `task` (default: the current one, `duet_envs.fingerprint.fingerprint_of`). extra: the
    writer's own keys; they may also replace a common one (a caller's "source" or "milestones")."""
    height, width = (int(v) for v in image_size)
    meta = {"task": task, "fps": fps, "modality": "human", "source": source, "image_size": [height, width],
            "features": human_features((height, width), objects_size), "milestones": list(milestones or []),
            "versions": versions(), "provenance": provenance(),
            "fingerprint": fingerprint or _current_fingerprint(task)}
    meta.update(extra or {})
    return meta


def _current_fingerprint(task: str) -> str:
    from duet_envs.fingerprint import fingerprint_of

    return fingerprint_of(task)


def recording_summary(attempts: int, successes: int, kept: int, wall_s: float) -> dict[str, Any]:
    """The meta's "recording": what a recorder stores about its collection.

    attempts: episodes attempted. successes: attempts that reached every milestone. episodes_kept:
    episodes written. wall_time_s: the collection's wall time (s). amortised_time_per_success_s:
    the paper's AT, wall time / successes (s; None without a success), which `duet effort
    --robot` reads."""
    return {"attempts": attempts, "successes": successes, "episodes_kept": kept, "wall_time_s": wall_s,
            "amortised_time_per_success_s": wall_s / successes if successes else None}
