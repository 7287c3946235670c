"""Vectorised envs: gymnasium.vector over the centralised env and over the PettingZoo view."""

import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env

import duet_envs
from duet_envs.vector import parallel_to_gym


def test_parallel_to_gym_is_a_valid_gymnasium_env():
    env = parallel_to_gym(duet_envs.parallel_env("BoardTilting"))
    check_env(env, skip_render_check=True)
    env.close()


def test_async_vector_env_steps_both_views():
    makers = [lambda: gym.make("Duet/BoardTilting-v0"),
              lambda: parallel_to_gym(duet_envs.parallel_env("BoardTilting"))]
    for make in makers:
        venv = gym.vector.AsyncVectorEnv([make, make])
        obs, _ = venv.reset(seed=[0, 1])
        probe = make()
        probe.reset(seed=0)
        hold = probe.unwrapped.hold_action()
        probe.close()
        actions = ({k: np.stack([v, v]) for k, v in hold.items()} if isinstance(hold, dict)
                   else np.stack([hold, hold]))
        for _ in range(3):
            obs, rewards, terminated, truncated, infos = venv.step(actions)
        assert rewards.shape == (2,) and not terminated.any()
        pose = obs["pose"] if "pose" in obs else obs["g1"]["pose"]
        assert pose.shape[0] == 2 and not np.array_equal(pose[0], pose[1])  # two seeds, two episodes
        venv.close()
