"""A trained dual-head ACT run as a duet_envs policy (`duet eval --policy RUN`).

At the env's control rate (10 Hz) it keeps the last K poses and images, predicts a chunk of H steps and executes it with
ACT's options: temporal ensembling (a chunk every step; the predictions made for the current step
averaged with weights exp(-coeff * i), i = 0 for the oldest, as ACT), or chunk stepping (a chunk
every n_action_steps steps, its first n_action_steps actions executed in turn). The joint block of
the action (joint targets and grasp commands) comes from the joint head; Vega1's base velocity
command from the pose head's base-velocity pseudo-joint (pose[54:57]), as the paper drives it.

The run's config says the execution; a RUN/policy.json with "n_action_steps" and/or
"temporal_ensemble_coeff" overrides it (to compare executions of one trained model).

The checkpoint's training-data fingerprint must be the current env's of the task
(`duet_envs.fingerprint`): a run trained on data of other physics, or older than fingerprints,
is refused with a one-line `StaleFingerprintError` unless allow_stale (`duet eval
--allow-stale`), which warns.
"""

from __future__ import annotations

import json
from collections import deque
from pathlib import Path

import numpy as np
import torch

from duet_envs.constants import BASE_VELOCITY_SLICE
from duet_envs.datasets.meta import HAND_KEYS, PROPRIO_KEYS
from duet_policies.act.modeling import CheckpointError, load_model
from duet_policies.act.processing import Normalizer, clip_steps, images_to_tensor, objects_input, with_g1_root

EXECUTION_KEYS = ("n_action_steps", "temporal_ensemble_coeff")


class ACTPolicy:
    """The policy of one checkpoint; see the module docstring. threads: torch CPU threads used at
    inference (1 by default: the evaluator runs one policy per worker process)."""

    def __init__(self, task: str, path: str | Path, threads: int | None = 1, allow_stale: bool = False,
                 **execution):
        from duet_envs.registration import canonical_task_name
        from duet_policies.act.train import check_run_fingerprint, run_model_path

        if threads:
            torch.set_num_threads(threads)
        self.task = canonical_task_name(task)
        self.path = run_model_path(path)
        self.model, self.stats, self.meta = load_model(self.path)
        self.config = self.model.config
        if self.config.task != self.task:
            raise ValueError(f"{path} was trained for {self.config.task}, not {self.task}")
        check_run_fingerprint(self.meta, self.task, path, allow_stale)
        if "robot" not in self.stats:
            raise CheckpointError(f"{path}: a stage-1 (human-only) run has no trained joint head and no robot stats; "
                                  "finetune it on robot data (--stage finetune --init RUN) before acting with it")
        overrides = {}
        run_dir = Path(path)
        if run_dir.is_dir() and (run_dir / "policy.json").is_file():
            overrides = json.loads((run_dir / "policy.json").read_text())
        overrides.update(execution)
        unknown = sorted(set(overrides) - set(EXECUTION_KEYS))
        if unknown:
            raise ValueError(f"unknown execution options {unknown}; expected {list(EXECUTION_KEYS)}")
        self.n_action_steps = int(overrides.get("n_action_steps", self.config.n_action_steps))
        self.ensemble_coeff = overrides.get("temporal_ensemble_coeff", self.config.temporal_ensemble_coeff)
        if "n_action_steps" in overrides and "temporal_ensemble_coeff" not in overrides:
            self.ensemble_coeff = None  # asking for chunk stepping turns ensembling off
        if self.ensemble_coeff is None and not 1 <= self.n_action_steps <= self.config.horizon:
            raise ValueError(f"n_action_steps {self.n_action_steps} must be in 1..{self.config.horizon}")
        self.normalizer = Normalizer(self.stats, "robot")
        # The state track acts on the state observation (it has the objects' poses).
        self.env_kwargs = ({"obs_mode": "rgb", "image_size": self.config.image_size} if self.config.cameras
                           else {"obs_mode": "state"})

    # ------------------------------------------------------------------ protocol
    def reset(self, *, env, seed: int | None) -> None:
        from duet_envs.datasets.meta import joint_block_indices

        layout = env.layout
        self.joint_idx = joint_block_indices(layout)
        if len(self.joint_idx) != self.config.joint_dim:
            raise ValueError(f"{self.path}: the model's joint head predicts {self.config.joint_dim} numbers, the env's "
                             f"joint block has {len(self.joint_idx)} (a checkpoint for another control mode or robot?)")
        base = [s for s in layout.segments if s.kind == "base"]
        if len(base) != 1 or base[0].stop - base[0].start != 3:
            raise ValueError("the env's action has no 3-number base velocity command for the pose head's base velocity")
        self.base_idx = np.arange(base[0].start, base[0].stop)
        self.action_size = env.action_space.shape[0]
        self.hold = np.asarray(env.hold_action(), float)
        self.poses: deque = deque(maxlen=self.config.history)
        self.frames: deque = deque(maxlen=self.config.image_history)
        self.chunks: deque = deque(maxlen=self.config.horizon)  # (step predicted at, (H, A) actions)
        self.queue: deque = deque()
        self.t = 0

    def _check(self, obs) -> None:
        size = (self.config.image_size, self.config.image_size, 3)
        for cam in self.config.cameras:
            if cam not in obs:
                raise ValueError(f"the observation has no {cam!r}: the ACT policy needs obs_mode='rgb'")
            if tuple(obs[cam].shape) != size:
                raise ValueError(f"{cam} is {tuple(obs[cam].shape)}, the model was trained on {size} "
                                 f"(build the env with image_size={self.config.image_size})")
        pose = np.asarray(obs["pose"])
        if pose.shape != (self.config.pose_dim,) or not np.isfinite(pose).all():
            raise ValueError(f"the pose must be {self.config.pose_dim} finite numbers, got shape {pose.shape}")
        if self.config.object_dim:
            if "objects" not in obs:
                raise ValueError("the observation has no 'objects': this state-track policy needs obs_mode='state'")
            if np.shape(obs["objects"]) != (self.config.object_dim,):
                raise ValueError(f"objects has shape {np.shape(obs['objects'])}, the model was trained on "
                                 f"({self.config.object_dim},)")
            if self.config.g1_root and np.shape(obs.get("g1_root")) != (3,):
                raise ValueError("the observation has no 'g1_root' (3,): this policy reads G1's root pose")
            if self.config.hand_objects and any(np.shape(obs.get(k)) != (14,) for k in HAND_KEYS):
                raise ValueError(f"the observation lacks {list(HAND_KEYS)} (14,) each: this policy reads the hands' frames")
        if self.config.proprio_dim:
            missing = [k for k in PROPRIO_KEYS if k not in obs]
            if missing:
                raise ValueError(f"the observation has no {missing}: this state-track policy reads the robots' "
                                 "proprioception")
            width = sum(np.size(obs[k]) for k in PROPRIO_KEYS)
            if width != self.config.proprio_dim:
                raise ValueError(f"the proprioception {list(PROPRIO_KEYS)} has {width} numbers, the model was "
                                 f"trained on {self.config.proprio_dim}")

    @torch.no_grad()
    def predict_chunk(self) -> np.ndarray:
        """(H, action size) actions from the current history; steps before the episode's start
        repeat its first observation (as the training windows pad)."""
        k, ki = self.config.history, self.config.image_history
        poses = [self.poses[0]] * (k - len(self.poses)) + list(self.poses)
        frames = [self.frames[0]] * (ki - len(self.frames)) + list(self.frames) if self.config.cameras else []
        pose = torch.from_numpy(self.normalizer.pose(np.stack(poses).astype(np.float32)))[None]
        images = images_to_tensor(np.stack(frames)[None], self.config.image_size) if self.config.cameras else None
        objects = proprio = None
        if self.config.object_dim:
            objects = torch.from_numpy(objects_input(self.objects[None], self.proprio[None] if self.config.base_frame_objects
                                                     else None, self.config, self.normalizer,
                                                     self.objects_start[None] if self.config.start_objects else None,
                                                     self.hands[None] if self.config.hand_objects else None))
        if self.config.proprio_dim:
            proprio = torch.from_numpy(self.normalizer.proprio(self.proprio.astype(np.float32)))[None]
        # The clock: the steps since reset over the clip length, as the training windows' phase.
        phase = torch.tensor([self.t / clip_steps(self.task, "robot")]) if self.config.clock else None
        out = self.model(images, pose, heads=("pose", "joints"), objects=objects, proprio=proprio, phase=phase)
        pose_chunk = self.normalizer.unpose(out["pose"][0].numpy())
        joint_chunk = self.normalizer.unjoints(out["joints"][0].numpy())
        actions = np.tile(self.hold, (self.config.horizon, 1))
        actions[:, self.joint_idx] = joint_chunk
        actions[:, self.base_idx] = pose_chunk[:, BASE_VELOCITY_SLICE]
        return actions

    def __call__(self, obs) -> np.ndarray:
        self._check(obs)
        self.poses.append(np.asarray(obs["pose"], np.float32))
        if self.config.cameras:
            self.frames.append(np.stack([obs[cam] for cam in self.config.cameras]))
        if self.config.object_dim:
            self.objects = (with_g1_root(obs["objects"], obs["g1_root"]) if self.config.g1_root
                            else np.asarray(obs["objects"], np.float64))
            if self.t == 0:  # the episode's first step: start_objects reads it to the end
                self.objects_start = self.objects
            if self.config.hand_objects:
                self.hands = np.concatenate([np.asarray(obs[k], np.float64) for k in HAND_KEYS])
        if self.config.proprio_dim:
            self.proprio = np.concatenate([np.asarray(obs[k], np.float64) for k in PROPRIO_KEYS])
        if self.ensemble_coeff is not None:
            self.chunks.append((self.t, self.predict_chunk()))
            preds = np.stack([chunk[self.t - start] for start, chunk in self.chunks])  # oldest first
            weights = np.exp(-self.ensemble_coeff * np.arange(len(preds)))
            action = (weights[:, None] * preds).sum(0) / weights.sum()
        else:
            if not self.queue:
                self.queue.extend(self.predict_chunk()[:self.n_action_steps])
            action = self.queue.popleft()
        self.t += 1
        return action


def make_policy(task: str, path: str | Path, allow_stale: bool = False, **kwargs) -> ACTPolicy:
    """The loader `duet eval --policy RUN_DIR` calls (duet_envs.policy.ACT_RUN_LOADER);
    allow_stale: `duet eval --allow-stale`."""
    return ACTPolicy(task, path, allow_stale=allow_stale, **kwargs)
