"""Inputs and targets of the dual-head ACT: per-modality normalisation, images, batches.

Normalisation (the paper's per-modality statistics): the pose and the joint block are z-scored
per dimension with the mean and standard deviation of the training data, kept apart for human and
robot data (a person's keypoints and a robot's differ in scale and offset); the stats are stored
with the checkpoint. A dimension that never varies (e.g. Vega1's base command in a task in which
it stands still, or the repeated torso keypoint) has its std floored at config.std_floor, so that
it normalises to 0 instead of dividing by zero. Images: [0, 1] then ImageNet mean and std (as the
ResNet's pretraining), resized to config.image_size when the dataset's differ.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F

from duet_envs.datasets.meta import HAND_KEYS, PROPRIO_KEYS, proprio_slice
from duet_envs.datasets import DatasetError
from duet_envs.datasets.reader import IMAGENET_MEAN, IMAGENET_STD, DemoDataset
from duet_policies.act.configuration import EE_FEATURES, HAND_NEAR_M, ACTConfig

Stats = dict[str, dict[str, np.ndarray]]


def objects_in_base_frame(objects: np.ndarray, proprio: np.ndarray) -> np.ndarray:
    """(..., 7 n) world object poses (position m, quaternion w x y z per object; `obs/objects`)
    -> the same in Vega1's base frame: positions relative to the base (x along its heading, y to
    its left, z as in the world) and orientations turned by minus the base's yaw; the base pose
    (x, y, yaw) is read from `proprio` (..., proprio_size()), as the env's `vega1_base` gives it."""
    objects = np.asarray(objects, np.float64)
    base = np.asarray(proprio, np.float64)[..., proprio_slice("vega1_base")]
    x, y, yaw = base[..., 0:1], base[..., 1:2], base[..., 2:3]
    per = objects.reshape(*objects.shape[:-1], -1, 7)
    c, s = np.cos(yaw), np.sin(yaw)
    dx, dy = per[..., 0] - x, per[..., 1] - y
    out = np.empty_like(per)
    out[..., 0], out[..., 1], out[..., 2] = c * dx + s * dy, -s * dx + c * dy, per[..., 2]
    # q' = q_z(-yaw) * q (Hamilton product; q_z(-yaw) = (cos(yaw/2), 0, 0, -sin(yaw/2))).
    ch, sh = np.cos(yaw / 2), -np.sin(yaw / 2)
    w, qx, qy, qz = per[..., 3], per[..., 4], per[..., 5], per[..., 6]
    out[..., 3] = ch * w - sh * qz
    out[..., 4] = ch * qx - sh * qy
    out[..., 5] = ch * qy + sh * qx
    out[..., 6] = ch * qz + sh * w
    return out.reshape(objects.shape)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (w, x, y, z) -> (..., 3, 3) rotation matrices."""
    w, x, y, z = (q[..., i] for i in range(4))
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def objects_in_hand_frames(objects: np.ndarray, hands: np.ndarray) -> np.ndarray:
    """(..., 7 n) world object poses and (..., 7 h) world hand frames (position, quaternion w x
    y z each; `HAND_KEYS` concatenated) -> (..., h n 3): each object's position in each hand's
    frame (m), hand-major: R_hand^T (p_object - p_hand)."""
    objects = np.asarray(objects, np.float64)
    hands = np.asarray(hands, np.float64)
    per_obj = objects.reshape(*objects.shape[:-1], -1, 7)[..., :3]          # (..., n, 3)
    per_hand = hands.reshape(*hands.shape[:-1], -1, 7)                        # (..., h, 7)
    rot = quat_to_matrix(per_hand[..., 3:])                                   # (..., h, 3, 3)
    diff = per_obj[..., None, :, :] - per_hand[..., :, None, :3]              # (..., h, n, 3)
    local = np.einsum("...hji,...hnj->...hni", rot, diff)                     # R^T diff
    return local.reshape(*objects.shape[:-1], -1)


def with_g1_root(objects: np.ndarray, g1_root: np.ndarray | None) -> np.ndarray:
    """(..., 7 n) object poses and (..., 3) G1 roots (the env's `g1_root`: x, y, yaw; world)
    -> (..., 7 (n + 1)) float64, G1's root appended as one more pose: (x, y, 0) and the yaw's
    quaternion (w x y z). None (human data, which has no G1) appends a constant pose, the world
    origin: human stats are their own, so it normalises to zero."""
    objects = np.asarray(objects, np.float64)
    root = np.zeros((*objects.shape[:-1], 7))
    if g1_root is None:
        root[..., 3] = 1.0
    else:
        g1_root = np.asarray(g1_root, np.float64)
        half = g1_root[..., 2] / 2
        root[..., 0], root[..., 1] = g1_root[..., 0], g1_root[..., 1]
        root[..., 3], root[..., 6] = np.cos(half), np.sin(half)
    return np.concatenate([objects, root], axis=-1)


def objects_input(objects: np.ndarray, proprio: np.ndarray | None, config: ACTConfig,
                  normalizer: "Normalizer", start: np.ndarray | None = None,
                  hands: np.ndarray | None = None) -> np.ndarray:
    """The objects token's normalised input (B, config.objects_input_dim), float32, from raw
    world poses (B, object_dim; with g1_root, plus G1's root, `with_g1_root`), with
    base_frame_objects the raw proprioception (B, proprio_dim), or None for data without it
    (people), whose base-frame part is zeros (the normalised mean), and with start_objects the
    raw world poses at the episode's first step (B, as `objects`), and with hand_objects the raw
    hand frames (B, 7 N_HANDS; `HAND_KEYS`), or None for data without them (people): zeros.
    The parts, in this order: world, base frame, first step, in the hands' frames (z-scored,
    then squashed)."""
    parts = [normalizer.objects(np.asarray(objects, np.float32))]  # float32 in, float32 out
    if config.base_frame_objects:
        if proprio is None:
            parts.append(np.zeros_like(parts[0]))
        else:
            parts.append(normalizer.objects_base(objects_in_base_frame(objects, proprio).astype(np.float32)))
    if config.start_objects:
        if start is None:
            raise ValueError("start_objects: the objects' poses at the first step are missing")
        parts.append(normalizer.objects_start(np.asarray(start, np.float32)))
    if config.hand_objects:
        if hands is None:
            parts.append(np.zeros((*parts[0].shape[:-1], config.hand_features), np.float32))
        else:
            local = objects_in_hand_frames(np.asarray(objects)[..., :config.object_dim], hands)
            parts += [normalizer.objects_hand(local.astype(np.float32)), np.tanh(local / HAND_NEAR_M).astype(np.float32)]
    return parts[0] if len(parts) == 1 else np.concatenate(parts, axis=-1).astype(np.float32)


def episode_objects(ds: DemoDataset, index: int, g1_root: bool = False) -> np.ndarray:
    """(T, 7 n) float64 object poses of one episode, as the objects token reads them (raw):
    obs/objects, and with `g1_root` G1's root appended (`with_g1_root`; robot data must store
    obs/g1_root, human data reads the constant)."""
    arrays = ds.episode(index)
    if not g1_root:
        return np.asarray(arrays["obs/objects"], np.float64)
    root = arrays.get("obs/g1_root")
    if root is None and ds.modality == "robot":
        raise ValueError(f"{ds.path} lacks obs/g1_root (recorded before the env observed it): record it again "
                         "with `duet demos record` to train with g1_root")
    return with_g1_root(arrays["obs/objects"], root)


@functools.lru_cache(maxsize=None)
def _hand_kinematics() -> tuple[tuple[str, slice, "HandFK"], ...]:
    """Per robot (action order): its name, its joint targets' columns in the joint block
    (`action/joints`: each robot's joint targets, then its grasp commands) and its `HandFK`."""
    from duet_envs.action import ActionLayout
    from duet_envs.robots import ROBOTS
    from duet_envs.robots.ik import HandFK

    out, col = [], 0
    for seg in ActionLayout(ROBOTS.values(), "joint").segments:
        if seg.kind == "joints":
            out.append((seg.robot, slice(col, col + seg.stop - seg.start), HandFK(ROBOTS[seg.robot])))
        if seg.kind in ("joints", "grasp"):
            col += seg.stop - seg.start
    return tuple(out)


def commanded_hand_poses(joint_block: np.ndarray) -> np.ndarray:
    """(T, 41) joint blocks (joint targets and grasps, `action/joints`) -> (T, EE_FEATURES *
    N_HANDS) the grasp-site pose each robot's joint targets command, per hand (G1 left, right,
    Vega1 left, right), in the robot's root frame: the position (m), then the rotation's first
    two columns (the continuous 6D representation of Zhou et al., 2019)."""
    parts = []
    for _, cols, fk in _hand_kinematics():
        pos, rot = fk(np.asarray(joint_block)[:, cols])
        parts.append(np.concatenate([pos, rot[..., :, 0], rot[..., :, 1]], -1))  # (T, hands, 9)
    out = np.concatenate(parts, 1)
    return out.reshape(len(out), -1)


def root_frames(proprio: np.ndarray, g1_root: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each robot's root frame in the world from the observations: {name: (position (..., 3),
    rotation (..., 3, 3))}; G1's from `g1_root` (x, y, yaw), Vega1's from the proprioception's
    `vega1_base` (x, y, yaw first), each turned about z only, at its constant root height (G1's
    pelvis on its mocap, Vega1's base on the floor; the observations give only x, y and yaw)."""
    from duet_envs.robots.g1 import PELVIS_HEIGHT
    from duet_envs.robots.vega1 import BASE_HEIGHT

    out = {}
    for name, pose, height in (("g1", np.asarray(g1_root, np.float64), PELVIS_HEIGHT),
                               ("vega1", np.asarray(proprio, np.float64)[..., proprio_slice("vega1_base")],
                                BASE_HEIGHT)):
        half, zero = pose[..., 2] / 2, np.zeros_like(pose[..., 2])
        rot = quat_to_matrix(np.stack([np.cos(half), zero, zero, np.sin(half)], -1))
        out[name] = (np.concatenate([pose[..., :2], np.full_like(pose[..., :1], height)], -1), rot)
    return out


def hand_poses_in_objects(hands: np.ndarray, objects: np.ndarray, proprio: np.ndarray,
                          g1_root: np.ndarray) -> np.ndarray:
    """(T, EE_FEATURES * N_HANDS) commanded hand poses in the roots' frames
    (`commanded_hand_poses`), the objects' world poses (T, 7 n) and the roots' (`root_frames`)
    -> (T, EE_FEATURES * N_HANDS * n): each hand's pose in each object's frame, hand-major
    (position, then the rotation's first two columns, as `commanded_hand_poses`)."""
    roots = root_frames(proprio, g1_root)
    per = np.asarray(hands, np.float64).reshape(len(hands), -1, EE_FEATURES)
    obj = np.asarray(objects, np.float64).reshape(len(objects), -1, 7)
    obj_rot = quat_to_matrix(obj[..., 3:])  # (T, n, 3, 3)
    out = []
    for i, name in enumerate(name for name, _, fk in _hand_kinematics() for _ in fk.sites):
        root_pos, root_rot = roots[name]
        pos = root_pos + np.einsum("tij,tj->ti", root_rot, per[:, i, :3])
        cols = np.einsum("tij,tjc->tic", root_rot, np.stack([per[:, i, 3:6], per[:, i, 6:9]], -1))
        rel_pos = np.einsum("tkji,tkj->tki", obj_rot, pos[:, None] - obj[..., :3])
        rel_cols = np.einsum("tkji,tjc->tkic", obj_rot, cols)
        out.append(np.concatenate([rel_pos, rel_cols[..., 0], rel_cols[..., 1]], -1))  # (T, n, 9)
    return np.stack(out, 1).reshape(len(hands), -1)


def ee_labels(ds: DemoDataset, episode: int, config: ACTConfig) -> np.ndarray:
    """(T, config.ee_dim) an ee_targets run's extra targets for one robot episode: the commanded
    hand poses, then with ee_objects the same in each object's frame."""
    arrays = ds.episode(episode)
    hands = commanded_hand_poses(arrays["action/joints"])
    if not config.ee_objects:
        return hands
    if "obs/g1_root" not in arrays or ds.proprio(episode) is None:
        raise DatasetError(f"{ds.path} lacks obs/g1_root or the proprioception, which ee_objects reads to place "
                           "the hands in the world: record it again with `duet demos record`")
    return np.concatenate([hands, hand_poses_in_objects(hands, arrays["obs/objects"], ds.proprio(episode),
                                                        arrays["obs/g1_root"])], 1)


def hand_targets(features: np.ndarray) -> list[tuple[str, int, np.ndarray, np.ndarray]]:
    """One step's `commanded_hand_poses` (EE_FEATURES * N_HANDS,) -> per hand (robot, hand index,
    position (3,), rotation matrix (3, 3)); the two columns are made orthonormal (Gram-Schmidt)."""
    per = np.asarray(features, np.float64).reshape(-1, EE_FEATURES)
    out, i = [], 0
    for name, _, fk in _hand_kinematics():
        for hand in range(len(fk.sites)):
            out.append((name, hand, per[i, :3].copy(), six_d_to_matrix(per[i, 3:])))
            i += 1
    return out


def rotation_fraction(rotation: np.ndarray, fraction: float) -> np.ndarray:
    """The rotation about the same axis by `fraction` of the angle of `rotation` (3, 3)."""
    import mujoco

    quat, vel, out = np.empty(4), np.empty(3), np.array([1.0, 0.0, 0.0, 0.0])
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, np.float64).ravel())
    mujoco.mju_quat2Vel(vel, quat, 1.0)  # the rotation vector
    mujoco.mju_quatIntegrate(out, vel, fraction)
    matrix = np.empty(9)
    mujoco.mju_quat2Mat(matrix, out)
    return matrix.reshape(3, 3)


def six_d_to_matrix(six: np.ndarray) -> np.ndarray:
    """A rotation's first two columns (6,), as predicted -> the nearest rotation matrix
    (Gram-Schmidt; the third column their cross product)."""
    a, b = np.asarray(six[:3], np.float64), np.asarray(six[3:6], np.float64)
    x = a / max(np.linalg.norm(a), 1e-9)
    y = b - x * (x @ b)
    y /= max(np.linalg.norm(y), 1e-9)
    return np.stack([x, y, np.cross(x, y)], 1)


def compute_stats(datasets: Sequence[DemoDataset], std_floor: float, objects: bool = False,
                  proprio: bool = False, base_frame_objects: bool = False, g1_root: bool = False,
                  start_objects: bool = False, hand_objects: bool = False,
                  ee: Sequence[np.ndarray] | None = None) -> Stats:
    """Per-modality mean and std of the pose ("pose_*"), for robot data the joint block
    ("joints_*") and with `proprio` the robots' proprioception ("proprio_*", `PROPRIO_KEYS`), and
    with `objects` the objects' poses ("objects_*"; with `base_frame_objects`, for robot data,
    also those in Vega1's base frame, "objects_base_*"; with `g1_root`, G1's root is one more
    object, `episode_objects`; with `start_objects`, "objects_start_*" over each episode's first
    step; with `hand_objects`, for robot data, "objects_hand_*" of the objects in the hands'
    frames); with `ee` (the robot episodes' `commanded_hand_poses`), "ee_*", over every frame of
    the given datasets (the training split)."""
    out: Stats = {}
    for modality in sorted({ds.modality for ds in datasets}):
        mine = [ds for ds in datasets if ds.modality == modality]
        robot = modality == "robot"
        keys = ([("pose", "obs/pose")] + ([("joints", "action/joints")] if robot else [])
                + ([("objects", "objects")] if objects else [])
                + ([("proprio", None)] if proprio and robot else [])
                + ([("objects_base", "base")] if base_frame_objects and robot else [])
                + ([("objects_start", "start")] if start_objects else [])
                + ([("objects_hand", "hand")] if hand_objects and robot else [])
                + ([("ee", "ee")] if ee is not None and robot else []))
        entry = {}
        for name, key in keys:
            if key is None:
                values = [ds.proprio(i) for ds in mine for i in range(len(ds))]
                if any(v is None for v in values):
                    raise ValueError(f"the {modality} data lacks some of {list(PROPRIO_KEYS)}; cannot normalise them")
                values, key = np.concatenate(values).astype(np.float64), "proprioception"
            elif key == "base":
                values = np.concatenate([objects_in_base_frame(episode_objects(ds, i, g1_root), ds.proprio(i))
                                         for ds in mine for i in range(len(ds))])
                key = "objects in Vega1's base frame"
            elif key == "hand":
                values = []
                for ds in mine:
                    for i in range(len(ds)):
                        hands = ds.hands(i)
                        if hands is None:
                            raise ValueError(f"{ds.path} lacks {['obs/' + k for k in HAND_KEYS]}; cannot normalise "
                                             "the objects in the hands' frames")
                        values.append(objects_in_hand_frames(ds.episode(i)["obs/objects"], hands))
                values, key = np.concatenate(values), "objects in the hands' frames"
            elif key == "ee":
                values, key = np.concatenate(list(ee)), "the commanded hand poses"
            elif key == "start":
                values = np.stack([episode_objects(ds, i, g1_root)[0] for ds in mine for i in range(len(ds))])
                key = "objects at the first step"
            elif key == "objects":
                values = np.concatenate([episode_objects(ds, i, g1_root) for ds in mine for i in range(len(ds))])
                key = "obs/objects"
            else:
                values = np.concatenate([ds.episode(i)[key] for ds in mine for i in range(len(ds))]).astype(np.float64)
            if not np.isfinite(values).all():
                raise ValueError(f"{key} of the {modality} data holds NaN or inf; cannot normalise")
            entry[f"{name}_mean"] = values.mean(0).astype(np.float32)
            entry[f"{name}_std"] = np.maximum(values.std(0), std_floor).astype(np.float32)
        out[modality] = entry
    return out


class Normalizer:
    """z-scoring with one modality's stats (numpy in, numpy out; or torch in, torch out)."""

    def __init__(self, stats: Stats, modality: str):
        if modality not in stats:
            raise ValueError(f"no normalisation stats for {modality} data (the checkpoint has {sorted(stats)})")
        self.modality = modality
        self.stats = stats[modality]

    def _get(self, key, like):
        v = self.stats[key]
        return torch.as_tensor(v, dtype=like.dtype, device=like.device) if isinstance(like, torch.Tensor) else v

    def pose(self, x):
        return (x - self._get("pose_mean", x)) / self._get("pose_std", x)

    def unpose(self, x):
        return x * self._get("pose_std", x) + self._get("pose_mean", x)

    def joints(self, x):
        return (x - self._get("joints_mean", x)) / self._get("joints_std", x)

    def unjoints(self, x):
        return x * self._get("joints_std", x) + self._get("joints_mean", x)

    def ee(self, x):
        return (x - self._get("ee_mean", x)) / self._get("ee_std", x)

    def unee(self, x):
        return x * self._get("ee_std", x) + self._get("ee_mean", x)

    def objects(self, x):
        return (x - self._get("objects_mean", x)) / self._get("objects_std", x)

    def proprio(self, x):
        return (x - self._get("proprio_mean", x)) / self._get("proprio_std", x)

    def objects_base(self, x):
        return (x - self._get("objects_base_mean", x)) / self._get("objects_base_std", x)

    def objects_hand(self, x):
        return (x - self._get("objects_hand_mean", x)) / self._get("objects_hand_std", x)

    def objects_start(self, x):
        return (x - self._get("objects_start_mean", x)) / self._get("objects_start_std", x)


def images_to_tensor(images: np.ndarray, size: int) -> torch.Tensor:
    """uint8 (..., H, W, 3) -> float (..., 3, size, size), ImageNet-normalised."""
    images = np.asarray(images)
    if images.dtype != np.uint8 or images.shape[-1] != 3:
        raise ValueError(f"images must be uint8 (..., H, W, 3), got {images.dtype} {images.shape}")
    lead = images.shape[:-3]
    x = torch.from_numpy(np.ascontiguousarray(images)).reshape(-1, *images.shape[-3:]).permute(0, 3, 1, 2).float() / 255.0
    if x.shape[-2:] != (size, size):
        x = F.interpolate(x, size=(size, size), mode="bilinear", antialias=True, align_corners=False)
    mean = torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1)
    std = torch.tensor(IMAGENET_STD).view(1, 3, 1, 1)
    return ((x - mean) / std).reshape(*lead, 3, size, size)


@functools.lru_cache(maxsize=None)
def clip_steps(task: str, modality: str) -> int:
    """The clip length (10 Hz steps) the clock token's phase divides by: the task's robot clip,
    or for human data the paper's human clip (the robots' divided by 1.5), so that a phase is
    the same point of the task in both."""
    from duet_envs.registration import make_task

    cls = make_task(task)
    return cls.clip_steps() if modality == "robot" else cls.human_clip_steps()


def collate(windows: Sequence[dict[str, np.ndarray]], config: ACTConfig, normalizer: Normalizer) -> dict[str, torch.Tensor]:
    """Reader windows (DemoDataset.window) of one modality -> the model's normalised batch
    (no "images" in the state track; "objects" where the config has an objects token; "proprio"
    for robot data where it has a proprioception token; "phase", each window's step over the
    modality's clip length, where it has a clock token)."""
    batch = {}
    if config.cameras:
        images = np.stack([w["images"][-config.image_history:] for w in windows])  # latest Ki steps
        batch["images"] = images_to_tensor(images, config.image_size)
    if config.object_dim:
        proprio = (np.stack([w["proprio"] for w in windows]) if config.base_frame_objects and normalizer.modality == "robot"
                   else None)
        objects = np.stack([w["objects"] for w in windows])
        start = np.stack([w["objects_start"] for w in windows]) if config.start_objects else None
        if config.g1_root:
            root = np.stack([w["g1_root"] for w in windows]) if normalizer.modality == "robot" else None
            objects = with_g1_root(objects, root)
            start = None if start is None else with_g1_root(start, root)  # G1 stands still
        hands = (np.stack([w["hands"] for w in windows]) if config.hand_objects and normalizer.modality == "robot"
                 else None)
        batch["objects"] = torch.from_numpy(objects_input(objects, proprio, config, normalizer, start, hands))
    if config.proprio_dim and normalizer.modality == "robot":  # human data has none: the model's absent token
        proprio = np.stack([w["proprio"] for w in windows]).astype(np.float32)
        batch["proprio"] = torch.from_numpy(normalizer.proprio(proprio))
    batch.update({
        "pose": torch.from_numpy(normalizer.pose(np.stack([w["pose"] for w in windows]).astype(np.float32))),
        "action_pose": torch.from_numpy(normalizer.pose(np.stack([w["action_pose"] for w in windows]).astype(np.float32))),
        "action_mask": torch.from_numpy(np.stack([w["action_mask"] for w in windows])),
    })
    if config.clock:
        steps = np.array([w["step"] for w in windows], np.float32)
        batch["phase"] = torch.from_numpy(steps / clip_steps(config.task, normalizer.modality))
    if normalizer.modality == "robot":
        batch["action_joints"] = torch.from_numpy(
            normalizer.joints(np.stack([w["action_joints"] for w in windows]).astype(np.float32)))
        if config.ee_targets:
            batch["action_ee"] = torch.from_numpy(normalizer.ee(np.stack([w["action_ee"] for w in windows]).astype(np.float32)))
    return batch


def _masked_mean(error: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean of (B, H, D) `error` over the chunk steps that exist (mask (B, H) True), all dimensions."""
    m = mask.to(error.dtype)[..., None]
    return (error * m).sum() / (m.sum() * error.shape[-1]).clamp(min=1.0)


def masked_l1(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean |pred - target| over the chunk steps that exist (mask (B, H) True), all dimensions."""
    return _masked_mean((pred - target).abs(), mask)


def masked_l2(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean (pred - target)^2 over the chunk steps that exist (mask (B, H) True), all dimensions."""
    return _masked_mean((pred - target).square(), mask)
