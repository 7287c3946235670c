"""Vectorised envs: gymnasium.vector over the centralised env and over the PettingZoo view."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import duet_envs
from duet_envs.vector import DuetVectorEnv, concatenate_infos, merge_infos, parallel_to_gym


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


def _assert_same(a, b):
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            _assert_same(a[key], b[key])
    else:
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_duet_vector_env_matches_sync_vector_env_bit_for_bit_through_autoresets():
    # gym.make_vec's default for our ids is the registered vector entry point, DuetVectorEnv.
    venv = gym.make_vec("Duet/BoardTilting-v0", num_envs=3, max_episode_steps=3)
    assert isinstance(venv, DuetVectorEnv) and venv.num_envs == 3
    sync = gym.vector.SyncVectorEnv([lambda: gym.make("Duet/BoardTilting-v0", max_episode_steps=3)] * 3)
    try:
        (obs, info), (sync_obs, sync_info) = venv.reset(seed=5), sync.reset(seed=5)
        _assert_same(obs, sync_obs)
        _assert_same(info, sync_info)
        rng = np.random.default_rng(0)
        ended = 0
        for _ in range(8):  # two autoresets per env
            actions = rng.uniform(venv.action_space.low, venv.action_space.high).astype(np.float32)
            ours, theirs = venv.step(actions), sync.step(actions)
            for a, b in zip(ours, theirs):  # infos too: every key, nested milestones, `_key` masks
                _assert_same(a, b)
            ended += int(ours[3].sum())
        assert ended == 6
        holds = venv.call("hold_action")
        assert len(holds) == 3 and all(h.shape == venv.single_action_space.shape for h in holds)
        assert venv.call("_max_episode_steps") == (3, 3, 3)  # TimeLimit's, as gym.make would set
    finally:
        venv.close()
        sync.close()


def test_group_infos_concatenate_to_what_add_info_builds_over_all_envs():
    # Keys that only some envs (and some groups) have, nested dicts, objects, arrays, mixed types.
    infos = [
        {"a": 1, "nested": {"x": True}, "obj": "s0"},
        {"a": 2, "arr": np.arange(3.0)},
        {"late": 0.5, "nested": {"y": np.int64(7)}},
        {"a": 4, "obj": None, "arr": np.ones(3)},
        {},
    ]
    expected = merge_infos(infos)  # gymnasium's VectorEnv._add_info over the five envs
    for sizes in ([1, 4], [2, 3], [3, 1, 1], [5]):
        bounds = np.cumsum([0, *sizes])
        parts = [merge_infos(infos[a:b]) for a, b in zip(bounds[:-1], bounds[1:])]
        got = concatenate_infos(parts, sizes)
        assert list(got) == list(expected)
        _assert_same(got, expected)
        for key in ("a", "obj", "late"):
            assert got[key].dtype == expected[key].dtype


def test_duet_vector_env_reports_a_failing_worker():
    venv = DuetVectorEnv([lambda: gym.make("Duet/BoardTilting-v0")] * 2)
    try:
        venv.reset(seed=0)
        bad = np.zeros(venv.action_space.shape, dtype=np.float32)
        bad[1, 0] = np.nan  # env 1 lives in the worker
        with pytest.raises(RuntimeError, match="NaN"):
            venv.step(bad)
    finally:
        venv.close()
