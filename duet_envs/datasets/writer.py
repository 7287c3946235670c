"""Writing demonstration datasets, one finished episode at a time.

Each episode is written in one short critical section: the file is opened, the episode's group
written, marked complete, flushed and closed. Ctrl-C during that section is held back until the
episode is on disk, so an interruption loses at most the episode in progress; a reader ignores an
episode group without its `complete` mark (a hard kill in the middle of a write). An interrupted
recording resumes (`resume=True`): the complete episodes stay, a half-written one is dropped, and
new episodes are appended after them.
"""

from __future__ import annotations

import contextlib
import errno
import json
import shutil
import signal
import threading
import time
from pathlib import Path
from typing import Any, Mapping

import h5py
import numpy as np

from duet_envs.errors import DatasetError, DuetError

FORMAT = "duet-demos"
FORMAT_VERSION = 1
IMAGE_KEYS = ("g1_rgb", "vega1_rgb")
STAT_KEYS = ("obs/pose", "action/joints")
FREE_SPACE_RESERVE = 4_000_000  # bytes kept free after an episode: finalize's stats and metadata
# Metadata that may differ between the sessions of one resumed recording: the software's versions
# and provenance of the last session, and the summary that finalize writes.
SESSION_META_KEYS = ("versions", "provenance", "recording")
# Seconds a write waits for another process's open handle on the file (a `duet demos info` or a
# reader: HDF5 locks the file while it is open) before it gives up with the finished episodes kept.
LOCK_WAIT_S = 120.0


@contextlib.contextmanager
def _sigint_deferred():
    """Hold SIGINT (Ctrl-C) until the block ends, then raise it (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: received.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if received:
            raise KeyboardInterrupt


def _locked(exc: OSError) -> bool:
    """Whether an HDF5 open failed because another process holds the file's lock."""
    return exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK) or "unable to lock file" in str(exc)


def _open_for_append(path: Path, kept: int | None) -> h5py.File:
    """h5py.File(path, "a"), waiting up to LOCK_WAIT_S while another process has it open; then a
    DatasetError that says so (the `kept` finished episodes stay on disk; None: nothing written yet)."""
    deadline = time.monotonic() + LOCK_WAIT_S
    delay = 0.05
    while True:
        try:
            return h5py.File(path, "a")
        except OSError as exc:
            if not _locked(exc):
                raise
            if time.monotonic() >= deadline:
                kept_part = "nothing was changed" if kept is None else f"the {kept} finished episodes are kept"
                raise DatasetError(f"{path}: another process has the file open (HDF5's lock) and kept it for "
                                   f"{LOCK_WAIT_S:.0f} s; {kept_part}; close the other reader and continue "
                                   "with --resume") from None
            time.sleep(delay)
            delay = min(delay * 2, 1.0)


class DiskFullError(DuetError, OSError):
    """The dataset's disk has no room for the next episode (errno ENOSPC)."""

    def __str__(self) -> str:
        return str(self.strerror)


class DatasetWriter:
    """Creates `path` and appends episodes to it.

    meta: the dataset's metadata (see duet_envs.datasets), stored as JSON in the root's attrs.
    resume: if `path` exists, keep its complete episodes and append after them (its metadata
        must equal `meta` but for SESSION_META_KEYS; an incomplete episode is deleted). The
        attrs of the kept episodes are in `existing`, in order. Without `path`, start afresh.
    """

    def __init__(self, path: str | Path, meta: Mapping[str, Any], overwrite: bool = False, resume: bool = False):
        self.path = Path(path)
        self.meta = dict(meta)
        self.existing: list[dict[str, Any]] = []
        if resume and self.path.exists():
            self._reopen()
            return
        if self.path.exists() and not overwrite:
            raise FileExistsError(f"{self.path} exists; pass overwrite=True (--overwrite) to replace it, "
                                  "or resume=True (--resume) to continue it")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with _sigint_deferred(), h5py.File(self.path, "w") as f:
            f.attrs["format"] = FORMAT
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["meta"] = json.dumps(self.meta)
            f.create_group("data")
        self.n_episodes = 0

    def _reopen(self) -> None:
        """Continue an existing dataset (resume=True): check that it is the same recording,
        delete a half-written episode, and count the complete ones."""
        try:
            f = _open_for_append(self.path, None)
        except OSError as exc:
            raise DatasetError(f"{self.path}: cannot resume, the file does not open as HDF5 ({exc})") from None
        with _sigint_deferred(), f:
            if f.attrs.get("format") != FORMAT or "data" not in f:
                raise DatasetError(f"{self.path}: cannot resume, it is not a {FORMAT} dataset")
            stored = json.loads(f.attrs["meta"])
            differ = sorted(k for k in set(stored) | set(self.meta)
                            if k not in SESSION_META_KEYS and stored.get(k) != self.meta.get(k))
            if differ:
                raise DatasetError(f"{self.path}: cannot resume, it was recorded with other settings "
                            f"(metadata differs in {', '.join(differ)}); record to a new file or pass --overwrite")
            complete = _complete_episodes(f)
            for name in set(f["data"]) - set(complete):
                del f["data"][name]
            if complete != [f"demo_{i}" for i in range(len(complete))]:
                raise DatasetError(f"{self.path}: cannot resume, its episodes are not demo_0 .. demo_{len(complete) - 1}")
            self.existing = [dict(f["data"][name].attrs) for name in complete]
            f.flush()
        self.n_episodes = len(self.existing)

    def add_episode(self, arrays: Mapping[str, np.ndarray], attrs: Mapping[str, Any]) -> int:
        """Write one episode: `arrays` keyed by their path inside the episode group (e.g.
        "obs/pose"), all with the same first dimension T. Returns the episode's index."""
        lengths = {k: len(v) for k, v in arrays.items()}
        if len(set(lengths.values())) != 1:
            raise ValueError(f"episode arrays have different lengths: {lengths}")
        index = self.n_episodes
        self._check_space(arrays, index)
        with _sigint_deferred(), _open_for_append(self.path, self.n_episodes) as f:
            group = f["data"].create_group(f"demo_{index}")
            for key, value in arrays.items():
                value = np.asarray(value)
                # fletcher32: a checksum per chunk, verified by HDF5 on every read, so that a
                # corrupted array is an error (DemoDataset names the episode), never data.
                if key.split("/")[-1] in IMAGE_KEYS:
                    group.create_dataset(key, data=value, chunks=(1, *value.shape[1:]), compression="lzf",
                                         fletcher32=True)
                else:
                    group.create_dataset(key, data=value, fletcher32=value.size > 0)
            for key, value in attrs.items():
                group.attrs[key] = value
            group.attrs["length"] = next(iter(lengths.values()))
            group.attrs["num_samples"] = group.attrs["length"]  # robomimic's name for it
            group.attrs["complete"] = True
            f.flush()
        self.n_episodes += 1
        return index

    def _check_space(self, arrays: Mapping[str, np.ndarray], index: int) -> None:
        """DiskFullError unless the episode's raw size (an upper bound: images are compressed)
        and FREE_SPACE_RESERVE fit on the file's disk. HDF5 can crash the process when a write
        fails for want of space, so a full disk is refused before the write, with every finished
        episode kept and room left for `finalize`."""
        need = sum(np.asarray(v).nbytes for v in arrays.values())
        free = shutil.disk_usage(self.path.parent).free
        if free < need + FREE_SPACE_RESERVE:
            raise DiskFullError(errno.ENOSPC, f"{self.path}: episode {index} needs up to {need / 1e6:.1f} MB and "
                                f"{free / 1e6:.1f} MB are free on its disk; the {index} finished episodes are kept, "
                                "free some space and continue with --resume")

    def finalize(self, **meta_updates: Any) -> None:
        """Store the normalisation statistics and the final metadata (counts, AT)."""
        self.meta.update(meta_updates)
        with _sigint_deferred(), _open_for_append(self.path, self.n_episodes) as f:
            demos = [f["data"][name] for name in _complete_episodes(f)]
            if "stats" in f:
                del f["stats"]
            stats = f.create_group("stats")
            for key in STAT_KEYS:
                if demos and key in demos[0]:
                    values = np.concatenate([d[key][()] for d in demos]).astype(np.float64)
                    mean, std = values.mean(axis=0), values.std(axis=0)
                    # Constant dimensions (the head keypoint is always 0) get std 1, not 0, so that
                    # standardising leaves them at 0 instead of dividing by zero.
                    std = np.where(std < 1e-6, 1.0, std)
                    g = stats.create_group(key.replace("/", "_"))
                    g.create_dataset("mean", data=mean.astype(np.float32))
                    g.create_dataset("std", data=std.astype(np.float32))
            f.attrs["meta"] = json.dumps(self.meta)
            _robomimic_index(f, demos, self.meta)
            f.flush()


# robomimic's EnvType for a Gymnasium env (robomimic.envs.env_base.EnvType.GYM_TYPE).
ROBOMIMIC_GYM_TYPE = 2
VALID_EVERY = 10  # every tenth episode (index 9, 19, ...) goes to mask/valid, the rest to mask/train


def _robomimic_index(f: h5py.File, demos: list, meta: Mapping[str, Any]) -> None:
    """robomimic's file-level keys: data.attrs total (samples) and env_args (JSON: env_name,
    type, env_kwargs), and mask/train, mask/valid (demo names as bytes)."""
    from duet_envs.registration import ENV_IDS

    data = f["data"]
    data.attrs["total"] = int(sum(int(d.attrs["length"]) for d in demos))
    height, width = (meta.get("image_size") or [0, 0])[:2]
    data.attrs["env_args"] = json.dumps({
        "env_name": ENV_IDS.get(meta.get("task"), meta.get("task")), "type": ROBOMIMIC_GYM_TYPE,
        "env_kwargs": {"obs_mode": "rgb" if height and width else "state",
                       **({"image_size": [int(height), int(width)]} if height and width else {}),
                       "control_mode": "joint"}})
    names = [d.name.rsplit("/", 1)[-1] for d in demos]
    # Every tenth episode validates; a dataset of 2 to 9 episodes gives its last one.
    picked = [i for i in range(len(names)) if i % VALID_EVERY == VALID_EVERY - 1] or ([len(names) - 1] if len(names) > 1 else [])
    valid = [names[i] for i in picked]
    train = [n for n in names if n not in valid]
    if "mask" in f:
        del f["mask"]
    mask = f.create_group("mask")
    mask.create_dataset("train", data=np.array(train, dtype="S"))
    mask.create_dataset("valid", data=np.array(valid, dtype="S"))


def _complete_episodes(f: h5py.File) -> list[str]:
    names = [n for n in f["data"] if f["data"][n].attrs.get("complete", False)]
    return sorted(names, key=lambda n: int(n.split("_")[1]))
