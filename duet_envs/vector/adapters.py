"""The PettingZoo view as a Gymnasium env.

The PettingZoo ParallelEnv has two agents with different spaces (G1's action has 19 numbers,
Vega1's 25, and Dict observations). `parallel_to_gym` wraps it as one Gymnasium env whose action
and observation are Dicts keyed by agent; that vectorises with `gymnasium.vector` (or
`DuetVectorEnv`) like any env, each process running its own ParallelEnv.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class ParallelToGym(gym.Env):
    """A Gymnasium env over a PettingZoo ParallelEnv: actions and observations keyed by agent.

    The reward is the team reward (both agents receive the same); the episode ends when any
    agent's does. `info` is the first agent's (all agents share it).
    """

    def __init__(self, penv):
        self.penv = penv
        agents = penv.possible_agents
        self.action_space = spaces.Dict({a: penv.action_space(a) for a in agents})
        self.observation_space = spaces.Dict({a: penv.observation_space(a) for a in agents})
        self.metadata = dict(penv.metadata)
        self.render_mode = penv.render_mode

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        obs, infos = self.penv.reset(seed=seed, options=options)
        return obs, infos[self.penv.possible_agents[0]]

    def step(self, action):
        agents = list(self.penv.agents)
        obs, rewards, terms, truncs, infos = self.penv.step({a: action[a] for a in agents})
        first = agents[0]
        return obs, float(rewards[first]), bool(any(terms.values())), bool(any(truncs.values())), infos[first]

    def hold_action(self) -> dict[str, np.ndarray]:
        """Per agent, the action holding its robot where it is (see DuetEnv.hold_action)."""
        full = self.penv.env.hold_action()
        return {a: full[self.penv.env.layout.agent_slices[a]].astype(np.float32) for a in self.penv.possible_agents}

    def render(self):
        return self.penv.render()

    def close(self):
        self.penv.close()


def parallel_to_gym(penv) -> ParallelToGym:
    return ParallelToGym(penv)
