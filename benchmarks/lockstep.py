"""What this machine allows two envs stepping in lockstep, against DuetVectorEnv.

    python benchmarks/lockstep.py [--task BoardTilting] [--rounds 30] [--pin]

A synchronous vector env waits, at every step, for the slower of its sub-envs, so even with no
work of its own it falls short of linear by however much two env steps on two cores differ
from step to step, and by however much each slows beside the other. This measures that bound,
in interleaved rounds of one episode each (every env holding its own reset posture, the
episode's steps before the last, so nothing autoresets while timed):

- alone: the one env in this process (the other core idle), on both seeds of the round;
- side by side: two processes each stepping its own env, not waiting for each other;
- lockstep: the same two through a shared-counter barrier before every step (a spin on shared
  memory, nothing else moved: no actions, observations, rewards or infos);
- DuetVectorEnv: 2 sub-envs (the parent steps one, a worker the other), as duet_envs.make_vec builds.

Per phase: the median over rounds of its time per env step (per vector step for the pairs), and
its efficiency: (mean of the two seeds' alone step times) / (its step time), round by round, the
median over rounds (this VM's speed drifts within seconds; pairing within a round keeps the
drift out of the ratio). Side by side is the co-running cost alone; lockstep adds the wait for
the slower env; DuetVectorEnv adds its own per-step work (actions, observations, rewards and
infos through shared memory, the parent's read-back). --pin puts each process on its own core.
"""

from __future__ import annotations

import argparse
import functools
import multiprocessing as mp
import os
import statistics
import time

import sys

import gymnasium as gym
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))  # benchmarks.speed

import duet_envs  # noqa: E402
from benchmarks.speed import hold_step_seconds  # noqa: E402
from duet_envs.vector import DuetVectorEnv  # noqa: E402


def _pair_member(index: int, env_id: str, conn, counters, cpu: int | None) -> None:
    """One of the pair: per command (lockstep, seed, steps), an episode from reset(seed) holding its
    posture, each step after a barrier with the other member if lockstep; replies seconds per step."""
    if cpu is not None:
        os.sched_setaffinity(0, {cpu})
    env = gym.make(env_id)
    mine, other = index, 1 - index
    while True:
        command = conn.recv()
        if command is None:
            break
        lockstep, seed, steps = command
        env.reset(seed=seed)
        action = env.unwrapped.hold_action()

        def barrier() -> None:
            counters[mine] += 1
            while counters[other] < counters[mine]:
                pass

        barrier()  # both start together, whatever each took to reset
        start = time.perf_counter()
        for _ in range(steps):
            if lockstep:
                barrier()
            env.step(action)
        elapsed = time.perf_counter() - start
        barrier()  # neither starts its next command while the other still steps
        conn.send(elapsed / steps)
    env.close()


class _Pair:
    """Two spawned processes, each with its own env, stepping on command."""

    def __init__(self, env_id: str, pin: bool):
        ctx = mp.get_context("spawn")
        # Each member's count of barriers passed (every command passes the same number in both).
        self.counters = ctx.RawArray("q", 2)
        self.conns, self.processes = [], []
        for index in range(2):
            ours, theirs = ctx.Pipe()
            process = ctx.Process(target=_pair_member, daemon=True,
                                  args=(index, env_id, theirs, self.counters, index if pin else None))
            process.start()
            theirs.close()
            self.conns.append(ours)
            self.processes.append(process)

    def run(self, lockstep: bool, seeds, steps: int) -> float:
        """Seconds per step of the slower member (a vector step's time, for lockstep)."""
        for conn, seed in zip(self.conns, seeds):
            conn.send((lockstep, seed, steps))
        return max(conn.recv() for conn in self.conns)

    def close(self) -> None:
        for conn in self.conns:
            conn.send(None)
        for process in self.processes:
            process.join(5)


def _make(env_id: str):
    return gym.make(env_id)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="BoardTilting")
    parser.add_argument("--rounds", type=int, default=30, help="interleaved rounds (one episode per phase)")
    parser.add_argument("--pin", action="store_true", help="each process on its own core")
    args = parser.parse_args()
    if (os.cpu_count() or 1) < 2:
        raise SystemExit("lockstep.py needs two cores")

    env_id = duet_envs.ENV_IDS[duet_envs.canonical_task_name(args.task)]
    steps = gym.spec(env_id).max_episode_steps - 1
    alone_env = gym.make(env_id)
    pair = _Pair(env_id, args.pin)
    vector = DuetVectorEnv([functools.partial(_make, env_id)] * 2)
    if args.pin:
        os.sched_setaffinity(0, {0})
        os.sched_setaffinity(vector._processes[0].pid, {1})  # noqa: SLF001 - the benchmark pins the worker

    def duet(seeds) -> float:
        vector.reset(seed=list(seeds))
        actions = np.stack(vector.call("hold_action"))
        vector.step(actions)  # the worker's first wake after the reset, outside the timing
        start = time.perf_counter()
        for _ in range(steps - 1):
            vector.step(actions)
        return (time.perf_counter() - start) / (steps - 1)

    phases = {
        "side by side (no waiting)": lambda seeds: pair.run(False, seeds, steps),
        "lockstep (bare barrier)": lambda seeds: pair.run(True, seeds, steps),
        "DuetVectorEnv (2 sub-envs)": duet,
    }
    times = {"alone": [], **{name: [] for name in phases}}
    efficiency = {name: [] for name in phases}
    rng = np.random.default_rng(0)
    try:
        for r in range(args.rounds + 1):  # round 0 warms every phase up and is not counted
            seeds = (2 * r, 2 * r + 1)
            alone = statistics.fmean(hold_step_seconds(alone_env, seed, steps) for seed in seeds)
            measured = {name: phases[name](seeds) for name in rng.permutation(list(phases))}
            if r == 0:
                continue
            times["alone"].append(alone)
            for name, seconds in measured.items():
                times[name].append(seconds)
                efficiency[name].append(alone / seconds)
    finally:
        pair.close()
        vector.close()
        alone_env.close()
    pinned = ", pinned" if args.pin else ""
    print(f"| {args.task} at rest, {args.rounds} rounds{pinned} | us per step (median) | efficiency (median) |")
    print("|---|---|---|")
    print(f"| alone (one env, one core) | {statistics.median(times['alone']) * 1e6:.0f} | 1 |")
    for name in phases:
        q1, q3 = np.percentile(efficiency[name], [25, 75])
        print(f"| {name} | {statistics.median(times[name]) * 1e6:.0f} | "
              f"{statistics.median(efficiency[name]):.2f} ({q1:.2f}-{q3:.2f}) |")


if __name__ == "__main__":
    main()
