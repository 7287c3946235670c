"""PettingZoo ParallelEnv view of a DUET task: agents "g1" and "vega1".

Each agent acts on its own part of the centralised action (see `duet_envs.action`) and observes
its own proprioception, its own head-relative keypoints, its own camera (obs_mode "rgb") and, in
obs_mode "state", the task's objects. Both agents receive the team reward (the points gained) and
the same info. `state()` is the centralised simulator state, `state_space` its space.
"""

from __future__ import annotations

import functools
import warnings

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from duet_envs.env import DuetEnv
from duet_envs.errors import DuetResetNeeded
from duet_envs.constants import AGENTS, BASE_VELOCITY_SLICE, G1_SLICE, VEGA1_SLICE



def agent_observations(obs: dict) -> dict[str, dict]:
    """Split a centralised observation into each agent's own: its `<agent>_*` entries (prefix
    dropped), its part of the pose (G1: 27 numbers; Vega1: 27 + the base velocity, 30) and, in
    obs_mode "state", the objects."""
    out = {}
    for agent in AGENTS:
        own = {k[len(agent) + 1:]: v for k, v in obs.items() if k.startswith(f"{agent}_")}
        pose = obs["pose"]
        own["pose"] = (pose[G1_SLICE] if agent == "g1"
                       else np.concatenate([pose[VEGA1_SLICE], pose[BASE_VELOCITY_SLICE]]))
        if "objects" in obs:
            own["objects"] = obs["objects"]
        out[agent] = own
    return out


def agent_observation_space(space: spaces.Dict, agent: str) -> spaces.Dict:
    """The space of `agent_observations(obs)[agent]`, from the centralised env's space."""
    full = space.spaces
    entries = {k[len(agent) + 1:]: v for k, v in full.items() if k.startswith(f"{agent}_")}
    pose = full["pose"]
    bounds = [(b[G1_SLICE] if agent == "g1" else np.concatenate([b[VEGA1_SLICE], b[BASE_VELOCITY_SLICE]]))
              for b in (pose.low, pose.high)]  # as agent_observations splits the pose
    entries["pose"] = spaces.Box(*bounds, dtype=np.float64)
    if "objects" in full:
        entries["objects"] = full["objects"]
    return spaces.Dict(entries)


class DuetParallelEnv(ParallelEnv):
    metadata = {"render_modes": ["rgb_array"], "name": "duet_v0", "render_fps": 10}

    def __init__(self, task: str = "BoardTilting", **kwargs):
        self.env = DuetEnv(task=task, **kwargs)
        self.possible_agents = list(AGENTS)
        self.agents: list[str] = []
        self.render_mode = self.env.render_mode
        self.metadata = dict(self.metadata, name=f"duet_{self.env.task_name}_v0")
        self._last_action = None
        n_state = self.env.state().shape[0]
        self.state_space = spaces.Box(-np.inf, np.inf, shape=(n_state,), dtype=np.float64)

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent: str) -> spaces.Dict:
        return agent_observation_space(self.env.observation_space, agent)

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent: str) -> spaces.Box:
        sl = self.env.layout.agent_slices[agent]
        box = self.env.action_space
        return spaces.Box(box.low[sl], box.high[sl], dtype=np.float32)

    def _split_obs(self, obs: dict) -> dict[str, dict]:
        return agent_observations(obs)

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode (seed as DuetEnv.reset). No options are defined: they are ignored with
        a warning, not refused as DuetEnv refuses them, because PettingZoo's own API test resets
        with options the env does not know."""
        if options:
            warnings.warn(f"DuetParallelEnv.reset defines no options; ignored {sorted(map(str, options))}",
                          stacklevel=2)
        obs, info = self.env.reset(seed=seed)
        self.agents = list(self.possible_agents)
        return self._split_obs(obs), {a: dict(info) for a in self.agents}

    def step(self, actions: dict):
        if not self.agents:
            raise DuetResetNeeded("no agent is active (before the first reset, or every agent is done); call reset()")
        unknown = sorted(map(str, set(actions) - set(self.possible_agents)))
        if unknown:
            raise ValueError(f"actions for unknown agents {unknown}; the agents are {self.possible_agents}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"actions missing for agents {missing}; expected one per agent in {self.agents}")
        action = np.zeros(self.env.action_space.shape, dtype=np.float64)
        for agent in self.agents:
            sl = self.env.layout.agent_slices[agent]
            part = np.asarray(actions[agent], dtype=np.float64)
            if part.shape != (sl.stop - sl.start,):
                raise ValueError(f"action for {agent!r} has shape {part.shape}, expected {(sl.stop - sl.start,)}")
            action[sl] = part
        obs, reward, terminated, truncated, info = self.env.step(action)
        agents = list(self.agents)
        if terminated or truncated:
            self.agents = []
        return (self._split_obs(obs), {a: reward for a in agents}, {a: terminated for a in agents},
                {a: truncated for a in agents}, {a: dict(info) for a in agents})

    def state(self) -> np.ndarray:
        return self.env.state()

    def render(self):
        return self.env.render()

    def close(self):
        self.env.close()
