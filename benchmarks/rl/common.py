"""What the RL baselines share: the env they train on, the run directory, the learning curve, and
the dense-return evaluation that their floor is measured with.

The env: the Gymnasium id with `obs_mode="state"` (joints, grasps, Vega1's base, the pose, the
objects), `reward_mode="dense"` (duet_envs.tasks.shaping, at most 1 per step) and a normalised
control mode ("joint_delta" by default: every action number in [-1, 1]), its observation
flattened to one float vector by gymnasium's `FlattenObservation` (`spaces.flatten` of the Dict
space, the order the policy adapters in `duet_policies.rl` use too).

A run directory (`--out`) holds `run.json` (library, task, env kwargs, task fingerprint,
observation size, hyperparameters, seed, env steps done, wall time, provenance), the library's
checkpoint, `curve.csv` (one row per finished training episode: env steps, wall seconds, dense
return, points, success, each milestone) and `curve.png` (dense return and milestone rates
against env steps). Every file is written atomically.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import FlattenObservation

import duet_envs
from duet_envs.constants import TEST_SEED
from duet_envs.io import atomic_path, write_json_atomic, write_text_atomic

ENV_KWARGS = {"obs_mode": "state", "reward_mode": "dense", "control_mode": "joint_delta"}
RL_CONTROL_MODES = ("joint_delta", "ee_delta")


def env_kwargs(control_mode: str) -> dict:
    if control_mode not in RL_CONTROL_MODES:
        raise SystemExit(f"error: --control-mode must be one of {RL_CONTROL_MODES} (normalised actions), "
                         f"got {control_mode!r}")
    return {**ENV_KWARGS, "control_mode": control_mode}


def make_env(task: str, kwargs: dict) -> gym.Env:
    """One training env: the registered id (so TimeLimit ends episodes at the task's clip),
    flattened."""
    return FlattenObservation(gym.make(f"Duet/{duet_envs.canonical_task_name(task)}-v0", **kwargs))


class Curve:
    """The learning curve: one row per finished training episode, appended and rewritten
    atomically (a run resumed from its checkpoint keeps the rows up to that checkpoint)."""

    def __init__(self, path: Path, milestones: list[str]):
        self.path = Path(path)
        self.milestones = list(milestones)
        self.columns = ["env_steps", "wall_s", "episode_return", "points", "success"] + \
            [f"milestone_{m}" for m in self.milestones]
        self.rows: list[dict] = []

    def load(self, upto_steps: int) -> None:
        """Rows of an earlier run up to `upto_steps` env steps (its last checkpoint)."""
        self.rows = read_csv(self.path, self.columns, upto_steps)

    def add(self, env_steps: int, wall_s: float, episode_return: float, info: dict) -> None:
        row = {"env_steps": env_steps, "wall_s": round(wall_s, 2), "episode_return": episode_return,
               "points": float(info["points"]), "success": float(info["is_success"])}
        for m in self.milestones:
            row[f"milestone_{m}"] = float(info["milestones"][m])
        self.rows.append(row)

    def write(self, title: str, validation: list[dict] | None = None) -> None:
        write_csv(self.path, self.columns, self.rows)
        self.plot(title, validation)

    def plot(self, title: str, validation: list[dict] | None = None, window: int = 20) -> None:
        """curve.png: the dense return (each episode, and a running mean over `window`) and each
        milestone's rate (running mean) against env steps; with `validation` (rows of
        `validation_row`), the validation scores of the checkpoints too (deterministic actions,
        where the training episodes sample)."""
        if not self.rows:
            return
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        steps = np.array([r["env_steps"] for r in self.rows])
        returns = np.array([r["episode_return"] for r in self.rows])
        fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
        top.plot(steps, returns, ".", alpha=0.3, color="tab:blue", label="episode")
        top.plot(steps, running_mean(returns, window), color="tab:blue", label=f"mean of {window}")
        if validation:
            top.plot([r["env_steps"] for r in validation], [r["mean_return"] for r in validation], "o-",
                     color="tab:red", label=f"validation (mean of {validation[0]['episodes']})")
            for m in self.milestones:
                bottom.plot([r["env_steps"] for r in validation], [r[f"milestone_{m}"] for r in validation], "o:",
                            label=f"{m}, validation")
        top.set_ylabel("dense return")
        top.legend(loc="upper left")
        top.set_title(title)
        for m in self.milestones:
            bottom.plot(steps, running_mean(np.array([r[f"milestone_{m}"] for r in self.rows]), window), label=m)
        bottom.set_ylim(-0.05, 1.05)
        bottom.set_ylabel(f"milestone rate (mean of {window})")
        bottom.set_xlabel("env steps")
        bottom.legend(loc="upper left")
        fig.tight_layout()
        with atomic_path(self.path.with_suffix(".png")) as tmp:
            fig.savefig(tmp, format="png", dpi=100)
        plt.close(fig)


VALIDATION_COLUMNS = ["env_steps", "wall_s", "episodes", "mean_return", "ci95_low", "ci95_high", "success_rate",
                      "mean_points"]


def validation_row(env_steps: int, wall_s: float, scores: dict) -> dict:
    """One row of `validation.csv`: a checkpoint's `dense_returns` on the validation seeds."""
    row = {"env_steps": int(env_steps), "wall_s": round(wall_s, 2), "episodes": len(scores["episodes"]),
           "mean_return": scores["mean_return"], "ci95_low": scores["return_ci95"][0],
           "ci95_high": scores["return_ci95"][1], "success_rate": scores["success_rate"],
           "mean_points": scores["mean_points"]}
    row.update({f"milestone_{m}": v for m, v in scores["milestone_rates"].items()})
    return row


class Selection:
    """Checkpoint selection, as the baselines share it: the validation rows of a run directory
    (`validation.csv`) and the best so far (the row kept in `OUT/best/run.json`). A resumed run
    (`done_before` env steps at its checkpoint) keeps the rows and the best up to that checkpoint."""

    def __init__(self, out: Path, milestones: list[str], done_before: int = 0, resume: bool = False):
        self.out = Path(out)
        self.columns = VALIDATION_COLUMNS + [f"milestone_{m}" for m in milestones]
        self.rows = read_csv(self.out / "validation.csv", self.columns, done_before)
        best_path = self.out / "best" / "run.json"
        self.best = json.loads(best_path.read_text())["validation"] if resume and best_path.exists() else None
        if self.best is not None and self.best["env_steps"] > done_before:
            self.best = None  # saved after the checkpoint the run resumes from: that stretch is trained again

    def add(self, env_steps: int, wall_s: float, scores: dict) -> tuple[dict, bool]:
        """Record one scoring (`dense_returns` on the validation seeds); returns its row and whether
        it is the best yet (the caller then saves the checkpoint into OUT/best)."""
        row = validation_row(env_steps, wall_s, scores)
        self.rows.append(row)
        write_csv(self.out / "validation.csv", self.columns, self.rows)
        is_best = self.best is None or row["mean_return"] > self.best["mean_return"]
        if is_best:
            self.best = row
        print(f"{env_steps} env steps: validation return {row['mean_return']:.1f}, best "
              f"{self.best['mean_return']:.1f} at {self.best['env_steps']}", flush=True)
        return row, is_best

    def due_at_end(self, env_steps: int) -> bool:
        """Whether the final policy still needs scoring (no row yet at `env_steps`)."""
        return not self.rows or self.rows[-1]["env_steps"] != env_steps


def read_csv(path: Path, columns: list[str], upto_steps: int) -> list[dict]:
    """The rows of a CSV written by `write_csv` up to `upto_steps` env steps (a resumed run's last
    checkpoint); its columns must be `columns`."""
    if not Path(path).exists():
        return []
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        if reader.fieldnames != columns:
            raise SystemExit(f"error: {path}: columns {reader.fieldnames} are not this run's {columns}")
        rows = [{k: int(v) if k in ("env_steps", "episodes") else float(v) for k, v in row.items()} for row in reader]
    return [row for row in rows if row["env_steps"] <= upto_steps]


def write_csv(path: Path, columns: list[str], rows: list[dict]) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomic(path, buf.getvalue())


def running_mean(values: np.ndarray, window: int) -> np.ndarray:
    out = np.empty(len(values))
    for i in range(len(values)):
        out[i] = values[max(0, i + 1 - window):i + 1].mean()
    return out


def write_run(out: Path, payload: dict) -> None:
    write_json_atomic(Path(out) / "run.json", payload)


def dense_returns(task: str, policy, kwargs: dict, episodes: int, seed: int = TEST_SEED) -> dict:
    """Score `policy` (the `duet_envs.policy` protocol) on `episodes` seeds from `seed` (the held-out
    test range by default) in the env of `kwargs`: per episode the dense return, points, success
    and milestones. The same seeds for every policy, so rows of one table are paired."""
    env = duet_envs.make(task, **kwargs)
    rows = []
    for i in range(episodes):
        obs, info = env.reset(seed=seed + i)
        policy.reset(env=env, seed=seed + i)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            total += reward
            done = terminated or truncated
        rows.append({"seed": seed + i, "return": total, "points": info["points"], "success": bool(info["is_success"]),
                     "milestones": dict(info["milestones"]), "unstable": bool(info["physics_unstable"])})
    env.close()
    returns = np.array([r["return"] for r in rows])
    half = 1.96 * returns.std(ddof=1) / math.sqrt(len(returns)) if len(returns) > 1 else float("nan")
    names = list(rows[0]["milestones"]) if rows else []
    return {"episodes": rows, "mean_return": float(returns.mean()), "return_ci95": [float(returns.mean() - half),
            float(returns.mean() + half)], "success_rate": float(np.mean([r["success"] for r in rows])),
            "milestone_rates": {m: float(np.mean([r["milestones"][m] for r in rows])) for m in names},
            "mean_points": float(np.mean([r["points"] for r in rows])), "seed": seed}


class WallClock:
    """Seconds spent in this run, across resumes (`before` is what earlier sessions spent)."""

    def __init__(self, before: float = 0.0):
        self.before = float(before)
        self.start = time.monotonic()

    def __call__(self) -> float:
        return self.before + time.monotonic() - self.start


# Both scripts' default `--steps`: out of reach on purpose, so that `--max-hours` ends a run
# unless a step budget is given.
UNBOUNDED_STEPS = 10_000_000
STEPS_HELP = "env steps in all (the default is meant to be out of reach: --max-hours ends the run)"


def stop_reason(env_steps: int, max_steps: int, wall_s: float, max_hours: float) -> str:
    """The line a run prints when it stops: which of its two budgets (`--steps`, `--max-hours`)
    ended it, so a run that stops early is not read as one that spent its wall-time budget."""
    which = (f"the --steps budget ({max_steps})" if env_steps >= max_steps
             else f"the --max-hours budget ({max_hours:g} h)" if wall_s >= max_hours * 3600
             else "neither budget (interrupted)")
    return f"stopped at {env_steps} env steps and {wall_s / 3600:.2f} h: {which}"


def threads(n: int) -> None:
    """Pin torch's intra-op threads (a learner beside env processes on a small machine)."""
    import torch

    torch.set_num_threads(n)
    os.environ.setdefault("OMP_NUM_THREADS", str(n))
