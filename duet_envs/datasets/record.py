"""Recording demonstrations with a policy (the scripted experts by default), and replaying them.

Episode i is attempted with seed S + i. By default only successful episodes are kept, as in the
paper ("successfully acquired trajectories"); the recording's attempts, successes and amortised
time per success (AT = total wall time / successes, the paper's measure) go into the metadata.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from duet_envs.datasets.reader import DemoDataset
from duet_envs.datasets.writer import DatasetWriter


def joint_block_indices(layout) -> np.ndarray:
    """Indices of the joint block (joint targets and grasp commands, action order) in the action."""
    idx = [np.arange(s.start, s.stop) for s in layout.segments if s.kind in ("joints", "grasp")]
    return np.concatenate(idx)


def _versions() -> dict[str, str]:
    import h5py
    import mujoco

    import duet_envs

    return {"duet_envs": duet_envs.__version__, "mujoco": mujoco.__version__, "h5py": h5py.__version__,
            "numpy": np.__version__}


def record(task: str, episodes: int, seed: int, out: str | Path, *, policy: str = "expert",
           image_size: int = 224, keep_failures: bool = False, max_attempts: int | None = None,
           overwrite: bool = False, progress: bool = True, vary_tempo: float = 0.0,
           vary_waypoints: float = 0.0, perturb: float = 0.0) -> dict[str, Any]:
    """Record `episodes` kept episodes into `out`; returns the summary stored in the metadata.

    vary_tempo, vary_waypoints: per-episode diversity of a scripted expert's plan (fractions, see
        duet_policies.experts.variation; needs an expert with a plan).
    perturb: DART-style injected noise: the robots execute the policy's joint block plus Gaussian
        noise of this standard deviation (rad, and grasp units), while the dataset records the
        policy's own, corrected action.
    """
    from duet_envs.env import CONTROL_HZ, DuetEnv
    from duet_envs.policy import resolve_policy
    from duet_envs.registration import canonical_task_name

    task = canonical_task_name(task)
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    env = DuetEnv(task=task, obs_mode="rgb", image_size=image_size)
    agent = resolve_policy(policy, task)
    if vary_tempo or vary_waypoints:
        from duet_envs.registration import load

        agent = load("duet_policies.experts.variation:VariedExpert")(agent, vary_tempo, vary_waypoints)
    joints = joint_block_indices(env.layout)
    noise_rng = np.random.default_rng([0xDA27, seed])
    milestone_names = [m.name for m in env.task.milestones]
    meta = {
        "task": task, "fps": CONTROL_HZ, "modality": "robot", "source": f"policy:{policy}",
        "image_size": list(env.image_size), "milestones": milestone_names,
        "action_names": env.layout.names, "joint_block_names": [env.layout.names[i] for i in joints],
        "features": {"obs/g1_rgb": [*env.image_size, 3], "obs/vega1_rgb": [*env.image_size, 3],
                     "obs/pose": [57], "action/joints": [len(joints)], "action/base_velocity": [3],
                     "action/full": [env.action_space.shape[0]], "milestones": [len(milestone_names)]},
        "versions": _versions(),
        "diversity": {"vary_tempo": vary_tempo, "vary_waypoints": vary_waypoints, "perturb": perturb},
    }
    writer = DatasetWriter(out, meta, overwrite=overwrite)
    max_attempts = max_attempts or 3 * episodes
    kept = attempts = successes = 0
    start = time.perf_counter()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=episodes, desc=f"record {task}", unit="ep")
    try:
        while kept < episodes and attempts < max_attempts:
            episode_seed = seed + attempts
            attempts += 1
            buffers: dict[str, list] = {k: [] for k in ("g1_rgb", "vega1_rgb", "pose", "action", "executed",
                                                        "milestones")}
            obs, info = env.reset(seed=episode_seed)
            agent.reset(env=env, seed=episode_seed)
            while True:
                action = np.asarray(agent(obs), dtype=np.float64)
                buffers["g1_rgb"].append(obs["g1_rgb"])
                buffers["vega1_rgb"].append(obs["vega1_rgb"])
                buffers["pose"].append(obs["pose"])
                # Recorded: the policy's action as the env applies it (clipped). Executed: the same,
                # or with DART's noise on the joint block.
                buffers["action"].append(env.validate_action(action))
                executed = action
                if perturb > 0:
                    executed = action.copy()
                    executed[joints] += noise_rng.normal(0.0, perturb, size=len(joints))
                    buffers["executed"].append(env.validate_action(executed))
                obs, _, terminated, truncated, info = env.step(executed)
                buffers["milestones"].append([info["milestones"][n] for n in milestone_names])
                if terminated or truncated:
                    break
            successes += bool(info["is_success"])
            if info["is_success"] or keep_failures:
                # The full action in float64, so that a replay is bit for bit; the training views
                # in float32.
                full = np.asarray(buffers["action"], dtype=np.float64)
                writer.add_episode({
                    "obs/g1_rgb": np.asarray(buffers["g1_rgb"]), "obs/vega1_rgb": np.asarray(buffers["vega1_rgb"]),
                    "obs/pose": np.asarray(buffers["pose"], dtype=np.float32),
                    "action/full": full, "action/joints": full[:, joints].astype(np.float32),
                    "action/base_velocity": full[:, -3:].astype(np.float32),
                    "milestones": np.asarray(buffers["milestones"], dtype=bool),
                    # With DART's noise, what the robots actually executed (replay needs it).
                    **({"action/executed": np.asarray(buffers["executed"], dtype=np.float64)} if perturb > 0 else {}),
                }, {"seed": episode_seed, "task": task, "success": bool(info["is_success"]),
                    "points": float(info["points"])})
                kept += 1
                if bar is not None:
                    bar.update(1)
            if bar is not None:
                bar.set_postfix(attempts=attempts, successes=successes)
    finally:
        wall = time.perf_counter() - start
        summary = recording_summary(attempts, successes, kept, wall)
        writer.finalize(recording=summary)
        if bar is not None:
            bar.close()
        env.close()
    return summary


def recording_summary(attempts: int, successes: int, kept: int, wall_s: float) -> dict[str, Any]:
    """What a recorder stores about its collection: attempts, successes, episodes kept, wall time,
    and the paper's AT, the amortised wall time per success (`duet effort --robot` reads it)."""
    return {"attempts": attempts, "successes": successes, "episodes_kept": kept, "wall_time_s": wall_s,
            "amortised_time_per_success_s": wall_s / successes if successes else None}


def replay(path: str | Path, episode: int) -> dict[str, Any]:
    """Re-simulate a recorded episode's actions from its seed; compare the milestones reached."""
    from duet_envs.env import DuetEnv

    with DemoDataset(path) as ds:
        if not 0 <= episode < len(ds):
            raise IndexError(f"episode {episode} not in {path} ({len(ds)} episodes)")
        attrs = ds.episode_attrs(episode)
        arrays = ds.episode(episode)
        group = ds._file["data"][ds.episode_names[episode]]
        actions = group["action/executed" if "action/executed" in group else "action/full"][()]
        names = ds.meta["milestones"]
        task = ds.meta["task"]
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
