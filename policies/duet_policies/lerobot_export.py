"""Export a duet-envs demonstration dataset as a LeRobotDataset (v3.0), with lerobot's own writer.

    duet demos export demos/board.hdf5 --format lerobot --out lerobot/board

lerobot (and with it torch) is an optional extra, `duet-envs[lerobot]`; lerobot 0.6 needs
Python >= 3.12 and pins torch < 2.12, so it usually lives in an environment of its own. duet_envs
reaches this module through an import string only, so the env suite never imports torch.

Features written, per frame (at the dataset's fps, the env's 10 Hz):
- observation.images.g1, observation.images.vega1: the egocentric cameras (video, or images
  with `use_videos=False`), (H, W, 3); none for a dataset recorded without images;
- observation.state: the robots' proprioception, 41 numbers: G1's 17 joint positions (rad) and
  its 2 hands' closures (0 open .. 1 closed), then Vega1's 20 and 2, named "g1.<joint>",
  "g1.grasp.<hand>", ... (`state_names`);
- observation.pose: the paper's 57-number pose, named "<robot>.<keypoint>.<axis>" and
  "vega1.base.<vx|vy|wz>" (`pose_names`);
- action: the env's action as the robots received it (44: G1 joint targets and grasp, Vega1
  joint targets, grasp and base velocity), names from the action layout;
- next.reward (the step's reward: points gained), next.done (the episode's last step),
  next.success (every milestone achieved after the step), each (1,);
- task: the task's one-line description.
Only lerobot's public API (`LeRobotDataset.create`, `add_frame`, `save_episode`, `finalize`) and
the dataset reader's public methods are used.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from duet_envs.constants import POSE_SIZE
from duet_envs.datasets import DatasetError, DemoDataset
from duet_envs.registration import TASKS, make_task

#: The pose's keypoints, in its order (duet_envs.pose), the same for both robots.
KEYPOINTS = ("head", "left_wrist", "right_wrist", "left_elbow", "right_elbow", "left_shoulder", "right_shoulder",
             "left_hip", "right_hip")
ROBOT_NAMES = ("g1", "vega1")


def state_names() -> list[str]:
    """The names of observation.state's 41 entries: each robot's joints, then its hands' closures."""
    from duet_envs.robots import ROBOTS

    return [name for robot in ROBOT_NAMES for name in
            [f"{robot}.{j}" for j in ROBOTS[robot].joints] + [f"{robot}.grasp.{h}" for h in ROBOTS[robot].grippers]]


def pose_names() -> list[str]:
    """The names of observation.pose's 57 entries."""
    names = [f"{robot}.{kp}.{axis}" for robot in ROBOT_NAMES for kp in KEYPOINTS for axis in "xyz"]
    return names + ["vega1.base.vx", "vega1.base.vy", "vega1.base.wz"]


#: The env observation keys observation.state concatenates, in its order.
STATE_PARTS = tuple(f"{robot}_{part}" for robot in ROBOT_NAMES for part in ("qpos", "grasp"))


def state_vector(observation) -> np.ndarray:
    """observation.state (41, float32) from the env's observation (or a dataset's obs/<key> rows:
    then (T, 41))."""
    return np.concatenate([np.asarray(observation[key]) for key in STATE_PARTS], axis=-1).astype(np.float32)


def task_text(task: str) -> str:
    """The text an exported dataset's frames carry as their `task`: the task class's one-sentence
    `description` (a variant has its base task's); an unregistered name is its own text."""
    return make_task(task).description if task in TASKS else task


#: Every registered task's text, by task name (derived from the registry; see `task_text`).
TASK_TEXT = {name: task_text(name) for name in TASKS}


def text_tasks() -> dict[str, str]:
    """The inverse of `task_text` over the registry: each description, to the task whose class
    states it (a variant inherits its base task's sentence, so the text names the base task)."""
    out = {}
    for name in TASKS:
        task_class = make_task(name)
        if "description" in vars(task_class):
            out[task_class.description] = name
    return out


def export_lerobot(dataset: str | Path, out: str | Path, *, repo_id: str | None = None,
                   use_videos: bool = True, vcodec: str = "h264") -> Path:
    """Write `dataset` (a duet-envs HDF5 file) as a LeRobotDataset under `out`; returns `out`."""
    try:
        from lerobot.configs.video import RGBEncoderConfig
        from lerobot.datasets.lerobot_dataset import LeRobotDataset
    except ImportError as err:
        raise ImportError("the LeRobot export needs lerobot: pip install 'duet-envs[lerobot]' "
                          "(lerobot 0.6 on Python >= 3.12, in its own environment: it pins torch < 2.12)") from err
    out = Path(out)
    if out.exists():
        raise FileExistsError(f"{out} exists; LeRobotDataset.create writes a new dataset directory")
    with DemoDataset(dataset) as ds:
        meta = ds.meta
        task = meta["task"]
        needed = ("actions", "rewards", "obs/g1_qpos", "obs/g1_grasp", "obs/vega1_qpos", "obs/vega1_grasp")
        missing = [k for k in needed if len(ds) and k not in ds.episode(0)]
        if ds.modality != "robot" or missing or not len(ds):
            raise DatasetError(f"{dataset}: the LeRobot export needs a robot dataset with the robots' state and "
                               f"actions per step (lacks {missing or 'episodes'}); record it with `duet demos record`")
        image_kind = "video" if use_videos else "image"
        height, width = meta["image_size"]
        images = ds.has_images
        features = {}
        if images:
            for robot in ROBOT_NAMES:
                features[f"observation.images.{robot}"] = {"dtype": image_kind, "shape": (height, width, 3),
                                                           "names": ["height", "width", "channels"]}
        names = state_names()
        features.update({
            "observation.state": {"dtype": "float32", "shape": (len(names),), "names": names},
            "observation.pose": {"dtype": "float32", "shape": (POSE_SIZE,), "names": pose_names()},
            "action": {"dtype": "float32", "shape": (len(meta["action_names"]),), "names": meta["action_names"]},
            "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
            "next.done": {"dtype": "bool", "shape": (1,), "names": None},
            "next.success": {"dtype": "bool", "shape": (1,), "names": None},
        })
        lerobot_ds = LeRobotDataset.create(repo_id=repo_id or f"duet/{task.lower()}", fps=int(meta["fps"]),
                                           features=features, root=out, robot_type="g1_vega1",
                                           use_videos=use_videos, rgb_encoder=RGBEncoderConfig(vcodec=vcodec))
        text = task_text(task)
        for episode in range(len(ds)):
            arrays = ds.episode(episode)
            n = int(ds.lengths[episode])
            actions = arrays["actions"].astype(np.float32)
            state = state_vector({k[len("obs/"):]: v for k, v in arrays.items() if k.startswith("obs/")})
            success = arrays["milestones"].all(axis=1)
            frames = ({robot: ds.images(episode, f"{robot}_rgb", slice(None)) for robot in ROBOT_NAMES}
                      if images else {})
            for t in range(n):
                frame = {f"observation.images.{robot}": frames[robot][t] for robot in frames}
                frame.update({"observation.state": state[t],
                              "observation.pose": arrays["obs/pose"][t].astype(np.float32),
                              "action": actions[t],
                              "next.reward": np.array([arrays["rewards"][t]], np.float32),
                              "next.done": np.array([t == n - 1]),
                              "next.success": np.array([bool(success[t])]),
                              "task": text})
                lerobot_ds.add_frame(frame)
            lerobot_ds.save_episode()
        lerobot_ds.finalize()
    return out
