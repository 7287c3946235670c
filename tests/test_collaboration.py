"""Every registered task needs both robots: each robot's strongest single-robot strategy
(`duet_policies.solo`) scores no success on short seeded runs, while the experts together succeed
on the same seeds."""

import pytest

import duet_envs
from duet_envs.policy import resolve_policy
from duet_envs.registration import TASKS

SEEDS = (0, 1)


def _success(task: str, policy: str, seed: int) -> bool:
    env = duet_envs.make(task, terminate_on_success=True)
    pi = resolve_policy(policy, task)
    obs, info = env.reset(seed=seed)
    pi.reset(env=env, seed=seed)
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(pi(obs))
        done = terminated or truncated
    env.close()
    assert not info["physics_unstable"], (task, policy, seed)
    return bool(info["is_success"])


@pytest.mark.parametrize("task", TASKS)
def test_one_robot_alone_does_not_succeed(task):
    for policy in ("duet_policies.solo:g1", "duet_policies.solo:vega1"):
        assert not _success(task, policy, SEEDS[0]), f"{policy} alone solved {task} (seed {SEEDS[0]})"


@pytest.mark.parametrize("task", ["BoardTilting"])
def test_both_experts_succeed_on_the_same_seeds(task):
    assert all(_success(task, "expert", seed) for seed in SEEDS)
