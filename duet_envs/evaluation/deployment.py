"""The paper's deployment protocol (appendix "Deployment"), with injectable faults.

On the real system each robot streams its observation (egocentric image and joint state) to the
centralised policy over the network; the 10 Hz command is sent only when fresh observations of
*both* robots have arrived, and otherwise both robots hold their last executed command (zero-order
hold), so that the two are never driven from an inconsistent view.

`SynchronizedDeployment` wraps the centralised env that way. Each robot's observation of tick t
is a message that arrives `delay` ticks later (an int, or a (low, high) range drawn per message)
unless it is dropped (probability `drop`). The policy sees, per robot, the newest observation
that has arrived (its `<robot>_*` keys and its part of the pose); `info["fresh"]` says per robot
whether that is the current tick's. `step(action)` applies `action` only if the observation the
policy was given was fresh for both robots; otherwise it applies the last applied action again,
and `info["held"]` is True. The task's objects (obs_mode "state") are simulator state, not part of
the protocol, and are always current. After `reset` the first observation counts as delivered
(the robots start synchronised). Faults are drawn from a generator seeded by `reset(seed=...)`.
"""

from __future__ import annotations

import collections
from typing import Any

import gymnasium as gym
import numpy as np

from duet_envs.errors import DuetValueError, is_whole_number
from duet_envs.pose import BASE_VELOCITY_SLICE, G1_SLICE, VEGA1_SLICE

ROBOTS = ("g1", "vega1")
POSE_PARTS = {"g1": [G1_SLICE], "vega1": [VEGA1_SLICE, BASE_VELOCITY_SLICE]}


class SynchronizedDeployment(gym.Wrapper):
    """Args:
        env: a centralised duet env (gym.make("Duet/...") or duet_envs.make(...)).
        delay: per robot, ticks an observation takes to arrive: an int or a (low, high) range.
        drop: per robot, probability that an observation never arrives.
    """

    def __init__(self, env, delay: dict[str, int | tuple[int, int]] | None = None,
                 drop: dict[str, float] | None = None):
        super().__init__(env)
        for name, setting in (("delay", delay), ("drop", drop)):
            if setting is not None and not isinstance(setting, dict):
                raise DuetValueError(f"{name} must be a dict keyed by robot ({', '.join(ROBOTS)}), got {setting!r}")
            unknown = sorted(map(str, set(setting or {}) - set(ROBOTS)))
            if unknown:
                raise DuetValueError(f"{name} names unknown robots {unknown}; the robots are {list(ROBOTS)}")
        self.delay = {r: _ticks(r, (delay or {}).get(r, 0)) for r in ROBOTS}
        self.drop = {}
        for r in ROBOTS:
            p = (drop or {}).get(r, 0.0)
            if isinstance(p, bool) or not isinstance(p, (int, float, np.integer, np.floating)) or not 0.0 <= p < 1.0:
                raise DuetValueError(f"drop probability for {r} must be a number in [0, 1), got {p!r}")
            self.drop[r] = float(p)
        self._rng = np.random.default_rng()

    # ------------------------------------------------------------------ messages
    def _send(self, obs: dict[str, np.ndarray]) -> None:
        for r in ROBOTS:
            if self._rng.random() < self.drop[r]:
                continue
            low, high = self.delay[r]
            arrival = self._tick + int(self._rng.integers(low, high + 1))
            self._queues[r].append((arrival, self._tick, self._robot_part(r, obs)))

    def _deliver(self) -> None:
        for r in ROBOTS:
            pending = collections.deque()
            for arrival, tick, part in self._queues[r]:
                if arrival <= self._tick:
                    if tick > self._latest[r][0]:
                        self._latest[r] = (tick, part)
                else:
                    pending.append((arrival, tick, part))
            self._queues[r] = pending

    @staticmethod
    def _robot_part(robot: str, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        part = {k: v for k, v in obs.items() if k.startswith(f"{robot}_")}
        part["pose"] = [obs["pose"][s].copy() for s in POSE_PARTS[robot]]
        return part

    def _compose(self, current: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        obs = dict(current)
        pose = current["pose"].copy()
        for r in ROBOTS:
            part = self._latest[r][1]
            for k, v in part.items():
                if k != "pose":
                    obs[k] = v
            for s, values in zip(POSE_PARTS[r], part["pose"]):
                pose[s] = values
        obs["pose"] = pose
        return obs

    def _fresh(self) -> dict[str, bool]:
        return {r: self._latest[r][0] == self._tick for r in ROBOTS}

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._rng = np.random.default_rng(None if seed is None else [0xD1A7, seed])
        self._tick = 0
        self._queues = {r: collections.deque() for r in ROBOTS}
        self._latest = {r: (0, self._robot_part(r, obs)) for r in ROBOTS}
        self._last_action = self.env.unwrapped.hold_action()
        self._given_fresh = True
        info = dict(info, fresh={r: True for r in ROBOTS}, observed_tick={r: 0 for r in ROBOTS}, held=False)
        return obs, info

    def step(self, action) -> tuple[Any, float, bool, bool, dict]:
        held = not self._given_fresh
        if not held:
            self._last_action = self.env.unwrapped.validate_action(action)
        obs, reward, terminated, truncated, info = self.env.step(self._last_action)
        self._tick += 1
        self._send(obs)
        self._deliver()
        fresh = self._fresh()
        self._given_fresh = all(fresh.values())
        info = dict(info, fresh=fresh, observed_tick={r: self._latest[r][0] for r in ROBOTS}, held=held)
        return self._compose(obs), reward, terminated, truncated, info


def _ticks(robot: str, d) -> tuple[int, int]:
    """A delay setting (whole ticks, or a (low, high) range of them) as (low, high)."""
    pair = (d, d) if is_whole_number(d) else d
    if (isinstance(pair, (str, bytes)) or not hasattr(pair, "__len__") or len(pair) != 2
            or not all(is_whole_number(v) for v in pair) or pair[0] < 0 or pair[1] < pair[0]):
        raise DuetValueError(f"delay for {robot} must be whole ticks >= 0, or a (low, high) range of them with "
                             f"low <= high, got {d!r}")
    return int(pair[0]), int(pair[1])
