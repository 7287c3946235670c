"""Multi-agent PPO with RLlib on the PettingZoo env: one policy per robot, a centralised critic.

    python benchmarks/rl/rllib_mappo.py --task TrashCollection --out runs/rl/mappo_trash [--steps 1000000]
        [--max-hours 2] [--env-runners 0] [--envs-per-runner 4] [--seed 0] [--val-every 50000]
        [--ray-address ADDR] [--resume]
    duet eval --task TrashCollection --policy rllib:runs/rl/mappo_trash/best --episodes 50 --seed 100000

RLlib (its new API stack: RLModule, Learner, EnvRunner) on Ray, the engine `duet eval --backend
ray` uses: with no address a local Ray on loopback only (duet_envs.evaluation.ray_session); with
`--ray-address` (or RAY_ADDRESS) a cluster, where `--env-runners N` spreads sampling over N
workers (0: sampling in this process, the right choice on a two-core machine).

Agents "g1" and "vega1" each have their own policy (duet_policies.rllib_modules'
`CentralisedCriticModule`: the actor on the agent's own observation, the critic on that and the
simulator state `state()`: MAPPO's centralised critic), both trained on the team's dense reward,
with normalised actions (`--control-mode`, joint_delta by default) and state observations.
PPO's settings match benchmarks/rl/sb3_ppo.py where both have them (2048 env steps per update,
minibatches of 256, 10 epochs, learning rate 3e-4 (`--learning-rate`), gamma 0.99, GAE lambda
0.95, clip 0.2, no entropy bonus, 256 x 256 networks, initial log standard deviation -2.5
(`--log-std-init`), each actor's initial mean at its robot's hold action (`--no-init-hold` for
0); the value loss is not clipped (SB3's default). sb3_ppo.py's docstring says why the narrow
initial noise and the hold action.

Stops at `--steps` env steps or after `--max-hours` (resumes included), whichever comes first,
and prints which (the default `--steps` is meant to be out of reach, so that `--max-hours` ends
a run unless `--steps` is given). Saves every `--save-every` env steps (RLlib's `save_to_path`,
swapped in atomically); `--resume` continues from the last save. The run directory
(benchmarks/rl/common.py) holds `checkpoint/` (RLlib's) and each robot's RLModule under it,
which `duet eval --policy rllib:RUN` restores.

Checkpoint selection as in sb3_ppo.py: every `--val-every` env steps (at the first training
iteration past it), and at the end, the actors as they are (deterministic actions) play
`--val-episodes` episodes on the validation seeds (VALIDATION_SEED + i, the same every time); the
scores go into `validation.csv` and curve.png, and the best so far is kept whole in `OUT/best/`,
a run directory of its own (`rllib:OUT/best` for `duet eval`; test it on TEST_SEED).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
from pathlib import Path

# Triton (torch._dynamo, which torch's optimisers import) segfaults when it loads after an EGL
# library (MUJOCO_GL=egl, loaded once ray.rllib imports MuJoCo): load it first.
import torch._dynamo  # noqa: E402, F401

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))  # benchmarks.rl

import numpy as np  # noqa: E402

import duet_envs  # noqa: E402
from benchmarks.rl.common import (  # noqa: E402
    Curve, Selection, WallClock, STEPS_HELP, UNBOUNDED_STEPS, dense_returns, env_kwargs, stop_reason, threads,
    write_run)
from duet_envs.constants import AGENTS, RL_TRAIN_SEED, VALIDATION_SEED  # noqa: E402
from duet_envs.evaluation.evaluator import ray_session  # noqa: E402
from duet_envs.provenance import provenance  # noqa: E402

HYPERPARAMETERS = {"train_batch_size_per_learner": 2048, "minibatch_size": 256, "num_epochs": 10, "lr": 3e-4,
                   "gamma": 0.99, "lambda_": 0.95, "clip_param": 0.2, "entropy_coeff": 0.0, "vf_clip_param": float("inf"),
                   "model": {"hiddens": [256, 256], "log_std_init": -2.5}}
EPISODES_KEY = "duet_episodes"  # the finished episodes' rows, logged by the callback


def module_dir(agent: str) -> str:
    """Where RLlib's checkpoint keeps an agent's RLModule, relative to the run directory."""
    return f"checkpoint/learner_group/learner/rl_module/{agent}"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", default="TrashCollection")
    p.add_argument("--out", required=True, type=Path, help="run directory")
    p.add_argument("--steps", type=int, default=UNBOUNDED_STEPS, help=STEPS_HELP)
    p.add_argument("--max-hours", type=float, default=2.0, help="wall-time budget of the whole run, resumes included")
    p.add_argument("--env-runners", type=int, default=0, help="remote sampling workers (0: this process)")
    p.add_argument("--envs-per-runner", type=int, default=4)
    p.add_argument("--seed", type=int, default=0, help="training seed")
    p.add_argument("--control-mode", default="joint_delta")
    p.add_argument("--save-every", type=int, default=50_000, help="env steps between checkpoints")
    p.add_argument("--val-every", type=int, default=50_000,
                   help="env steps between validation scorings of the actors; the best is kept in OUT/best (0: none)")
    p.add_argument("--val-episodes", type=int, default=10, help="validation episodes per scoring")
    p.add_argument("--learning-rate", type=float, default=HYPERPARAMETERS["lr"], help="Adam's step size (constant)")
    p.add_argument("--log-std-init", type=float, default=HYPERPARAMETERS["model"]["log_std_init"],
                   help="initial log standard deviation of each actor's Gaussian, in normalised action units")
    p.add_argument("--no-init-hold", dest="init_hold", action="store_false",
                   help="start each actor's mean at 0 instead of at its robot's hold action")
    p.add_argument("--threads", type=int, default=1, help="torch threads of the learner")
    p.add_argument("--ray-address", default=None, help="a Ray cluster to run on (its security is yours)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    args = p.parse_args(argv)
    if (args.steps < 1 or args.envs_per_runner < 1 or args.env_runners < 0 or args.save_every < 1
            or args.max_hours <= 0 or args.val_every < 0 or args.val_episodes < 2 or args.learning_rate <= 0):
        p.error("--steps, --envs-per-runner, --save-every, --max-hours and --learning-rate must be positive, "
                "--env-runners and --val-every >= 0, --val-episodes at least 2")
    task = duet_envs.canonical_task_name(args.task)
    kwargs = env_kwargs(args.control_mode)
    out: Path = args.out
    meta_path = out / "run.json"
    if meta_path.exists() and not args.resume:
        p.error(f"{out} already holds a run; pass --resume to continue it, or choose another --out")
    done_before, wall_before = 0, 0.0
    if args.resume:
        if not meta_path.exists():
            p.error(f"--resume: {out} holds no run (no run.json)")
        meta = json.loads(meta_path.read_text())
        if (meta["task"], meta["env_kwargs"], meta["seed"]) != (task, kwargs, args.seed):
            p.error(f"--resume: {out} was run with task {meta['task']}, env {meta['env_kwargs']}, seed {meta['seed']}; "
                    "the command line differs")
        done_before, wall_before = int(meta["env_steps"]), float(meta["wall_s"])
        # The checkpoint holds its own config: what it was started with is what it goes on with.
        saved = meta["hyperparameters"]
        args.learning_rate, args.log_std_init = saved["lr"], saved["model"]["log_std_init"]
        args.init_hold = saved.get("initial_mean") == "hold"
    threads(args.threads)

    from duet_policies.rl import RLlibActor
    from duet_policies.rllib_modules import CentralisedCriticModule, DuetMultiAgentEnv, env_creator
    from ray.rllib.algorithms.algorithm import Algorithm
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.callbacks.callbacks import RLlibCallback
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.rllib.utils.metrics import ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME
    from ray.tune.registry import register_env

    probe = DuetMultiAgentEnv({"task": task, "env_kwargs": kwargs})
    own_sizes = dict(probe.own_sizes)
    fingerprint = probe.penv.env.fingerprint
    milestones = [m.name for m in probe.penv.env.task.milestones]
    probe.penv.reset(seed=RL_TRAIN_SEED + 1000 * args.seed)
    hold = probe.penv.env.hold_action()  # in a delta mode: no joint change, grasps as at reset, base still
    initial_means = {a: hold[probe.penv.env.layout.agent_slices[a]].tolist() for a in AGENTS}
    probe.close()

    class EpisodeRows(RLlibCallback):
        """Logs each finished episode's team return and outcome (a row of the learning curve)."""

        def on_episode_end(self, *, episode, metrics_logger=None, **kw):
            info = episode.get_infos(-1)[AGENTS[0]]
            row = {"return": float(sum(episode.get_rewards(agent_ids=[AGENTS[0]])[AGENTS[0]])),
                   "points": float(info["points"]), "success": float(info["is_success"]),
                   **{f"milestone_{m}": float(info["milestones"][m]) for m in milestones}}
            metrics_logger.log_value(EPISODES_KEY, row, reduce="item_series")

    register_env("duet_multi_agent", env_creator)
    model = {**HYPERPARAMETERS["model"], "log_std_init": args.log_std_init}
    hyperparameters = {**HYPERPARAMETERS, "lr": args.learning_rate, "model": model}
    config = (
        PPOConfig()
        .environment("duet_multi_agent", env_config={"task": task, "env_kwargs": kwargs})
        .env_runners(num_env_runners=args.env_runners, num_envs_per_env_runner=args.envs_per_runner)
        .learners(num_learners=0)
        .multi_agent(policies=set(AGENTS), policy_mapping_fn=lambda agent_id, episode, **kw: agent_id)
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={
            a: RLModuleSpec(module_class=CentralisedCriticModule, model_config={
                "own": own_sizes[a], **model, **({"initial_mean": initial_means[a]} if args.init_hold else {})})
            for a in AGENTS}))
        .training(**{k: v for k, v in hyperparameters.items() if k != "model"})
        .callbacks(EpisodeRows)
        .debugging(seed=RL_TRAIN_SEED + 1000 * args.seed)
    )
    curve = Curve(out / "curve.csv", milestones)
    curve.load(done_before)
    selection = Selection(out, milestones, done_before, args.resume)
    clock = WallClock(wall_before)
    title = f"RLlib MAPPO, {task}, {kwargs['control_mode']}, seed {args.seed}"
    out.mkdir(parents=True, exist_ok=True)
    with ray_session(args.ray_address):
        algo = Algorithm.from_checkpoint(str(out / "checkpoint")) if args.resume else config.build_algo()
        steps = done_before

        def run_meta() -> dict:
            return {"library": "rllib", "algorithm": "PPO, one policy per agent, centralised critic",
                    "task": task, "env_kwargs": kwargs, "fingerprint": fingerprint,
                    "own_obs_sizes": own_sizes, "modules": {a: module_dir(a) for a in AGENTS},
                    "seed": args.seed,
                    "hyperparameters": {**hyperparameters, "vf_clip_param": "inf",
                                        "initial_mean": "hold" if args.init_hold else "zero"},
                    "env_runners": args.env_runners, "envs_per_runner": args.envs_per_runner,
                    "validation_protocol": {"every": args.val_every, "episodes": args.val_episodes,
                                            "first_seed": VALIDATION_SEED},
                    "env_steps": steps, "wall_s": round(clock(), 1),
                    "env_steps_per_s": round((steps - done_before) / max(clock() - wall_before, 1e-9), 1),
                    "episodes": len(curve.rows), "best": selection.best, "provenance": provenance()}

        def save_checkpoint(directory: Path, meta: dict) -> None:
            """RLlib's checkpoint into `directory`/checkpoint, swapped in whole; run.json last."""
            directory.mkdir(parents=True, exist_ok=True)
            tmp, old = directory / ".checkpoint.tmp", directory / ".checkpoint.old"
            shutil.rmtree(tmp, ignore_errors=True)
            algo.save_to_path(str(tmp.resolve()))
            if (directory / "checkpoint").exists():
                os.replace(directory / "checkpoint", old)
            os.replace(tmp, directory / "checkpoint")
            shutil.rmtree(old, ignore_errors=True)
            write_run(directory, meta)

        def validate() -> None:
            """Score the actors as they are now on the validation seeds; keep them in OUT/best if
            they are the best yet."""
            actor = RLlibActor({a: algo.get_module(a) for a in AGENTS}, own_sizes, out)
            row, is_best = selection.add(steps, clock(), dense_returns(task, actor, kwargs, args.val_episodes,
                                                                       VALIDATION_SEED))
            if is_best:
                save_checkpoint(out / "best", {**run_meta(), "validation": row, "selected_from": str(out)})

        def save() -> None:
            save_checkpoint(out, run_meta())
            curve.write(title, selection.rows)
            recent = [r["episode_return"] for r in curve.rows[-20:]]
            print(f"{steps} env steps, {clock():.0f} s, {len(curve.rows)} episodes; last 20 returns "
                  f"{np.mean(recent) if recent else float('nan'):.1f}", flush=True)

        next_save = (done_before // args.save_every + 1) * args.save_every
        next_val = (done_before // args.val_every + 1) * args.val_every if args.val_every else None
        saved_at = None
        while steps < args.steps and clock() < args.max_hours * 3600:
            result = algo.train()
            runners = result.get(ENV_RUNNER_RESULTS, {})
            steps = int(runners.get(NUM_ENV_STEPS_SAMPLED_LIFETIME, steps))
            for row in runners.get(EPISODES_KEY, []) or []:
                curve.add(steps, clock(), row["return"], {"points": row["points"], "is_success": row["success"],
                                                          "milestones": {m: row[f"milestone_{m}"] for m in milestones}})
            if next_val is not None and steps >= next_val:
                validate()
                next_val = (steps // args.val_every + 1) * args.val_every
            if steps >= next_save:
                save()
                saved_at = steps
                next_save = (steps // args.save_every + 1) * args.save_every
        final_validation = bool(args.val_every) and selection.due_at_end(steps)
        if final_validation:
            validate()  # the final actors compete too
        if final_validation or saved_at != steps:
            save()
        algo.stop()
    print(stop_reason(steps, args.steps, clock(), args.max_hours), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
