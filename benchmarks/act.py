"""Dual-head ACT speed: training samples per second and inference milliseconds per step.

    python benchmarks/act.py [--configs cpu paper state] [--train-steps 5] [--infer-steps 20] [--threads 1]

Per config (named configs for BoardTilting, random init): training is full optimisation steps
(CVAE, both heads, masked L1 + KL, backward, AdamW) on random inputs of the config's shapes and
batch size, after one warm-up step; samples/s = batch x steps / time (data loading excluded: the
reader's windows/s are in benchmarks/datasets.py). Inference is one eval-mode chunk prediction of
batch 1, which is what the policy runs every 10 Hz step under temporal ensembling; ms/step.
One torch thread by default: on cores shared with other processes, two OpenMP threads spin
against each other and run many times slower (benchmarks/RESULTS.md).
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import torch

from duet_policies.act.configuration import named_config
from duet_policies.act.modeling import DualHeadACT, kl_divergence
from duet_policies.act.processing import masked_l1


# The state track's objects token: Board Tilting's five objects (position and quaternion each).
STATE_OBJECT_DIM = 35


def inputs(cfg, batch: int):
    g = torch.Generator().manual_seed(0)
    images = (torch.randn(batch, cfg.image_history, len(cfg.cameras), 3, cfg.image_size, cfg.image_size, generator=g)
              if cfg.cameras else None)
    pose = torch.randn(batch, cfg.history, cfg.pose_dim, generator=g)
    action_pose = torch.randn(batch, cfg.horizon, cfg.pose_dim, generator=g)
    action_joints = torch.randn(batch, cfg.horizon, cfg.joint_dim, generator=g)
    mask = torch.ones(batch, cfg.horizon, dtype=torch.bool)
    return images, pose, action_pose, action_joints, mask


def bench(name: str, train_steps: int, infer_steps: int) -> dict:
    cfg = named_config(name, "BoardTilting").replace(pretrained_backbone=False)
    if not cfg.cameras:
        cfg = cfg.replace(object_dim=STATE_OBJECT_DIM)
    torch.manual_seed(0)
    model = DualHeadACT(cfg)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    images, pose, action_pose, action_joints, mask = inputs(cfg, cfg.batch_size)
    objects = torch.randn(cfg.batch_size, cfg.object_dim) if cfg.object_dim else None

    def step():
        out = model(images, pose, action_pose, mask, objects=objects)
        loss = (masked_l1(out["pose"], action_pose, mask) + masked_l1(out["joints"], action_joints, mask)
                + cfg.kl_weight * kl_divergence(out["mu"], out["log_var"]))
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
    with torch.no_grad():
        model(*one, objects=one_objects)
        start = time.perf_counter()
        for _ in range(infer_steps):
            model(*one, objects=one_objects)
        infer_s = time.perf_counter() - start
    return {"config": name, "image_size": cfg.image_size if cfg.cameras else 0, "batch": cfg.batch_size, "horizon": cfg.horizon,
            "params_M": round(sum(p.numel() for p in model.parameters()) / 1e6, 1),
            "train_samples_per_s": round(cfg.batch_size * train_steps / train_s, 2),
            "train_s_per_step": round(train_s / train_steps, 3),
            "infer_ms_per_step": round(1000 * infer_s / infer_steps, 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--configs", nargs="+", default=["cpu", "paper", "state"])
    parser.add_argument("--train-steps", type=int, default=5)
    parser.add_argument("--infer-steps", type=int, default=20)
    parser.add_argument("--threads", type=int, default=1, help="torch threads (0: torch's default)")
    parser.add_argument("--json", help="also write the results here")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    device = {"torch": torch.__version__, "threads": torch.get_num_threads(), "cpu": platform.processor() or platform.machine()}
    results = [bench(name, args.train_steps, args.infer_steps) for name in args.configs]
    print(json.dumps({"device": device, "results": results}, indent=2))
    print("\n| config | images | batch | H | params (M) | train samples/s | s/step | inference ms/step |")
    print("|---|---|---|---|---|---|---|---|")
    for r in results:
        images = f"{r['image_size']}^2" if r["image_size"] else "none (state)"
        print(f"| {r['config']} | {images} | {r['batch']} | {r['horizon']} | {r['params_M']} | "
              f"{r['train_samples_per_s']} | {r['train_s_per_step']} | {r['infer_ms_per_step']} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"device": device, "results": results}, f, indent=2)


if __name__ == "__main__":
    main()
