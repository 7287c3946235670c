"""Human demonstrations in the robot datasets' format: modality "human", no joint block.

Each episode holds obs/pose (T, 57) from `duet_envs.human.pipeline.pose.human_pose` at the env's
control rate (`CONTROL_HZ`) and the two people's egocentric images (obs/g1_rgb, obs/vega1_rgb: the
head cameras of the people standing in for G1 and Vega1); the reader's windows then carry only the
pose chunk (the paper: the qpos block is absent for human data). The metadata is
`duet_envs.datasets.meta.human_meta`'s.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from duet_envs.constants import POSE_SIZE
from duet_envs.datasets.meta import human_meta
from duet_envs.datasets.writer import DatasetWriter


def episode_arrays(ep: Mapping[str, np.ndarray], index: int = 0) -> dict[str, np.ndarray]:
    """The dataset arrays of one human episode ({"pose", "g1_rgb", "vega1_rgb"}, optional
    "milestones" and "objects"; without either image, an episode of a recording without head
    cameras), checked."""
    pose = np.asarray(ep["pose"], np.float32)
    if pose.ndim != 2 or pose.shape[1] != POSE_SIZE:
        raise ValueError(f"episode {index}: pose has shape {pose.shape}, expected (T, {POSE_SIZE})")
    if not np.isfinite(pose).all():
        raise ValueError(f"episode {index}: pose holds NaN or inf")
    cams = [c for c in ("g1_rgb", "vega1_rgb") if c in ep]
    if len(cams) == 1:
        raise ValueError(f"episode {index}: has {cams[0]} but not the other camera's images")
    arrays = {"obs/pose": pose, **{f"obs/{c}": np.asarray(ep[c], np.uint8) for c in cams}}
    if "milestones" in ep:
        arrays["milestones"] = np.asarray(ep["milestones"], bool)
    if "objects" in ep:  # simulated recordings: the objects' poses per step
        arrays["obs/objects"] = np.asarray(ep["objects"], np.float64)
    return arrays


def write_human_dataset(path: str | Path, task: str, episodes: Iterable[Mapping[str, np.ndarray]],
                        meta: Mapping[str, Any] | None = None, overwrite: bool = False) -> int:
    """Write human episodes ({"pose", "g1_rgb", "vega1_rgb"}, optional "milestones" and "seed");
    returns how many were written. meta: extra metadata keys (`human_meta`'s `extra`; its
    "milestones", if any, names the milestone columns)."""
    from duet_envs.registration import canonical_task_name

    task = canonical_task_name(task)
    episodes = list(episodes)
    if not episodes:
        raise ValueError("no human episodes to write")
    height, width = episodes[0]["g1_rgb"].shape[1:3] if "g1_rgb" in episodes[0] else (0, 0)
    full_meta = human_meta(task, (height, width), list((meta or {}).get("milestones", [])), extra=meta)
    arrays = [episode_arrays(ep, i) for i, ep in enumerate(episodes)]
    writer = DatasetWriter(path, full_meta, overwrite=overwrite)
    for i, (ep, a) in enumerate(zip(episodes, arrays)):
        writer.add_episode(a, {"task": task, "seed": int(ep.get("seed", i)), "success": True, "points": 1.0})
    writer.finalize()
    return len(episodes)
