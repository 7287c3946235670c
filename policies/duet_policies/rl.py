"""Policies trained by the RL baselines (benchmarks/rl) as benchmark policies:

    duet eval --task TrashCollection --policy sb3:runs/rl/ppo_trash/best --episodes 50 --seed 100000
    duet eval --task TrashCollection --policy rllib:runs/rl/mappo_trash/best --episodes 50 --seed 100000

A run directory holds `run.json` (benchmarks/rl/common.py: the library, the task, the env
kwargs it trained with, its task fingerprint, its observation size) and the library's own
checkpoint. The policy acts in the env it trained in: `env_kwargs` carries its observation and
control mode to the evaluator (its reward mode does not matter: the evaluator scores points).
Observations are flattened with `gymnasium.spaces.flatten` of the env's Dict space, as
`FlattenObservation` flattened them in training. Actions are the mean of the policy's Gaussian
(deterministic), so the same seed gives the same episode.

- `sb3:RUN` (benchmarks/rl/sb3_ppo.py): `model.zip`, loaded with Stable-Baselines3's `PPO.load`,
  and `vecnormalize.npz`, VecNormalize's observation statistics (the policy acts on normalised
  observations, clipped as VecNormalize clips them). `RUN/best` is a run directory too: the
  checkpoint that scored best on the validation seeds while training, the one to test.
- `rllib:RUN` (benchmarks/rl/rllib_mappo.py): one RLlib RLModule per robot
  (`duet_policies.rllib_modules`), restored with `RLModule.from_checkpoint` from the run's
  checkpoint; each actor acts on its own agent's flattened PettingZoo observation
  (`duet_envs.parallel.agent_observations`; the critic's simulator state is not needed to act),
  and the centralised action is their parts side by side. `RUN/best`, as for SB3, is the
  checkpoint that scored best on the validation seeds.

RUN is one run directory, or a directory of them named by task (`RUN/TrashCollection/`,
`RUN/DollPassing/`, ...), so that one leaderboard entry covers every task it has a run for:
`duet leaderboard --entry sb3:runs/rl/ppo --task TrashCollection DollPassing`. A run trained on
other physics (another task fingerprint) is refused unless `allow_stale`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from gymnasium import spaces

from duet_envs.errors import DuetValueError
from duet_envs.fingerprint import check_fingerprint, fingerprint_of


def task_run(path: str | Path, task: str) -> Path:
    """The run directory for `task`: `path` itself, or, for a directory of runs (one per task,
    `path/<Task>/run.json`, what a leaderboard entry over several tasks names), `path/<task>`."""
    path = Path(path)
    if not (path / "run.json").is_file() and (path / task / "run.json").is_file():
        return path / task
    return path


def read_run(path: str | Path, library: str, task: str, *, allow_stale: bool = False) -> dict:
    """The run's `run.json`, checked: it exists, names `library`, was trained on `task`, and on
    the current physics (DuetValueError, one line, otherwise)."""
    path = Path(path)
    meta_path = path / "run.json"
    if not meta_path.is_file():
        raise DuetValueError(f"{path}: not an RL run directory (no run.json, nor {task}/run.json; benchmarks/rl "
                             "writes one)")
    try:
        meta = json.loads(meta_path.read_text())
    except json.JSONDecodeError as err:
        raise DuetValueError(f"{meta_path}: not valid JSON ({err}); the run is damaged") from err
    if meta.get("library") != library:
        raise DuetValueError(f"{path}: a {meta.get('library')!r} run, not a {library!r} one")
    if meta.get("task") != task:
        raise DuetValueError(f"{path}: trained on {meta.get('task')}, not {task}")
    check_fingerprint(meta.get("fingerprint"), fingerprint_of(task), source=str(path), task=task, kind="run",
                      allow_stale=allow_stale)
    return meta


def _flat_size(space: spaces.Dict, expected: int, path: Path) -> None:
    size = spaces.flatdim(space)
    if size != expected:
        raise DuetValueError(f"{path}: trained on {expected}-number observations, the env gives {size}")


class SB3Actor:
    """A Stable-Baselines3 model acting on the centralised observation: flattened, normalised with
    VecNormalize's observation statistics (`mean`, `var`) and clipped to +-`clip` as VecNormalize
    does, then the Gaussian's mean (deterministic). What `SB3Policy` loads from a run, and what
    benchmarks/rl/sb3_ppo.py scores its checkpoints with while it trains."""

    def __init__(self, model, mean: np.ndarray, var: np.ndarray, clip: float, epsilon: float, obs_size: int,
                 source: str | Path):
        self.model = model
        self.mean, self.var = np.asarray(mean), np.asarray(var)
        self.clip, self.epsilon = float(clip), float(epsilon)
        self.obs_size, self.source = int(obs_size), Path(source)
        self.space: spaces.Dict | None = None

    def reset(self, *, env, seed: int | None) -> None:
        self.space = env.observation_space
        _flat_size(self.space, self.obs_size, self.source)

    def __call__(self, observation) -> np.ndarray:
        x = spaces.flatten(self.space, observation)
        x = np.clip((x - self.mean) / np.sqrt(self.var + self.epsilon), -self.clip, self.clip)
        action, _ = self.model.predict(x.astype(np.float32), deterministic=True)
        return np.asarray(action, dtype=np.float64)


class SB3Policy(SB3Actor):
    """A Stable-Baselines3 policy (benchmarks/rl/sb3_ppo.py) loaded from its run directory."""

    def __init__(self, task: str, path: str | Path, allow_stale: bool = False):
        from stable_baselines3 import PPO

        self.path = task_run(path, task)
        self.task = task
        self.meta = read_run(self.path, "stable-baselines3", task, allow_stale=allow_stale)
        self.env_kwargs = {k: v for k, v in self.meta["env_kwargs"].items() if k != "reward_mode"}
        with np.load(self.path / "vecnormalize.npz") as z:
            stats = z["obs_mean"], z["obs_var"], float(z["clip_obs"]), float(z["epsilon"])
        super().__init__(PPO.load(self.path / "model.zip", device="cpu"), *stats, self.meta["obs_size"], self.path)


class RLlibActor:
    """RLlib RLModules, one per robot (`duet_policies.rllib_modules`), each acting on its agent's
    own flattened view (`own_obs_sizes` numbers), the centralised action their parts side by side:
    what `RLlibPolicy` loads from a run, and what benchmarks/rl/rllib_mappo.py scores its modules
    with while it trains."""

    def __init__(self, modules: dict, own_obs_sizes: dict, source: str | Path):
        self.modules = dict(modules)
        self.own_obs_sizes = {agent: int(n) for agent, n in own_obs_sizes.items()}
        self.source = Path(source)
        self.spaces: dict | None = None
        self.layout = None

    def reset(self, *, env, seed: int | None) -> None:
        from duet_envs.parallel import agent_observation_space

        self.layout = env.layout
        self.size = env.action_space.shape[0]
        self.spaces = {agent: agent_observation_space(env.observation_space, agent) for agent in self.modules}
        for agent, space in self.spaces.items():
            _flat_size(space, self.own_obs_sizes[agent], self.source)

    def __call__(self, observation) -> np.ndarray:
        from duet_policies.rllib_modules import action_means

        from duet_envs.parallel import agent_observations

        per_agent = agent_observations(observation)
        action = np.zeros(self.size)
        for agent, module in self.modules.items():
            own = spaces.flatten(self.spaces[agent], per_agent[agent])  # the actor reads only its own view
            action[self.layout.agent_slices[agent]] = action_means(module, own)
        return action


class RLlibPolicy(RLlibActor):
    """An RLlib multi-agent policy (benchmarks/rl/rllib_mappo.py) loaded from its run directory."""

    def __init__(self, task: str, path: str | Path, allow_stale: bool = False):
        # Triton (torch._dynamo) segfaults when it loads after ray.rllib has loaded MuJoCo's EGL
        # (MUJOCO_GL=egl): load it first.
        import torch._dynamo  # noqa: F401
        from ray.rllib.core.rl_module.rl_module import RLModule

        self.path = task_run(path, task)
        self.task = task
        self.meta = read_run(self.path, "rllib", task, allow_stale=allow_stale)
        self.env_kwargs = {k: v for k, v in self.meta["env_kwargs"].items() if k != "reward_mode"}
        modules = {}
        for agent, module_dir in self.meta["modules"].items():
            module = RLModule.from_checkpoint(str(self.path / module_dir))
            module.eval()
            modules[agent] = module
        super().__init__(modules, self.meta["own_obs_sizes"], self.path)


def make_sb3_policy(task: str, path: str, allow_stale: bool = False) -> SB3Policy:
    return SB3Policy(task, path, allow_stale=allow_stale)


def make_rllib_policy(task: str, path: str, allow_stale: bool = False) -> RLlibPolicy:
    return RLlibPolicy(task, path, allow_stale=allow_stale)
