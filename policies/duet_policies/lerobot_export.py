"""Export a duet-envs demonstration dataset as a LeRobotDataset (v3.0), with lerobot's own writer.

    duet demos export demos/board.hdf5 --format lerobot --out lerobot/board

lerobot (and with it torch) is an optional extra, `duet-envs[lerobot]`; lerobot 0.4.x supports
Python 3.11 and pins torch < 2.11, so it usually lives in an environment of its own. duet_envs
reaches this module through an import string only, so the env suite never imports torch.

Features written, per frame (10 Hz):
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

from duet_envs.datasets import DemoDataset

TASK_TEXT = {
    "TrashCollection": "Vega1 holds the bin at the table's edge while G1 sweeps two pieces of trash into it.",
    "BoxOrganization": "G1 clears the workspace, Vega1 places the box on the table, G1 nudges it inside the line.",
    "BoxOrganization-OOD": "G1 clears the workspace, Vega1 places the box on the table, G1 nudges it inside the line.",
    "BoardTilting": "G1 and Vega1 tilt the whiteboard together so that the three items slide into the bin.",
    "BoardTilting-OOD": "G1 and Vega1 tilt the whiteboard together so that the three items slide into the bin.",
    "DollPassing": "Vega1 grasps the doll and hands it to G1.",
}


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
            "observation.state": {"dtype": "float32", "shape": (57,), "names": [f"pose_{i}" for i in range(57)]},
            "action": {"dtype": "float32", "shape": (len(meta["action_names"]),), "names": meta["action_names"]},
        }
        lerobot_ds = LeRobotDataset.create(repo_id=repo_id or f"duet/{task.lower()}", fps=int(meta["fps"]),
                                           features=features, root=out, robot_type="g1_vega1",
                                           use_videos=use_videos, vcodec=vcodec)
        text = TASK_TEXT.get(task, task)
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
