"""The policy protocol, and how a policy is named on the command line.

A policy maps the centralised observation to the centralised action:

    policy.reset(env=env.unwrapped, seed=seed)   # before each episode
    action = policy(observation)                  # every 10 Hz step

`reset` receives the unwrapped `DuetEnv` so that scripted experts can read privileged state (as
ACT's scripted policies read the physics); learned policies ignore it. Policies are named by an
import string resolved at run time, so this package never imports `duet_policies` (or torch).
`resolve_policy` tries these, in this order:

- a built-in name (`BUILTIN_POLICIES`), never shadowed by a file or directory of that name:
  "expert": the task's scripted expert, `duet_policies.experts:make_expert`;
  "zero": hold the reset posture (a baseline that scores what doing nothing scores);
  "random": uniform actions over the action space, seeded by the episode's seed.
- "g1=SPEC,vega1=SPEC": decentralised, one policy per robot (`DecentralisedPolicy`). Each SPEC
  is a built-in name, standing for that robot's part of the centralised policy ("expert"), or
  "package.module:factory" called as `factory(task=NAME, agent=AGENT)` returning an agent
  policy: `reset(env=, seed=, agent=)` and `__call__(agent_observation) -> agent_action`, where
  the agent observation is what the PettingZoo env gives that agent.
- "lerobot:PATH": a checkpoint trained with lerobot's own trainer on an exported dataset, loaded
  by `duet_policies.lerobot_policy:make_policy(task=NAME, path=PATH)` (in the lerobot environment).
- "sb3:RUN" and "rllib:RUN": a run of the RL baselines (benchmarks/rl), trained with
  Stable-Baselines3 or RLlib, loaded by `duet_policies.rl` (the `rl` or `rllib` extra).
- a directory: a trained dual-head ACT run (`duet train --out RUN`), loaded by
  `duet_policies.act.policy:make_policy(task=NAME, path=RUN, allow_stale=...)`. A run directory
  named like a built-in is given with a path: `./expert`. The run must have been trained on data
  of the current env (its task fingerprint, `duet_envs.fingerprint`); `allow_stale=True`
  (`duet eval --allow-stale`) lets an older one act, with a warning.
- "package.module:factory": any callable `factory(task=NAME) -> policy`. The current working
  directory is put at the front of sys.path (unless sys.path has it), so `my_policy:Clap` finds
  `./my_policy.py` whichever way Python was started. Importing a module runs its code, with
  the user's rights: name only modules you trust (as with `python -m`).

A policy may carry `env_kwargs` (a dict, e.g. `{"obs_mode": "rgb", "image_size": 96}`): the
evaluator builds the env with them, since a learned policy can act only on what it was trained on.

A name that stands for nothing, an import string whose module or attribute does not exist, and a
policy without `reset` and `__call__` raise `DuetError`s (one line on the command line); an
exception raised inside a user's module or factory propagates with its traceback.
"""

from __future__ import annotations

import importlib
import os
import sys
from typing import Any, Protocol, runtime_checkable

import numpy as np

from duet_envs.errors import DuetError, DuetImportError, DuetTypeError, DuetValueError
from duet_envs.registration import canonical_task_name, load

BUILTIN_POLICIES = {
    "expert": "duet_policies.experts:make_expert",
    "zero": "duet_envs.policy:HoldPolicy",
    "random": "duet_envs.policy:RandomPolicy",
}
ACT_RUN_LOADER = "duet_policies.act.policy:make_policy"
LEROBOT_LOADER = "duet_policies.lerobot_policy:make_policy"
RL_LOADERS = {"sb3:": "duet_policies.rl:make_sb3_policy", "rllib:": "duet_policies.rl:make_rllib_policy"}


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
            raise DuetValueError(f"a decentralised policy needs one policy per agent {list(AGENTS)}, "
                                 f"got {sorted(agents)}")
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


def _cwd_on_path() -> None:
    """Put the working directory at the front of sys.path unless it is there: the `duet` script's
    own sys.path holds only its install, and `--policy my_policy:Clap` means ./my_policy.py."""
    cwd = os.getcwd()
    if cwd not in sys.path:
        sys.path.insert(0, cwd)
        importlib.invalidate_caches()


def _load_factory(entry: str, label: str, *, ours: bool = False):
    """The factory an import string names; `label` says which policy in the errors.

    ours: `entry` is one of this project's loaders (a built-in, the ACT or lerobot loader), whose
    ImportError can only mean a missing extra; a user's import string is looked up from the
    working directory first, and an ImportError inside the user's module keeps its traceback."""
    if ":" not in entry:
        raise DuetValueError(f"unknown policy {label}: not one of {sorted(BUILTIN_POLICIES)}, a directory "
                             "(a `duet train` run), 'lerobot:PATH', 'sb3:RUN', 'rllib:RUN', or an import string "
                             "'package.module:factory'")
    if not ours:
        _cwd_on_path()
    try:
        return load(entry)
    except DuetError as err:
        where = ""
        if not ours and isinstance(err.__cause__, ImportError):
            where = f" (looked in {os.getcwd()} and on sys.path)"
        # load's message starts with the import string: said once where it is the policy's name.
        text = f"policy {err}" if label == repr(entry) else f"policy {label}: {err}"
        raise DuetValueError(text + where) from err
    except ImportError as err:
        if not ours:
            raise
        raise DuetValueError(f"policy {label}: {err}") from err


def _resolve_agent_policy(spec: str, task: str, agent: str):
    if spec in BUILTIN_POLICIES:
        return _CentralisedPart(resolve_policy(spec, task), agent)
    return _load_factory(spec, f"{spec!r} for agent {agent!r}")(task=task, agent=agent)


def _decentralised_specs(name: str) -> dict[str, str]:
    parts = [part.split("=", 1) for part in name.split(",")]
    if any(len(part) != 2 for part in parts):
        raise DuetValueError(f"decentralised policy {name!r}: give AGENT=SPEC for each robot, separated by commas")
    return {agent.strip(): spec.strip() for agent, spec in parts}


def resolve_policy(name: str, task: str, *, allow_stale: bool = False) -> Policy:
    """Build the policy that `name` stands for, for `task` (the forms and their order are in the
    module's docstring). allow_stale: let a trained run whose task fingerprint is not the current
    env's act, with a warning (passed to the ACT and RL run loaders only; other policies store none)."""
    task = canonical_task_name(task)
    ours = True
    if name in BUILTIN_POLICIES:
        entry, kwargs = BUILTIN_POLICIES[name], {}
    elif "=" in name:
        return DecentralisedPolicy(task, _decentralised_specs(name))
    elif name.startswith("lerobot:"):
        entry, kwargs = LEROBOT_LOADER, {"path": name[len("lerobot:"):]}
    elif name.startswith(tuple(RL_LOADERS)):
        prefix = name[:name.index(":") + 1]
        entry = RL_LOADERS[prefix]
        kwargs = {"path": name[len(prefix):], **({"allow_stale": True} if allow_stale else {})}
    elif os.path.isdir(name):
        entry, kwargs = ACT_RUN_LOADER, {"path": name, **({"allow_stale": True} if allow_stale else {})}
    else:
        entry, kwargs, ours = name, {}, False
    factory = _load_factory(entry, repr(name), ours=ours)
    if not ours:
        policy = factory(task=task, **kwargs)
    else:
        try:
            policy = factory(task=task, **kwargs)
        except ImportError as err:
            # Our loaders import their extra (torch, lerobot) when called: a missing extra.
            raise DuetImportError(f"policy {name!r}: {err}") from err
    if not isinstance(policy, Policy):
        made_by = "" if entry == name else f" (made by {entry})"
        raise DuetTypeError(f"policy {name!r}{made_by} has no reset(env=, seed=) and __call__(obs)")
    return policy
