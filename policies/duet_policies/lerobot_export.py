"""Export a duet-envs demonstration dataset as a LeRobotDataset (v3.0), with lerobot's own writer.

    duet demos export demos/board.hdf5 --format lerobot --out lerobot/board

lerobot (and with it torch) is an optional extra, `duet-envs[lerobot]`; lerobot 0.4.x supports
Python 3.11 and pins torch < 2.11, so it usually lives in an environment of its own. duet_envs
reaches this module through an import string only, so the env suite never imports torch.

Features written, per frame (at the dataset's fps, the env's 10 Hz):
- observation.images.g1, observation.images.vega1: the egocentric cameras (video, or images
  with `use_videos=False`), (H, W, 3);
- observation.state: the paper's 57-number pose;
- action: the env's action as the robots received it (44: G1 joint targets and grasp, Vega1
  joint targets, grasp and base velocity), names from the action layout;
- task: the task's one-line description.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from duet_envs.constants import POSE_SIZE
from duet_envs.datasets import DemoDataset
from duet_envs.registration import TASKS, make_task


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
        from lerobot.datasets.lerobot_dataset import LeRobotDataset
    except ImportError as err:
        raise ImportError("the LeRobot export needs lerobot: pip install 'duet-envs[lerobot]' "
                          "(lerobot 0.4.x, in its own environment: it pins torch < 2.11)") from err
    out = Path(out)
    if out.exists():
        raise FileExistsError(f"{out} exists; LeRobotDataset.create writes a new dataset directory")
    with DemoDataset(dataset) as ds:
        meta = ds.meta
        task = meta["task"]
        height, width = meta["image_size"]
        image_kind = "video" if use_videos else "image"
        features = {
            "observation.images.g1": {"dtype": image_kind, "shape": (height, width, 3),
                                      "names": ["height", "width", "channels"]},
            "observation.images.vega1": {"dtype": image_kind, "shape": (height, width, 3),
                                         "names": ["height", "width", "channels"]},
            "observation.state": {"dtype": "float32", "shape": (POSE_SIZE,),
                                  "names": [f"pose_{i}" for i in range(POSE_SIZE)]},
            "action": {"dtype": "float32", "shape": (len(meta["action_names"]),), "names": meta["action_names"]},
        }
        lerobot_ds = LeRobotDataset.create(repo_id=repo_id or f"duet/{task.lower()}", fps=int(meta["fps"]),
                                           features=features, root=out, robot_type="g1_vega1",
                                           use_videos=use_videos, vcodec=vcodec)
        text = task_text(task)
        for episode in range(len(ds)):
            arrays = ds.episode(episode)
            group = ds._file["data"][ds.episode_names[episode]]
            actions = group["action/full"][()].astype(np.float32)
            g1 = ds.images(episode, "g1_rgb", slice(None))
            vega1 = ds.images(episode, "vega1_rgb", slice(None))
            for t in range(int(ds.lengths[episode])):
                lerobot_ds.add_frame({"observation.images.g1": g1[t], "observation.images.vega1": vega1[t],
                                      "observation.state": arrays["obs/pose"][t].astype(np.float32),
                                      "action": actions[t], "task": text})
            lerobot_ds.save_episode()
        lerobot_ds.finalize()
    return out
