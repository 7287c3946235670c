"""The RL baselines (benchmarks/rl): a short run of each library, resumed, scored by `duet eval`
and by the dense-return evaluation. Stable-Baselines3 is in the test extra; RLlib pins its own
gymnasium, so its test runs in CI's second environment (`.ci/run`) and is skipped elsewhere."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import duet_envs
from duet_envs.constants import VALIDATION_SEED
from duet_envs.errors import DuetValueError
from duet_envs.evaluation.evaluator import run_episodes
from duet_envs.policy import resolve_policy

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # benchmarks.rl


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _actions(policy, task: str, seed: int, steps: int) -> np.ndarray:
    env = duet_envs.make(task, **policy.env_kwargs)
    obs, _ = env.reset(seed=seed)
    policy.reset(env=env, seed=seed)
    out = []
    for _ in range(steps):
        action = policy(obs)
        out.append(action)
        obs, *_ = env.step(action)
    env.close()
    return np.array(out)


def test_stop_reason_names_the_budget_that_ended_the_run():
    from benchmarks.rl.common import stop_reason

    assert stop_reason(1_001_472, 1_000_000, 5281.5, 2.0).endswith("the --steps budget (1000000)")
    assert stop_reason(900_000, 1_000_000, 7200.4, 2.0).endswith("the --max-hours budget (2 h)")
    assert stop_reason(900_000, 1_000_000, 3600.0, 2.0).endswith("neither budget (interrupted)")
    assert stop_reason(1_001_472, 1_000_000, 5281.5, 2.0).startswith("stopped at 1001472 env steps and 1.47 h")


def test_sb3_ppo_run_resumes_and_is_scored_by_duet_eval(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    from benchmarks.rl import evaluate, sb3_ppo
    from benchmarks.rl.common import dense_returns

    out = tmp_path / "ppo" / "DollPassing"  # a directory of runs by task, as a leaderboard entry names one
    common = ["--task", "DollPassing", "--out", str(out), "--n-envs", "4", "--save-every", "2048",
              "--val-every", "2048", "--val-episodes", "2"]
    assert sb3_ppo.main(common + ["--steps", "2048"]) == 0
    assert "stopped at 2048 env steps" in capsys.readouterr().out.splitlines()[-1]
    meta = json.loads((out / "run.json").read_text())
    assert meta["env_steps"] == 2048 and meta["library"] == "stable-baselines3"
    assert meta["fingerprint"] == duet_envs.make("DollPassing").fingerprint
    assert meta["env_kwargs"] == {"obs_mode": "state", "reward_mode": "dense", "control_mode": "joint_delta"}
    assert meta["hyperparameters"]["initial_mean"] == "hold"
    first = _rows(out / "curve.csv")
    assert len(first) == 4  # four copies, 512 steps each: one 300-step episode apiece
    assert {"env_steps", "episode_return", "points", "success", "milestone_initial_grasp"} <= set(first[0])
    assert all(0 < float(r["episode_return"]) <= 300 for r in first)  # dense: at most 1 per step
    assert (out / "curve.png").stat().st_size > 0
    with pytest.raises(SystemExit):  # a second start into the same run directory is refused
        sb3_ppo.main(common + ["--steps", "2048"])
    assert sb3_ppo.main(common + ["--steps", "4096", "--resume"]) == 0
    meta = json.loads((out / "run.json").read_text())
    assert meta["env_steps"] == 4096 and meta["starts"] == 2
    assert meta["first_reset_seeds"] == [300004, 300007]  # the resumed copies start from new scenes
    rows = _rows(out / "curve.csv")
    assert rows[:4] == first and len(rows) >= 8

    # Checkpoint selection: one validation row per 2048 steps, on the same validation seeds; the best
    # is kept whole in OUT/best, and scoring it again reproduces its validation score exactly.
    validation = _rows(out / "validation.csv")
    assert [int(r["env_steps"]) for r in validation] == [2048, 4096]
    best = json.loads((out / "best" / "run.json").read_text())
    top = max(validation, key=lambda r: float(r["mean_return"]))
    assert best["validation"]["env_steps"] == int(top["env_steps"]) == best["env_steps"]
    assert best["validation"]["mean_return"] == float(top["mean_return"]) == meta["best"]["mean_return"]
    rescored = dense_returns("DollPassing", resolve_policy(f"sb3:{out / 'best'}", "DollPassing"), meta["env_kwargs"],
                             2, VALIDATION_SEED)
    assert rescored["mean_return"] == best["validation"]["mean_return"]

    assert resolve_policy(f"sb3:{out.parent}", "DollPassing").path == out
    policy = resolve_policy(f"sb3:{out}", "DollPassing")
    assert policy.env_kwargs == {"obs_mode": "state", "control_mode": "joint_delta"}
    np.testing.assert_array_equal(_actions(policy, "DollPassing", 5, 15), _actions(policy, "DollPassing", 5, 15))
    records = run_episodes("DollPassing", f"sb3:{out}", [100000])
    assert records[0]["env"]["control_mode"] == "joint_delta" and records[0]["steps"] == 300

    report = tmp_path / "evaluation.json"
    assert evaluate.main([f"sb3:{out}", "--episodes", "2", "--out", str(report)]) == 0
    scores = json.loads(report.read_text())["tasks"]["DollPassing"]["policies"]
    assert set(scores) == {f"sb3:{out}", "random", "zero"}
    assert scores["random"]["ratio_to_random"] == 1.0
    assert [e["seed"] for e in scores["zero"]["episodes"]] == [100000, 100001]

    meta["fingerprint"] = "0" * 16  # a run of other physics is refused, with the remedy
    (out / "run.json").write_text(json.dumps(meta))
    with pytest.raises(DuetValueError, match="retrain"):
        resolve_policy(f"sb3:{out}", "DollPassing")
    with pytest.raises(DuetValueError, match="trained on DollPassing"):
        resolve_policy(f"sb3:{out}", "BoardTilting")
    with pytest.raises(DuetValueError, match="no run.json"):
        resolve_policy(f"sb3:{tmp_path}", "DollPassing")


def test_rllib_mappo_run_resumes_and_its_actors_ignore_the_critics_state(tmp_path):
    pytest.importorskip("torch")
    # Triton (torch._dynamo) segfaults if it loads after ray.rllib has loaded MuJoCo's EGL: first.
    import torch._dynamo  # noqa: F401

    pytest.importorskip("ray.rllib", exc_type=ImportError)  # ray without its rllib extra: ImportError
    out = tmp_path / "mappo"
    script = [sys.executable, str(ROOT / "benchmarks" / "rl" / "rllib_mappo.py"), "--task", "DollPassing",
              "--out", str(out), "--save-every", "2048", "--envs-per-runner", "2", "--val-every", "2048",
              "--val-episodes", "2"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    subprocess.run(script + ["--steps", "2048"], check=True, env=env, timeout=600)
    meta = json.loads((out / "run.json").read_text())
    assert meta["library"] == "rllib" and meta["env_steps"] >= 2048
    assert meta["hyperparameters"]["initial_mean"] == "hold" and meta["hyperparameters"]["model"]["log_std_init"] == -2.5
    first = _rows(out / "curve.csv")
    assert first and all(0 < float(r["episode_return"]) <= 300 for r in first)
    subprocess.run(script + ["--steps", "4096", "--resume"], check=True, env=env, timeout=600)
    meta = json.loads((out / "run.json").read_text())
    assert meta["env_steps"] >= 4096 and _rows(out / "curve.csv")[:len(first)] == first

    import torch

    from benchmarks.rl.common import dense_returns

    # Checkpoint selection as in the SB3 baseline: a validation row per scoring, the best kept whole
    # in OUT/best, which scores the same again when loaded as `duet eval` loads it.
    validation = _rows(out / "validation.csv")
    assert len(validation) == 2 and int(validation[0]["env_steps"]) >= 2048
    best = json.loads((out / "best" / "run.json").read_text())
    top = max(validation, key=lambda r: float(r["mean_return"]))
    assert best["validation"]["env_steps"] == int(top["env_steps"]) == best["env_steps"]
    assert best["validation"]["mean_return"] == float(top["mean_return"]) == meta["best"]["mean_return"]
    rescored = dense_returns("DollPassing", resolve_policy(f"rllib:{out / 'best'}", "DollPassing"),
                             meta["env_kwargs"], 2, VALIDATION_SEED)
    assert rescored["mean_return"] == best["validation"]["mean_return"]

    policy = resolve_policy(f"rllib:{out}", "DollPassing")
    np.testing.assert_array_equal(_actions(policy, "DollPassing", 5, 10), _actions(policy, "DollPassing", 5, 10))
    # Decentralised execution: the actor's output does not depend on the simulator-state part.
    module = policy.modules["vega1"]
    own = module.own
    obs = torch.zeros((2, module.observation_space.shape[0]))
    obs[1, own:] = torch.randn(obs.shape[1] - own)
    with torch.no_grad():
        inputs = module.forward_inference({"obs": obs})["action_dist_inputs"]
        assert torch.equal(inputs[0], inputs[1])
        values = module.compute_values({"obs": obs})
    assert values[0] != values[1]  # while the critic reads it
    records = run_episodes("DollPassing", f"rllib:{out}", [100000])
    assert records[0]["env"]["control_mode"] == "joint_delta"


def test_rllib_actor_starts_at_its_initial_mean():
    """The actor's head starts at 0.01 of its weights: the first mean is about `initial_mean`, the
    hold action the baseline passes (so the first episodes do not drop what the hands hold)."""
    pytest.importorskip("torch")
    import torch._dynamo  # noqa: F401

    pytest.importorskip("ray.rllib", exc_type=ImportError)
    import torch
    from duet_policies.rllib_modules import CentralisedCriticModule
    from gymnasium import spaces
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    mean = [0.5, -1.0, 0.0, 1.0]
    obs_space = spaces.Box(-10.0, 10.0, (12,), np.float32)
    module = RLModuleSpec(module_class=CentralisedCriticModule, observation_space=obs_space,
                          action_space=spaces.Box(-1.0, 1.0, (4,), np.float32),
                          model_config={"own": 8, "hiddens": [32, 32], "log_std_init": -2.5,
                                        "initial_mean": mean}).build()
    with torch.no_grad():
        inputs = module.forward_inference({"obs": torch.as_tensor(
            np.random.default_rng(0).uniform(-10, 10, (64, 12)), dtype=torch.float32)})["action_dist_inputs"]
    np.testing.assert_allclose(inputs[:, :4].numpy(), np.tile(mean, (64, 1)), atol=0.05)
    np.testing.assert_array_equal(inputs[:, 4:].numpy(), np.full((64, 4), -2.5, np.float32))
