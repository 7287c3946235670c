"""Dataset speed: writing demonstrations and reading ACT training windows.

    python benchmarks/datasets.py [--episodes 4] [--windows 2000]

Writing: the images of one real expert episode of Board Tilting (both 224 x 224 cameras,
rendered), written as `--episodes` episodes through `DatasetWriter.add_episode`; reported as
frames per second, a frame being one time step with both camera images (the unit of the
LeRobotDataset figure it is compared with, `LEROBOT_VIDEO_FRAMES_PER_S`: a reference rate of its
video path, see benchmarks/RESULTS.md). Reading: `DemoDataset.sample_window` at uniformly drawn
steps with K = 3 history steps and an H = 40 chunk, both cameras, one process.
Floors: writing >= 460 frames/s (10x the reference), reading >= 500 windows/s.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

import duet_envs
from duet_envs.datasets import DatasetWriter, DemoDataset
from duet_envs.policy import resolve_policy

LEROBOT_VIDEO_FRAMES_PER_S = 46.0  # reference rate, see benchmarks/RESULTS.md


def one_episode(task: str = "BoardTilting", seed: int = 0) -> dict[str, np.ndarray]:
    env = duet_envs.make(task, obs_mode="rgb")
    expert = resolve_policy("expert", task)
    obs, _ = env.reset(seed=seed)
    expert.reset(env=env, seed=seed)
    frames: dict[str, list] = {"g1": [], "vega1": [], "pose": [], "action": []}
    while True:
        action = expert(obs)
        frames["g1"].append(obs["g1_rgb"])
        frames["vega1"].append(obs["vega1_rgb"])
        frames["pose"].append(obs["pose"])
        frames["action"].append(action)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    env.close()
    action = np.asarray(frames["action"])
    return {"obs/g1_rgb": np.asarray(frames["g1"]), "obs/vega1_rgb": np.asarray(frames["vega1"]),
            "obs/pose": np.asarray(frames["pose"], np.float32), "action/full": action,
            "action/joints": np.concatenate([action[:, :19], action[:, 19:41]], axis=1).astype(np.float32),
            "action/base_velocity": action[:, -3:].astype(np.float32),
            "milestones": np.zeros((len(action), 2), bool)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--windows", type=int, default=2000)
    args = parser.parse_args()
    episode = one_episode()
    steps = len(episode["obs/pose"])
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.hdf5"
        writer = DatasetWriter(path, {"task": "BoardTilting", "fps": 10, "modality": "robot",
                                      "milestones": ["a", "b"], "features": {}})
        start = time.perf_counter()
        for i in range(args.episodes):
            writer.add_episode(episode, {"seed": i, "task": "BoardTilting", "success": True, "points": 1.0})
        writer.finalize()
        write_fps = args.episodes * steps / (time.perf_counter() - start)
        size_mb = path.stat().st_size / 2**20
        with DemoDataset(path) as ds:
            rng = np.random.default_rng(0)
            for _ in range(50):
                ds.sample_window(rng, 3, 40)
            start = time.perf_counter()
            for _ in range(args.windows):
                ds.sample_window(rng, 3, 40)
            read_wps = args.windows / (time.perf_counter() - start)
    print("| measure | value | floor |")
    print("|---|---|---|")
    print(f"| write, frames/s (2 x 224^2 images + pose + action) | {write_fps:.0f} "
          f"({write_fps / LEROBOT_VIDEO_FRAMES_PER_S:.0f}x LeRobotDataset's video path, 46) | 460 (10x) |")
    print(f"| read, random training windows/s (K=3, H=40, 2 cameras) | {read_wps:.0f} | 500 |")
    print(f"| file size per frame | {size_mb * 1024 / (args.episodes * steps):.0f} KiB "
          f"(raw {2 * 224 * 224 * 3 / 1024:.0f} KiB) | |")


if __name__ == "__main__":
    main()
