"""Evaluate a lerobot checkpoint on the benchmark: `duet eval --policy lerobot:PATH`.

Any policy trained with lerobot's own trainer (ACT, Diffusion Policy, ...) on a dataset written by
`duet demos export` (duet_policies.lerobot_export) is loaded with lerobot's own machinery: its config
and weights with `PreTrainedConfig.from_pretrained` / `<Policy>.from_pretrained`, its
normalisation with the pre/post-processor pipelines saved beside the weights
(`make_pre_post_processors(..., pretrained_path=...)`), and the env's observation is turned into
lerobot's batch with lerobot's own `preprocess_observation`, the function `lerobot-eval` uses.

Like the exporter, this needs lerobot 0.6 (`pip install 'duet-envs[lerobot]'`, Python >= 3.12), which
pins torch < 2.12, so it usually lives in an environment of its own; duet_envs reaches this module
through an import string only and never imports torch.

## Training

    duet demos record --task BoardTilting --episodes 50 --out demos/board.hdf5 --image-size 96
    duet demos export demos/board.hdf5 --format lerobot --out lerobot/board
    lerobot-train --dataset.repo_id=duet/boardtilting --dataset.root=lerobot/board \\
        --dataset.video_backend=pyav --policy.type=act --policy.push_to_hub=false \\
        --wandb.enable=false --output_dir=outputs/act_board --steps=100000 --batch_size=8
    duet eval --task BoardTilting --policy lerobot:outputs/act_board --episodes 50

(`--dataset.repo_id` is the exporter's default, `duet/<task in lower case>`; `pyav` decodes the
export's videos where torchcodec finds no FFmpeg libraries, and with `--images` on the export the
frames are PNGs and the backend does not matter. lerobot's own `lerobot-eval` runs the same
checkpoint through the env plugin in policies/lerobot_env_duet.) PATH may be the
training's `--output_dir` (its `checkpoints/last` is used), one checkpoint (`checkpoints/000100`)
or its `pretrained_model` directory.

## The mapping (the exporter's, inverted)

| lerobot feature | shape, dtype | from the env's observation (`DuetEnv`, `obs_mode="rgb"`) |
|---|---|---|
| `observation.images.g1` | (1, 3, H, W) float32 in [0, 1] | `g1_rgb` (H, W, 3) uint8, / 255, channels first |
| `observation.images.vega1` | (1, 3, H, W) float32 in [0, 1] | `vega1_rgb` (H, W, 3) uint8, / 255, channels first |
| `observation.state` | (1, 41) float32 | `g1_qpos`, `g1_grasp`, `vega1_qpos`, `vega1_grasp` concatenated (duet_policies.lerobot_export.state_vector) |
| `observation.pose` | (1, 57) float32 | `pose`, the paper's 57-number pose (float64 in the env) |
| `task` | one string | the task's description (duet_policies.lerobot_export.task_text) |
| `action` (output) | (1, 44) float32 | the env's action (docs/action.md), float64 (44,) |

This is exactly what lerobot's dataset loader gives the trainer for an exported frame: the
exporter stores the env's uint8 frames and the float32 state and pose, and lerobot decodes frames to float32
in [0, 1], channels first. (Frames stored as video come back through the codec, so the trainer
saw slightly compressed images; the env gives the rendered ones.) The env is built with the
image size found in the checkpoint's features (`env_kwargs`), and with `obs_mode="pose"` for a
policy without cameras. A checkpoint whose dataset (its train_config's `dataset.root`) is still on
disk also has its action names checked against the env's action layout. Checkpoints trained
with a `rename_map` are handled by the rename step saved in their pre-processor.

`reset(env=, seed=)` empties the lerobot policy's queues (`policy.reset()`, its action chunk and
observation history) and seeds torch's global generator with the episode's seed (the sampling of
Diffusion Policy, say, draws from it), so the same seed gives the same actions bit for bit on the
same machine and device.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from duet_envs.constants import POSE_SIZE
from duet_envs.registration import canonical_task_name

#: The dataset keys the exporter writes, and where they come from in the env's observation.
IMAGE_KEYS = {"observation.images.g1": "g1_rgb", "observation.images.vega1": "vega1_rgb"}
STATE_KEY = "observation.state"
POSE_KEY = "observation.pose"
STATE_SIZE = 41  # both robots' joint positions and hand closures (duet_policies.lerobot_export.state_names)
ACTION_KEY = "action"


def _import_lerobot():
    try:
        import torch
        from lerobot.configs.policies import PreTrainedConfig
        from lerobot.configs.types import FeatureType
        from lerobot.envs.utils import preprocess_observation
        from lerobot.policies.factory import get_policy_class, make_pre_post_processors
    except ImportError as err:
        raise ImportError(
            f"lerobot:PATH policies need lerobot ({err}): pip install 'duet-envs[lerobot]' in an environment of "
            "its own (lerobot 0.6 needs Python >= 3.12 and pins torch < 2.12), and run `duet eval` from there") from err
    return torch, PreTrainedConfig, FeatureType, preprocess_observation, get_policy_class, make_pre_post_processors


def find_pretrained_dir(path: str | Path) -> Path:
    """The `pretrained_model` directory that `path` names: itself, `path/pretrained_model`, or a
    training output's `path/checkpoints/last/pretrained_model`."""
    path = Path(path).expanduser()
    if not path.exists():
        raise FileNotFoundError(f"lerobot checkpoint {str(path)!r} does not exist")
    if not path.is_dir():
        raise ValueError(f"lerobot checkpoint {str(path)!r} is not a directory; give lerobot-train's --output_dir, "
                         "a checkpoint under its checkpoints/, or that checkpoint's pretrained_model/")
    for candidate in (path, path / "pretrained_model", path / "checkpoints" / "last" / "pretrained_model"):
        if (candidate / "config.json").is_file():
            break
    else:
        raise ValueError(f"{str(path)!r} is not a lerobot checkpoint: no config.json in it, in its pretrained_model/, "
                         "or in checkpoints/last/pretrained_model/")
    missing = [name for name in ("model.safetensors", "policy_preprocessor.json", "policy_postprocessor.json")
               if not (candidate / name).is_file()]
    if missing:
        raise ValueError(f"{str(candidate)!r} is not a complete lerobot checkpoint: {', '.join(missing)} missing "
                         "(checkpoints of lerobot < 0.4 have no processor files)")
    try:
        config = json.loads((candidate / "config.json").read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"{str(candidate / 'config.json')!r} is not a readable lerobot policy config: {err}") from err
    if not isinstance(config, dict) or "type" not in config:
        raise ValueError(f"{str(candidate / 'config.json')!r} is not a lerobot policy config (no policy 'type')")
    return candidate


def _action_layouts():
    from duet_envs.action import ActionLayout
    from duet_envs.robots import ROBOTS

    return {mode: ActionLayout.from_robots(ROBOTS.values(), mode) for mode in ("joint", "ee")}


def _dataset_action_names(pretrained: Path) -> list[str] | None:
    """The action names of the dataset the checkpoint was trained on, where it is still on disk."""
    try:
        train = json.loads((pretrained / "train_config.json").read_text())
        root = (train.get("dataset") or {}).get("root")
        if not root:
            return None
        info = json.loads((Path(root) / "meta" / "info.json").read_text())
        return list(info["features"][ACTION_KEY]["names"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None  # the dataset is elsewhere (or from the Hub): the shapes are all we can check


def _trained_on_tasks(pretrained: Path) -> tuple[set[str], str] | None:
    """The task descriptions of the checkpoint's training dataset, and where they were read:
    its meta/tasks.parquet where the dataset is still on disk, else the exporter's default
    repo_id (`duet/<task in lower case>`) in its train_config; None where neither tells."""
    from duet_policies.lerobot_export import TASK_TEXT

    try:
        dataset = json.loads((pretrained / "train_config.json").read_text()).get("dataset") or {}
    except (OSError, ValueError, AttributeError):
        return None
    root = dataset.get("root")
    if root and (Path(root) / "meta" / "tasks.parquet").is_file():
        try:
            import pandas as pd

            tasks = pd.read_parquet(Path(root) / "meta" / "tasks.parquet")
            return {str(t) for t in tasks.index}, f"{root}/meta/tasks.parquet"
        except (OSError, ValueError, ImportError):
            pass
    repo_id = str(dataset.get("repo_id") or "")
    if repo_id.startswith("duet/"):
        texts = {text for task, text in TASK_TEXT.items() if task.lower() == repo_id[len("duet/"):]}
        if texts:
            return texts, f"its train_config's dataset.repo_id {repo_id!r}"
    return None


class LeRobotPolicy:
    """A lerobot policy checkpoint as a duet-envs centralised policy (see the module docstring)."""

    def __init__(self, task: str, path: str | Path, device: str | None = None, threads: int | None = None):
        (self._torch, PreTrainedConfig, FeatureType, self._preprocess_observation, get_policy_class,
         make_pre_post_processors) = _import_lerobot()
        from duet_policies.lerobot_export import task_text

        self.task = canonical_task_name(task)
        self.task_text = task_text(self.task)
        self.path = find_pretrained_dir(path)
        cfg = PreTrainedConfig.from_pretrained(self.path)
        if getattr(cfg, "use_peft", False):
            raise ValueError(f"{str(self.path)!r} is a PEFT adapter; this loader reads full lerobot checkpoints only")
        if device is None:
            device = cfg.device or "cpu"
        if device.startswith("cuda") and not self._torch.cuda.is_available():
            device = "cpu"  # trained on a GPU, evaluated on a machine without one
        cfg.device = device
        if device == "cpu":
            # torch's intra-op threads are process-wide. One by default: the evaluator runs episodes
            # in parallel processes, and when the cores are busy with those, a small policy's
            # per-step inference with several threads is many times slower than with one.
            # OMP_NUM_THREADS overrides it.
            threads = threads or int(os.environ.get("OMP_NUM_THREADS") or 1)
            self._torch.set_num_threads(threads)
        # The backbone's weights are in the checkpoint; its ImageNet initialisation would only be
        # downloaded (ACT's default) to be overwritten.
        if hasattr(cfg, "pretrained_backbone_weights"):
            cfg.pretrained_backbone_weights = None

        preprocessor, postprocessor = make_pre_post_processors(
            cfg, pretrained_path=str(self.path), preprocessor_overrides={"device_processor": {"device": device}},
            postprocessor_overrides={"device_processor": {"device": "cpu"}})
        rename = {}
        for step in preprocessor.steps:
            rename.update(getattr(step, "rename_map", None) or {})
        self._needs, self.env_kwargs = self._check_features(cfg, FeatureType, rename)

        policy_cls = get_policy_class(cfg.type)
        self.policy = policy_cls.from_pretrained(str(self.path), config=cfg)
        self.policy.eval()
        self.config = cfg
        self.preprocessor, self.postprocessor = preprocessor, postprocessor

    def _check_features(self, cfg, FeatureType, rename: dict[str, str]):
        """The env observation keys the policy needs, and the env it needs; or a ValueError naming
        each feature that does not match what the exporter writes for this task's env."""
        to_dataset = {new: old for old, new in rename.items()}
        where = f"lerobot checkpoint {str(self.path)!r}"
        problems, needs, sizes = [], {}, set()
        for key, feature in (cfg.input_features or {}).items():
            source = to_dataset.get(key, key)
            shape = tuple(feature.shape)
            if source in IMAGE_KEYS:
                if feature.type is not FeatureType.VISUAL or len(shape) != 3 or shape[0] != 3:
                    problems.append(f"{key}: expected a VISUAL (3, H, W) feature, got {feature.type.name} {shape}")
                else:
                    needs[source] = IMAGE_KEYS[source]
                    sizes.add(shape[1:])
            elif source == STATE_KEY:
                if shape != (STATE_SIZE,):
                    problems.append(f"{key}: expected the robots' {STATE_SIZE} joint positions and hand closures, "
                                    f"got shape {shape}")
                else:
                    needs[source] = "state"
            elif source == POSE_KEY:
                if shape != (POSE_SIZE,):
                    problems.append(f"{key}: expected the {POSE_SIZE}-number pose, got shape {shape}")
                else:
                    needs[source] = "pose"
            else:
                problems.append(f"{key}: not a feature of the exported datasets "
                                f"(they have {sorted([*IMAGE_KEYS, STATE_KEY, POSE_KEY])})")
        if len(sizes) > 1:
            problems.append(f"the cameras have different sizes {sorted(sizes)}; the env renders both at one size")
        layouts = _action_layouts()
        out = (cfg.output_features or {}).get(ACTION_KEY)
        control_mode = None
        if out is None:
            problems.append(f"no '{ACTION_KEY}' output feature")
        else:
            by_size = {layout.size: mode for mode, layout in layouts.items()}
            shape = tuple(out.shape)
            control_mode = by_size.get(shape[0]) if len(shape) == 1 else None
            if control_mode is None:
                problems.append(f"{ACTION_KEY}: shape {tuple(out.shape)} is not {self.task}'s action "
                                f"({layouts['joint'].size} joint targets, docs/action.md)")
        names = _dataset_action_names(self.path)
        if control_mode is not None and names is not None and names != layouts[control_mode].names:
            expected = layouts[control_mode].names
            first = next((i for i, (a, b) in enumerate(zip(names, expected)) if a != b), min(len(names), len(expected)))
            problems.append(f"{ACTION_KEY}: the training dataset's action names differ from the env's action layout "
                            f"from index {first} on (docs/action.md)")
        trained = _trained_on_tasks(self.path)
        if trained is not None:
            from duet_policies.lerobot_export import text_tasks

            texts, source = trained
            known = text_tasks()
            others = sorted(known[t] for t in texts if t in known)
            if others and self.task_text not in texts:
                problems.append(f"it was trained on {', '.join(others)} demonstrations ({source}), not {self.task}'s")
        if problems:
            raise ValueError(f"{where} does not match the {self.task} env: " + "; ".join(problems))
        env_kwargs: dict[str, Any] = {"obs_mode": "rgb" if sizes else "pose"}
        if sizes:
            height, width = next(iter(sizes))
            env_kwargs["image_size"] = height if height == width else (height, width)
        if control_mode != "joint":
            env_kwargs["control_mode"] = control_mode
        return needs, env_kwargs

    def reset(self, *, env, seed: int | None) -> None:
        self.policy.reset()
        if seed is not None:
            self._torch.manual_seed(int(seed))  # all devices' generators

    def __call__(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        from duet_policies.lerobot_export import STATE_PARTS, state_vector

        wanted = [k for obs_key in self._needs.values() for k in (STATE_PARTS if obs_key == "state" else [obs_key])]
        missing = [obs_key for obs_key in wanted if obs_key not in observation]
        if missing:
            raise ValueError(f"the lerobot policy needs {missing} in the observation; build the env with "
                             f"{self.env_kwargs} (the policy's env_kwargs)")
        pixels, raw, extra = {}, {}, {}
        for dataset_key, obs_key in self._needs.items():
            value = state_vector(observation) if obs_key == "state" else np.asarray(observation[obs_key])
            if dataset_key in IMAGE_KEYS:
                expected = (*self.config.input_features[self._policy_key(dataset_key)].shape[1:], 3)
                if value.shape != expected or value.dtype != np.uint8:
                    raise ValueError(f"{obs_key}: expected a {expected} uint8 image, got {value.shape} {value.dtype}")
                pixels[dataset_key[len("observation.images."):]] = value
            elif dataset_key == STATE_KEY:
                if value.shape != (STATE_SIZE,):
                    raise ValueError(f"the robots' state: expected shape ({STATE_SIZE},), got {value.shape}")
                raw["agent_pos"] = value  # lerobot's env convention: becomes observation.state
            else:
                if value.shape != (POSE_SIZE,):
                    raise ValueError(f"{obs_key}: expected shape ({POSE_SIZE},), got {value.shape}")
                extra[POSE_KEY] = value
        if pixels:
            raw["pixels"] = pixels
        batch = self._preprocess_observation(raw)  # lerobot's env -> policy conversion (lerobot-eval's)
        for key, value in extra.items():  # a feature lerobot's env conversion has no slot for
            batch[key] = self._torch.from_numpy(np.asarray(value, np.float32))[None]
        batch["task"] = [self.task_text]
        batch = self.preprocessor(batch)
        with self._torch.inference_mode():
            action = self.policy.select_action(batch)
        action = self.postprocessor(action)
        action = action.detach().to("cpu").numpy().astype(np.float64).reshape(-1)
        if not np.all(np.isfinite(action)):
            raise ValueError(f"the lerobot policy at {str(self.path)!r} produced a non-finite action")
        return action

    def _policy_key(self, dataset_key: str) -> str:
        for step in self.preprocessor.steps:
            mapped = (getattr(step, "rename_map", None) or {}).get(dataset_key)
            if mapped:
                return mapped
        return dataset_key


def make_policy(task: str, path: str | Path, device: str | None = None, threads: int | None = None) -> LeRobotPolicy:
    """`duet eval --policy lerobot:PATH`: the lerobot checkpoint at `path`, for `task`.

    device: "cpu", "cuda", ...; default the checkpoint's device, or the CPU where it has none.
    threads: torch's intra-op threads on the CPU (process-wide); default OMP_NUM_THREADS, else 1."""
    return LeRobotPolicy(task, path, device=device, threads=threads)
