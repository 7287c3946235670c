"""The policy protocol, and how a policy is named on the command line.

A policy maps the centralised observation to the centralised action:

    policy.reset(env=env.unwrapped, seed=seed)   # before each episode
    action = policy(observation)                  # every 10 Hz step

`reset` receives the unwrapped `DuetEnv` so that scripted experts can read privileged state (as
ACT's scripted policies read the physics); learned policies ignore it. Policies are named by an
import string resolved at run time, so this package never imports `policies` (or torch):

- "expert": the task's scripted expert, `duet_policies.experts:make_expert`.
- "zero": hold the reset posture (a baseline that scores what doing nothing scores).
- "random": uniform actions over the action space, seeded by the episode's seed.
- "package.module:factory": any callable `factory(task=NAME) -> policy`.
- a directory: a trained dual-head ACT run (`duet train --out RUN`), loaded by
  `duet_policies.act.policy:make_policy(task=NAME, path=RUN)`.
- "lerobot:PATH": a checkpoint trained with lerobot's own trainer on an exported dataset, loaded
  by `duet_policies.lerobot_policy:make_policy(task=NAME, path=PATH)` (in the lerobot environment).

A policy may carry `env_kwargs` (a dict, e.g. `{"obs_mode": "rgb", "image_size": 96}`): the
evaluator builds the env with them, since a learned policy can act only on what it was trained on.
- "g1=SPEC,vega1=SPEC": decentralised, one policy per robot (`DecentralisedPolicy`). Each SPEC
  is "zero", "random", a centralised policy name whose part for that robot is used ("expert"),
  or "package.module:factory" called as `factory(task=NAME, agent=AGENT)` returning an agent
  policy: `reset(env=, seed=, agent=)` and `__call__(agent_observation) -> agent_action`, where
  the agent observation is what the PettingZoo env gives that agent.
"""

from __future__ import annotations

import os
from typing import Any, Protocol, runtime_checkable

import numpy as np

from duet_envs.registration import canonical_task_name, load

BUILTIN_POLICIES = {
    "expert": "duet_policies.experts:make_expert",
    "zero": "duet_envs.policy:HoldPolicy",
    "random": "duet_envs.policy:RandomPolicy",
}
ACT_RUN_LOADER = "duet_policies.act.policy:make_policy"
LEROBOT_LOADER = "duet_policies.lerobot_policy:make_policy"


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


class _CentralisedPart:
    """An agent's part of a centralised policy's action (it sees the centralised observation)."""

    wants_centralised = True

    def __init__(self, policy: Policy, agent: str):
        self.policy, self.agent = policy, agent

    def reset(self, *, env, seed, agent) -> None:
        self.slice = env.layout.agent_slices[agent]
        self.policy.reset(env=env, seed=seed)

    def __call__(self, observation):
        return np.asarray(self.policy(observation))[self.slice]


class DecentralisedPolicy:
    """One policy per robot, each acting on its own agent observation (the PettingZoo view); the
    centralised action is their parts side by side."""

    def __init__(self, task: str, agents: dict[str, str]):
        from duet_envs.parallel import AGENTS

        if sorted(agents) != sorted(AGENTS):
            raise ValueError(f"a decentralised policy needs one policy per agent {list(AGENTS)}, got {sorted(agents)}")
        self.task = task
        self.agents = {agent: _resolve_agent_policy(spec, task, agent) for agent, spec in agents.items()}

    def reset(self, *, env, seed: int | None) -> None:
        self.layout = env.layout
        self.size = env.action_space.shape[0]
        for agent, policy in self.agents.items():
            policy.reset(env=env, seed=None if seed is None else seed * 2 + (agent == "vega1"), agent=agent)

    def __call__(self, observation):
        from duet_envs.parallel import agent_observations

        per_agent = agent_observations(observation)
        action = np.zeros(self.size)
        for agent, policy in self.agents.items():
            seen = observation if getattr(policy, "wants_centralised", False) else per_agent[agent]
            action[self.layout.agent_slices[agent]] = policy(seen)
        return action


def _load_factory(entry: str, label: str):
    """The factory an import string names; `label` says which policy in the errors."""
    if ":" not in entry:
        raise ValueError(f"unknown policy {label}: use one of {sorted(BUILTIN_POLICIES)} "
                         "or an import string 'package.module:factory'")
    try:
        return load(entry)
    except ImportError as err:
        raise ValueError(f"policy {label}: cannot import {entry!r} ({err})") from err


def _resolve_agent_policy(spec: str, task: str, agent: str):
    if spec in BUILTIN_POLICIES:
        return _CentralisedPart(resolve_policy(spec, task), agent)
    return _load_factory(spec, f"{spec!r} for agent {agent!r}")(task=task, agent=agent)


def resolve_policy(name: str, task: str) -> Policy:
    """Build the policy that `name` stands for, for `task`."""
    task = canonical_task_name(task)
    if "=" in name:
        agents = dict(part.split("=", 1) for part in name.split(","))
        return DecentralisedPolicy(task, {a.strip(): s.strip() for a, s in agents.items()})
    if name.startswith("lerobot:"):
        entry, kwargs = LEROBOT_LOADER, {"path": name[len("lerobot:"):]}
    elif os.path.isdir(name):
        entry, kwargs = ACT_RUN_LOADER, {"path": name}
    else:
        entry, kwargs = BUILTIN_POLICIES.get(name, name), {}
    policy = _load_factory(entry, repr(name))(task=task, **kwargs)
    if not isinstance(policy, Policy):
        raise TypeError(f"policy {name!r} ({entry}) has no reset(env=, seed=) and __call__(obs)")
    return policy
