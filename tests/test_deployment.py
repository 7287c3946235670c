"""The deployment protocol: commands only from fresh observations of both robots, else hold."""

import numpy as np
import pytest

import duet_envs
from duet_envs.evaluation.deployment import SynchronizedDeployment


def _run(wrapper, steps=60, seed=0):
    obs, info = wrapper.reset(seed=seed)
    base = wrapper.unwrapped.hold_action()
    g1_act = wrapper.unwrapped.robots["g1"].joint_act
    log = []
    for k in range(steps):
        given_fresh = all(info["fresh"].values())
        given_ticks = dict(info["observed_tick"])
        action = base.copy()
        action[5] += 0.001 * (k + 1)  # every command differs, so a hold is visible in the ctrl
        before = wrapper.unwrapped.data.ctrl[g1_act].copy()
        obs, reward, terminated, truncated, info = wrapper.step(action)
        after = wrapper.unwrapped.data.ctrl[g1_act].copy()
        log.append((k, given_fresh, given_ticks, info["held"], before, after))
    return log


@pytest.mark.parametrize("delay, drop", [
    ({"g1": 0, "vega1": 0}, {}),
    ({"g1": 1, "vega1": 0}, {}),
    ({"g1": (0, 2), "vega1": (0, 3)}, {"g1": 0.2, "vega1": 0.1}),
])
def test_no_command_from_a_stale_observation(delay, drop):
    wrapper = SynchronizedDeployment(duet_envs.make("BoardTilting"), delay=delay, drop=drop)
    log = _run(wrapper)
    for k, given_fresh, ticks, held, before, after in log:
        if not held:
            # A new command: computed from both robots' observations of the current tick.
            assert given_fresh and ticks["g1"] == ticks["vega1"] == k
        else:
            np.testing.assert_array_equal(after, before)  # zero-order hold: nothing changed
    n_held = sum(held for *_, held, _, _ in log)
    if delay == {"g1": 0, "vega1": 0} and not drop:
        assert n_held == 0
    else:
        assert 0 < n_held < len(log)


def test_late_robot_observations_are_shown_as_they_were():
    env = duet_envs.make("BoardTilting")
    wrapper = SynchronizedDeployment(env, delay={"g1": 2, "vega1": 0})
    obs, info = wrapper.reset(seed=1)
    action = env.hold_action()
    action[6] += 0.3  # G1's left elbow moves
    seen = []
    for _ in range(6):
        obs, *_, info = wrapper.step(action)
        seen.append((info["observed_tick"]["g1"], obs["g1_qpos"][3].copy(), env.data.qpos[env.robots["g1"].joint_qpos][3]))
    assert [s[0] for s in seen] == [0, 0, 1, 2, 3, 4]  # two ticks late
    for k in range(3, 6):  # what the policy sees of G1 is G1's state two ticks ago
        assert seen[k][1] == seen[k - 2][2]
    assert seen[5][1] != seen[5][2]
    assert not info["fresh"]["g1"] and info["fresh"]["vega1"]


def test_faults_are_seeded_and_bad_settings_named():
    make = lambda: SynchronizedDeployment(duet_envs.make("BoardTilting"), delay={"g1": (0, 3)}, drop={"vega1": 0.3})
    a = [h for *_, h, _, _ in _run(make(), 30, seed=4)]
    b = [h for *_, h, _, _ in _run(make(), 30, seed=4)]
    assert a == b
    with pytest.raises(ValueError, match="delay for g1"):
        SynchronizedDeployment(duet_envs.make("BoardTilting"), delay={"g1": -1})
    with pytest.raises(ValueError, match="drop probability for vega1"):
        SynchronizedDeployment(duet_envs.make("BoardTilting"), drop={"vega1": 1.0})
