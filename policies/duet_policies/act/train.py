"""`duet train`: the dual-head ACT's two-stage training (the paper's "Collective Training").

    duet train --stage pretrain   --data HUMAN.hdf5 --config cpu --out RUN1
    duet train --stage finetune   --data ROBOT.hdf5 --config cpu --init RUN1 --out RUN2
    duet train --stage robot-only --data ROBOT.hdf5 --config cpu --out RUN3
    duet train ... --out RUN --resume            # continue an interrupted run from its last checkpoint

Stage 1 (pretrain) trains every weight on (human) data; stage 2 (finetune) warm-starts every
weight from RUN1's last checkpoint except the joint head, which starts fresh; robot-only is stage
2 from scratch. A batch is of one modality: human batches train the pose head only (the joint
head is not run, so it gets no gradient), robot batches both heads. With datasets of both
modalities, batches alternate between them.

Loss: masked L1 on the pose chunk, plus (robot batches) masked L1 on the joint-block chunk, plus
kl_weight x KL (ACT's 10), plus base_velocity_l2 x the masked squared error of the pose chunk's
base-velocity pseudo-joint (0 in the image configs, the paper's loss; see ACTConfig). Both L1
terms are means over their own dimensions, so the pose and the joint block weigh the same
whatever their sizes.

Task fingerprints (`duet_envs.fingerprint`): every dataset must carry the current env's
fingerprint of its task (and a --init run must have been trained on such data); a stale one
(recorded before a change of the task's physics or rules, or before fingerprints) is a one-line
error unless --allow-stale, which warns. The run stores its training data's fingerprint in
run.json and in every checkpoint's metadata ("fingerprint"; "data_fingerprints" per dataset),
and `duet eval --policy RUN` checks it against the env's.

The run directory: run.json (the arguments, config and data fingerprint), log.csv (one row per log_every steps:
step, modality, loss, l1_pose, l1_joints, kl, lr, samples_per_s, wall_s: the run's training
time so far, over resumes, l2_base, l1_ee), checkpoints/NNNNNNN/
{model.safetensors (weights, config, normalisation stats), train_state.pt (optimizer, schedule,
RNG states)} and checkpoints/last.json. Checkpoints are written atomically (a directory renamed
into place); SIGINT / SIGTERM finish the current step, write a checkpoint and stop, and
--time-limit does the same after that many minutes; --resume continues bit for bit where the
checkpoint left off (same seed, same batches, same weights as an uninterrupted run).

The ablation of stage 1 (`--shuffle-pose-targets`, pretrain only): each window's future pose
chunk comes from a uniformly drawn window of another episode, so stage 1 still sees the human
images and poses but not how the person moves next from what is seen (visual pretraining without
the motion prior).

Validation (`--val-every N`): every N steps (and at the end) a checkpoint is scored in simulation
on `--val-episodes` episodes from `--val-seed` (the validation seed range, disjoint from the
demonstrations' and the test's: duet_envs.constants), as `duet eval` would score it.
validation.csv holds one row per validation (step, success rate, mean points, training loss,
wall time), checkpoints/best.json names the best checkpoint (highest success, then points, then
the earliest), which checkpoint pruning keeps, and curves.png plots the training loss and the
validation scores against steps. Score the chosen model on the test seeds with
`duet eval --policy RUN/checkpoints/NNNNNNN` (`best_checkpoint(RUN)`). Validation leaves the
training's random state alone: a validated run trains the same weights as one without.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import os
import shutil
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from duet_envs.cli.args import output_dir
from duet_envs.constants import BASE_VELOCITY_SLICE, VALIDATION_SEED
from duet_envs.datasets.meta import PROPRIO_KEYS
from duet_envs.datasets.reader import DatasetError, DemoDataset
from duet_envs.fingerprint import check_fingerprint, fingerprint_of
from duet_envs.io import write_json_atomic, write_text_atomic
from duet_envs.provenance import provenance
from duet_policies.act.configuration import EE_OBJECT_RULES, LR_SCHEDULES, ACTConfig, architecture_mismatch, named_config
from duet_policies.act.modeling import (
    IMAGENET_HOWTO,
    CheckpointError,
    DualHeadACT,
    imagenet_weights_file,
    kl_divergence,
    read_checkpoint,
    save_model,
)
from duet_policies.act.processing import Normalizer, collate, compute_stats, ee_labels, masked_l1, masked_l2

STAGES = ("pretrain", "finetune", "robot-only")
LOG_FIELDS = ("step", "modality", "loss", "l1_pose", "l1_joints", "kl", "lr", "samples_per_s", "wall_s", "l2_base",
              "l1_ee")
VALIDATION_FIELDS = ("step", "episodes", "seed", "success_rate", "mean_points", "train_loss", "wall_s")
KEEP_CHECKPOINTS = 2


# The state track's optional inputs of the objects token (ACTConfig fields, each a --flag /
# --no-flag): what each adds.
STATE_INPUT_OPTIONS = {
    "base_frame_objects": "the objects' poses in Vega1's base frame",
    "g1_root": "G1's root pose, the env's g1_root, as one more object",
    "start_objects": "the objects' poses at the episode's first step, with their own stats",
    "hand_objects": "each object's position in each hand's frame",
}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="duet train", description="Train the dual-head ACT (policies/act).")
    p.add_argument("--stage", required=True, choices=STAGES)
    p.add_argument("--data", required=True, action="append", help="a dataset (HDF5); repeat for several")
    p.add_argument("--config", default="paper", help="paper (a GPU's), cpu, or a JSON file of ACTConfig fields (default: paper)")
    p.add_argument("--steps", type=int, help="training steps (default: the config's)")
    p.add_argument("--init", help="finetune: the stage-1 run directory (or model.safetensors) to warm-start from")
    p.add_argument("--out", required=True, type=output_dir, help="the run directory")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    p.add_argument("--batch-size", type=int)
    p.add_argument("--lr", type=float, help="learning rate of every weight (default: the config's)")
    p.add_argument("--lr-schedule", choices=LR_SCHEDULES,
                   help="after warm-up: constant (the paper's) or cosine down to 0 at --steps (default: the config's)")
    p.add_argument("--checkpoint-every", type=int)
    p.add_argument("--time-limit", type=float, help="minutes: checkpoint and stop after this wall time")
    p.add_argument("--n-action-steps", type=int,
                   help="execution: steps of each chunk executed before predicting anew (no temporal ensembling)")
    p.add_argument("--temporal-ensemble", type=float, help="execution: temporal ensembling with this coefficient")
    p.add_argument("--horizon", type=int, help="chunk length H (default: the config's)")
    p.add_argument("--clock", action=argparse.BooleanOptionalAction, default=None,
                   help="a clock token, the phase of the clip t / clip length (ACTConfig.clock; default: "
                        "the config's)")
    p.add_argument("--base-velocity-l2", type=float,
                   help="weight of the squared error on the base-velocity output (ACTConfig.base_velocity_l2; "
                        "default: the config's, 1 in the state track)")
    p.add_argument("--ee-targets", action=argparse.BooleanOptionalAction, default=None,
                   help="the joint head also predicts each hand's commanded pose, and acting, the arms are moved "
                        "toward it by IK (ACTConfig.ee_targets; default: the config's, off)")
    p.add_argument("--ee-objects", action=argparse.BooleanOptionalAction, default=None,
                   help="with --ee-targets, also each hand's pose in each object's frame, which takes over near "
                        "the object (ACTConfig.ee_objects; default: the config's, off)")
    p.add_argument("--ee-object-near", choices=EE_OBJECT_RULES,
                   help="with --ee-objects, near means near the object's origin (centre) or its collision box "
                        "(surface) (ACTConfig.ee_object_near; default: the config's, centre)")
    for field, what in STATE_INPUT_OPTIONS.items():
        p.add_argument("--" + field.replace("_", "-"), action=argparse.BooleanOptionalAction, default=None,
                       help=f"the state track's objects token also reads {what} (ACTConfig.{field}; default: "
                            "the config's, off)")
    p.add_argument("--random-init", "--no-pretrained", dest="no_pretrained", action="store_true",
                   help="random-init the ResNets where the config asks for ImageNet weights (the paper config "
                        "does; without the weights on disk, that is an error unless this is given)")
    p.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda"),
                   help="where to train: auto (CUDA if there is a GPU, else the CPU), cpu or cuda; on CUDA with "
                        "mixed precision. Checkpoints load on either")
    p.add_argument("--threads", type=int, help="torch CPU threads (default: torch's)")
    p.add_argument("--allow-stale", action="store_true",
                   help="train on datasets (or --init a run) whose task fingerprint is not the current env's "
                        "(a warning, not an error)")
    p.add_argument("--shuffle-pose-targets", action="store_true",
                   help="pretrain ablation: each window's future pose chunk from another episode (visual "
                        "pretraining without the motion prior)")
    p.add_argument("--val-every", type=int, default=None,
                   help="steps between validations: a checkpoint scored in simulation on --val-episodes seeds")
    p.add_argument("--val-episodes", type=int, default=10, help="episodes per validation (default 10)")
    p.add_argument("--val-seed", type=int, default=VALIDATION_SEED,
                   help=f"first validation seed (default {VALIDATION_SEED}, the validation range)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


# ---------------------------------------------------------------------------------- helpers
def run_model_path(run: str | Path) -> Path:
    """The model file of a run directory's last checkpoint (or `run` itself if it is a file, or
    the checkpoint directory's model if `run` is one checkpoint's directory)."""
    run = Path(run)
    if run.is_file():
        return run
    if (run / "model.safetensors").is_file():  # one checkpoint's directory (RUN/checkpoints/NNNNNNN)
        return run / "model.safetensors"
    last = run / "checkpoints" / "last.json"
    if not last.is_file():
        raise CheckpointError(f"{run}: no checkpoint (no checkpoints/last.json); is it a `duet train --out` directory?")
    try:
        name = json.loads(last.read_text())["dir"]
    except (ValueError, KeyError, TypeError) as err:
        raise CheckpointError(f"{last}: unreadable ({err})") from None
    # A checkpoint of this run: a directory directly under checkpoints/, never a path elsewhere.
    if not isinstance(name, str) or not name.isdigit():
        raise CheckpointError(f"{last}: 'dir' must name a checkpoint directory under {run / 'checkpoints'} "
                              f"(digits), got {name!r}")
    return run / "checkpoints" / name / "model.safetensors"


def open_datasets(paths: Sequence[str], allow_stale: bool = False) -> list[DemoDataset]:
    """The datasets, all of one task, each with episodes and the current env's task fingerprint
    (else StaleFingerprintError; with allow_stale a warning)."""
    datasets = [DemoDataset(p) for p in paths]
    tasks = {ds.meta.get("task") for ds in datasets}
    if len(tasks) != 1:
        raise DatasetError(f"the datasets hold different tasks {sorted(map(str, tasks))}; train one task per run")
    for ds in datasets:
        if len(ds) == 0:
            raise DatasetError(f"{ds.path}: holds no complete episode")
        ds.check_fingerprint(allow_stale=allow_stale)
    return datasets


def data_fingerprint(fingerprints: Sequence[str | None]) -> str | None:
    """The training data's fingerprint: the datasets' common one; None if none has one; with
    datasets of different fingerprints (only with --allow-stale), "mixed:" and their list."""
    unique = sorted({str(f) for f in fingerprints if f})
    if not unique:
        return None
    if len(unique) == 1 and all(fingerprints):
        return unique[0]
    return "mixed:" + ",".join(unique + (["none"] if not all(fingerprints) else []))


def check_run_fingerprint(meta: dict, task: str, source, allow_stale: bool = False) -> bool:
    """Check a checkpoint's stored training-data fingerprint (its meta's "fingerprint") against
    the current env's of `task`: StaleFingerprintError (a DuetValueError) if it differs or is
    missing (a run older than fingerprints), unless allow_stale (a warning)."""
    return check_fingerprint(meta.get("fingerprint"), fingerprint_of(task), source=str(source), task=task,
                             kind="run", allow_stale=allow_stale)


def best_checkpoint(run: str | Path) -> Path:
    """The checkpoint directory that validation chose (checkpoints/best.json), for
    `duet eval --policy` (a checkpoint directory is a policy too)."""
    best = Path(run) / "checkpoints" / "best.json"
    if not best.is_file():
        raise CheckpointError(f"{run}: no validated checkpoint (no checkpoints/best.json); train with --val-every")
    name = json.loads(best.read_text())["dir"]
    if not isinstance(name, str) or not name.isdigit():
        raise CheckpointError(f"{best}: 'dir' must name a checkpoint directory (digits), got {name!r}")
    return Path(run) / "checkpoints" / name


def plot_curves(run: str | Path) -> Path | None:
    """RUN/curves.png: training loss (log.csv) and validation success and points
    (validation.csv) against steps; None without matplotlib (the `plot` extra)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    run = Path(run)
    log = list(csv.DictReader((run / "log.csv").open())) if (run / "log.csv").is_file() else []
    val = list(csv.DictReader((run / "validation.csv").open())) if (run / "validation.csv").is_file() else []
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    top.plot([int(r["step"]) for r in log], [float(r["loss"]) for r in log], color="tab:blue")
    top.set_ylabel("training loss")
    top.set_yscale("log")
    top.set_title(f"{run.parent.name}/{run.name}")
    steps = [int(r["step"]) for r in val]
    bottom.plot(steps, [float(r["success_rate"]) for r in val], "o-", label="success rate")
    bottom.plot(steps, [float(r["mean_points"]) for r in val], "s--", label="mean points")
    if val:
        best = max(val, key=lambda r: (float(r["success_rate"]), float(r["mean_points"]), -int(r["step"])))
        bottom.axvline(int(best["step"]), color="grey", lw=0.8, label=f"best: step {best['step']}")
        bottom.set_ylabel(f"validation ({val[-1]['episodes']} episodes, seeds {val[-1]['seed']}+)")
    bottom.set_ylim(-0.05, 1.05)
    bottom.set_xlabel("training step")
    bottom.legend(loc="upper left")
    fig.tight_layout()
    from duet_envs.io import atomic_path

    with atomic_path(run / "curves.png") as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    plt.close(fig)
    return run / "curves.png"


def _config_for(args, task: str, joint_dim: int | None, init_config: ACTConfig | None) -> ACTConfig:
    cfg = named_config(args.config, task)
    changes = {"task": task}
    for arg, name in (("steps", "steps"), ("batch_size", "batch_size"), ("checkpoint_every", "checkpoint_every"),
                      ("horizon", "horizon")):
        if getattr(args, arg) is not None:
            changes[name] = getattr(args, arg)
    for field in ("clock", "ee_targets", "ee_objects", "ee_object_near", *STATE_INPUT_OPTIONS):
        if getattr(args, field, None) is not None:
            changes[field] = getattr(args, field)
    if getattr(args, "lr_schedule", None) is not None:
        changes["lr_schedule"] = args.lr_schedule
    if getattr(args, "base_velocity_l2", None) is not None:
        changes["base_velocity_l2"] = args.base_velocity_l2
    if args.lr is not None:
        changes.update(lr=args.lr, lr_backbone=args.lr)
    if args.n_action_steps is not None:
        changes.update(n_action_steps=args.n_action_steps, temporal_ensemble_coeff=None)
    if args.temporal_ensemble is not None:
        changes.update(temporal_ensemble_coeff=args.temporal_ensemble)
    if args.no_pretrained:
        changes["pretrained_backbone"] = False
    if joint_dim is not None:
        changes["joint_dim"] = joint_dim
    elif init_config is not None:
        changes["joint_dim"] = init_config.joint_dim
    if init_config is not None and not cfg.cameras:
        # The state track's objects token is sized from the data (below); a warm start takes the
        # stage-1 run's, and the data is checked against it there.
        changes["object_dim"] = init_config.object_dim
    cfg = cfg.replace(**changes)
    if init_config is not None:
        mismatch = architecture_mismatch(cfg, init_config)
        if mismatch:
            raise ValueError(f"--config {args.config} does not match the --init run's architecture: " + "; ".join(mismatch))
    return cfg


def lr_factor(config: ACTConfig, step: int) -> float:
    """The learning rate's factor at optimiser step `step` (0-based): a linear warm-up over
    `warmup_steps`, then 1 ("constant") or half a cosine down to 0 at `steps` ("cosine")."""
    warmup = max(config.warmup_steps, 0)
    if warmup and step < warmup:
        return (step + 1) / warmup
    if config.lr_schedule == "cosine":
        span = max(config.steps - warmup, 1)
        return 0.5 * (1.0 + math.cos(math.pi * min(max(step - warmup, 0) / span, 1.0)))
    return 1.0


class _Stopper:
    """SIGINT / SIGTERM ask the loop to stop after the current step (a second one aborts)."""

    def __init__(self):
        self.requested = False
        self._old = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread: no signal handling
                pass
        return self

    def _handle(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)


def _device(name: str) -> torch.device:
    """--device: "auto" (CUDA if torch sees a GPU, else the CPU), "cpu" or "cuda"."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise CheckpointError("--device cuda: torch sees no CUDA GPU here (use --device cpu or auto)")
    return torch.device(name)


# ---------------------------------------------------------------------------------- training
class Trainer:
    def __init__(self, args):
        self.args = args
        self.out = Path(args.out)
        if args.stage == "finetune" and not args.init:
            raise ValueError("--stage finetune needs --init RUN (the stage-1 run); --stage robot-only trains from scratch")
        if args.stage != "finetune" and args.init:
            raise ValueError(f"--init is for --stage finetune only, not {args.stage}")
        allow_stale = getattr(args, "allow_stale", False)
        self.val_every = getattr(args, "val_every", None)
        self.val_episodes = getattr(args, "val_episodes", 10)
        self.val_seed = getattr(args, "val_seed", VALIDATION_SEED)
        if self.val_every is not None:
            if self.val_every < 1 or self.val_episodes < 1 or self.val_seed < 0:
                raise ValueError("--val-every and --val-episodes must be positive, --val-seed non-negative")
            if args.stage == "pretrain":
                raise ValueError("--val-every scores checkpoints in simulation, which a stage-1 (pretrain) model "
                                 "cannot act in (no trained joint head); validate its finetuned run instead")
        self.validated: dict[int, dict] = {}  # step -> its validation row
        self.datasets = open_datasets(args.data, allow_stale)
        self.shuffle_targets = bool(getattr(args, "shuffle_pose_targets", False))
        if self.shuffle_targets:
            if args.stage != "pretrain":
                raise ValueError("--shuffle-pose-targets is the stage-1 ablation: give it with --stage pretrain")
            few = [str(ds.path) for ds in self.datasets if len(ds) < 2]
            if few:
                raise DatasetError(f"--shuffle-pose-targets draws the targets from other episodes; {few} hold one")
        self.task = self.datasets[0].meta["task"]
        if args.stage != "pretrain":
            human = [str(ds.path) for ds in self.datasets if ds.modality != "robot"]
            if human:
                raise DatasetError(f"--stage {args.stage} trains on robot data; {human} hold {self.datasets[0].modality} "
                                   "data (pretrain on it with --stage pretrain)")
        robot = [ds for ds in self.datasets if ds.modality == "robot"]
        joint_dims = {ds.episode(0)["action/joints"].shape[1] for ds in robot}
        if len(joint_dims) > 1:
            raise DatasetError(f"the robot datasets have joint blocks of different sizes {sorted(joint_dims)}")
        joint_dim = joint_dims.pop() if joint_dims else None
        init_config = init_state = None
        init_stats: dict = {}
        if args.init:
            init_path = run_model_path(args.init)
            init_config, init_state, init_stats, init_meta = read_checkpoint(init_path)
            if init_config.task != self.task:
                print(f"note: --init run was trained on {init_config.task}, this run trains on {self.task}", file=sys.stderr)
            else:
                check_run_fingerprint(init_meta, self.task, args.init, allow_stale)
            self.init_path = str(init_path)
        self.config = _config_for(args, self.task, joint_dim, init_config)
        if not self.config.cameras:
            # The state track: the objects token's size from the data, which must store them.
            lacking = [str(ds.path) for ds in self.datasets if "obs/objects" not in ds.episode(0)]
            if lacking:
                raise DatasetError(f"the state track needs the objects' poses per step (obs/objects), which {lacking} "
                                   "lack: record them with this version (`duet demos record`, either --source)")
            widths = {ds.episode(0)["obs/objects"].shape[1] for ds in self.datasets}
            if len(widths) != 1:
                raise DatasetError(f"the datasets' obs/objects have different sizes {sorted(widths)}")
            width = widths.pop()
            if init_config is not None and init_config.object_dim != width:
                raise ValueError(f"the --init run's objects token takes {init_config.object_dim} numbers, the data "
                                 f"{width}")
            self.config = self.config.replace(object_dim=width)
            lacking = [str(ds.path) for ds in self.datasets
                       if self.config.g1_root and ds.modality == "robot" and "obs/g1_root" not in ds.episode(0)]
            if lacking:
                raise DatasetError(f"g1_root reads G1's root pose per step (obs/g1_root), which {lacking} lack "
                                   "(recorded before the env observed it): record them again (`duet demos record`)")
            lacking = [str(ds.path) for ds in self.datasets
                       if self.config.hand_objects and ds.modality == "robot" and ds.hands(0) is None]
            if lacking:
                raise DatasetError(f"hand_objects reads the hands' frames per step (obs/g1_hands, obs/vega1_hands), "
                                   f"which {lacking} lack (recorded before the env observed them): record them again "
                                   "(`duet demos record`)")
            if self.config.proprio_dim:
                first = {str(ds.path): ds.proprio(0) for ds in self.datasets if ds.modality == "robot"}
                lacking = [path for path, rows in first.items() if rows is None]
                if lacking:
                    raise DatasetError(f"the state track reads the robots' proprioception ({', '.join(PROPRIO_KEYS)}), "
                                       f"which {lacking} lack: record them with this version (`duet demos record`)")
                widths = {rows.shape[1] for rows in first.values()}
                if widths - {self.config.proprio_dim}:
                    raise DatasetError(f"the datasets' proprioception has {sorted(widths)} numbers, the config "
                                       f"{self.config.proprio_dim}")
        elif not self.config.object_dim:
            # An image dataset needs images; the state track reads none.
            lacking = [str(ds.path) for ds in self.datasets if not ds.has_images]
            if lacking:
                raise DatasetError(f"--config {args.config} reads the egocentric images, which {lacking} lack "
                                   "(recorded with --image-size 0): record with images, or train --config state")
        # ee_targets: each robot episode's commanded hand poses, computed once (the windows slice them).
        self.ee = ({id(ds): [ee_labels(ds, i, self.config) for i in range(len(ds))]
                    for ds in self.datasets if ds.modality == "robot"} if self.config.ee_targets else {})
        # Stats of this run's data per modality; a stage-1 run's other modalities are carried along.
        self.stats = {**init_stats, **compute_stats(self.datasets, self.config.std_floor,
                                                     objects=bool(self.config.object_dim),
                                                     proprio=bool(self.config.proprio_dim),
                                                     base_frame_objects=self.config.base_frame_objects,
                                                     g1_root=self.config.g1_root,
                                                     start_objects=self.config.start_objects,
                                                     hand_objects=self.config.hand_objects,
                                                     ee=[e for per in self.ee.values() for e in per] or None)}
        self.by_modality = {m: [ds for ds in self.datasets if ds.modality == m] for m in sorted({ds.modality for ds in self.datasets})}
        self.normalizers = {m: Normalizer(self.stats, m) for m in self.by_modality}
        self.order = list(self.by_modality)

        self.device = _device(getattr(args, "device", "cpu"))
        torch.manual_seed(args.seed)
        self.rng = np.random.default_rng(args.seed)
        pretrained = self.config.pretrained_backbone and init_state is None
        if pretrained and not imagenet_weights_file().is_file():
            raise CheckpointError(f"--config {args.config} starts its ResNets from ImageNet weights, which are not at "
                                  f"{imagenet_weights_file()}: {IMAGENET_HOWTO}; or pass --random-init to train "
                                  "from random init")
        self.model = DualHeadACT(self.config, pretrained=pretrained)
        if init_state is not None:
            fresh = {k for k in self.model.state_dict() if k.startswith("joint_head.")}
            warm = {k: v for k, v in init_state.items() if k not in fresh}
            missing, unexpected = self.model.load_state_dict(warm, strict=False)
            if set(missing) != fresh or unexpected:
                raise CheckpointError(f"{self.init_path}: does not fit this model (missing {sorted(set(missing) - fresh)}, "
                                      f"unexpected {sorted(unexpected)})")
            self.model.init_joint_head(args.seed)
        self.model.to(self.device)
        # Mixed precision on CUDA: bfloat16 where the GPU has it (no loss scaling), else float16
        # with a GradScaler. The CPU trains in float32, bit for bit reproducible.
        self.amp_dtype = None
        if self.device.type == "cuda":
            self.amp_dtype = torch.bfloat16 if torch.cuda.is_bf16_supported() else torch.float16
        self.scaler = torch.amp.GradScaler("cuda", enabled=self.amp_dtype == torch.float16)
        backbone = {id(p) for p in self.model.backbone_parameters()}
        groups = [{"params": [p for p in self.model.parameters() if id(p) not in backbone], "lr": self.config.lr},
                  {"params": list(self.model.backbone_parameters()), "lr": self.config.lr_backbone}]
        # The fused kernel: one pass over all parameters instead of a dozen per-tensor ops, on the
        # CPU as on CUDA; the optimiser's state is the same (a run resumed from a checkpoint of the
        # unfused optimiser takes that one's settings back with its state, so stays bit-exact).
        self.optimizer = torch.optim.AdamW(groups, lr=self.config.lr, weight_decay=self.config.weight_decay, fused=True)
        self.schedule = torch.optim.lr_scheduler.LambdaLR(self.optimizer, lambda step: lr_factor(self.config, step))
        self.step = 0
        self.wall_before = 0.0  # training wall time of earlier commands of this run (set on --resume)
        self.run_record = {"stage": args.stage, "shuffle_pose_targets": self.shuffle_targets,
                           "data": [str(Path(p).resolve()) for p in args.data],
                           "config_name": args.config, "seed": args.seed,
                           "init": getattr(self, "init_path", None), "task": self.task,
                           "config": self.config.to_dict(),
                           "fingerprint": data_fingerprint([ds.fingerprint for ds in self.datasets]),
                           "data_fingerprints": [ds.fingerprint for ds in self.datasets],
                           "provenance": provenance()}

    # ------------------------------------------------------------------ run directory
    def prepare_run_dir(self) -> None:
        last = self.out / "checkpoints" / "last.json"
        # Checkpoint writes that a kill interrupted (they are renamed into place only when whole).
        for stray in (self.out / "checkpoints").glob(".tmp-*"):
            shutil.rmtree(stray, ignore_errors=True)
        if self.args.resume:
            if not last.is_file() and not (self.out / "run.json").is_file():
                raise CheckpointError(f"--resume: {self.out} holds no run to resume (no run.json)")
            if not last.is_file():
                # Killed before its first checkpoint: the same run, started again from step 0.
                self._check_same_run()
                write_text_atomic(self.out / "log.csv", ",".join(LOG_FIELDS) + "\n")
                return
            self._resume()
        else:
            if last.is_file() or (self.out / "run.json").is_file():
                raise FileExistsError(f"{self.out} already holds a run; pass --resume to continue it, or choose another --out")
            self.out.mkdir(parents=True, exist_ok=True)
            write_json_atomic(self.out / "run.json", self.run_record)
            write_text_atomic(self.out / "log.csv", ",".join(LOG_FIELDS) + "\n")
            if self.val_every:
                self._write_validation()

    def _check_same_run(self) -> None:
        """--resume: run.json must record this command's run (its stage, data, config, ...)."""
        try:
            recorded = json.loads((self.out / "run.json").read_text())
        except (OSError, ValueError) as err:
            raise CheckpointError(f"--resume: {self.out / 'run.json'} is unreadable ({err})") from None
        for key in ("stage", "shuffle_pose_targets", "data", "config_name", "seed", "init", "task", "config",
                    "fingerprint"):
            if key in ("fingerprint", "shuffle_pose_targets") and key not in recorded:
                continue  # a run started before fingerprints, or before the ablation
            want = recorded.get(key)
            got = self.run_record[key]
            if key == "config":  # the step budget may grow on resume; nothing else may change
                # A field the run's version did not have yet took its default then.
                defaults = {f.name: f.default for f in dataclasses.fields(ACTConfig)
                            if f.default is not dataclasses.MISSING and f.name not in want}
                want = {k: v for k, v in {**defaults, **want}.items() if k != "steps"}
                got = {k: v for k, v in got.items() if k != "steps"}
            if want != got:
                raise ValueError(f"--resume: {self.out} was started with {key} = {want!r}, this command gives {got!r}")

    def _resume(self) -> None:
        self._check_same_run()
        path = run_model_path(self.out)
        _, state, stats, _ = read_checkpoint(path)
        self.model.load_state_dict(state, strict=True)
        self.stats = stats
        self.normalizers = {m: Normalizer(self.stats, m) for m in self.by_modality}
        train_state = torch.load(path.parent / "train_state.pt", weights_only=True, map_location="cpu")
        self.optimizer.load_state_dict(train_state["optimizer"])  # moves its state to the parameters' device
        self.schedule.load_state_dict(train_state["schedule"])
        torch.set_rng_state(train_state["torch_rng"])
        if self.device.type == "cuda" and "cuda_rng" in train_state:
            torch.cuda.set_rng_state(train_state["cuda_rng"], self.device)
        self.rng.bit_generator.state = json.loads(train_state["numpy_rng"])
        self.step = int(train_state["step"])
        # Log rows past the checkpoint were of steps that are now redone.
        log = self.out / "log.csv"
        rows = list(csv.DictReader(log.open())) if log.is_file() else []
        kept = [r for r in rows if int(r["step"]) <= self.step]
        # Logs written before the l2_base column have none: an empty field.
        lines = [",".join(LOG_FIELDS)] + [",".join(r.get(f) or "" for f in LOG_FIELDS) for r in kept]
        write_text_atomic(log, "\n".join(lines) + "\n")
        # The log's wall_s is the run's training time over all its commands: this one adds to it.
        self.wall_before = float(kept[-1]["wall_s"]) if kept else 0.0
        validation = self.out / "validation.csv"
        if validation.is_file():
            rows = list(csv.DictReader(validation.open()))
            self.validated = {int(r["step"]): r for r in rows if int(r["step"]) <= self.step}
        if self.val_every or validation.is_file():
            self._write_validation()

    def save_checkpoint(self) -> Path:
        root = self.out / "checkpoints"
        root.mkdir(parents=True, exist_ok=True)
        name = f"{self.step:07d}"
        tmp = root / f".tmp-{name}-{os.getpid()}"
        if tmp.exists():
            shutil.rmtree(tmp)
        # The weights and Adam's two moments: refuse a checkpoint that cannot fit before writing it.
        need = 3 * sum(p.numel() * p.element_size() for p in self.model.parameters())
        free = shutil.disk_usage(root).free
        if free < need:
            raise CheckpointError(f"{root}: checkpoint {name} needs about {need / 1e6:.0f} MB and {free / 1e6:.0f} MB "
                                  f"are free; the run keeps its last checkpoint: free space, then --resume")
        try:
            self._write_checkpoint(tmp, name)
        except Exception as err:
            shutil.rmtree(tmp, ignore_errors=True)
            if isinstance(err, OSError) or type(err).__name__ == "SafetensorError":  # safetensors' I/O error
                raise CheckpointError(f"{root}: checkpoint {name} could not be written ({err}); the run keeps its "
                                      "last checkpoint: free space, then --resume") from err
            raise
        final = root / name
        if final.exists():
            shutil.rmtree(final)
        os.replace(tmp, final)
        write_json_atomic(root / "last.json", {"step": self.step, "dir": name})
        kept = sorted(p for p in root.iterdir() if p.is_dir() and p.name.isdigit())
        best = self.best_step()
        for old in kept[:-KEEP_CHECKPOINTS]:
            if best is None or int(old.name) != best:  # the validation's best stays
                shutil.rmtree(old)
        return final

    def _write_checkpoint(self, tmp: Path, name: str) -> None:
        tmp.mkdir()
        meta = {"stage": self.args.stage, "step": self.step, "task": self.task, "seed": self.args.seed,
                "data": self.run_record["data"], "init": self.run_record["init"],
                "fingerprint": self.run_record["fingerprint"],
                "data_fingerprints": self.run_record["data_fingerprints"]}
        save_model(tmp / "model.safetensors", self.model, self.stats, meta)
        state = {"optimizer": self.optimizer.state_dict(), "schedule": self.schedule.state_dict(),
                 "torch_rng": torch.get_rng_state(), "numpy_rng": json.dumps(self.rng.bit_generator.state),
                 "step": self.step}
        if self.device.type == "cuda":
            state["cuda_rng"] = torch.cuda.get_rng_state(self.device)
        torch.save(state, tmp / "train_state.pt")

    # ------------------------------------------------------------------ validation
    def best_step(self) -> int | None:
        """The validated checkpoint with the highest success rate (then mean points, then the
        earliest), or None before any validation."""
        if not self.validated:
            return None
        return max(self.validated, key=lambda step: (float(self.validated[step]["success_rate"]),
                                                     float(self.validated[step]["mean_points"]), -step))

    def validate(self, checkpoint: Path, train_loss: float | None, wall_s: float) -> dict:
        """Score `checkpoint` (a checkpoint directory) in simulation on the validation seeds, as
        `duet eval` would (the run's policy, its env kwargs); record the row, the best checkpoint
        (checkpoints/best.json) and the curves. The training's RNG state is left as it was, so a
        validated run trains exactly as one without validation."""
        from duet_envs.env import DuetEnv
        from duet_policies.act.policy import ACTPolicy

        rng = torch.get_rng_state()
        threads = torch.get_num_threads()
        policy = ACTPolicy(self.task, checkpoint, threads=None)
        env = DuetEnv(task=self.task, **{"obs_mode": "state", **policy.env_kwargs})
        successes, points = [], []
        try:
            for i in range(self.val_episodes):
                seed = self.val_seed + i
                obs, info = env.reset(seed=seed)
                policy.reset(env=env, seed=seed)
                done = False
                while not done:
                    obs, _, terminated, truncated, info = env.step(policy(obs))
                    done = terminated or truncated
                successes.append(bool(info["is_success"]))
                points.append(float(info["points"]))
        finally:
            env.close()
            torch.set_rng_state(rng)
            torch.set_num_threads(threads)
        row = {"step": self.step, "episodes": self.val_episodes, "seed": self.val_seed,
               "success_rate": float(np.mean(successes)), "mean_points": float(np.mean(points)),
               "train_loss": "" if train_loss is None else f"{train_loss:.6g}", "wall_s": f"{wall_s:.1f}"}
        self.validated[self.step] = row
        self._write_validation()
        return row

    def _write_validation(self) -> None:
        """validation.csv, checkpoints/best.json and curves.png from the validated rows."""
        lines = [",".join(VALIDATION_FIELDS)] + [",".join(str(self.validated[step][f]) for f in VALIDATION_FIELDS)
                                                 for step in sorted(self.validated)]
        write_text_atomic(self.out / "validation.csv", "\n".join(lines) + "\n")
        best = self.best_step()
        if best is not None:
            row = self.validated[best]
            write_json_atomic(self.out / "checkpoints" / "best.json",
                              {"step": best, "dir": f"{best:07d}", "success_rate": float(row["success_rate"]),
                               "mean_points": float(row["mean_points"]), "episodes": int(row["episodes"]),
                               "seed": int(row["seed"])})
            plot_curves(self.out)

    # ------------------------------------------------------------------ steps
    def sample(self, modality: str) -> dict[str, torch.Tensor]:
        datasets = self.by_modality[modality]
        frames = np.array([ds.lengths.sum() for ds in datasets], float)
        picks = self.rng.choice(len(datasets), size=self.config.batch_size, p=frames / frames.sum())
        # Only the latest image_history steps' frames are decoded: the model reads no others.
        images = self.config.image_history if self.config.cameras else False
        if not self.shuffle_targets:
            windows = [datasets[i].sample_window(self.rng, self.config.history, self.config.horizon, images=images)
                       for i in picks]
        else:
            windows = [self._shuffled_window(datasets[i], images) for i in picks]
        if self.config.ee_targets and modality == "robot":
            for w, i in zip(windows, picks):  # the chunk's steps t .. t+H-1, padded as action_joints
                ee = self.ee[id(datasets[i])][w["episode"]]
                w["action_ee"] = ee[np.clip(np.arange(w["step"], w["step"] + self.config.horizon), 0, len(ee) - 1)]
        return collate(windows, self.config, self.normalizers[modality])

    def _shuffled_window(self, ds: DemoDataset, images: bool | int) -> dict:
        """--shuffle-pose-targets: a window whose inputs (images, pose history, objects) are one
        episode's and whose future pose chunk (and its mask) is a uniformly drawn window's of
        another episode of the dataset: the images and the poses' distribution stay, the link
        from what is seen to how the person moves next is cut."""
        episode, t = ds.sample_step(self.rng)
        window = ds.window(episode, t, self.config.history, self.config.horizon, images=images)
        other = episode
        while other == episode:
            other, t_other = ds.sample_step(self.rng)
        donor = ds.window(other, t_other, self.config.history, self.config.horizon, images=False)
        window["action_pose"], window["action_mask"] = donor["action_pose"], donor["action_mask"]
        return window

    def train_step(self, modality: str) -> dict[str, float]:
        batch = {k: v.to(self.device, non_blocking=True) if isinstance(v, torch.Tensor) else v
                 for k, v in self.sample(modality).items()}
        robot = modality == "robot"
        with torch.autocast(self.device.type, dtype=self.amp_dtype, enabled=self.amp_dtype is not None):
            out = self.model(batch.get("images"), batch["pose"], batch["action_pose"], batch["action_mask"],
                             heads=("pose", "joints") if robot else ("pose",), objects=batch.get("objects"),
                             proprio=batch.get("proprio"), phase=batch.get("phase"))
        out = {k: v.float() for k, v in out.items()}  # the losses in float32
        l1_pose = masked_l1(out["pose"], batch["action_pose"], batch["action_mask"])
        l2_base = masked_l2(out["pose"][..., BASE_VELOCITY_SLICE], batch["action_pose"][..., BASE_VELOCITY_SLICE],
                            batch["action_mask"])
        l1_joints = (masked_l1(out["joints"], batch["action_joints"], batch["action_mask"]) if robot
                     else torch.zeros((), device=self.device))
        l1_ee = (masked_l1(out["ee"], batch["action_ee"], batch["action_mask"]) if robot and self.config.ee_targets
                 else torch.zeros((), device=self.device))
        kl = kl_divergence(out["mu"], out["log_var"])
        loss = l1_pose + l1_joints + l1_ee + self.config.kl_weight * kl + self.config.base_velocity_l2 * l2_base
        if not torch.isfinite(loss):
            raise FloatingPointError(f"step {self.step}: the loss is {loss.item()} (diverged); lower --lr")
        self.optimizer.zero_grad(set_to_none=True)
        self.scaler.scale(loss).backward()
        if self.config.grad_clip:
            self.scaler.unscale_(self.optimizer)
            torch.nn.utils.clip_grad_norm_(self.model.parameters(), self.config.grad_clip)
        self.scaler.step(self.optimizer)
        self.scaler.update()
        lr = self.schedule.get_last_lr()[0]  # the rate this step took (the log's), before the next one's
        self.schedule.step()
        return {"loss": loss.item(), "l1_pose": l1_pose.item(), "l1_joints": l1_joints.item(), "kl": kl.item(),
                "l2_base": l2_base.item(), "l1_ee": l1_ee.item(), "lr": lr}

    def run(self, progress: bool = True) -> dict:
        cfg = self.config
        total = cfg.steps
        start_wall = time.perf_counter()
        limit = None if self.args.time_limit is None else self.args.time_limit * 60.0
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=total, initial=self.step, desc=f"train {self.args.stage}", unit="step", dynamic_ncols=True)
        window: list[dict[str, float]] = []
        window_start = time.perf_counter()
        reason = "done"
        last_loss = None
        self.model.train()
        log = (self.out / "log.csv").open("a", newline="")
        writer = csv.writer(log)
        try:
            with _Stopper() as stopper:
                while self.step < total:
                    modality = self.order[self.step % len(self.order)]
                    window.append({**self.train_step(modality), "modality": modality})
                    self.step += 1
                    if bar is not None:
                        bar.update(1)
                    if self.step % cfg.log_every == 0 or self.step == total:
                        now = time.perf_counter()
                        means = {k: float(np.mean([w[k] for w in window])) for k in ("loss", "l1_pose", "l1_joints", "kl")}
                        rate = len(window) * cfg.batch_size / max(now - window_start, 1e-9)
                        writer.writerow([self.step, "+".join(sorted({w["modality"] for w in window})),
                                         *(f"{means[k]:.6g}" for k in ("loss", "l1_pose", "l1_joints", "kl")),
                                         f"{window[-1]['lr']:.3g}", f"{rate:.2f}",
                                         f"{self.wall_before + now - start_wall:.1f}",
                                         f"{float(np.mean([w['l2_base'] for w in window])):.6g}",
                                         f"{float(np.mean([w['l1_ee'] for w in window])):.6g}"])
                        log.flush()
                        if bar is not None:
                            bar.set_postfix(loss=f"{means['loss']:.4f}", kl=f"{means['kl']:.3f}")
                        window, window_start = [], now
                        last_loss = means["loss"]
                    saved = None
                    if self.step % cfg.checkpoint_every == 0 and self.step < total:
                        saved = self.save_checkpoint()
                    if self.val_every and self.step % self.val_every == 0 and self.step < total:
                        self.validate(saved or self.save_checkpoint(), last_loss,
                                      self.wall_before + time.perf_counter() - start_wall)
                    if stopper.requested:
                        reason = "interrupted"
                        break
                    if limit is not None and time.perf_counter() - start_wall > limit:
                        reason = "time limit"
                        break
            final = self.save_checkpoint()
            if self.val_every and reason != "interrupted" and self.step not in self.validated:
                self.validate(final, last_loss, self.wall_before + time.perf_counter() - start_wall)
        finally:
            log.close()
            if bar is not None:
                bar.close()
        wall = time.perf_counter() - start_wall
        return {"step": self.step, "steps": total, "stopped": reason, "wall_s": round(wall, 1), "out": str(self.out),
                "best_step": self.best_step()}


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    try:
        trainer = Trainer(args)
        trainer.prepare_run_dir()
    except (ValueError, FileExistsError, OSError) as err:
        print(f"duet train: {err}", file=sys.stderr)
        return 2
    summary = trainer.run(progress=not args.quiet)
    print(f"{summary['stopped']}: step {summary['step']} of {summary['steps']} in {summary['wall_s']} s; "
          f"checkpoint in {summary['out']}/checkpoints" + ("; continue with --resume" if summary["step"] < summary["steps"] else ""))
    return 0 if summary["stopped"] != "interrupted" else 130


if __name__ == "__main__":
    sys.exit(main())
