"""Scaling across cores: env steps per second of one env against N in `gymnasium.vector`.

    python benchmarks/vector.py [--task BoardTilting] [--envs 2] [--steps 300] [--obs-mode state]

Runs the centralised env alone (one process), then N copies in `AsyncVectorEnv` (one process
each, shared-memory observations), and the PettingZoo env the same way through
`duet_envs.vector.parallel_to_gym` (agents' actions and observations concatenated per agent, the
form SuperSuit-style vector wrappers expect). Reports aggregate env steps per second and the
scaling efficiency, rate(N) / (N x rate(1)). Actions hold the reset posture.
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np

import duet_envs  # noqa: F401  (registers the ids)
from duet_envs.vector import parallel_to_gym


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


def rate_vector(make, n: int, steps: int) -> float:
    # spawn, not fork: a forked child of a process that has rendered inherits its EGL context and hangs.
    venv = gym.vector.AsyncVectorEnv([make] * n, shared_memory=True, context="spawn")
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
    parser.add_argument("--envs", type=int, default=2)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--obs-mode", default="state")
    args = parser.parse_args()
    env_id = duet_envs.ENV_IDS[duet_envs.canonical_task_name(args.task)]
    makers = {
        "gymnasium (centralised)": lambda: gym.make(env_id, obs_mode=args.obs_mode),
        "pettingzoo (per agent)": lambda: parallel_to_gym(duet_envs.parallel_env(args.task, obs_mode=args.obs_mode)),
    }
    print(f"| {args.task} ({args.obs_mode}) | 1 env steps/s | {args.envs} envs steps/s | efficiency |")
    print("|---|---|---|---|")
    for name, make in makers.items():
        one = rate_single(make, args.steps)
        many = rate_vector(make, args.envs, args.steps)
        print(f"| {name} | {one:.0f} | {many:.0f} | {many / (args.envs * one):.2f} |")


if __name__ == "__main__":
    main()
