"""Scaling across cores: env steps per second of one env against N in `gymnasium.vector`.

    python benchmarks/vector.py [--task BoardTilting] [--envs 2,8] [--steps 1500] [--obs-mode state]

Runs the centralised env alone (one process), then N copies in `AsyncVectorEnv` (one process
each, shared-memory observations) and in `duet_envs.vector.DuetVectorEnv` (the parent steps a
share of the envs itself), and the PettingZoo env the same way through
`duet_envs.vector.parallel_to_gym` (agents' actions and observations concatenated per agent, the
form SuperSuit-style vector wrappers expect). Reports aggregate env steps per second and the
scaling efficiency against the cores used, rate(N) / (min(N, cores) x rate(1)). Every timed
window holds --steps env steps (--steps / N vector steps); median of 3. Actions hold the reset
posture.
"""

from __future__ import annotations

import argparse
import functools
import os
import statistics
import time

import gymnasium as gym
import numpy as np

import duet_envs
from duet_envs.vector import DuetVectorEnv, parallel_to_gym


def _make_gym(env_id: str, obs_mode: str):
    return gym.make(env_id, obs_mode=obs_mode)


def _make_pettingzoo(task: str, obs_mode: str):
    return parallel_to_gym(duet_envs.parallel_env(task, obs_mode=obs_mode))


def _hold(env) -> np.ndarray:
    return env.unwrapped.hold_action()


def rate_single(make, steps: int) -> float:
    env = make()
    env.reset(seed=0)
    action = _hold(env)
    for _ in range(10):
        env.step(action)
    rates = []
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(steps):
            *_, terminated, truncated, _ = env.step(action)
            if terminated or truncated:  # as the vector env's autoreset does
                env.reset()
        rates.append(steps / (time.perf_counter() - start))
    env.close()
    return statistics.median(rates)


def rate_vector(make, n: int, steps: int, kind: str = "async") -> float:
    # spawn, not fork: a forked child of a process that has rendered inherits its EGL context and hangs.
    if kind == "async":
        venv = gym.vector.AsyncVectorEnv([make] * n, shared_memory=True, context="spawn")
    else:
        venv = DuetVectorEnv([make] * n)
    venv.reset(seed=list(range(n)))
    probe = make()
    probe.reset(seed=0)
    hold = _hold(probe)
    probe.close()
    actions = ({k: np.stack([v] * n) for k, v in hold.items()} if isinstance(hold, dict)
               else np.stack([hold] * n))
    for _ in range(10):
        venv.step(actions)
    rates = []
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(steps):
            venv.step(actions)
        rates.append(n * steps / (time.perf_counter() - start))
    venv.close()
    return statistics.median(rates)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="BoardTilting")
    parser.add_argument("--envs", default="2,8", help="comma-separated numbers of sub-envs")
    parser.add_argument("--steps", type=int, default=1500, help="env steps per timed window")
    parser.add_argument("--obs-mode", default="state")
    args = parser.parse_args()
    env_id = duet_envs.ENV_IDS[duet_envs.canonical_task_name(args.task)]
    makers = {
        "gymnasium (centralised)": functools.partial(_make_gym, env_id, args.obs_mode),
        "pettingzoo (per agent)": functools.partial(_make_pettingzoo, args.task, args.obs_mode),
    }
    cores = os.cpu_count() or 1
    print(f"| {args.task} ({args.obs_mode}) | vector env | envs | 1 env steps/s | N envs steps/s | efficiency |")
    print("|---|---|---|---|---|---|")
    for name, make in makers.items():
        one = rate_single(make, args.steps)
        for n in (int(x) for x in args.envs.split(",")):
            for kind, label in (("async", "gymnasium AsyncVectorEnv"), ("duet", "duet_envs DuetVectorEnv")):
                many = rate_vector(make, n, max(1, args.steps // n), kind)
                print(f"| {name} | {label} | {n} | {one:.0f} | {many:.0f} | {many / (min(n, cores) * one):.2f} |",
                      flush=True)


if __name__ == "__main__":
    main()
