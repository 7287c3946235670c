"""Exporting a robot dataset to Minari (the `minari` extra), the Farama format Gymnasium users load.

    duet demos export demos/board.hdf5 --format minari --out minari_root [--dataset-id duet/BoardTilting-expert-v0]

The Minari dataset is written under `out` (Minari's datasets root: load it with
`MINARI_DATASETS_PATH=out` and `minari.load_dataset(dataset_id)`); its environment spec is the
registered env in state observation and joint control mode, so `recover_environment()` builds it.
Per episode: observations (T + 1 of the env's state observation dict: both robots' joint
positions, velocities, grasp closures, Vega1's base, the pose and the objects' poses), actions
(T, the joint-mode action as the robots received it, in the action space's float32; the source
HDF5 keeps float64 for bit-exact replays), rewards, terminations (none: recorded
episodes run to the clip's end) and truncations (the last step), the episode's seed. The final
observation, after the last action, is not in the source dataset; it is rebuilt by restoring the
last step's MuJoCo state and stepping its action, which reproduces it bit for bit.
"""

from __future__ import annotations

import contextlib
import os
import warnings
from pathlib import Path

import numpy as np

from duet_envs.datasets.meta import STATE_OBS_KEYS
from duet_envs.datasets.reader import DatasetError, DemoDataset

STATE_KEYS = (*STATE_OBS_KEYS, "pose", "objects")  # the env's state observation, as a dataset stores it


@contextlib.contextmanager
def _datasets_root(root: Path):
    """Minari reads its root from MINARI_DATASETS_PATH: point it at `root` for the block."""
    previous = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield
    finally:
        if previous is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous


def default_dataset_id(meta: dict) -> str:
    source = str(meta.get("source", "demos")).split(":")[-1].replace("_", "-") or "demos"
    return f"duet/{meta['task']}-{source}-v0"


def export_minari(path: str | Path, out: str | Path, dataset_id: str | None = None) -> str:
    """Write the robot dataset at `path` as a Minari dataset under the root `out`; returns its id."""
    import gymnasium as gym
    import minari
    from minari.data_collector import EpisodeBuffer

    import duet_envs  # noqa: F401 (registers the ids)
    from duet_envs.datasets.record import restore_physics_state
    from duet_envs.registration import ENV_IDS

    out = Path(out).resolve()  # Minari joins a relative root onto paths it has already joined
    with DemoDataset(path) as ds:
        meta = ds.meta
        if ds.modality != "robot":
            raise DatasetError(f"{path}: a {ds.modality} dataset has no robot actions; Minari exports robot datasets")
        missing = [k for k in ("actions", "rewards", "dones", *(f"obs/{k}" for k in STATE_KEYS))
                   if len(ds) and k not in ds.episode(0)]
        if missing or not len(ds):
            raise DatasetError(f"{path}: lacks {missing or 'episodes'}; re-record it with `duet demos record`, "
                               "which stores the env's state per step")
        ds.check_fingerprint()
        env = gym.make(ENV_IDS[meta["task"]], obs_mode="state")
        space = env.observation_space
        buffers = []
        for i in range(len(ds)):
            arrays, states, seed = ds.episode(i), ds.states(i), int(ds.episode_attrs(i)["seed"])
            env.reset(seed=seed)
            restore_physics_state(env.unwrapped, states[-1])
            final, *_ = env.unwrapped.step(arrays["actions"][-1])
            observations = {key: np.concatenate([arrays[f"obs/{key}"], final[key][None]]).astype(space[key].dtype)
                            for key in STATE_KEYS}
            n = len(arrays["actions"])
            buffers.append(EpisodeBuffer(id=i, seed=seed, observations=observations,
                                         actions=np.asarray(arrays["actions"], env.action_space.dtype),
                                         rewards=list(map(float, arrays["rewards"])),
                                         terminations=[False] * n,
                                         truncations=[bool(d) for d in arrays["dones"]], infos={}))
    dataset_id = dataset_id or default_dataset_id(meta)
    git = (meta.get("provenance") or {}).get("git") or {}
    with _datasets_root(out), warnings.catch_warnings():
        # Minari asks for a code permalink and an e-mail; the description names the commit instead.
        warnings.filterwarnings("ignore", message="`(code_permalink|author_email)` is set to None")
        minari.create_dataset_from_buffers(
            dataset_id, buffers, env=env.spec, eval_env=env.spec, algorithm_name=str(meta.get("source", "unknown")),
            author="duet-envs",
            description=f"{meta['task']}: {len(buffers)} episodes recorded by duet-envs ({meta.get('source')}); "
                        f"task fingerprint {meta.get('fingerprint')}; code commit {git.get('commit', 'unknown')}",
            data_format="hdf5")
    env.close()
    return dataset_id
