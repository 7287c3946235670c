"""The evaluator: N seeded episodes per task, scored by the paper's milestones.

Episode i of a run with seed S is reset with seed S + i, so any episode can be replayed alone.
Results are reported as the paper does (milestone counts, points summed over the trials, success
rate) plus a 95 % Wilson interval on the success rate, which the paper's 10 trials lack. Each
task's block of results.json holds the env's task fingerprint (`duet_envs.fingerprint`), so that
results made before a change of the task's physics or rules can be told apart, and the env's
observation and control modes and image size ("env"); the file's "provenance" says which package
versions and which git commit produced it (`duet_envs.provenance`).
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing as mp
import time
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np

from duet_envs.constants import CONTROL_HZ
from duet_envs.errors import DuetValueError
from duet_envs.io import write_json_atomic, write_text_atomic
from duet_envs.provenance import provenance
from duet_envs.registration import canonical_task_name, make_task


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def mcnemar_exact(only_a: int, only_b: int) -> float:
    """Two-sided exact McNemar p-value of two policies scored on the same trials: `only_a` trials
    that only the first succeeded on, `only_b` only the second (the discordant pairs); under the
    null hypothesis each discordant pair goes either way with probability 1/2."""
    n = only_a + only_b
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(min(only_a, only_b) + 1)) / 2 ** n
    return min(1.0, 2.0 * tail)


def run_episodes(task: str, policy: str, seeds: Sequence[int], obs_mode: str = "state",
                 progress: bool = False, video_dir: str | Path | None = None,
                 allow_stale: bool = False) -> list[dict[str, Any]]:
    """Run one episode per seed; returns the per-episode records. With `video_dir`, the first
    seed's episode is also rendered (third-person view) to `video_dir/<task>_seed<S>.mp4`.
    allow_stale: let a trained run whose task fingerprint is not the env's act (a warning)."""
    from duet_envs.env import DuetEnv
    from duet_envs.policy import resolve_policy

    agent = resolve_policy(policy, task, allow_stale=allow_stale)
    # A learned policy says what it was trained on (e.g. obs_mode="rgb", image_size=96); that
    # overrides the command line's observation mode, since it cannot act on anything else.
    env_kwargs = {"obs_mode": obs_mode, **dict(getattr(agent, "env_kwargs", {}) or {})}
    env = DuetEnv(task=task, render_mode="rgb_array" if video_dir else None, **env_kwargs)
    records = []
    iterator = seeds
    if progress:
        from tqdm import tqdm

        iterator = tqdm(seeds, desc=f"{task}", unit="ep")
    for seed in iterator:
        obs, info = env.reset(seed=int(seed))
        agent.reset(env=env, seed=int(seed))
        filming = video_dir is not None and seed == seeds[0]
        frames = [env.render()] if filming else []
        steps = 0
        while True:
            obs, _, terminated, truncated, info = env.step(agent(obs))
            steps += 1
            if filming:
                frames.append(env.render())
            if terminated or truncated:
                break
        if filming:
            from duet_envs.datasets.video import write_mp4

            write_mp4(np.asarray(frames), Path(video_dir) / f"{task}_seed{seed}.mp4", fps=CONTROL_HZ)
        records.append({"seed": int(seed), "points": info["points"], "success": bool(info["is_success"]),
                        "milestones": dict(info["milestones"]), "steps": steps,
                        "physics_unstable": bool(info["physics_unstable"]),
                        "env": {"obs_mode": env.obs_mode, "control_mode": env.control_mode, "reward": "sparse points",
                                "image_size": list(env.image_size)}})
    env.close()
    return records


def _worker(args):
    return run_episodes(*args)


# Ray has no authentication: a local Ray must listen on loopback only. On Linux a local Ray binds
# its servers to the node's IP or the wildcard address, whatever `_node_ip_address` says; with
# clusters disabled (Ray's behaviour on macOS and Windows, this variable read when ray is
# imported) the node is 127.0.0.1 and every server listens there.
RAY_LOCAL_ONLY_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


@contextlib.contextmanager
def ray_session(address: str | None = None) -> Iterator[Any]:
    """Ray, initialised for the block (and shut down after it, if started here).

    address None: a local Ray on loopback only (DuetValueError, after shutting it down, if it
    would listen elsewhere). An address (or RAY_ADDRESS, or a Ray the caller already initialised)
    is the caller's cluster, and its security is theirs."""
    import os
    import sys

    local = address is None and not os.environ.get("RAY_ADDRESS")
    constants = sys.modules.get("ray._private.ray_constants")
    if local and constants is None:
        os.environ.setdefault(RAY_LOCAL_ONLY_ENV, "0")
    try:
        import ray
    except ImportError as err:
        raise ImportError("--backend ray needs Ray: pip install 'duet-envs[ray]'") from err
    started_here = not ray.is_initialized()
    if started_here:
        # ray imported before: the flag the variable sets, set for the start (the check below
        # catches a Ray where this no longer works).
        patched = local and constants is not None and getattr(constants, "ENABLE_RAY_CLUSTER", False)
        if patched:
            constants.ENABLE_RAY_CLUSTER = False
        try:
            ray.init(address=address, include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)
        finally:
            if patched:
                constants.ENABLE_RAY_CLUSTER = True
        if local and ray.util.get_node_ip_address() not in ("127.0.0.1", "::1"):
            ray.shutdown()
            raise DuetValueError(f"a local Ray here would listen on {ray.util.get_node_ip_address()}, not loopback "
                                 f"only: set {RAY_LOCAL_ONLY_ENV}=0 before importing ray, "
                                 "or pass the address of your own cluster")
    try:
        yield ray
    finally:
        if started_here:
            ray.shutdown()


def _run_on_ray(args_list: list[tuple], address: str | None) -> list[list[dict[str, Any]]]:
    """Run `run_episodes(*args)` for each chunk as Ray tasks (`ray_session(address)`)."""
    with ray_session(address) as ray:
        remote = ray.remote(_worker)
        return ray.get([remote.remote(args) for args in args_list])


def evaluate_task(task: str, policy: str, episodes: int, seed: int, workers: int = 1,
                  obs_mode: str = "state", progress: bool = True,
                  video_dir: str | Path | None = None, backend: str = "local",
                  ray_address: str | None = None, allow_stale: bool = False) -> dict[str, Any]:
    """Evaluate `policy` on `task`; returns the task's block of results.json.

    backend: "local" (local worker processes) or "ray" (one Ray task per chunk of
    seeds, on the cluster at `ray_address`, a local one by default). Results do not depend on
    the backend or the number of workers: episode i always runs with seed + i.
    allow_stale: evaluate a trained run whose task fingerprint is not the env's (a warning,
    not an error)."""
    from duet_envs.fingerprint import fingerprint_of

    if backend not in ("local", "ray"):
        raise ValueError(f"unknown backend {backend!r}; expected 'local' or 'ray'")
    task = canonical_task_name(task)
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    seeds = [seed + i for i in range(episodes)]
    start = time.perf_counter()
    if workers <= 1 and backend == "local":
        records = run_episodes(task, policy, seeds, obs_mode, progress, video_dir, allow_stale)
    else:
        chunks = [seeds[i::max(workers, 1)] for i in range(max(workers, 1))]  # chunk 0 starts with the first seed
        args_list = [(task, policy, c, obs_mode, False, video_dir if i == 0 else None, allow_stale)
                     for i, c in enumerate(chunks) if c]
        if backend == "ray":
            parts = _run_on_ray(args_list, ray_address)
        else:
            with mp.get_context("spawn").Pool(workers) as pool:
                parts = pool.map(_worker, args_list)
        records = sorted((r for part in parts for r in part), key=lambda r: r["seed"])
    wall = time.perf_counter() - start
    milestones = [m.name for m in make_task(task).milestones]
    successes = sum(r["success"] for r in records)
    points_total = float(sum(r["points"] for r in records))
    low, high = wilson_interval(successes, len(records))
    return {
        "fingerprint": fingerprint_of(task),  # DuetEnv(task).fingerprint: the env the episodes ran in
        "env": records[0]["env"],
        "episodes": len(records),
        "seed": seed,
        "success_rate": successes / len(records),
        "success_rate_ci95": [low, high],
        "points_total": points_total,
        "points_mean": points_total / len(records),
        "milestones": {name: sum(r["milestones"][name] for r in records) for name in milestones},
        "physics_unstable_episodes": sum(r["physics_unstable"] for r in records),
        "wall_seconds": wall,
        "per_episode": [{k: r[k] for k in ("seed", "success", "points", "milestones", "steps")} for r in records],
    }


def paper_table(results: dict[str, Any]) -> str:
    """A markdown table in the paper's style: milestone counts, points, success rate."""
    lines = ["| task | milestones (count / trials) | points | success rate (95 % CI) |",
             "|---|---|---|---|"]
    for task, r in results["tasks"].items():
        n = r["episodes"]
        counts = ", ".join(f"{name} {count}/{n}" for name, count in r["milestones"].items())
        lo, hi = r["success_rate_ci95"]
        lines.append(f"| {task} | {counts} | {r['points_total']:g} / {n} | "
                     f"{100 * r['success_rate']:.0f} % ({100 * lo:.0f}-{100 * hi:.0f} %) |")
    return "\n".join(lines)


def evaluate(tasks: Sequence[str], policy: str, episodes: int, seed: int, out: str | Path | None = None,
             workers: int = 1, obs_mode: str = "state", progress: bool = True,
             video: bool = False, backend: str = "local", ray_address: str | None = None,
             allow_stale: bool = False) -> dict[str, Any]:
    """Evaluate on several tasks; writes `out/results.json` and `out/results.md` when `out` is
    given, and with `video` the first episode of each task to `out/videos/`. allow_stale: as
    `evaluate_task`'s."""
    if video and out is None:
        raise ValueError("videos need an output directory (--out)")
    video_dir = Path(out) / "videos" if video else None
    results = {"policy": policy, "provenance": provenance(), "tasks": {}}
    for task in tasks:
        name = canonical_task_name(task)
        results["tasks"][name] = evaluate_task(name, policy, episodes, seed, workers, obs_mode, progress,
                                               video_dir, backend, ray_address, allow_stale)
    if out is not None:
        out = Path(out)
        write_json_atomic(out / "results.json", results)
        write_text_atomic(out / "results.md", paper_table(results) + "\n")
    return results
