"""The dual-head ACT's configuration, and the two named configs: `paper` and `cpu`.

`paper` is the paper's appendix "Architecture Detail" and its training table (B, K, H per task,
from each task's `paper_act`); `cpu` is a small config sized to learn without a GPU. Their
differences, and why, are in policies/duet_policies/act/README.md and beside each field below.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from duet_envs.constants import BASE_VELOCITY_SLICE, POSE_SIZE

N_HANDS = 4  # G1's two and Vega1's two: the env's g1_hands and vega1_hands, 7 numbers a hand
EE_FEATURES = 9  # ee_targets, per hand: the grasp site's position (3) and 6D rotation (two columns)
EE_OBJECT_NEAR_M, EE_OBJECT_FAR_M = 0.05, 0.15  # ee_objects: where an object's frame takes over
EE_OBJECT_LATCH = 0.2  # ee_objects: a hand whose grasp command is above this holds its correction
EE_OBJECT_RULES = ("centre", "surface")  # ACTConfig.ee_object_near
HAND_NEAR_M = 0.05  # m: hand_objects' squashing scale, about a gripper's opening (8 cm)

# Names other modules import from here; the values live in duet_envs.constants.
POSE_DIM = POSE_SIZE  # the shared pose space: G1's 9 keypoints, Vega1's 9, Vega1's base command
BASE_SLICE = BASE_VELOCITY_SLICE  # Vega1's base velocity command (vx, vy m/s, wz rad/s) inside the pose


def paper_task_params(task: str) -> tuple[int, int, int]:
    """The paper's training table for `task`: (B, K, H) = batch size, pose history (steps) and
    chunk length (10 Hz steps), the task class's `paper_act` (a variant has its base task's).
    ValueError for a task that is not registered."""
    from duet_envs.registration import TASKS, canonical_task_name, make_task

    try:
        name = canonical_task_name(task)
    except ValueError:
        raise ValueError(f"no paper training parameters for task {task!r}; known: {sorted(TASKS)}") from None
    return tuple(make_task(name).paper_act)


LR_SCHEDULES = ("constant", "cosine")  # ACTConfig.lr_schedule


@dataclass
class ACTConfig:
    """Every number that shapes the model, its inputs and its training.

    Sizes: image_size is the square side (px) of the egocentric images the model takes; history
    (K) is the number of pose steps (t-K+1 .. t), image_history the number of those latest steps
    whose images enter (K in the paper; image_history <= history); horizon (H) the chunk length in
    10 Hz steps.

    The state track (`state_config`): no cameras, and object_dim > 0, the size of the objects'
    poses (`obs/objects`, the task's object observation) that enter as one more token beside the
    pose history, and proprio_dim > 0, the robots' proprioception at the current step (joint
    positions, hand closures, Vega1's base pose and velocity: `PROPRIO_KEYS`) as another. A real
    recording has no object poses in the world frame, so the state track is simulation's.
    """

    task: str | None = None  # the task the run is trained for; None until data is chosen
    image_size: int = 224
    history: int = 3
    image_history: int = 3
    horizon: int = 40
    pose_dim: int = POSE_DIM
    joint_dim: int = 41  # set from the robot dataset's joint block (41 here, the paper's 23 + 18)
    cameras: tuple[str, ...] = ("g1_rgb", "vega1_rgb")
    object_dim: int = 0  # the objects token's input size (set from the data); 0: no such token
    # The proprioception token's input size (`duet_envs.datasets.meta.proprio_size()`); 0: no such
    # token. Human data has no proprioception: its batches take a learned "absent" token instead.
    proprio_dim: int = 0
    # Whether the pose history's base-velocity pseudo-joint (pose[54:57]) enters the model, as the
    # paper's input does. That entry is the previous step's base command, i.e. the previous action:
    # a model that reads it learns to repeat it (the copycat of behaviour cloning), and from rest
    # it then never starts the base. False zeroes it in the input (the targets keep it), so the
    # command is read off the state: the base pose in the proprioception and the objects.
    history_base_velocity: bool = True
    # The objects token also reads every object's pose in Vega1's base frame (x forward, y left
    # from the base, and its orientation relative to the base's heading), computed from the
    # world poses and the base pose of the proprioception; human batches, which have no base
    # pose, read zeros there. The world frame alone leaves the rigid transform between the
    # base and what it drives to or reaches for for the model to learn from a few hundred demos,
    # and a few centimetres of it are the difference between a grasp and a miss.
    base_frame_objects: bool = False
    # The objects token also reads G1's root pose (the env's `g1_root`: pelvis x, y, yaw) as one
    # more object (position with z = 0, yaw quaternion), in the world and, with
    # base_frame_objects, in Vega1's base frame. The tasks draw G1's placement at reset and the
    # experts plan from it (where Vega1 presents the doll, where G1 reaches): without it the
    # state track lacks what the expert acts on. Human batches, which have no G1, read a constant.
    g1_root: bool = False
    # The objects token also reads the objects' poses at the episode's first step (world; with
    # g1_root, G1's root too), z-scored with their own statistics, those of the first steps.
    # The experts plan from that first state (which hand sweeps G1's object out, where Vega1
    # stops for the doll), and its spread is a few centimetres where the current poses', which
    # the carrying and the sweeping make, are tens: normalised with the current poses' stats,
    # what decides the plan is a tenth of a unit, and the model blends the plans instead of
    # choosing one. A real robot keeps its first observation as easily.
    start_objects: bool = False
    # The objects token also reads each object's position in each hand's grasp-site frame (the
    # env's `g1_hands` and `vega1_hands`; robosuite's object-to-eef features), twice: z-scored,
    # and squashed as tanh(d / HAND_NEAR_M), which resolves the last centimetres of a reach. A
    # grasp needs the hand within a centimetre or two of its spot, and what the model must
    # otherwise infer (forward kinematics from the joints, minus the object's pose) is a small
    # difference of large inputs: the arm stalled with a finger against the doll's torso, 2 cm
    # to the side. Human batches read zeros there.
    hand_objects: bool = False
    # The joint head also predicts, per chunk step, the pose each hand's grasp site is commanded
    # to (`processing.commanded_hand_poses` of the joint targets: the robot's root frame), and
    # acting, each robot's arms are moved from the predicted joint targets toward the predicted
    # poses by the env's differential IK (`ArmIK`; the waist, torso and head as predicted). In
    # hand coordinates a grasp is close to a linear function of the object's pose, in joint
    # coordinates the arm's inverse kinematics of it; alone, though, it did not lift Doll Passing
    # (the root-frame poses too were regressed as the demos' mean path): ee_objects builds on it.
    # False: the joint targets as predicted (the paper's).
    ee_targets: bool = False
    # With ee_targets, the joint head also predicts each hand's commanded pose in each task
    # object's frame. Acting, a hand whose predicted pose lies within EE_OBJECT_FAR_M of an object
    # (fully within EE_OBJECT_NEAR_M) is moved toward the pose that object's frame gives, where the
    # object is now; the correction is held while the hand is closed (an object in the hand moves
    # with it, so its frame says nothing new), as the Doll Passing expert moves its targets into
    # the frame of the base where it stands. A model that read the objects' poses regressed the
    # root-frame targets of a grasp with no dependence on where the object was (d target / d
    # doll 0.02 where the expert's is 1); in the object's frame that dependence is exact by
    # construction, and what is left to learn is nearly constant.
    ee_objects: bool = False
    # How ee_objects judges a hand near an object and holds its correction (EE_OBJECT_RULES):
    # "centre": by the predicted position's distance from the object's origin, and a closed hand
    # keeps the correction it had when it closed (the rule Doll Passing was measured with);
    # "surface": by its distance from the box around the object's collision geometry
    # (`contacts.body_bounds`; Box Organization's box is held by tabs 13 cm from its origin), and a
    # closed hand takes each correction nearer than the one it holds, and lets it go once it is
    # predicted far from every object (G1 closes its fists before it sweeps, far from the object, and
    # pushes the box with them later).
    ee_object_near: str = "centre"
    # The clock token: the phase of the clip, t / clip length (each modality's own: the paper's
    # human clips are 1.5x shorter), as Fourier features. The scripted experts coordinate by a
    # shared clock, and in their holds (Vega1 holding the box before it carries it, G1 waiting for
    # the box) nothing observable changes: without the time, the start and the end of a hold look
    # the same, so a memoryless policy cannot tell when to go. False: no such token (the paper's
    # inputs).
    clock: bool = False

    # Backbone: torchvision's ResNet-18 per camera. backbone_width is its first stage's channels
    # (64: ResNet-18 itself; smaller: the same layout narrower, random init only; see make_backbone).
    backbone_width: int = 64
    pretrained_backbone: bool = True  # ImageNet weights from the torch hub cache when present
    # "frozen": FrozenBatchNorm2d as lerobot's ACT (right for ImageNet weights); "batch": trainable
    # BatchNorm2d (needed to train a randomly initialised ResNet).
    backbone_norm: str = "frozen"

    # Transformer.
    dim_model: int = 512
    n_heads: int = 8
    dim_feedforward: int = 3200
    n_encoder_layers: int = 4
    n_decoder_layers: int = 1
    n_vae_encoder_layers: int = 4
    latent_dim: int = 32
    dropout: float = 0.1
    head_hidden: int = 512  # the two sibling MLP heads: dim_model -> hidden -> hidden -> d

    # Training.
    batch_size: int = 32
    lr: float = 1e-5
    lr_backbone: float = 1e-5
    weight_decay: float = 1e-4
    kl_weight: float = 10.0  # ACT's
    # The weight of a squared-error term on the base-velocity pseudo-joint (pose[54:57], normalised
    # units) beside the pose head's L1 (0: none, the paper's loss). That entry is the one part of the
    # pose head that is executed, and the base moves in a few steps of an episode only: L1, robust
    # to outliers, fits the many standing steps and treats the few moving ones as outliers (its
    # optimum is "never move", the conditional median), where a squared error fits them.
    base_velocity_l2: float = 0.0
    grad_clip: float = 10.0
    warmup_steps: int = 0
    # The learning rate after warm-up: "constant" (ACT's and the paper's), or "cosine", from lr down
    # to 0 at `steps` (half a cosine). A run continued to more steps than it was started with
    # (--resume --steps N) follows the cosine of the new N from where it stands.
    lr_schedule: str = "constant"
    steps: int = 100_000
    checkpoint_every: int = 5000
    log_every: int = 50
    std_floor: float = 1e-2  # z-score std floor (a constant dimension divides by this, not by 0)

    # Execution (ACT's options): a new chunk every n_action_steps steps, or temporal ensembling
    # (a new chunk every step, the overlapping predictions averaged with weights exp(-coeff * age
    # index), oldest first, as ACT).
    n_action_steps: int = 1
    temporal_ensemble_coeff: float | None = 0.01

    def __post_init__(self):
        self.cameras = tuple(self.cameras)
        problems = []
        if not 1 <= self.image_history <= self.history:
            problems.append(f"image_history {self.image_history} must be in 1..history ({self.history})")
        if self.dim_model % self.n_heads:
            problems.append(f"dim_model {self.dim_model} is not divisible by n_heads {self.n_heads}")
        if self.backbone_norm not in ("frozen", "batch"):
            problems.append(f"backbone_norm {self.backbone_norm!r}: expected 'frozen' or 'batch'")
        if self.lr_schedule not in LR_SCHEDULES:
            problems.append(f"lr_schedule {self.lr_schedule!r}: expected one of {', '.join(LR_SCHEDULES)}")
        if self.temporal_ensemble_coeff is None and not 1 <= self.n_action_steps <= self.horizon:
            problems.append(f"n_action_steps {self.n_action_steps} must be in 1..horizon ({self.horizon})")
        if self.backbone_width < 1:
            problems.append(f"backbone_width must be at least 1, got {self.backbone_width}")
        if self.cameras and self.pretrained_backbone and self.backbone_width != 64:
            problems.append(f"pretrained_backbone needs backbone_width 64 (ImageNet's ResNet-18), got {self.backbone_width}")
        if self.cameras and self.image_size < 32:
            problems.append(f"image_size {self.image_size} is below ResNet-18's 32 px stride")
        if not self.cameras and self.object_dim < 0:
            problems.append(f"object_dim must be >= 0, got {self.object_dim}")
        if self.base_frame_objects and (self.cameras or not self.proprio_dim):
            problems.append("base_frame_objects needs the objects and proprioception tokens (the state track)")
        if self.g1_root and self.cameras:
            problems.append("g1_root needs the objects token (the state track)")
        if self.start_objects and self.cameras:
            problems.append("start_objects needs the objects token (the state track)")
        if self.ee_object_near not in EE_OBJECT_RULES:
            problems.append(f"ee_object_near must be one of {list(EE_OBJECT_RULES)}, got {self.ee_object_near!r}")
        if self.ee_objects and (self.cameras or not self.ee_targets):
            problems.append("ee_objects needs ee_targets and the objects token (the state track)")
        if self.hand_objects and (self.cameras or not self.proprio_dim):
            problems.append("hand_objects needs the objects and proprioception tokens (the state track)")
        if self.proprio_dim < 0:
            problems.append(f"proprio_dim must be >= 0, got {self.proprio_dim}")
        if not self.base_velocity_l2 >= 0:
            problems.append(f"base_velocity_l2 must be >= 0, got {self.base_velocity_l2}")
        for name in ("history", "horizon", "batch_size", "latent_dim", "n_encoder_layers", "n_decoder_layers"):
            if getattr(self, name) < 1:
                problems.append(f"{name} must be at least 1, got {getattr(self, name)}")
        if problems:
            raise ValueError("bad ACT config: " + "; ".join(problems))

    @property
    def objects_input_dim(self) -> int:
        """The objects token's input width: object_dim (plus 7 with g1_root) per part, the world
        poses, with base_frame_objects those in Vega1's base frame, with start_objects those at
        the first step; with hand_objects, `hand_features` more."""
        return (self.object_dim + 7 * self.g1_root) * (1 + self.base_frame_objects + self.start_objects) + self.hand_features

    @property
    def ee_dim(self) -> int:
        """ee_targets' width: EE_FEATURES per hand (N_HANDS) in the roots' frames, and with
        ee_objects as many per task object; or 0."""
        if not self.ee_targets:
            return 0
        return EE_FEATURES * N_HANDS * (1 + (self.object_dim // 7 if self.ee_objects else 0))

    @property
    def hand_features(self) -> int:
        """hand_objects' width: each task object's position (3) in each hand's frame (N_HANDS),
        z-scored and squashed."""
        return 2 * 3 * N_HANDS * (self.object_dim // 7) if self.hand_objects else 0

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        out["cameras"] = list(self.cameras)
        return out

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> ACTConfig:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"ACT config has unknown fields {unknown} (a checkpoint of another version?)")
        return cls(**values)

    def replace(self, **changes: Any) -> ACTConfig:
        return dataclasses.replace(self, **changes)

    # Fields that fix the weights' shapes (and meaning): a stage-2 init or a resume must agree.
    ARCHITECTURE = ("image_size", "history", "image_history", "horizon", "pose_dim", "cameras", "object_dim",
                    "proprio_dim", "history_base_velocity", "base_frame_objects", "g1_root", "start_objects", "hand_objects",
                    "ee_targets", "ee_objects", "clock", "backbone_width",
                    "backbone_norm", "dim_model", "n_heads", "dim_feedforward", "n_encoder_layers", "n_decoder_layers", "n_vae_encoder_layers",
                    "latent_dim", "head_hidden")


def paper_config(task: str) -> ACTConfig:
    """The paper's model: D 512, 8 heads, FFN 3200, 4 + 1 layers, 224 x 224, B/K/H per task; the
    learning rates and weight decay are lerobot's ACT defaults (the paper trains with lerobot)."""
    batch, history, horizon = paper_task_params(task)
    return ACTConfig(task=task, image_size=224, history=history, image_history=history, horizon=horizon,
                     batch_size=batch)


def cpu_config(task: str) -> ACTConfig:
    """A small model sized to train to usefulness on CPUs within a few thousand steps.

    Differences from `paper`, and why (see README.md): 64 px images (a ResNet-18 at 224 px costs
    about 12x more per image: (224 / 64)^2); ResNet-18's layout at a quarter of its width
    (backbone_width 16: 1/16 of its multiply-adds, 0.7 M parameters per camera instead of 11 M;
    at full width the two ResNets were most of a training step's time on a CPU); only the current
    step's images (image_history 1; the paper's K pose history stays, it is one token and carries
    the motion); D 256, 4 heads, FFN 1024, 2 encoder layers, 1 CVAE layer (the CVAE encodes only
    the pose chunk, and fits as well with one), heads 256 wide; chunk 20
    instead of 40 with temporal ensembling; random init with trainable BatchNorm (no ImageNet
    weights: they cannot be downloaded on an offline machine, and a JSON config with
    pretrained_backbone true asks for them); batch 16 and lr 2e-4 (ACT's 1e-5 is meant for 100k+
    steps; this config's budget is 3000).
    ValueError for a task that is not registered.
    """
    from duet_envs.registration import TASKS

    try:
        _, history, _ = paper_task_params(task)
    except ValueError:
        raise ValueError(f"unknown task {task!r}; known: {sorted(TASKS)}") from None
    return ACTConfig(task=task, image_size=64, history=history, image_history=1, horizon=20, backbone_width=16,
                     backbone_norm="batch", pretrained_backbone=False, dim_model=256, n_heads=4, dim_feedforward=1024,
                     n_encoder_layers=2, n_decoder_layers=1, n_vae_encoder_layers=1, head_hidden=256,
                     batch_size=16, lr=2e-4, lr_backbone=2e-4, warmup_steps=100, steps=3000,
                     checkpoint_every=250, log_every=10)


# The state track's longest chunk (10 s at 10 Hz). The paper's H of 400 for T1 and T4 is longer
# than their 300-step clips, so most of each chunk is past the episode's end (masked), and on a CPU
# a training step costs about 8x one of H = 100 (attention over the chunk's tokens).
STATE_MAX_HORIZON = 100


def state_config(task: str) -> ACTConfig:
    """The state track: the dual-head ACT without images, its encoder tokens the latent, the pose
    history, the objects' poses at the current step (object_dim from the data) and the robots'
    proprioception at the current step (the pose keypoints alone leave out the wrists' angles,
    the hands' closure and where Vega1's base stands in the world frame the objects are given in);
    the paper's K per task and its H up to STATE_MAX_HORIZON steps; a transformer of width 128
    (FFN 512, 2 encoder layers, 1 decoder and 1 CVAE layer: four input tokens need no more),
    batch 32. Two departures from the paper's recipe make the base drive (see the fields): the
    pose history's base-velocity entry (the previous command) is left out of the input, and the
    executed base-velocity output gets a squared-error term beside the L1. Trains in minutes on a
    CPU; the image configs keep the paper's architecture and loss."""
    from duet_envs.datasets.meta import proprio_size
    from duet_envs.registration import TASKS

    try:
        _, history, horizon = paper_task_params(task)
    except ValueError:
        raise ValueError(f"unknown task {task!r}; known: {sorted(TASKS)}") from None
    return ACTConfig(task=task, cameras=(), image_history=1, history=history,
                     horizon=min(horizon, STATE_MAX_HORIZON), proprio_dim=proprio_size(),
                     history_base_velocity=False, base_velocity_l2=1.0, pretrained_backbone=False,
                     dim_model=128, n_heads=4, dim_feedforward=512,
                     n_encoder_layers=2, n_decoder_layers=1, n_vae_encoder_layers=1, head_hidden=256,
                     batch_size=32, lr=3e-4, lr_backbone=3e-4, warmup_steps=100, steps=3000,
                     checkpoint_every=250, log_every=20)


CONFIGS = {"paper": paper_config, "cpu": cpu_config, "state": state_config}


def named_config(name: str, task: str) -> ACTConfig:
    """A named config ("paper", "cpu", "state") for `task`, or a JSON file of ACTConfig fields (a
    researcher's own, or a recipe of benchmarks/recipes/). Fields the file leaves out take the
    ACTConfig defaults, which are the paper's sizes, or with a "base" key naming a config, that
    config's values for the task: {"base": "state", "horizon": 40} is `--config state --horizon 40`."""
    if name in CONFIGS:
        return CONFIGS[name](task)
    if name.endswith(".json"):
        import json
        from pathlib import Path

        path = Path(name)
        if not path.is_file():
            raise ValueError(f"config file {path} does not exist")
        try:
            values = json.loads(path.read_text())
        except ValueError as err:
            raise ValueError(f"config file {path}: not valid JSON ({err})") from None
        if not isinstance(values, dict):
            raise ValueError(f"config file {path}: expected a JSON object of ACTConfig fields")
        base = values.pop("base", None)
        if base is None:
            return ACTConfig.from_dict({**values, "task": task})
        if base not in CONFIGS:
            raise ValueError(f"config file {path}: base {base!r} is not one of {sorted(CONFIGS)}")
        return ACTConfig.from_dict({**CONFIGS[base](task).to_dict(), **values, "task": task})
    raise ValueError(f"unknown ACT config {name!r}; expected one of {sorted(CONFIGS)} or a .json file")


# Architecture fields that shape only the joint head, which a finetune (stage 2) starts afresh:
# a warm start may differ from its --init run in them.
JOINT_HEAD_FIELDS = ("ee_targets", "ee_objects")


def architecture_mismatch(a: ACTConfig, b: ACTConfig) -> list[str]:
    """The architecture fields in which a finetune's config `a` and its --init run's `b` differ
    (but those of the fresh joint head, JOINT_HEAD_FIELDS), as 'name: a != b' lines."""
    return [f"{k}: {getattr(a, k)!r} != {getattr(b, k)!r}" for k in ACTConfig.ARCHITECTURE
            if k not in JOINT_HEAD_FIELDS and getattr(a, k) != getattr(b, k)]

