"""Seeds: the same seed gives the same episode, bit for bit, in any process."""

import subprocess
import sys

import numpy as np


ROLLOUT = """
import hashlib, numpy as np, duet_envs
env = duet_envs.make({task!r})
obs, _ = env.reset(seed={seed})
rng = np.random.default_rng(123)
h = hashlib.sha256()
h.update(env.state().tobytes())
for _ in range(15):
    a = rng.uniform(env.action_space.low, env.action_space.high)
    obs, r, te, tr, info = env.step(a)
    h.update(env.state().tobytes())
    for k in sorted(obs):
        h.update(np.ascontiguousarray(obs[k]).tobytes())
print(h.hexdigest())
"""


def _digest_here(task, seed):
    return subprocess.run([sys.executable, "-c", ROLLOUT.format(task=task, seed=seed)], check=True,
                          capture_output=True, text=True).stdout.strip()


def test_same_seed_same_episode_across_processes(task_name):
    a = _digest_here(task_name, 7)
    b = _digest_here(task_name, 7)
    assert len(a) == 64 and a == b
    c = _digest_here(task_name, 8)
    assert c != a


def test_reset_twice_in_one_env_gives_the_same_start(env):
    obs1, _ = env.reset(seed=3)
    s1 = env.state().copy()
    env.reset(seed=4)
    obs2, _ = env.reset(seed=3)
    np.testing.assert_array_equal(s1, env.state())
    for k in obs1:
        np.testing.assert_array_equal(obs1[k], obs2[k])


def test_starts_are_randomised(env):
    starts = []
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        starts.append(obs["objects"].copy())
    assert not np.allclose(starts[0], starts[1]) and not np.allclose(starts[1], starts[2])
