"""RLlib pieces of the multi-agent PPO baseline (benchmarks/rl/rllib_mappo.py): the env and the
RLModule with a centralised critic. Here, in an importable package, because an RLlib checkpoint
names its module class by import path: `duet eval --policy rllib:RUN` restores it from here.

## The env (`DuetMultiAgentEnv`)

The PettingZoo env (`duet_envs.parallel_env`) as an RLlib `MultiAgentEnv`: agents "g1" and
"vega1", each with its own action (its part of the centralised action) and an observation that is
its own flattened PettingZoo observation (`gymnasium.spaces.flatten`: joints, grasps, its
keypoints, the objects) followed by the centralised simulator state (`DuetParallelEnv.state()`:
every qpos, qvel, actuator activation and mocap pose). Both agents receive the team reward.

## The module (`CentralisedCriticModule`): decentralised actors, a centralised critic

RLlib's new API stack (RLModule and Learner) has no built-in centralised critic; this module is
one, as MAPPO has it (Yu et al. 2022): the actor reads only the first `own` numbers of the
observation (the agent's own view), the critic all of it (the agent's view and the simulator
state). So execution is decentralised (a test checks that an action does not change with the state
part) and only training sees the state. Actor: an MLP to the means of a diagonal Gaussian, with a
learned log standard deviation per action (initial `log_std_init`); critic: an MLP to one value.
The actor's last layer starts with its weights scaled by 0.01 (the policy-head gain of MAPPO and
SB3), so that its first mean is about its bias: `initial_mean` (benchmarks/rl/rllib_mappo.py
passes the agent's hold action) or 0.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.apis import ValueFunctionAPI
from ray.rllib.core.rl_module.torch import TorchRLModule
from ray.rllib.env.multi_agent_env import MultiAgentEnv

import duet_envs
from duet_envs.constants import AGENTS


class DuetMultiAgentEnv(MultiAgentEnv):
    """config: {"task": NAME, "env_kwargs": {...}} (obs_mode "state"; the env kwargs of
    benchmarks/rl/common.py)."""

    def __init__(self, config: dict | None = None):
        super().__init__()
        config = dict(config or {})
        self.penv = duet_envs.parallel_env(config.get("task", "TrashCollection"), **config.get("env_kwargs", {}))
        self.agents = self.possible_agents = list(AGENTS)
        state_size = self.penv.state_space.shape[0]
        self.own_sizes = {a: spaces.flatdim(self.penv.observation_space(a)) for a in self.agents}
        self.observation_spaces = {}
        for a in self.agents:
            own = spaces.flatten_space(self.penv.observation_space(a))
            self.observation_spaces[a] = spaces.Box(
                np.concatenate([own.low, np.full(state_size, -np.inf)]).astype(np.float32),
                np.concatenate([own.high, np.full(state_size, np.inf)]).astype(np.float32), dtype=np.float32)
        self.action_spaces = {a: self.penv.action_space(a) for a in self.agents}

    def _observations(self, obs: dict) -> dict:
        state = self.penv.state()
        return {a: np.concatenate([spaces.flatten(self.penv.observation_space(a), obs[a]), state]).astype(np.float32)
                for a in self.agents}

    def reset(self, *, seed=None, options=None):
        obs, infos = self.penv.reset(seed=seed)
        return self._observations(obs), infos

    def step(self, action_dict):
        obs, rewards, terminated, truncated, infos = self.penv.step(action_dict)
        done_t, done_tr = all(terminated.values()), all(truncated.values())
        terminated["__all__"], truncated["__all__"] = done_t, done_tr
        return self._observations(obs), rewards, terminated, truncated, infos

    def close(self):
        self.penv.close()


def _mlp(sizes: list[int]) -> torch.nn.Sequential:
    layers: list[torch.nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(torch.nn.Linear(a, b))
        if i < len(sizes) - 2:
            layers.append(torch.nn.Tanh())
    return torch.nn.Sequential(*layers)


class CentralisedCriticModule(TorchRLModule, ValueFunctionAPI):
    """model_config: {"own": the agent's own observation size, "hiddens": [256, 256],
    "log_std_init": -1.0, "initial_mean": the actor's first mean, one number per action (optional;
    0s)}."""

    def setup(self):
        own = int(self.model_config["own"])
        hiddens = list(self.model_config.get("hiddens", [256, 256]))
        n_actions = int(np.prod(self.action_space.shape))
        self.own = own
        self.actor = _mlp([own, *hiddens, n_actions])
        initial_mean = self.model_config.get("initial_mean")
        with torch.no_grad():
            self.actor[-1].weight.mul_(0.01)
            self.actor[-1].bias.copy_(torch.zeros(n_actions) if initial_mean is None
                                      else torch.as_tensor(initial_mean, dtype=torch.float32))
        self.log_std = torch.nn.Parameter(torch.full((n_actions,), float(self.model_config.get("log_std_init", -1.0))))
        if not self.inference_only:
            self.critic = _mlp([int(self.observation_space.shape[0]), *hiddens, 1])

    def _forward(self, batch, **kwargs):
        mean = self.actor(batch[Columns.OBS][..., : self.own])
        return {Columns.ACTION_DIST_INPUTS: torch.cat([mean, self.log_std.expand_as(mean)], dim=-1)}

    def compute_values(self, batch, embeddings=None):
        return self.critic(batch[Columns.OBS]).squeeze(-1)


def action_means(module: CentralisedCriticModule, own_observation: np.ndarray) -> np.ndarray:
    """The actor's deterministic action (the Gaussian's mean) for one agent's own flattened view."""
    with torch.no_grad():
        return module.actor(torch.as_tensor(own_observation, dtype=torch.float32)[None])[0].numpy()


def env_creator(config: dict) -> gym.Env:
    return DuetMultiAgentEnv(config)
