"""PPO from Stable-Baselines3 on the centralised env: one policy acting for both robots.

    python benchmarks/rl/sb3_ppo.py --task TrashCollection --out runs/rl/ppo_trash [--steps 2000000]
        [--max-hours 2] [--n-envs 8] [--seed 0] [--control-mode joint_delta] [--val-every 50000] [--resume]
    duet eval --task TrashCollection --policy sb3:runs/rl/ppo_trash/best --episodes 50 --seed 100000

The env (benchmarks/rl/common.py): state observations flattened, the dense reward, normalised
actions. `--n-envs` copies step in this process (SB3's DummyVecEnv; `--subproc` puts each in a
process of its own, for machines with cores to spare), each wrapped in SB3's Monitor, and SB3's
VecNormalize normalises observations and rewards (its running statistics are saved beside the
model, since the policy acts on normalised observations). Copy i's first reset has seed
RL_TRAIN_SEED + 1000 x --seed + i (duet_envs.constants' seed ranges; after the k-th resume,
+ k x --n-envs), PPO's own generators --seed.

Hyperparameters are SB3's defaults for continuous control except: 2048 samples per update
(n_steps = 2048 / n_envs), minibatches of 256, a 256 x 256 MLP for the actor and the critic,
an initial action standard deviation of e^-2.5 by default (`--log-std-init`; 0.08 of the
[-1, 1] range. In the delta modes the noise integrates into the joint targets over an episode,
so wide early noise loosens grasps and drifts arms until most of the dense reward is lost before
anything is learnt; benchmarks/RESULTS.md measures it), and the Gaussian's
initial mean at the env's hold action (grasps as they are at reset, base still; SB3's 0 would
be half-closed hands; `--no-init-hold` for SB3's).

Stops at `--steps` env steps or after `--max-hours` of wall time, whichever comes first (the
default `--steps` is meant to be out of reach, so `--max-hours` ends a run), prints which, and
saves every `--save-every` env steps: `--resume` continues from the last save (model, optimiser,
normalisation statistics, learning curve). The run directory is described in
benchmarks/rl/common.py; the checkpoint is `model.zip` with `vecnormalize.npz`.

Checkpoint selection, as `duet train --val-every` does for ACT: every `--val-every` env steps, and
at the end, the policy as it is (deterministic actions, the statistics of that moment) plays
`--val-episodes` episodes on the validation seeds (VALIDATION_SEED + i, the same every time) and
its mean dense return goes into `validation.csv` and curve.png. The best so far is kept whole in
`OUT/best/` (its own run.json names the validation score), a run directory of its own, so that
`sb3:OUT/best` is the selected policy for `duet eval` and benchmarks/rl/evaluate.py; test it on
TEST_SEED, which neither training nor selection has seen.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))  # benchmarks.rl

import numpy as np  # noqa: E402

import duet_envs  # noqa: E402
from benchmarks.rl.common import (  # noqa: E402
    Curve, Selection, WallClock, STEPS_HELP, UNBOUNDED_STEPS, dense_returns, env_kwargs, make_env,
    stop_reason, threads, write_run)
from duet_envs.constants import RL_TRAIN_SEED, VALIDATION_SEED  # noqa: E402
from duet_envs.io import atomic_path  # noqa: E402
from duet_envs.provenance import provenance  # noqa: E402
from duet_policies.rl import SB3Actor  # noqa: E402

HYPERPARAMETERS = {"batch_size": 256, "n_epochs": 10, "learning_rate": 3e-4, "gamma": 0.99, "gae_lambda": 0.95,
                   "clip_range": 0.2, "ent_coef": 0.0, "samples_per_update": 2048,
                   "policy_kwargs": {"net_arch": {"pi": [256, 256], "vf": [256, 256]}, "log_std_init": -2.5}}


def save_vecnormalize(path: Path, venv) -> None:
    """VecNormalize's running statistics as plain arrays (no pickle): what the policy adapter
    (duet_policies.rl) needs to normalise observations, and what a resumed run continues."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez(f, obs_mean=venv.obs_rms.mean, obs_var=venv.obs_rms.var, obs_count=venv.obs_rms.count,
                 ret_mean=venv.ret_rms.mean, ret_var=venv.ret_rms.var, ret_count=venv.ret_rms.count,
                 clip_obs=venv.clip_obs, epsilon=venv.epsilon)


def load_vecnormalize(path: Path, venv) -> None:
    with np.load(path) as z:
        venv.obs_rms.mean, venv.obs_rms.var, venv.obs_rms.count = z["obs_mean"], z["obs_var"], float(z["obs_count"])
        venv.ret_rms.mean, venv.ret_rms.var, venv.ret_rms.count = z["ret_mean"], z["ret_var"], float(z["ret_count"])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", default="TrashCollection")
    p.add_argument("--out", required=True, type=Path, help="run directory")
    p.add_argument("--steps", type=int, default=UNBOUNDED_STEPS, help=STEPS_HELP)
    p.add_argument("--max-hours", type=float, default=2.0, help="wall-time budget of the whole run, resumes included")
    p.add_argument("--n-envs", type=int, default=8)
    p.add_argument("--subproc", action="store_true", help="one process per env copy (SB3's SubprocVecEnv)")
    p.add_argument("--seed", type=int, default=0, help="training seed")
    p.add_argument("--control-mode", default="joint_delta")
    p.add_argument("--save-every", type=int, default=50_000, help="env steps between checkpoints")
    p.add_argument("--val-every", type=int, default=50_000,
                   help="env steps between validation scorings of the policy; the best is kept in OUT/best (0: none)")
    p.add_argument("--val-episodes", type=int, default=10, help="validation episodes per scoring")
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--no-init-hold", dest="init_hold", action="store_false",
                   help="start the policy's mean at 0 (SB3's default) instead of at the hold action")
    p.add_argument("--log-std-init", type=float, default=HYPERPARAMETERS["policy_kwargs"]["log_std_init"],
                   help="initial log standard deviation of the Gaussian policy, in normalised action units "
                        "(in the delta modes the noise integrates into the joint targets over an episode)")
    p.add_argument("--learning-rate", type=float, default=HYPERPARAMETERS["learning_rate"],
                   help="Adam's step size (constant)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    args = p.parse_args(argv)
    if args.steps < 1 or args.n_envs < 1 or args.save_every < 1 or args.max_hours <= 0:
        p.error("--steps, --n-envs, --save-every and --max-hours must be positive")
    if args.val_every < 0 or (args.val_every and args.val_episodes < 2):
        p.error("--val-every must be 0 (no validation) or positive, with --val-episodes at least 2")
    if HYPERPARAMETERS["samples_per_update"] % args.n_envs:
        p.error(f"--n-envs must divide {HYPERPARAMETERS['samples_per_update']} (the samples per update)")
    task = duet_envs.canonical_task_name(args.task)
    kwargs = env_kwargs(args.control_mode)

    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

    threads(args.threads)
    out: Path = args.out
    meta_path = out / "run.json"
    done_before, wall_before, starts = 0, 0.0, 0
    init_hold = args.init_hold
    if meta_path.exists() and not args.resume:
        p.error(f"{out} already holds a run; pass --resume to continue it, or choose another --out")
    if args.resume:
        if not meta_path.exists():
            p.error(f"--resume: {out} holds no run (no run.json)")
        meta = json.loads(meta_path.read_text())
        if (meta["task"], meta["env_kwargs"], meta["seed"], meta["n_envs"]) != (task, kwargs, args.seed, args.n_envs):
            p.error(f"--resume: {out} was run with task {meta['task']}, env {meta['env_kwargs']}, seed {meta['seed']}, "
                    f"{meta['n_envs']} envs; the command line differs")
        done_before, wall_before, starts = int(meta["env_steps"]), float(meta["wall_s"]), int(meta["starts"])
        init_hold = meta["hyperparameters"].get("initial_mean", "zero") == "hold"
        args.log_std_init = meta["hyperparameters"]["policy_kwargs"]["log_std_init"]  # the saved model holds its own
        args.learning_rate = meta["hyperparameters"]["learning_rate"]

    # A resumed run's copies start from scenes of their own, not the first start's again.
    seed0 = RL_TRAIN_SEED + 1000 * args.seed + args.n_envs * starts
    venv = make_vec_env(lambda: make_env(task, kwargs), n_envs=args.n_envs, seed=seed0,
                        vec_env_cls=SubprocVecEnv if args.subproc else DummyVecEnv)
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=HYPERPARAMETERS["gamma"])
    probe = duet_envs.make(task, **kwargs)
    fingerprint, milestones = probe.fingerprint, [m.name for m in probe.task.milestones]
    probe.reset(seed=seed0)
    hold = probe.hold_action()
    probe.close()
    hyperparameters = {**HYPERPARAMETERS, "learning_rate": args.learning_rate,
                       "policy_kwargs": {**HYPERPARAMETERS["policy_kwargs"], "log_std_init": args.log_std_init}}
    ppo_kwargs = {k: v for k, v in hyperparameters.items() if k != "samples_per_update"}
    if args.resume:
        model = PPO.load(out / "model.zip", env=venv, device="cpu")
        load_vecnormalize(out / "vecnormalize.npz", venv)
    else:
        model = PPO("MlpPolicy", venv, n_steps=HYPERPARAMETERS["samples_per_update"] // args.n_envs, seed=args.seed,
                    device="cpu", verbose=0, **ppo_kwargs)
        if args.init_hold:
            # The Gaussian's mean starts at the hold action: no joint change, the hands as they are
            # at reset (Vega1 grips the bin in Trash Collection), base still. SB3's mean at 0 is a
            # half-closed grasp in the normalised modes, which drops what a hand holds.
            import torch

            with torch.no_grad():
                model.policy.action_net.bias.copy_(torch.as_tensor(hold, dtype=torch.float32))
    curve = Curve(out / "curve.csv", milestones)
    curve.load(done_before)
    selection = Selection(out, milestones, done_before, args.resume)
    clock = WallClock(wall_before)
    title = f"SB3 PPO, {task}, {kwargs['control_mode']}, seed {args.seed}"

    def run_meta(steps: int) -> dict:
        return {"library": "stable-baselines3", "algorithm": "PPO", "task": task, "env_kwargs": kwargs,
                "fingerprint": fingerprint, "obs_size": int(venv.observation_space.shape[0]),
                "action_size": int(venv.action_space.shape[0]), "seed": args.seed, "n_envs": args.n_envs,
                "starts": starts + 1, "first_reset_seeds": [seed0, seed0 + args.n_envs - 1],
                "hyperparameters": {**hyperparameters, "initial_mean": "hold" if init_hold else "zero"},
                "validation_protocol": {"every": args.val_every, "episodes": args.val_episodes,
                                        "first_seed": VALIDATION_SEED},
                "env_steps": steps, "wall_s": round(clock(), 1),
                "env_steps_per_s": round((steps - done_before) / max(clock() - wall_before, 1e-9), 1),
                "episodes": len(curve.rows), "best": selection.best, "provenance": provenance()}

    def save_checkpoint(directory: Path, meta: dict) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        with atomic_path(directory / "model.zip") as tmp:
            model.save(str(tmp))  # SB3 appends .zip to a path without it: give it the temporary name as is
            if not tmp.exists() and Path(str(tmp) + ".zip").exists():
                os.replace(str(tmp) + ".zip", tmp)
        save_vecnormalize(directory / "vecnormalize.npz", venv)
        write_run(directory, meta)  # last: a directory with run.json holds a whole checkpoint

    def validate() -> None:
        """Score the policy as it is now on the validation seeds (the same ones every time, so
        checkpoints are compared on the same scenes); keep it in OUT/best if it is the best yet."""
        steps = int(model.num_timesteps)
        actor = SB3Actor(model, venv.obs_rms.mean.copy(), venv.obs_rms.var.copy(), venv.clip_obs, venv.epsilon,
                         venv.observation_space.shape[0], out)
        row, is_best = selection.add(steps, clock(), dense_returns(task, actor, kwargs, args.val_episodes,
                                                                   VALIDATION_SEED))
        if is_best:
            save_checkpoint(out / "best", {**run_meta(steps), "validation": row, "selected_from": str(out)})

    saved_at = -1  # env steps at this process's last save

    def save() -> None:
        nonlocal saved_at
        steps = saved_at = int(model.num_timesteps)
        save_checkpoint(out, run_meta(steps))
        curve.write(title, selection.rows)
        print(f"{steps} env steps, {clock():.0f} s, {len(curve.rows)} episodes; last 20 returns "
              f"{np.mean([r['episode_return'] for r in curve.rows[-20:]]) if curve.rows else float('nan'):.1f}",
              flush=True)

    class Progress(BaseCallback):
        def __init__(self):
            super().__init__()
            self.next_save = (done_before // args.save_every + 1) * args.save_every
            self.next_val = (done_before // args.val_every + 1) * args.val_every if args.val_every else None

        def _on_step(self) -> bool:
            for info, done in zip(self.locals["infos"], self.locals["dones"]):
                if done and "episode" in info:
                    curve.add(self.num_timesteps, clock(), float(info["episode"]["r"]), info)
            if self.next_val is not None and self.num_timesteps >= self.next_val:
                validate()
                self.next_val += args.val_every
            if self.num_timesteps >= self.next_save:
                save()
                self.next_save += args.save_every
            return clock() < args.max_hours * 3600

    out.mkdir(parents=True, exist_ok=True)
    remaining = args.steps - done_before
    if remaining > 0 and clock() < args.max_hours * 3600:
        model.learn(total_timesteps=remaining, callback=Progress(), reset_num_timesteps=not args.resume)
    final_validation = bool(args.val_every) and selection.due_at_end(model.num_timesteps)
    if final_validation:
        validate()  # the final policy competes too
    if final_validation or saved_at != model.num_timesteps:
        save()  # the last state, and the last validation in the curve
    venv.close()
    print(stop_reason(model.num_timesteps, args.steps, clock(), args.max_hours), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
