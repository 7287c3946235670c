"""Scaling across cores: env steps per second of one env against N in `gymnasium.vector`.

    python benchmarks/vector.py [--task BoardTilting] [--envs 2,8] [--steps 1000] [--windows 5] [--obs-mode state]
                                [--actions hold|expert]

Runs the centralised env alone (one process) and N copies in `AsyncVectorEnv` (one process
each, shared-memory observations) or in `duet_envs.vector.DuetVectorEnv` (the parent steps a
share of the envs itself), and the PettingZoo env the same way through
`duet_envs.vector.parallel_to_gym` (actions and observations keyed by agent) and, where
SuperSuit is installed (the `marl` extra), SuperSuit's own way with a row per agent
(`duet_envs.vector.supersuit_vector_env`, its worker processes; state at rest only). Reports aggregate env steps per second and the
scaling efficiency against the cores used, rate(N) / (min(N, cores) x rate(1)). The one env and
the N are timed in alternating windows, --steps steps of the one env then as many vector steps
(rounded to whole episodes; --steps / N vector steps for SuperSuit), and the efficiency is the median over --windows such pairs (see `paired_episode_rates`). Every env
is reset with its own seed and then either holds its own reset posture (resting contacts; the
episode's steps before the last, so no env autoresets while timed, --steps of them per window)
or (--actions expert) replays the scripted expert's episode from that seed, one per window and
env: the contacts, and the step cost, of real manipulation. SuperSuit seeds its copies itself, so
its rows hold one posture across autoresets (`supersuit_paired_rates`).
"""

from __future__ import annotations

import argparse
import functools
import os
import statistics
import sys
import time

import gymnasium as gym
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))  # benchmarks.speed

import duet_envs  # noqa: E402
from benchmarks.speed import expert_episode  # noqa: E402
from duet_envs.vector import DuetVectorEnv, ParallelToGym, parallel_to_gym, supersuit_vector_env  # noqa: E402


def _make_gym(env_id: str, obs_mode: str):
    return gym.make(env_id, obs_mode=obs_mode)


def _make_pettingzoo(task: str, obs_mode: str):
    return parallel_to_gym(duet_envs.parallel_env(task, obs_mode=obs_mode))


def _run(env, action, steps: int, envs: int | None = None) -> float:
    """Env steps per second over `steps` calls: of one env (`envs` None), or of a vector env of
    `envs` envs (not its num_envs: a SuperSuit vector env's rows are agents, two per env)."""
    start = time.perf_counter()
    for _ in range(steps):
        *_, terminated, truncated, _ = env.step(action)
        if envs is None and (terminated or truncated):  # as the vector env's autoreset does
            env.reset()
    rate = steps / (time.perf_counter() - start)
    return rate if envs is None else rate * envs


def _vector_env(make, n: int, kind: str, task: str | None = None):
    # spawn, not fork: a forked child of a process that has rendered inherits its EGL context and hangs.
    if kind == "async":
        return gym.vector.AsyncVectorEnv([make] * n, shared_memory=True, context="spawn")
    if kind == "supersuit":  # the PettingZoo env SuperSuit's way: a row per agent, its worker processes
        return supersuit_vector_env(task, n, num_cpus=min(n, os.cpu_count() or 1))
    return DuetVectorEnv([make] * n)


def _as_rows(single, actions: np.ndarray) -> np.ndarray:
    """Centralised actions (envs x action size) as SuperSuit's agent rows (2 envs x padded size)."""
    layout = single.unwrapped.penv.env.layout
    parts = [actions[:, cut] for cut in layout.agent_slices.values()]
    width = max(part.shape[1] for part in parts)
    padded = [np.pad(part, ((0, 0), (0, width - part.shape[1]))) for part in parts]
    return np.stack(padded, axis=1).reshape(-1, width).astype(np.float32)


def _medians_of_pairs(single, venv, n: int, windows: int, timed_pair) -> tuple[float, float, float]:
    """Run `timed_pair(w)` -> (1-env rate, N-env rate) for each window w, close both envs, and
    return (median 1-env rate, median N-env rate, median over windows of the efficiency
    rate(N) / (min(N, cores) x rate(1)))."""
    cores = min(n, os.cpu_count() or 1)
    ones, manys, efficiencies = [], [], []
    for w in range(windows):
        one, many = timed_pair(w)
        ones.append(one)
        manys.append(many)
        efficiencies.append(many / (cores * one))
    venv.close()
    single.close()
    return statistics.median(ones), statistics.median(manys), statistics.median(efficiencies)


def supersuit_paired_rates(make, n: int, steps: int, windows: int,
                           task: str) -> tuple[float, float, float]:
    """One env alone (the PettingZoo view) and SuperSuit's vector env of N copies (agent rows),
    timed in alternating windows of `steps` env steps: (median 1-env rate, median N-env rate,
    median over windows of the efficiency of each window with the 1-env window before it).
    SuperSuit seeds its copies itself, so every env holds the posture of the one env's
    reset(seed=0), across autoresets (the other vector envs go through `paired_episode_rates`,
    each env holding its own)."""
    single = make()
    single.reset(seed=0)
    hold = single.unwrapped.hold_action()
    venv = _vector_env(make, n, "supersuit", task)
    venv.reset(seed=0)
    actions = _as_rows(single, np.stack([single.unwrapped.penv.env.hold_action()] * n))
    _run(single, hold, 10)
    _run(venv, actions, 10, envs=n)
    return _medians_of_pairs(single, venv, n, windows, lambda _: (
        _run(single, hold, steps), _run(venv, actions, max(1, steps // n), envs=n)))


def hold_episodes(task: str, seeds) -> list[np.ndarray]:
    """For each seed, an episode's worth (its step limit) of the action holding the posture that
    reset(seed) gives (centralised layout, steps x action size): each env at rest in its own pose.
    A pose held from another seed's reset would drive the robots towards it, contacts and all."""
    env = gym.make(duet_envs.ENV_IDS[task])
    length = env.spec.max_episode_steps
    episodes = []
    for seed in seeds:
        env.reset(seed=seed)
        episodes.append(np.repeat(env.unwrapped.hold_action()[None], length, axis=0))
    env.close()
    return episodes


def expert_episodes(task: str, seeds) -> list[np.ndarray]:
    """For each seed, the scripted expert's actions over its episode from reset(seed) (centralised
    layout, steps x action size): replayed, they give each env the contacts of real manipulation."""
    env = duet_envs.make(task)
    episodes = [np.stack(expert_episode(env, task, seed)[0]) for seed in seeds]
    env.close()
    return episodes


def _for_view(env, actions: np.ndarray):
    """Centralised actions (..., action size) in the form `env` takes: per agent for the PettingZoo view."""
    base = env.unwrapped
    if isinstance(base, ParallelToGym):
        slices = base.penv.env.layout.agent_slices
        return {agent: actions[..., cut] for agent, cut in slices.items()}
    return actions


def paired_episode_rates(make, n: int, windows: int, episodes: list[np.ndarray], kind: str = "async",
                         task: str | None = None, per_window: int = 1):
    """One env alone and N envs in a vector env (`kind`), timed in alternating windows, every env
    replaying an episode of its own seed (`episodes[seed]`: that seed's actions): a window is
    `per_window` episodes (each its steps before the last, so that no env autoresets) of the one
    env, seeds k = w*per_window ..., then as many of the N envs, seeds k*N ... k*N+N-1; only
    steps are timed, resets not. Returns (median 1-env rate, median N-env rate, median over
    windows of the efficiency of each window). This shared VM's speed drifts by up to 25 % within
    a minute; pairing windows keeps the drift out of the ratio."""
    single = make()
    venv = _vector_env(make, n, kind, task)

    def timed_pair(w: int) -> tuple[float, float]:
        one_steps = one_time = many_steps = many_time = 0.0
        for k in range(w * per_window, (w + 1) * per_window):
            single.reset(seed=k % len(episodes))
            steps = [_for_view(single, a) for a in episodes[k % len(episodes)][:-1]]
            start = time.perf_counter()
            for action in steps:
                single.step(action)
            one_time += time.perf_counter() - start
            one_steps += len(steps)
            seeds = [(k * n + i) % len(episodes) for i in range(n)]
            length = min(len(episodes[s]) for s in seeds) - 1
            batch = np.stack([episodes[s][:length] for s in seeds], axis=1)  # steps x envs x action
            venv.reset(seed=seeds)
            steps = [_for_view(single, a) for a in batch]
            start = time.perf_counter()
            for actions in steps:
                venv.step(actions)
            many_time += time.perf_counter() - start
            many_steps += n * length
        return one_steps / one_time, many_steps / many_time

    return _medians_of_pairs(single, venv, n, windows, timed_pair)


def _has_supersuit() -> bool:
    import importlib.util

    return importlib.util.find_spec("supersuit") is not None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="BoardTilting")
    parser.add_argument("--envs", default="2,8", help="comma-separated numbers of sub-envs")
    parser.add_argument("--steps", type=int, default=1000,
                        help="env steps per timed window, at rest (whole episodes: rounded to them)")
    parser.add_argument("--windows", type=int, default=5, help="timed window pairs per row")
    parser.add_argument("--obs-mode", default="state")
    parser.add_argument("--actions", choices=("hold", "expert"), default="hold",
                        help="hold the reset posture (resting contacts), or replay the scripted "
                             "expert's episodes (one per window; --steps is then unused)")
    args = parser.parse_args()
    task = duet_envs.canonical_task_name(args.task)
    most = max(int(x) for x in args.envs.split(","))
    if args.actions == "expert":
        per_window = 1
        episodes = expert_episodes(task, range(max(most * args.windows, args.windows)))
    else:
        per_window = max(1, round(args.steps / (gym.spec(duet_envs.ENV_IDS[task]).max_episode_steps - 1)))
        episodes = hold_episodes(task, range(most * args.windows * per_window))
    env_id = duet_envs.ENV_IDS[duet_envs.canonical_task_name(args.task)]
    makers = {
        "gymnasium (centralised)": functools.partial(_make_gym, env_id, args.obs_mode),
        "pettingzoo (per agent)": functools.partial(_make_pettingzoo, args.task, args.obs_mode),
    }
    actions = "expert's actions" if args.actions == "expert" else "at rest"
    print(f"| {args.task} ({args.obs_mode}, {actions}) | vector env | envs | 1 env steps/s | N envs steps/s | efficiency |")
    print("|---|---|---|---|---|---|")
    for name, make in makers.items():
        for n in (int(x) for x in args.envs.split(",")):
            kinds = [("async", "gymnasium AsyncVectorEnv"), ("duet", "duet_envs DuetVectorEnv")]
            # SuperSuit at rest with state observations only: it seeds its copies from one seed,
            # two alike with more copies than processes (the expert's episodes cannot be matched
            # to its copies), and forks its workers (a fork of a process that has rendered hangs).
            if (name.startswith("pettingzoo") and _has_supersuit() and args.actions == "hold"
                    and args.obs_mode == "state"):
                kinds.append(("supersuit", "SuperSuit concat_vec_envs_v1 (agent rows)"))
            for kind, label in kinds:
                if kind == "supersuit":
                    one, many, efficiency = supersuit_paired_rates(make, n, args.steps, args.windows, task)
                else:
                    one, many, efficiency = paired_episode_rates(make, n, args.windows, episodes, kind, task,
                                                                 per_window)
                print(f"| {name} | {label} | {n} | {one:.0f} | {many:.0f} | {efficiency:.2f} |", flush=True)


if __name__ == "__main__":
    main()
