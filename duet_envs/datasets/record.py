"""Recording demonstrations with a policy (the scripted experts by default), and replaying them.

Episode i is attempted with seed S + i. By default only successful episodes are kept, as in the
paper ("successfully acquired trajectories"); the recording's attempts, successes and amortised
time per success (AT = total wall time / successes, the paper's measure) go into the metadata.
`record_attempts` is that attempt loop, shared with the simulated human demonstrators
(`duet_envs.human.sim.record`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, NamedTuple

import mujoco
import numpy as np

from duet_envs.datasets.meta import (STATE_OBS_KEYS, action_arrays, base_velocity_indices, joint_block_indices,
                                     recording_summary, robot_meta)
from duet_envs.datasets.reader import DemoDataset
from duet_envs.datasets.writer import DatasetWriter
from duet_envs.errors import DatasetError

# joint_block_indices and recording_summary are re-exported: they lived here before meta.py.
__all__ = ["Attempt", "joint_block_indices", "record", "record_attempts", "recording_summary", "replay"]


class Attempt(NamedTuple):
    """One attempt's outcome, as `record_attempts`'s per-attempt callable returns it.

    success: whether the attempt reached every milestone (as the recorder judges it).
    points:  the task's score at the attempt's end (0.5 per milestone).
    episode: builds the episode's dataset arrays (keyed by path, e.g. "obs/pose") for a kept
             attempt, given the index the episode gets in the dataset; never called for an
             attempt that is dropped, so an expensive conversion runs only for kept ones.
    """

    success: bool
    points: float
    episode: Callable[[int], Mapping[str, np.ndarray]]


def record_attempts(writer: DatasetWriter, attempt: Callable[[int], Attempt], *, task: str, episodes: int,
                    seed: int, max_attempts: int | None = None, keep_failures: bool = False,
                    progress: bool = True, desc: str | None = None) -> dict[str, Any]:
    """The recorders' attempt loop: attempt i (from 0) runs `attempt(seed + i)`; successful
    attempts (all of them with keep_failures) are written to `writer` in attempt order, with the
    episode attrs seed, task, success and points, until `episodes` are kept or `max_attempts`
    (default 3 x episodes) have run. The writer is finalised with the `recording_summary` even
    when an attempt raises; the summary is returned.

    progress: a tqdm bar (`desc`, default "record <task>") over the kept episodes, with the
    attempts and successes so far.

    A resumed writer (`DatasetWriter(..., resume=True)`) continues the count: its episodes are
    kept ones, the attempt after the last of them is the next, and the wall time stored with it
    (`recording_wall_s`, the running total) carries on; attempts dropped after the last kept
    episode are run again (same seeds, same outcomes), and the wall time they took is not
    counted twice but lost."""
    max_attempts = max_attempts or 3 * episodes
    prior = writer.existing
    kept, attempts, successes, wall_before = len(prior), 0, 0, 0.0
    if prior:
        seeds = [int(a["seed"]) for a in prior]
        if min(seeds) < seed:
            raise DatasetError(f"{writer.path} holds episodes of seed {min(seeds)}, below --seed {seed}: "
                             "resume it with the seed it was recorded with")
        attempts = max(seeds) - seed + 1
        successes = sum(bool(a["success"]) for a in prior)
        wall_before = float(prior[-1].get("recording_wall_s", 0.0))
    start = time.perf_counter()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=episodes, initial=min(kept, episodes), desc=desc or f"record {task}", unit="ep")
    try:
        while kept < episodes and attempts < max_attempts:
            episode_seed = seed + attempts
            attempts += 1
            result = attempt(episode_seed)
            success = bool(result.success)
            successes += success
            if success or keep_failures:
                writer.add_episode(result.episode(kept), {
                    "seed": episode_seed, "task": task, "success": success, "points": float(result.points),
                    "recording_wall_s": wall_before + time.perf_counter() - start})
                kept += 1
                if bar is not None:
                    bar.update(1)
            if bar is not None:
                bar.set_postfix(attempts=attempts, successes=successes)
    finally:
        wall = wall_before + time.perf_counter() - start
        summary = recording_summary(attempts, successes, kept, wall)
        writer.finalize(recording=summary)
        if bar is not None:
            bar.close()
    return summary


# MuJoCo's state that `states` holds per step: everything integration reads (time, qpos, qvel,
# actuator activations, warm start, controls, applied forces, mocap poses), so that
# `restore_physics_state` then the recorded actions continue the episode bit for bit.
STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION


def physics_state(env) -> np.ndarray:
    """The env's MuJoCo state (`STATE_SPEC`), a float64 vector."""
    state = np.empty(mujoco.mj_stateSize(env.model, STATE_SPEC))
    mujoco.mj_getState(env.model, env.data, state, STATE_SPEC)
    return state


def restore_physics_state(env, state: np.ndarray) -> None:
    """Put a recorded `states` row back into the env's MuJoCo data (then mj_forward)."""
    mujoco.mj_setState(env.model, env.data, np.asarray(state, np.float64), STATE_SPEC)
    mujoco.mj_forward(env.model, env.data)


def state_sizes(env) -> dict[str, int]:
    """Per-step sizes of the state arrays of a robot dataset recorded in `env`."""
    obs = env.proprioception("g1") | env.proprioception("vega1")
    return {**{f"obs/{k}": int(np.size(obs[k])) for k in STATE_OBS_KEYS},
            "obs/objects": int(env.task.object_observation_size),
            "states": int(mujoco.mj_stateSize(env.model, STATE_SPEC))}


def record(task: str, episodes: int, seed: int, out: str | Path, *, policy: str = "expert",
           image_size: int = 224, keep_failures: bool = False, max_attempts: int | None = None,
           overwrite: bool = False, progress: bool = True, vary_tempo: float = 0.0,
           vary_waypoints: float = 0.0, perturb: float = 0.0, perturb_base: float = 0.0,
           resume: bool = False) -> dict[str, Any]:
    """Record `episodes` kept episodes into `out`; returns the summary stored in the metadata.

    resume: continue an interrupted (or shorter) recording in `out` made with the same settings,
        up to `episodes` kept in all; the result is the one an uninterrupted run gives, but for
        its wall time (see `record_attempts`).

    vary_tempo, vary_waypoints: per-episode diversity of a scripted expert's plan (fractions, see
        duet_policies.experts.variation; needs an expert with a plan).
    perturb: DART-style injected noise: the robots execute the policy's joint block plus Gaussian
        noise of this standard deviation (rad, and grasp units), while the dataset records the
        policy's own, corrected action.
    perturb_base: the same for Vega1's base velocity command: Gaussian noise of this standard
        deviation (m/s on vx and vy, rad/s on wz) on the executed command, so that the base
        strays from the expert's path and the recorded (clean) commands bring it back, which
        clean demonstrations never show; the training chunk's base entries are the recorded
        commands (`DemoDataset.window`).
    """
    from duet_envs.env import DuetEnv
    from duet_envs.policy import resolve_policy
    from duet_envs.registration import canonical_task_name

    task = canonical_task_name(task)
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    images = image_size > 0
    # image_size 0: no cameras at all (a state-only dataset; nothing is rendered).
    env = DuetEnv(task=task, obs_mode="rgb" if images else "state", image_size=image_size if images else 224)
    agent = resolve_policy(policy, task)
    if vary_tempo or vary_waypoints:
        from duet_envs.registration import load

        agent = load("duet_policies.experts.variation:VariedExpert")(agent, vary_tempo, vary_waypoints)
    joints = joint_block_indices(env.layout)
    base = base_velocity_indices(env.layout)
    milestone_names = [m.name for m in env.task.milestones]
    meta = robot_meta(task, f"policy:{policy}", env.image_size if images else (0, 0), milestone_names, env.layout,
                      fingerprint=env.fingerprint, state_sizes=state_sizes(env), extra={
        "diversity": {"vary_tempo": vary_tempo, "vary_waypoints": vary_waypoints, "perturb": perturb,
                      **({"perturb_base": perturb_base} if perturb_base else {})}})
    try:
        writer = DatasetWriter(out, meta, overwrite=overwrite, resume=resume)
    except BaseException:
        env.close()
        raise

    def attempt(episode_seed: int) -> Attempt:
        buffers: dict[str, list] = {k: [] for k in ("action", "executed", "milestones", "states", "rewards")}
        # DART's noise: a stream per attempt, so that a resumed recording draws what an
        # uninterrupted one does.
        noise_rng = np.random.default_rng([0xDA27, episode_seed])
        obs, info = env.reset(seed=episode_seed)
        agent.reset(env=env, seed=episode_seed)
        while True:
            action = np.asarray(agent(obs), dtype=np.float64)
            # The step's observation (before the action): every key, and the objects' poses, which
            # only the state mode's observation carries (the task gives them in the rgb mode).
            for key, value in obs.items():
                if key != "objects":
                    buffers.setdefault(key, []).append(value)
            objects = obs["objects"] if "objects" in obs else env.task.object_observation(env.data)
            buffers.setdefault("objects", []).append(objects)
            buffers["states"].append(physics_state(env))
            # Recorded: the policy's action as the env applies it (clipped). Executed: the same,
            # or with DART's noise on the joint block.
            buffers["action"].append(env.validate_action(action))
            executed = action
            if perturb > 0 or perturb_base > 0:
                executed = action.copy()
                if perturb > 0:
                    executed[joints] += noise_rng.normal(0.0, perturb, size=len(joints))
                if perturb_base > 0:
                    executed[base] += noise_rng.normal(0.0, perturb_base, size=len(base))
                buffers["executed"].append(env.validate_action(executed))
            obs, reward, terminated, truncated, info = env.step(executed)
            buffers["milestones"].append([info["milestones"][n] for n in milestone_names])
            buffers["rewards"].append(reward)
            if terminated or truncated:
                break

        def episode(index: int) -> dict[str, np.ndarray]:
            n = len(buffers["action"])
            dones = np.zeros(n, dtype=np.uint8)
            dones[-1] = 1
            arrays = {**{f"obs/{key}": np.asarray(buffers[key]) for key in ("g1_rgb", "vega1_rgb") if key in buffers},
                      "obs/pose": np.asarray(buffers["pose"], dtype=np.float32),
                      **{f"obs/{key}": np.asarray(buffers[key], dtype=np.float64) for key in STATE_OBS_KEYS},
                      "obs/objects": np.asarray(buffers["objects"], dtype=np.float64),
                      **action_arrays(buffers["action"], env.layout),
                      "actions": np.asarray(buffers["action"], dtype=np.float64),
                      "rewards": np.asarray(buffers["rewards"], dtype=np.float64),
                      "dones": dones,
                      "states": np.asarray(buffers["states"], dtype=np.float64),
                      "milestones": np.asarray(buffers["milestones"], dtype=bool)}
            if perturb > 0 or perturb_base > 0:
                # With DART's noise, what the robots actually executed (replay needs it).
                arrays["action/executed"] = np.asarray(buffers["executed"], dtype=np.float64)
            return arrays

        return Attempt(bool(info["is_success"]), float(info["points"]), episode)

    try:
        return record_attempts(writer, attempt, task=task, episodes=episodes, seed=seed,
                               max_attempts=max_attempts, keep_failures=keep_failures, progress=progress)
    finally:
        env.close()


def replay(path: str | Path, episode: int, *, allow_stale: bool = False) -> dict[str, Any]:
    """Re-simulate a recorded episode's actions from its seed; compare the milestones reached.

    A dataset whose task fingerprint is not the env's (recorded before a change of the task's
    physics or rules, or before fingerprints) raises `StaleFingerprintError` (a DuetValueError);
    `allow_stale` replays it anyway, with a warning."""
    from duet_envs.env import DuetEnv

    with DemoDataset(path) as ds:
        if not 0 <= episode < len(ds):
            raise IndexError(f"episode {episode} not in {path} ({len(ds)} episodes)")
        attrs = ds.episode_attrs(episode)
        arrays = ds.episode(episode)
        group = ds._file["data"][ds.episode_names[episode]]
        key = "action/executed" if "action/executed" in group else "action/full"
        if key not in group:
            raise DatasetError(f"{path}: episode {ds.episode_names[episode]} lacks action/full, the actions to replay")
        actions = ds._read(group[key], ds.episode_names[episode])
        names = ds.meta["milestones"]
        task = ds.meta["task"]
        ds.check_fingerprint(allow_stale=allow_stale)  # against fingerprint_of(task), the env's below
    env = DuetEnv(task=task, obs_mode="state")
    env.reset(seed=int(attrs["seed"]))
    reached = []
    for action in actions:
        _, _, terminated, truncated, info = env.step(action)
        reached.append([info["milestones"][n] for n in names])
    env.close()
    recorded = arrays["milestones"]
    reached = np.asarray(reached, dtype=bool)
    return {"episode": episode, "seed": int(attrs["seed"]), "steps": len(actions),
            "recorded_final": dict(zip(names, recorded[-1].tolist())),
            "replayed_final": dict(zip(names, reached[-1].tolist())),
            "match": bool(np.array_equal(recorded, reached))}
