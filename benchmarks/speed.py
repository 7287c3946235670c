"""Env speed: steps per second (state and rgb observations) and reset time, every registered task.

    python benchmarks/speed.py [--steps 400] [--repeats 3] [--task T ...] [--json PATH]

One process. "At rest": the env alone, the action holding the reset posture (resting contacts);
"expert's actions": episodes of the scripted expert (the contacts of real manipulation: grasps,
sliding, falling objects), timing the env's step only, replayed from the recorded actions and,
beside it, with the expert computing each action between the steps ("in the loop"; see
`steps_per_second_with_expert`). Reported per task and obs mode: env steps per second (median
of `repeats` timed windows; with the expert, of `repeats` episodes on seeds 0, 1, ...),
simulated seconds per wall second, and reset time (median over resets with fresh seeds).
Floors: >= 300 steps/s and >= 80 simulated s per wall s with state obs, >= 100 steps/s with two
cameras, reset < 2 ms without recompiling.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import duet_envs
from duet_envs.registration import TASKS


def hold_step_seconds(env, seed: int, steps: int) -> float:
    """Seconds per env step over `steps` steps from reset(seed), the action holding the reset
    posture (resting contacts)."""
    env.reset(seed=seed)
    action = env.unwrapped.hold_action()
    start = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    return (time.perf_counter() - start) / steps


def steps_per_second(task: str, obs_mode: str, steps: int, repeats: int) -> float:
    env = duet_envs.make(task, obs_mode=obs_mode)
    hold_step_seconds(env, 0, 5)  # warm up (renderer creation, caches)
    rates = [1.0 / hold_step_seconds(env, r, steps) for r in range(repeats)]
    env.close()
    return statistics.median(rates)


def expert_episode(env, task: str, seed: int) -> tuple[list[np.ndarray], float]:
    """The scripted expert's episode on `env` from reset(seed): its actions, and the seconds the
    env's steps took (closed loop: the expert computes each action between the steps)."""
    from duet_envs.policy import resolve_policy

    expert = resolve_policy("expert", task)
    obs, _ = env.reset(seed=seed)
    expert.reset(env=env, seed=seed)
    actions, spent = [], 0.0
    while True:
        action = np.asarray(expert(obs), dtype=np.float64)
        actions.append(action)
        start = time.perf_counter()
        obs, _, terminated, truncated, _ = env.step(action)
        spent += time.perf_counter() - start
        if terminated or truncated:
            return actions, spent


def steps_per_second_with_expert(task: str, seed: int = 0) -> tuple[float, float]:
    """Env steps per second over one episode (`seed`) driven by the scripted expert, with the
    contacts of real manipulation (grasps, sliding, falling objects), timing the env's step only:
    (closed loop: the expert computes each action between the steps, as in a rollout;
     replayed: the same actions again from the same reset, with nothing between the steps).
    The expert's IK between steps evicts the env's data from the caches, which lengthens the
    step (benchmarks/RESULTS.md): a cost that belongs to whatever runs beside the env; the replay
    is the env's own rate and reproduces the episode bit for bit (checked)."""
    env = duet_envs.make(task)
    actions, spent = expert_episode(env, task, seed)
    final = env.unwrapped.state()
    closed_loop = len(actions) / spent
    env.reset(seed=seed)
    start = time.perf_counter()
    for action in actions:
        env.step(action)
    replayed = len(actions) / (time.perf_counter() - start)
    if not np.array_equal(env.unwrapped.state(), final):
        raise RuntimeError(f"{task}: replaying the expert's actions did not reproduce its episode")
    env.close()
    return closed_loop, replayed


def reset_ms(task: str, n: int = 50) -> float:
    env = duet_envs.make(task)
    env.reset(seed=0)
    times = []
    for seed in range(1, n + 1):
        start = time.perf_counter()
        env.reset(seed=seed)
        times.append((time.perf_counter() - start) * 1000)
    env.close()
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--rgb-steps", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", default=None)
    parser.add_argument("--task", action="append", help="a registered task (repeat); default: all")
    args = parser.parse_args()
    tasks = [duet_envs.canonical_task_name(t) for t in args.task] if args.task else TASKS
    rows = []
    print("| task | state steps/s (at rest) | state sim s/s | state steps/s (expert's actions) | "
          "(expert in the loop) | rgb (2 x 224^2) steps/s | reset ms |")
    print("|---|---|---|---|---|---|---|")
    for task in tasks:
        state = steps_per_second(task, "state", args.steps, args.repeats)
        episodes = [steps_per_second_with_expert(task, seed) for seed in range(args.repeats)]
        in_loop = statistics.median(closed for closed, _ in episodes)
        acting = statistics.median(replayed for _, replayed in episodes)
        rgb = steps_per_second(task, "rgb", args.rgb_steps, args.repeats)
        reset = reset_ms(task)
        rows.append({"task": task, "state_steps_per_s": state, "state_sim_s_per_s": state / 10,
                     "state_steps_per_s_expert": acting, "state_steps_per_s_expert_in_loop": in_loop,
                     "rgb_steps_per_s": rgb, "reset_ms": reset})
        print(f"| {task} | {state:.0f} | {state / 10:.1f} | {acting:.0f} | {in_loop:.0f} | {rgb:.1f} | {reset:.2f} |")
    if args.json:
        from duet_envs.io import write_json_atomic

        write_json_atomic(args.json, rows)


if __name__ == "__main__":
    main()
