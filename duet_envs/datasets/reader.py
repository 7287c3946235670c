"""Reading demonstration datasets: validation, and training windows as ACT takes them.

No torch here: windows are numpy arrays; the ACT trainer (policies/) turns them into tensors.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from duet_envs.constants import BASE_VELOCITY_SLICE
from duet_envs.datasets.meta import STATE_OBS_KEYS, hand_rows, proprio_rows
from duet_envs.datasets.writer import FORMAT, FORMAT_VERSION, IMAGE_KEYS, _complete_episodes
from duet_envs.errors import DatasetError

REQUIRED = {"robot": ("obs/pose", "action/joints", "action/base_velocity", "milestones"),
            "human": ("obs/pose",)}
# Per-step arrays read at open where an episode has them (robot datasets recorded by
# `duet demos record`); `states` is read per episode on demand (`DemoDataset.states`).
OPTIONAL = (*(f"obs/{k}" for k in STATE_OBS_KEYS), "obs/objects", "actions", "rewards", "dones")
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def _is_episode_name(name: str) -> bool:
    return name.startswith("demo_") and name[len("demo_"):].isdigit()




class DemoDataset:
    """A demonstration dataset opened read-only.

    task: if given, the dataset must hold that task (canonical name), else DatasetError.
    Everything but the images is loaded into memory at open; images are read per window.
    """

    def __init__(self, path: str | Path, task: str | None = None):
        self.path = Path(path)
        if not self.path.is_file():
            raise DatasetError(f"{self.path}: no such dataset file")
        try:
            self._file = h5py.File(self.path, "r")
        except OSError as err:
            raise DatasetError(f"{self.path}: not a readable HDF5 file (corrupt or truncated?): {err}") from None
        f = self._file
        if f.attrs.get("format") != FORMAT:
            raise DatasetError(f"{self.path}: not a duet-demos dataset (format {f.attrs.get('format')!r})")
        if int(f.attrs.get("format_version", -1)) != FORMAT_VERSION:
            raise DatasetError(f"{self.path}: format version {f.attrs.get('format_version')}, "
                               f"this reader reads {FORMAT_VERSION}")
        self.meta: dict[str, Any] = self._meta(f)
        if task is not None:
            from duet_envs.registration import canonical_task_name

            if canonical_task_name(task) != self.meta.get("task"):
                raise DatasetError(f"{self.path}: holds task {self.meta.get('task')!r}, not {task!r}")
        if not isinstance(f.get("data"), h5py.Group):
            raise DatasetError(f"{self.path}: has no data group (no episodes were ever written to it)")
        odd = sorted(n for n in f["data"] if not _is_episode_name(n))
        if odd:
            raise DatasetError(f"{self.path}: data/{odd[0]} is not an episode (episodes are data/demo_<N>)")
        self.episode_names = _complete_episodes(f)
        self.modality = self.meta.get("modality", "robot")
        if self.modality not in REQUIRED:
            raise DatasetError(f"{self.path}: unknown modality {self.modality!r}; expected one of {sorted(REQUIRED)}")
        required = REQUIRED[self.modality]
        # Images are expected where the metadata says they were recorded (image_size not 0 x 0).
        images_expected = any(self.meta.get("image_size") or [])
        self._arrays: list[dict[str, np.ndarray]] = []
        self._images: list[tuple[h5py.Dataset, ...]] = []
        for name in self.episode_names:
            group = f["data"][name]
            missing = [k for k in required if k not in group]
            if images_expected:
                missing += [f"obs/{k}" for k in IMAGE_KEYS if f"obs/{k}" not in group]
            missing += [f"attribute {a!r}" for a in ("success", "seed") if a not in group.attrs]
            if missing:
                raise DatasetError(f"{self.path}: episode {name} lacks {missing}")
            arrays = {}
            for k in REQUIRED["robot"] + OPTIONAL:
                if k in group:
                    arrays[k] = self._read(group[k], name)
            lengths = {k: len(v) for k, v in arrays.items()}
            lengths.update({k: group[f"obs/{k}"].shape[0] for k in IMAGE_KEYS if f"obs/{k}" in group})
            if len(set(lengths.values())) != 1:
                raise DatasetError(f"{self.path}: episode {name} has mismatched lengths {lengths}")
            self._arrays.append(arrays)
            # Dataset handles, looked up once: a lookup by path costs as much as reading a frame.
            # None: recorded without images (--image-size 0).
            cams = [f"obs/{cam}" for cam in IMAGE_KEYS]
            self._images.append(tuple(group[c] for c in cams) if all(c in group for c in cams) else None)
        self.lengths = np.array([len(a["obs/pose"]) for a in self._arrays], dtype=int)
        # Each episode's proprioception concatenated once here, not per training window.
        self._proprio = [proprio_rows(a) for a in self._arrays]
        self._hands = [hand_rows(a) for a in self._arrays]  # likewise the hands' frames
        self.stats = {key: {s: f["stats"][key][s][()] for s in ("mean", "std")}
                      for key in (f["stats"] if "stats" in f else [])}

    def _meta(self, f: h5py.File) -> dict[str, Any]:
        """The metadata: a JSON object with at least the task's name."""
        if "meta" not in f.attrs:
            raise DatasetError(f"{self.path}: has no metadata (the root's 'meta' attribute)")
        try:
            meta = json.loads(f.attrs["meta"])
        except (TypeError, ValueError) as err:
            raise DatasetError(f"{self.path}: its metadata is not JSON ({err})") from None
        if not isinstance(meta, dict):
            raise DatasetError(f"{self.path}: its metadata is a {type(meta).__name__}, not a JSON object")
        if not isinstance(meta.get("task"), str):
            raise DatasetError(f"{self.path}: its metadata names no task")
        return meta

    def _read(self, array: h5py.Dataset, episode: str, index=()) -> np.ndarray:
        """`array[index]`, or a DatasetError naming the episode and array when HDF5 cannot read
        it back as written (a failed fletcher32 checksum: the file is corrupt)."""
        try:
            return array[index]
        except OSError as err:
            raise DatasetError(f"{self.path}: episode {episode}: {array.name} cannot be read back ({err}); "
                               "the file is corrupt") from None

    # ---------------------------------------------------------------- facts
    @property
    def fingerprint(self) -> str | None:
        """The task fingerprint stored in the metadata (`duet_envs.fingerprint`); None in files
        older than fingerprints."""
        return self.meta.get("fingerprint")

    def check_fingerprint(self, current: str | None = None, *, allow_stale: bool = False) -> bool:
        """Whether the dataset was made in the current env of its task: True if its fingerprint
        is `current` (default: `fingerprint_of` its task); otherwise `StaleFingerprintError`
        (a `DuetValueError`: re-record it, or pass --allow-stale), or with `allow_stale` a
        warning and False. What replaying and training call before using the episodes."""
        from duet_envs.fingerprint import check_fingerprint, fingerprint_of

        task = self.meta.get("task")
        current = current or fingerprint_of(task)
        return check_fingerprint(self.fingerprint, current, source=str(self.path), task=str(task),
                                 kind="dataset", allow_stale=allow_stale)

    def __len__(self) -> int:
        return len(self.episode_names)

    def episode_attrs(self, episode: int) -> dict[str, Any]:
        return dict(self._file["data"][self.episode_names[episode]].attrs)

    def episode(self, episode: int) -> dict[str, np.ndarray]:
        """Every non-image array of one episode (in memory)."""
        return dict(self._arrays[episode])

    def proprio(self, episode: int) -> np.ndarray | None:
        """(T, 47) the robots' proprioception of one episode (`meta.PROPRIO_KEYS` concatenated), or
        None where the episode lacks it (human data)."""
        return self._proprio[episode]

    def hands(self, episode: int) -> np.ndarray | None:
        """(T, 28) the hands' frames of one episode (`meta.HAND_KEYS` concatenated), or None where
        the episode lacks them."""
        return self._hands[episode]

    @property
    def has_images(self) -> bool:
        """Whether every episode has both cameras' images (not recorded with --image-size 0)."""
        return all(images is not None for images in self._images)

    def _camera_frames(self, episode: int):
        images = self._images[episode]
        if images is None:
            raise DatasetError(f"{self.path}: episode {self.episode_names[episode]} has no images (recorded with "
                               "--image-size 0); record with images for an image-based policy")
        return images

    def images(self, episode: int, camera: str, steps: np.ndarray | slice) -> np.ndarray:
        """Frames of one camera ("g1_rgb" or "vega1_rgb") of an episode, (n, H, W, 3) uint8."""
        return self._read(self._camera_frames(episode)[IMAGE_KEYS.index(camera)], self.episode_names[episode], steps)

    def states(self, episode: int) -> np.ndarray:
        """(T, S) MuJoCo states of an episode (`states`, see duet_envs.datasets), read from disk."""
        group = self._file["data"][self.episode_names[episode]]
        if "states" not in group:
            raise DatasetError(f"{self.path}: episode {self.episode_names[episode]} stores no states (recorded "
                               "before they were, or not by `duet demos record`)")
        return self._read(group["states"], self.episode_names[episode])

    # ---------------------------------------------------------------- windows
    def window(self, episode: int, t: int, history: int, horizon: int,
               images: bool | int = True) -> dict[str, np.ndarray]:
        """The training sample at step t of an episode, as ACT takes it (images=False: without
        the images, which the state track does not read; an int n in 1..K: the images of only
        the latest n steps, which is what a model with image_history n reads, so the others are
        not decoded).

        Returns:
            images:        (K, 2, H, W, 3) uint8, steps t-K+1 .. t, cameras (G1, Vega1); (n, ...)
                           steps t-n+1 .. t for images=n
            objects:       (7 n,) the objects' poses at step t, where the episode stores them
            proprio:       (47,) the robots' proprioception at step t (`meta.PROPRIO_KEYS`), where
                           the episode stores it (robot data)
            pose:          (K, 57) the pose at the same steps
            history_mask:  (K,) False for steps before the episode's start (padded with step 0)
            action_pose:   (H, 57) the pose at steps t+1 .. t+H (the future chunk)
            action_joints: (H, 41) the joint block at steps t .. t+H-1 (robot modality)
            action_mask:   (H,) True where step t+k+1 exists (padded entries repeat the last one)
            step:          t (10 Hz steps since the episode's start)
            episode:       the episode's index
        """
        arrays = self._arrays[episode]
        length = int(self.lengths[episode])
        if not 0 <= t < length:
            raise IndexError(f"step {t} outside episode {episode} of length {length}")
        past = np.arange(t - history + 1, t + 1)
        history_mask = past >= 0
        past = np.clip(past, 0, length - 1)
        # Chunk step k pairs the action at t+k with the pose it leads to, at t+k+1: valid while
        # that pose was recorded.
        future = np.arange(t, t + horizon)
        out = {
            "pose": arrays["obs/pose"][past],
            "history_mask": history_mask,
            "action_pose": arrays["obs/pose"][np.clip(future + 1, 0, length - 1)],
            "action_mask": future + 1 < length,
            "step": t,
            "episode": episode,
        }
        if "action/joints" in arrays:
            out["action_joints"] = arrays["action/joints"][np.clip(future, 0, length - 1)]
        if "action/base_velocity" in arrays and length > 1:
            # The chunk's base-velocity entries are the commands the policy gave (action/base_velocity
            # at t+k), which the pose at t+k+1 repeats, but for a recording with DART's noise on the
            # base, whose pose holds the executed (noisy) command. Padded steps repeat the last
            # pose's, as above. (action_pose is already a copy: fancy indexing.)
            out["action_pose"][:, BASE_VELOCITY_SLICE] = arrays["action/base_velocity"][np.clip(future, 0, length - 2)]
        if "obs/objects" in arrays:
            out["objects"] = arrays["obs/objects"][t]
            out["objects_start"] = arrays["obs/objects"][0]  # the episode's first step
        if "obs/g1_root" in arrays:
            out["g1_root"] = arrays["obs/g1_root"][t]
        if self._hands[episode] is not None:
            out["hands"] = self._hands[episode][t]
        if self._proprio[episode] is not None:
            out["proprio"] = self._proprio[episode][t]
        if images is False:
            return out
        if images is not True:
            if isinstance(images, bool) or not isinstance(images, (int, np.integer)) or not 1 <= images <= history:
                raise ValueError(f"images must be a bool or a step count in 1..history ({history}), got {images!r}")
            past = past[history - int(images):]
        # One contiguous slice per camera (fast in h5py, unlike fancy indexing); the history's
        # padded steps before the start repeat step 0.
        lo = int(past[0])
        name = self.episode_names[episode]
        out["images"] = np.stack([self._read(images, name, slice(lo, t + 1))[past - lo]
                                  for images in self._camera_frames(episode)], axis=1)
        return out

    def sample_window(self, rng: np.random.Generator, history: int, horizon: int,
                      images: bool | int = True) -> dict[str, np.ndarray]:
        """A window at a uniformly drawn step of the whole dataset (images as `window`)."""
        episode, t = self.sample_step(rng)
        return self.window(episode, t, history, horizon, images=images)

    def sample_step(self, rng: np.random.Generator) -> tuple[int, int]:
        """(episode, step) of a uniformly drawn step of the whole dataset."""
        flat = int(rng.integers(int(self.lengths.sum())))
        episode = int(np.searchsorted(np.cumsum(self.lengths), flat, side="right"))
        return episode, flat - int(self.lengths[:episode].sum())

    def close(self) -> None:
        self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
