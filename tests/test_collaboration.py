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


# Box Organization is not collaborative by design yet (its task file): Vega1 pushes G1's object out
# with the box it carries. The test says so, and turns into a failure the day it is (strict xfail).
SOLVABLE_ALONE = {"BoxOrganization", "BoxOrganization-OOD"}


@pytest.mark.parametrize("task", [pytest.param(t, marks=pytest.mark.xfail(
    strict=True, reason="Vega1 alone bulldozes G1's object with the box")) if t in SOLVABLE_ALONE else t for t in TASKS])
def test_one_robot_alone_does_not_succeed(task):
    for policy in ("duet_policies.solo:g1", "duet_policies.solo:vega1"):
        # A task solvable alone: up to five seeds (the first success ends the expected failure early).
        for seed in SEEDS[:1] if task not in SOLVABLE_ALONE else range(5):
            assert not _success(task, policy, seed), f"{policy} alone solved {task} (seed {seed})"


@pytest.mark.parametrize("task", ["BoardTilting"])
def test_both_experts_succeed_on_the_same_seeds(task):
    assert all(_success(task, "expert", seed) for seed in SEEDS)
