"""Human demonstrations in the robot datasets' format: modality "human", no joint block.

Each episode holds obs/pose (T, 57) from `duet_envs.human.pose.human_pose` at 10 Hz and the two
people's egocentric images (obs/g1_rgb, obs/vega1_rgb: the head cameras of the people standing in
for G1 and Vega1); the reader's windows then carry only the pose chunk (the paper: the qpos block
is absent for human data).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from duet_envs.datasets.writer import DatasetWriter


def write_human_dataset(path: str | Path, task: str, episodes: Iterable[Mapping[str, np.ndarray]],
                        meta: Mapping[str, Any] | None = None, overwrite: bool = False) -> int:
    """Write human episodes ({"pose", "g1_rgb", "vega1_rgb"}, optional "milestones"); returns
    how many were written."""
    from duet_envs.registration import canonical_task_name

    task = canonical_task_name(task)
    episodes = list(episodes)
    if not episodes:
        raise ValueError("no human episodes to write")
    height, width = episodes[0]["g1_rgb"].shape[1:3]
    full_meta = {"task": task, "fps": 10, "modality": "human", "source": "human-pipeline",
                 "image_size": [int(height), int(width)],
                 "features": {"obs/g1_rgb": [int(height), int(width), 3], "obs/vega1_rgb": [int(height), int(width), 3],
                              "obs/pose": [57]},
                 "milestones": list((meta or {}).get("milestones", []))}
    full_meta.update(meta or {})
    writer = DatasetWriter(path, full_meta, overwrite=overwrite)
    for i, ep in enumerate(episodes):
        pose = np.asarray(ep["pose"], np.float32)
        if pose.ndim != 2 or pose.shape[1] != 57:
            raise ValueError(f"episode {i}: pose has shape {pose.shape}, expected (T, 57)")
        arrays = {"obs/pose": pose, "obs/g1_rgb": np.asarray(ep["g1_rgb"], np.uint8),
                  "obs/vega1_rgb": np.asarray(ep["vega1_rgb"], np.uint8)}
        if "milestones" in ep:
            arrays["milestones"] = np.asarray(ep["milestones"], bool)
        writer.add_episode(arrays, {"task": task, "seed": int(ep.get("seed", i)), "success": True, "points": 1.0})
    writer.finalize()
    return len(episodes)
