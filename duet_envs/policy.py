"""The policy protocol, and how a policy is named on the command line.

A policy maps the centralised observation to the centralised action:

    policy.reset(env=env.unwrapped, seed=seed)   # before each episode
    action = policy(observation)                  # every 10 Hz step

`reset` receives the unwrapped `DuetEnv` so that scripted experts can read privileged state (as
ACT's scripted policies read the physics); learned policies ignore it. Policies are named by an
import string resolved at run time, so this package never imports `policies` (or torch):

- "expert": the task's scripted expert, `policies.experts:make_expert`.
- "zero": hold the reset posture (a baseline that scores what doing nothing scores).
- "random": uniform actions over the action space, seeded by the episode's seed.
- "package.module:factory": any callable `factory(task=NAME) -> policy`.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from duet_envs.registration import canonical_task_name, load

BUILTIN_POLICIES = {
    "expert": "policies.experts:make_expert",
    "zero": "duet_envs.policy:HoldPolicy",
    "random": "duet_envs.policy:RandomPolicy",
}


@runtime_checkable
class Policy(Protocol):
    def reset(self, *, env: Any, seed: int | None) -> None: ...

    def __call__(self, observation: dict[str, np.ndarray]) -> np.ndarray: ...


class HoldPolicy:
    """Holds every joint at its reset position, hands open, base still."""

    def __init__(self, task: str):
        self.task = task
        self._action: np.ndarray | None = None

    def reset(self, *, env, seed: int | None) -> None:
        self._action = env.hold_action()

    def __call__(self, observation):
        return self._action.copy()


class RandomPolicy:
    """Uniform random actions over the env's action space; the same seed, the same actions."""

    def __init__(self, task: str):
        self.task = task
        self._space = None
        self._rng = np.random.default_rng()

    def reset(self, *, env, seed: int | None) -> None:
        self._space = env.action_space
        self._rng = np.random.default_rng(None if seed is None else [0x2A2D, seed])

    def __call__(self, observation):
        return self._rng.uniform(self._space.low, self._space.high)


def resolve_policy(name: str, task: str) -> Policy:
    """Build the policy that `name` stands for, for `task`."""
    task = canonical_task_name(task)
    entry = BUILTIN_POLICIES.get(name, name)
    if ":" not in entry:
        raise ValueError(f"unknown policy {name!r}: use one of {sorted(BUILTIN_POLICIES)} "
                         "or an import string 'package.module:factory'")
    try:
        factory = load(entry)
    except ImportError as err:
        raise ValueError(f"policy {name!r}: cannot import {entry!r} ({err})") from err
    policy = factory(task=task)
    if not isinstance(policy, Policy):
        raise TypeError(f"policy {name!r} ({entry}) has no reset(env=, seed=) and __call__(obs)")
    return policy
