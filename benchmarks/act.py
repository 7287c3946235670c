"""Dual-head ACT speed: training samples per second and inference milliseconds per step.

    python benchmarks/act.py [--configs cpu paper state] [--train-steps 5] [--infer-steps 20] [--threads 1]
                             [--profile-steps 10] [--data DEMOS.hdf5]

Model only, per config (named configs for BoardTilting, random init): training is full
optimisation steps (CVAE, both heads, masked L1 + KL, backward, AdamW as `duet train` builds
it) on random inputs of the config's shapes and batch size, after one warm-up step; samples/s =
batch x steps / time. Inference is one eval-mode chunk prediction of batch 1, which is what the
policy runs every 10 Hz step under temporal ensembling; ms/step.

Profile (`--profile-steps`, 0 to skip): the cpu config's whole training step on real
demonstrations, split into its phases (window reads with their image decoding, collation and
normalisation, the cameras' encoders' forward, the rest of the forward (transformer, heads and
loss), backward, optimiser), beside the same for `cpu-resnet18`: the cpu config
as it was before it got the narrow encoder (a full-width ResNet-18 per camera, 2 CVAE layers,
AdamW's per-tensor update, every history step's images decoded). The two alternate step by step
in one process, so a shared machine slows both alike; the ratio of their end-to-end samples/s is
the speed-up. The demonstrations are `--data` (64 px) or, by default, 3 Board Tilting expert
episodes recorded into a temporary directory first (about 20 s).

One torch thread by default: on cores shared with other processes, two OpenMP threads spin
against each other and run many times slower (benchmarks/RESULTS.md).
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from duet_policies.act.configuration import ACTConfig, named_config
from duet_policies.act.modeling import DualHeadACT, kl_divergence
from duet_policies.act.processing import Normalizer, collate, compute_stats, masked_l1

# The state track's objects token: Board Tilting's five objects (position and quaternion each).
STATE_OBJECT_DIM = 35


def named(name: str) -> tuple[ACTConfig, dict, bool]:
    """(config, AdamW keyword arguments, whether windows decode only the model's image steps) for
    a config name of this benchmark: a named config, or "cpu-resnet18" (see the docstring)."""
    if name == "cpu-resnet18":
        return (named_config("cpu", "BoardTilting").replace(backbone_width=64, n_vae_encoder_layers=2),
                {"foreach": True}, False)
    return named_config(name, "BoardTilting").replace(pretrained_backbone=False), {"fused": True}, True


def inputs(cfg, batch: int):
    g = torch.Generator().manual_seed(0)
    images = (torch.randn(batch, cfg.image_history, len(cfg.cameras), 3, cfg.image_size, cfg.image_size, generator=g)
              if cfg.cameras else None)
    pose = torch.randn(batch, cfg.history, cfg.pose_dim, generator=g)
    action_pose = torch.randn(batch, cfg.horizon, cfg.pose_dim, generator=g)
    action_joints = torch.randn(batch, cfg.horizon, cfg.joint_dim, generator=g)
    mask = torch.ones(batch, cfg.horizon, dtype=torch.bool)
    return images, pose, action_pose, action_joints, mask


def loss_of(cfg, out, batch) -> torch.Tensor:
    mask = batch["action_mask"]
    return (masked_l1(out["pose"], batch["action_pose"], mask) + masked_l1(out["joints"], batch["action_joints"], mask)
            + cfg.kl_weight * kl_divergence(out["mu"], out["log_var"]))


def build(cfg, optimizer: dict):
    torch.manual_seed(0)
    model = DualHeadACT(cfg)
    return model, torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay, **optimizer)


def bench(name: str, train_steps: int, infer_steps: int) -> dict:
    cfg, optimizer, _ = named(name)
    if not cfg.cameras:
        cfg = cfg.replace(object_dim=STATE_OBJECT_DIM)
    model, opt = build(cfg, optimizer)
    images, pose, action_pose, action_joints, mask = inputs(cfg, cfg.batch_size)
    objects = torch.randn(cfg.batch_size, cfg.object_dim) if cfg.object_dim else None
    proprio = torch.randn(cfg.batch_size, cfg.proprio_dim) if cfg.proprio_dim else None
    batch = {"action_pose": action_pose, "action_joints": action_joints, "action_mask": mask}

    def step():
        loss = loss_of(cfg, model(images, pose, action_pose, mask, objects=objects, proprio=proprio), batch)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    model.train()
    step()
    start = time.perf_counter()
    for _ in range(train_steps):
        step()
    train_s = time.perf_counter() - start
    model.eval()
    one = [None if t is None else t[:1] for t in (images, pose)]
    one_objects = None if objects is None else objects[:1]
    one_proprio = None if proprio is None else proprio[:1]
    with torch.no_grad():
        model(*one, objects=one_objects, proprio=one_proprio)
        start = time.perf_counter()
        for _ in range(infer_steps):
            model(*one, objects=one_objects, proprio=one_proprio)
        infer_s = time.perf_counter() - start
    return {"config": name, "image_size": cfg.image_size if cfg.cameras else 0, "batch": cfg.batch_size, "horizon": cfg.horizon,
            "params_M": round(sum(p.numel() for p in model.parameters()) / 1e6, 1),
            "train_samples_per_s": round(cfg.batch_size * train_steps / train_s, 2),
            "train_s_per_step": round(train_s / train_steps, 3),
            "infer_ms_per_step": round(1000 * infer_s / infer_steps, 1)}


PHASES = ("data", "collate", "encoder_forward", "rest_forward", "backward", "optimizer")


class Profiled:
    """One config's training step on real windows, as `duet train` runs it, timed per phase."""

    def __init__(self, name: str, dataset):
        self.name = name
        cfg, optimizer, latest_only = named(name)
        self.cfg = cfg.replace(joint_dim=int(dataset.episode(0)["action/joints"].shape[1]))
        self.images = self.cfg.image_history if latest_only else True
        self.dataset = dataset
        self.normalizer = Normalizer(compute_stats([dataset], self.cfg.std_floor), "robot")
        self.model, self.opt = build(self.cfg, optimizer)
        self.model.train()
        self.rng = np.random.default_rng(0)
        self.seconds = dict.fromkeys(PHASES, 0.0)
        self.steps = 0
        # The cameras' encoders' forward time, taken out of the forward phase by hooks.
        self._encoders, self._started = 0.0, 0.0
        for backbone in self.model.backbones:
            backbone.register_forward_pre_hook(self._encoder_starts)
            backbone.register_forward_hook(self._encoder_ends)

    def _encoder_starts(self, module, args) -> None:
        self._started = time.perf_counter()

    def _encoder_ends(self, module, args, output) -> None:
        self._encoders += time.perf_counter() - self._started

    def step(self, timed: bool = True) -> None:
        cfg, clock = self.cfg, [time.perf_counter()]

        def lap():
            clock.append(time.perf_counter())

        windows = [self.dataset.sample_window(self.rng, cfg.history, cfg.horizon, images=self.images)
                   for _ in range(cfg.batch_size)]
        lap()
        batch = collate(windows, cfg, self.normalizer)
        lap()
        out = self.model(batch["images"], batch["pose"], batch["action_pose"], batch["action_mask"])
        loss = loss_of(cfg, out, batch)
        lap()
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.model.parameters(), cfg.grad_clip)
        lap()
        self.opt.step()
        lap()
        if timed:
            phases = [p for p in PHASES if p != "encoder_forward"]
            for phase, a, b in zip(phases, clock, clock[1:]):
                self.seconds[phase] += b - a
            self.seconds["encoder_forward"] += self._encoders
            self.seconds["rest_forward"] -= self._encoders
            self.steps += 1
        self._encoders = 0.0

    def result(self) -> dict:
        total = sum(self.seconds.values())
        return {"config": self.name, "steps": self.steps, "batch": self.cfg.batch_size,
                "params_M": round(sum(p.numel() for p in self.model.parameters()) / 1e6, 1),
                "samples_per_s": round(self.cfg.batch_size * self.steps / total, 2),
                "s_per_step": round(total / self.steps, 3),
                "phase_s_per_step": {k: round(v / self.steps, 4) for k, v in self.seconds.items()}}


def record_demos(out: Path) -> Path:
    from duet_envs.constants import ROBOT_DEMO_SEED
    from duet_envs.datasets.record import record

    path = out / "bt3_64px.hdf5"
    record("BoardTilting", 3, ROBOT_DEMO_SEED, path, image_size=64, progress=False)
    return path


def profile(steps: int, data: str | None) -> list[dict]:
    from duet_envs.datasets import DemoDataset

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(data) if data else record_demos(Path(tmp))
        dataset = DemoDataset(path)
        try:
            runs = [Profiled(name, dataset) for name in ("cpu", "cpu-resnet18")]
            for run in runs:
                run.step(timed=False)  # warm-up
            for _ in range(steps):
                for run in runs:
                    run.step()
            return [run.result() for run in runs]
        finally:
            dataset.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--configs", nargs="+", default=["cpu", "paper", "state"])
    parser.add_argument("--train-steps", type=int, default=5)
    parser.add_argument("--infer-steps", type=int, default=20)
    parser.add_argument("--profile-steps", type=int, default=10, help="steps of each profiled config (0: no profile)")
    parser.add_argument("--data", help="64 px demonstrations for the profile (default: record 3 episodes)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (0: torch's default)")
    parser.add_argument("--json", help="also write the results here")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    device = {"torch": torch.__version__, "threads": torch.get_num_threads(), "cpu": platform.processor() or platform.machine()}
    results = [bench(name, args.train_steps, args.infer_steps) for name in args.configs]
    profiled = profile(args.profile_steps, args.data) if args.profile_steps > 0 else []
    print(json.dumps({"device": device, "results": results, "profile": profiled}, indent=2))
    print("\n| config | images | batch | H | params (M) | train samples/s | s/step | inference ms/step |")
    print("|---|---|---|---|---|---|---|---|")
    for r in results:
        images = f"{r['image_size']}^2" if r["image_size"] else "none (state)"
        print(f"| {r['config']} | {images} | {r['batch']} | {r['horizon']} | {r['params_M']} | "
              f"{r['train_samples_per_s']} | {r['train_s_per_step']} | {r['infer_ms_per_step']} |")
    if profiled:
        print("\nWhole training steps on demonstrations (s per step by phase):\n")
        print("| config | params (M) | " + " | ".join(PHASES) + " | s/step | samples/s |")
        print("|---|---|" + "---|" * len(PHASES) + "---|---|")
        for r in profiled:
            print(f"| {r['config']} | {r['params_M']} | " + " | ".join(f"{r['phase_s_per_step'][k]:.3f}" for k in PHASES)
                  + f" | {r['s_per_step']} | {r['samples_per_s']} |")
        print(f"\ncpu vs cpu-resnet18: {profiled[0]['samples_per_s'] / profiled[1]['samples_per_s']:.2f}x the samples/s "
              f"({args.profile_steps} steps each, alternating)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"device": device, "results": results, "profile": profiled}, f, indent=2)


if __name__ == "__main__":
    main()
