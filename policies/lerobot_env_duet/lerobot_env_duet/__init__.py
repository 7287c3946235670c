"""The duet-envs tasks as a lerobot env: `lerobot-eval --env.type=duet --env.task=BoardTilting`.

lerobot imports every installed distribution whose name starts with `lerobot_env_` before it
parses its command line (`register_third_party_plugins`); importing this one registers the env
type "duet" (`DuetEnvConfig`). Install it beside duet-envs and lerobot 0.6, in an environment of
its own (lerobot pins torch < 2.12):

    pip install "duet-envs[lerobot]" ./policies/lerobot_env_duet
    lerobot-eval --policy.path=outputs/act_board/checkpoints/last/pretrained_model \\
        --env.type=duet --env.task=BoardTilting --env.image_size=224 \\
        --eval.n_episodes=10 --eval.batch_size=1 --policy.device=cpu

The env gives a policy exactly what `duet demos export --format lerobot` gave its trainer
(duet_policies.lerobot_export): `observation.images.g1`, `observation.images.vega1`,
`observation.state` (both robots' 41 joint positions and hand closures) and `observation.pose`
(the paper's 57-number pose), and takes the env's 44-number joint action (docs/action.md).
lerobot's env convention has no slot for the pose: it travels as `environment_state` and this
env's pre-processor renames it to `observation.pose`. An episode succeeds (`is_success`) when
the task's last milestone is reached; the paper's points are in `info["points"]`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.processor import PolicyProcessorPipeline, RenameObservationsProcessorStep
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGES, OBS_STATE

from duet_envs.constants import CONTROL_HZ, POSE_SIZE
from duet_envs.registration import canonical_task_name
from duet_policies.lerobot_policy import IMAGE_KEYS, POSE_KEY, STATE_SIZE

__all__ = ["DuetEnvConfig", "LeRobotDuetEnv"]

# lerobot camera name ("g1", from the exported feature observation.images.g1) -> DuetEnv observation key
CAMERAS = {key[len(f"{OBS_IMAGES}."):]: obs_key for key, obs_key in IMAGE_KEYS.items()}


class LeRobotDuetEnv(gym.Wrapper):
    """A DuetEnv (obs_mode "rgb") with lerobot's observation convention.

    Observation: {"pixels": {"g1": (H, W, 3) uint8, "vega1": ...}, "agent_pos": (41,) float32,
    "environment_state": (57,) float32, the pose}. Action: the env's (44,) joint targets, grasps
    and base velocity. `task_description` is the exporter's text for the task, and
    `_max_episode_steps` the episode's length in steps (lerobot-eval reads both)."""

    def __init__(self, task: str = "BoardTilting", image_size: int = 224, episode_length: int | None = None,
                 render_mode: str | None = "rgb_array"):
        from duet_envs.env import DuetEnv
        from duet_policies.lerobot_export import task_text

        env = DuetEnv(task=task, obs_mode="rgb", image_size=image_size, render_mode=render_mode)
        super().__init__(env)
        self.task = canonical_task_name(task)
        self.task_description = task_text(self.task)
        self._max_episode_steps = int(episode_length or env.max_episode_steps)
        height, width = env.image_size
        image = gym.spaces.Box(0, 255, (height, width, 3), np.uint8)
        self.observation_space = gym.spaces.Dict({
            "pixels": gym.spaces.Dict({name: image for name in CAMERAS}),
            "agent_pos": gym.spaces.Box(-np.inf, np.inf, (STATE_SIZE,), np.float32),
            "environment_state": gym.spaces.Box(-np.inf, np.inf, (POSE_SIZE,), np.float32)})
        self._steps = 0

    def _convert(self, obs: dict[str, np.ndarray]) -> dict[str, Any]:
        from duet_policies.lerobot_export import state_vector

        return {"pixels": {name: obs[key] for name, key in CAMERAS.items()}, "agent_pos": state_vector(obs),
                "environment_state": np.asarray(obs["pose"], np.float32)}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        # lerobot-eval passes its own rollout options (lerobot_new_rollout); DuetEnv defines
        # none and refuses unknown ones, so they stop here.
        obs, info = self.env.reset(seed=seed)
        self._steps = 0
        return self._convert(obs), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(np.asarray(action, np.float64))
        self._steps += 1
        truncated = bool(truncated or self._steps >= self._max_episode_steps)
        return self._convert(obs), reward, terminated, truncated, info


@EnvConfig.register_subclass("duet")
@dataclass
class DuetEnvConfig(EnvConfig):
    """`--env.type=duet`: task (a duet-envs task name), image_size (the cameras' square size in
    px: the exported dataset's, 224 as `duet demos record` by default), episode_length (steps; default the task's own)."""

    task: str | None = "BoardTilting"
    fps: int = int(CONTROL_HZ)
    image_size: int = 224  # `duet demos record`'s default
    episode_length: int | None = None
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=lambda: {
        ACTION: ACTION, "agent_pos": OBS_STATE, "environment_state": POSE_KEY,
        **{f"pixels/{name}": f"{OBS_IMAGES}.{name}" for name in CAMERAS}})

    def __post_init__(self):
        from duet_envs.action import ActionLayout
        from duet_envs.robots import ROBOTS

        self.task = canonical_task_name(self.task or "BoardTilting")
        action_size = ActionLayout.from_robots(ROBOTS.values(), "joint").size
        self.features = {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(action_size,)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(STATE_SIZE,)),
            "environment_state": PolicyFeature(type=FeatureType.STATE, shape=(POSE_SIZE,)),
            **{f"pixels/{name}": PolicyFeature(type=FeatureType.VISUAL, shape=(self.image_size, self.image_size, 3))
               for name in CAMERAS}}

    @property
    def package_name(self) -> str:
        return "lerobot_env_duet"

    @property
    def gym_id(self) -> str:
        from duet_envs.registration import ENV_IDS

        return ENV_IDS[self.task]

    @property
    def gym_kwargs(self) -> dict:
        return {"task": self.task, "image_size": self.image_size, "episode_length": self.episode_length}

    def create_envs(self, n_envs: int, use_async_envs: bool = False) -> dict[str, dict[int, gym.vector.VectorEnv]]:
        """{"duet": {0: a vector env of n_envs LeRobotDuetEnv}} (async: forkserver processes)."""
        kwargs = self.gym_kwargs

        def make_one():
            return LeRobotDuetEnv(**kwargs)

        fns = [make_one for _ in range(n_envs)]
        if use_async_envs and n_envs > 1:
            vec = gym.vector.AsyncVectorEnv(fns, context="forkserver",
                                            autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
        else:
            vec = gym.vector.SyncVectorEnv(fns, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
        return {self.type: {0: vec}}

    def get_env_processors(self):
        """The pose, sent as lerobot's environment_state, renamed to the exported feature's name."""
        rename = RenameObservationsProcessorStep(rename_map={OBS_ENV_STATE: POSE_KEY})
        return PolicyProcessorPipeline(steps=[rename]), PolicyProcessorPipeline(steps=[])
