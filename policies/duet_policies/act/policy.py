"""A trained dual-head ACT run as a duet_envs policy (`duet eval --policy RUN`).

At the env's control rate (10 Hz) it keeps the last K poses and images, predicts a chunk of H steps and executes it with
ACT's options: temporal ensembling (a chunk every step; the predictions made for the current step
averaged with weights exp(-coeff * i), i = 0 for the oldest, as ACT), or chunk stepping (a chunk
every n_action_steps steps, its first n_action_steps actions executed in turn). The joint block of
the action (joint targets and grasp commands) comes from the joint head; Vega1's base velocity
command from the pose head's base-velocity pseudo-joint (pose[54:57]), as the paper drives it.
A model trained with ee_targets also predicts each hand's commanded pose; the executed (ensembled)
step's arm targets are then moved toward the executed step's hand poses by differential IK
(`duet_envs.robots.ik.ArmIK`, 3 iterations from the predicted joint targets, which stay the posture
it regularises toward; waist, torso and head as predicted); "ee_correction": false in policy.json
(or the keyword) executes the joint targets as predicted. With ee_objects, a hand's pose near an
object is taken from that object's frame (`ACTConfig.ee_objects`); "ee_objects": false uses the
root-frame poses only.

The run's config says the execution; a RUN/policy.json with "n_action_steps" and/or
"temporal_ensemble_coeff" overrides it (to compare executions of one trained model).

A run acts on the task it was trained for, or on a variant of it (`Task.variant_of`: the OOD
variants, the paper's generalisation test), with the same weights and normalisation. The
checkpoint's training-data fingerprint must be the current env's of the trained task
(`duet_envs.fingerprint`): a run trained on data of other physics, or older than fingerprints,
is refused with a one-line `StaleFingerprintError` unless allow_stale (`duet eval
--allow-stale`), which warns.
"""

from __future__ import annotations

import json
from collections import deque
from pathlib import Path

import mink
import numpy as np
import torch

from duet_envs.constants import BASE_VELOCITY_SLICE
from duet_envs.datasets.meta import HAND_KEYS, PROPRIO_KEYS
from duet_policies.act.modeling import CheckpointError, load_model
from duet_policies.act.configuration import (EE_FEATURES, EE_OBJECT_FAR_M, EE_OBJECT_LATCH, EE_OBJECT_NEAR_M,
                                             EE_OBJECT_RULES, N_HANDS)
from duet_policies.act.processing import (Normalizer, clip_steps, hand_targets, images_to_tensor, objects_input,
                                          quat_to_matrix, root_frames, rotation_fraction, six_d_to_matrix,
                                          with_g1_root)

EXECUTION_KEYS = ("n_action_steps", "temporal_ensemble_coeff", "ee_correction", "ee_objects", "ee_object_near")
EE_IK_ITERATIONS = 3  # as the env's ee control mode


class ACTPolicy:
    """The policy of one checkpoint; see the module docstring. threads: torch CPU threads used at
    inference (1 by default: the evaluator runs one policy per worker process)."""

    def __init__(self, task: str, path: str | Path, threads: int | None = 1, allow_stale: bool = False,
                 **execution):
        from duet_envs.registration import canonical_task_name, make_task
        from duet_policies.act.train import check_run_fingerprint, run_model_path

        if threads:
            torch.set_num_threads(threads)
        self.task = canonical_task_name(task)
        self.path = run_model_path(path)
        self.model, self.stats, self.meta = load_model(self.path)
        self.config = self.model.config
        if self.config.task not in (self.task, make_task(self.task).variant_of):
            raise ValueError(f"{path} was trained for {self.config.task}, not {self.task} "
                             "(nor a task it is a variant of)")
        check_run_fingerprint(self.meta, self.config.task, path, allow_stale)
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
        self.ik = {}
        if self.config.ee_targets and overrides.get("ee_correction", True):
            from duet_envs.robots import ROBOTS
            from duet_envs.robots.ik import ArmIK

            self.ik = {name: ArmIK(r, frozen=tuple(j for j in r.joints if j not in r.arm_joints))
                       for name, r in ROBOTS.items()}
        self.use_ee_objects = bool(self.ik) and self.config.ee_objects and overrides.get("ee_objects", True)
        self.ee_object_near = overrides.get("ee_object_near", self.config.ee_object_near)
        if self.ee_object_near not in EE_OBJECT_RULES:
            raise ValueError(f"ee_object_near must be one of {list(EE_OBJECT_RULES)}, not {self.ee_object_near!r}")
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
        self.robot_joint_idx = {s.robot: np.arange(s.start, s.stop) for s in layout.segments if s.kind == "joints"}
        self.grasp_idx = np.concatenate([np.arange(s.start, s.stop) for s in layout.segments if s.kind == "grasp"])
        self.corrections: dict[int, tuple[float, np.ndarray, np.ndarray]] = {}  # ee_objects, per hand
        if self.use_ee_objects and self.ee_object_near == "surface":
            from duet_envs.tasks.contacts import body_bounds

            model = env.model
            self.bounds = np.array([body_bounds(model, model.body(n).id) for n in env.task.object_names])
        self.dt = env.dt
        self.action_size = env.action_space.shape[0]
        self.hold = np.asarray(env.hold_action(), float)
        self.poses: deque = deque(maxlen=self.config.history)
        self.frames: deque = deque(maxlen=self.config.image_history)
        self.chunks: deque = deque(maxlen=self.config.horizon)  # (step predicted at, (H, A) actions)
        self.ik_failures = 0  # ee_targets: steps of this episode whose IK found no solution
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
            if self.use_ee_objects and np.shape(obs.get("g1_root")) != (3,):
                raise ValueError("the observation has no 'g1_root' (3,): this policy places G1's hands in the world")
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
        repeat its first observation (as the training windows pad). With ee_targets each row also
        has the commanded hand poses appended (`processing.commanded_hand_poses`' columns)."""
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
        phase = torch.tensor([self.t / clip_steps(self.config.task, "robot")]) if self.config.clock else None
        out = self.model(images, pose, heads=("pose", "joints"), objects=objects, proprio=proprio, phase=phase)
        pose_chunk = self.normalizer.unpose(out["pose"][0].numpy())
        joint_chunk = self.normalizer.unjoints(out["joints"][0].numpy())
        actions = np.tile(self.hold, (self.config.horizon, 1))
        actions[:, self.joint_idx] = joint_chunk
        actions[:, self.base_idx] = pose_chunk[:, BASE_VELOCITY_SLICE]
        if self.config.ee_targets:
            actions = np.concatenate([actions, self.normalizer.unee(out["ee"][0].numpy())], 1)
        return actions

    def _toward_hands(self, row: np.ndarray) -> np.ndarray:
        """An executed row (action, then hand poses) -> the action with each robot's arm targets
        moved toward its hands' predicted poses by IK from the predicted joint targets."""
        action = row[:self.action_size].copy()
        if not self.ik:
            return action
        ee = row[self.action_size:]
        targets = hand_targets(ee[:EE_FEATURES * N_HANDS])
        if self.use_ee_objects:
            targets = self._near_objects(targets, ee[EE_FEATURES * N_HANDS:], action)
        for name, ik in self.ik.items():
            idx = self.robot_joint_idx[name]
            limits = ik.robot.joint_limits
            # Within the limits (the env clips the targets there too), where mink's limit starts.
            action[idx] = np.clip(action[idx], limits[:, 0], limits[:, 1])
            ik.reset(action[idx])
            for robot, hand, position, rotation in targets:
                if robot == name:
                    ik.set_target(hand, position, rotation)
            try:
                action[idx] = ik.solve(self.dt, iterations=EE_IK_ITERATIONS)
            except mink.NoSolutionFound:  # the step keeps its predicted joint targets
                self.ik_failures += 1
        return action

    def _near_objects(self, targets, relative: np.ndarray, action: np.ndarray):
        """ee_objects: each hand's root-frame target moved toward the pose predicted in the frame of
        the object it is predicted nearest to (in that frame), by a weight from 1 (within
        EE_OBJECT_NEAR_M) to 0 (beyond EE_OBJECT_FAR_M). While the hand's grasp command is above
        EE_OBJECT_LATCH it holds a correction (in the root frame): with ee_object_near "centre" the
        one it had when it closed; with "surface" the nearest one since it closed, until it is
        predicted beyond EE_OBJECT_FAR_M of every object."""
        objects = self.raw_objects.reshape(-1, 7)
        rotations = quat_to_matrix(objects[:, 3:])
        relative = relative.reshape(len(targets), len(objects), EE_FEATURES)
        surface = self.ee_object_near == "surface"
        out = []
        for i, (name, hand, position, rotation) in enumerate(targets):
            root_pos, root_rot = self.roots[name]
            # How near: the hand's predicted position in each object's frame (the root-frame one
            # carries the error this corrects), from the origin or from the object's box.
            offset = relative[i, :, :3]
            if surface:
                offset = np.maximum(np.abs(offset - self.bounds[:, 0]) - self.bounds[:, 1], 0.0)
            distance = np.linalg.norm(offset, axis=1)
            k = int(np.argmin(distance))
            weight = float(np.clip((EE_OBJECT_FAR_M - distance[k]) / (EE_OBJECT_FAR_M - EE_OBJECT_NEAR_M), 0, 1))
            held = self.corrections.get(i)
            closed = action[self.grasp_idx[i]] > EE_OBJECT_LATCH
            if not closed or (surface and (held is None or weight > held[0] or weight == 0.0)):
                world = objects[k, :3] + rotations[k] @ relative[i, k, :3]
                to_pos = root_rot.T @ (world - root_pos)
                to_rot = root_rot.T @ rotations[k] @ six_d_to_matrix(relative[i, k, 3:])
                held = (weight, weight * (to_pos - position), rotation_fraction(to_rot @ rotation.T, weight))
                self.corrections[i] = held
            _, shift, turn = held or (0.0, np.zeros(3), np.eye(3))
            out.append((name, hand, position + shift, turn @ rotation))
        return out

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
        if self.use_ee_objects:
            self.raw_objects = np.asarray(obs["objects"], np.float64)
            self.roots = root_frames(self.proprio, np.asarray(obs["g1_root"], np.float64))
        if self.ensemble_coeff is not None:
            self.chunks.append((self.t, self.predict_chunk()))
            preds = np.stack([chunk[self.t - start] for start, chunk in self.chunks])  # oldest first
            weights = np.exp(-self.ensemble_coeff * np.arange(len(preds)))
            row = (weights[:, None] * preds).sum(0) / weights.sum()
        else:
            if not self.queue:
                self.queue.extend(self.predict_chunk()[:self.n_action_steps])
            row = self.queue.popleft()
        self.t += 1
        return self._toward_hands(row) if self.config.ee_targets else row


def make_policy(task: str, path: str | Path, allow_stale: bool = False, **kwargs) -> ACTPolicy:
    """The loader `duet eval --policy RUN_DIR` calls (duet_envs.policy.ACT_RUN_LOADER);
    allow_stale: `duet eval --allow-stale`."""
    return ACTPolicy(task, path, allow_stale=allow_stale, **kwargs)
