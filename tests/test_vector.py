"""Vectorised envs: gymnasium.vector over the centralised env and over the PettingZoo view."""

import itertools
import time

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import duet_envs
from duet_envs.vector import DuetVectorEnv, concatenate_infos, merge_infos, parallel_to_gym, supersuit_vector_env
from duet_envs.vector.ipc import _InfoLayout


def test_parallel_to_gym_is_a_valid_gymnasium_env():
    env = parallel_to_gym(duet_envs.parallel_env("BoardTilting"))
    check_env(env, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("vector", ["async", "duet"])
def test_vector_envs_step_both_views(vector):
    makers = [lambda: gym.make("Duet/BoardTilting-v0"),
              lambda: parallel_to_gym(duet_envs.parallel_env("BoardTilting"))]
    for make in makers:
        venv = gym.vector.AsyncVectorEnv([make, make]) if vector == "async" else DuetVectorEnv([make, make])
        obs, _ = venv.reset(seed=[0, 1])
        probe = make()
        probe.reset(seed=0)
        hold = probe.unwrapped.hold_action()
        probe.close()
        actions = ({k: np.stack([v, v]) for k, v in hold.items()} if isinstance(hold, dict)
                   else np.stack([hold, hold]))
        for _ in range(3):
            obs, rewards, terminated, _truncated, _infos = venv.step(actions)
        assert rewards.shape == (2,) and not terminated.any()
        pose = obs["pose"] if "pose" in obs else obs["g1"]["pose"]
        assert pose.shape[0] == 2 and not np.array_equal(pose[0], pose[1])  # two seeds, two episodes
        venv.close()


def _assert_same(a, b):
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            _assert_same(a[key], b[key])
    elif isinstance(a, tuple):
        assert isinstance(b, tuple) and len(a) == len(b)
        for x, y in zip(a, b):
            _assert_same(x, y)
    elif isinstance(a, np.ndarray) and a.dtype == object:  # e.g. final_obs of only some envs
        assert isinstance(b, np.ndarray) and b.dtype == object and a.shape == b.shape
        for x, y in zip(a.ravel(), b.ravel()):
            assert (x is None) == (y is None)
            if x is not None:
                _assert_same(x, y)
    else:
        assert np.asarray(a).dtype == np.asarray(b).dtype
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_duet_vector_env_matches_sync_vector_env_bit_for_bit_through_autoresets():
    venv = duet_envs.make_vec("Duet/BoardTilting-v0", num_envs=3, max_episode_steps=3)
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
        parts = [merge_infos(infos[a:b]) for a, b in itertools.pairwise(bounds)]
        got = concatenate_infos(parts, sizes)
        assert list(got) == list(expected)
        _assert_same(got, expected)
        for key in ("a", "obj", "late"):
            assert got[key].dtype == expected[key].dtype


@pytest.mark.parametrize("info", [
    {},
    {"empty": {}},
    {"empty": {}, "b": 1.0},
    {"x": np.arange(3.0), "m": {"p": True, "q": np.int32(3), "deep": {"r": np.ones((2, 2), np.float32)}}, "k": 2},
])
def test_info_layout_reads_back_what_add_info_builds(info):
    # The shared-memory path for infos (a fixed record per env) must give the same keys, masks,
    # dtypes, shapes and values as gymnasium's own batching, nested and empty dicts included.
    infos = [info, {k: v for k, v in info.items()}]
    layout = _InfoLayout.of(info, 4096)
    buffer = np.zeros((3, 4096), dtype=np.uint8)
    assert layout.write(buffer, 1, infos)
    got, expected = layout.read(buffer, slice(1, 3)), merge_infos(infos)
    assert list(got) == list(expected)
    _assert_same(got, expected)
    assert layout.values({**info, "extra": 1}) is None  # a new key leaves the layout


def test_duet_vector_env_infos_that_change_keys_and_types_match_sync_vector_env():
    # Infos normally travel in a fixed shared-memory layout; ones that leave it (a key only some
    # steps have, a value changing type, an object) must still batch exactly as SyncVectorEnv does.
    class ChangingInfos(gym.Wrapper):
        def __init__(self, env):
            super().__init__(env)
            self.count = self.offset = 0

        def reset(self, *, seed=None, options=None):
            if seed is not None:  # envs differ by their seeds: so do the steps whose infos change
                self.offset = seed
            return self.env.reset(seed=seed, options=options)

        def step(self, action):
            obs, reward, terminated, truncated, info = self.env.step(action)
            self.count += 1
            info = dict(info)
            if (self.count + self.offset) % 3 == 0:
                info["extra"] = np.full(2, self.count)
            if (self.count + self.offset) % 4 == 0:
                info["steps"] = float(info["steps"])
            if self.count + self.offset == 7:
                info["note"] = "five"
            return obs, reward, terminated, truncated, info

    def make():
        return ChangingInfos(gym.make("Duet/BoardTilting-v0", max_episode_steps=4))

    venv = DuetVectorEnv([make] * 3)
    sync = gym.vector.SyncVectorEnv([make] * 3)
    try:
        _assert_same(venv.reset(seed=1), sync.reset(seed=1))
        hold = np.stack(venv.call("hold_action"))
        for _ in range(9):
            ours, theirs = venv.step(hold), sync.step(hold)
            assert list(ours[4]) == list(theirs[4])
            for a, b in zip(ours, theirs):
                _assert_same(a, b)
            assert ours[4]["steps"].dtype == theirs[4]["steps"].dtype
    finally:
        venv.close()
        sync.close()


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


def test_duet_vector_env_raises_when_a_worker_dies_without_a_word():
    venv = DuetVectorEnv([lambda: gym.make("Duet/BoardTilting-v0")] * 2)
    try:
        venv.reset(seed=0)
        worker = venv._processes[0]
        worker.kill()  # as the OOM killer or a segfault would: no reply, no traceback
        worker.join(5)
        hold = np.zeros(venv.action_space.shape, np.float32)
        with pytest.raises(RuntimeError, match="worker 0 died"):
            venv.step(hold)
    finally:
        venv.close()


def test_a_hung_worker_is_a_timeout_not_a_hang():
    import os
    import signal
    import time

    # The worker's start is allowed STARTUP_TIMEOUT_S whatever timeout_s says (a loaded machine
    # takes seconds to spawn and import); steps and resets get timeout_s.
    venv = DuetVectorEnv([lambda: gym.make("Duet/BoardTilting-v0")] * 2, timeout_s=5)
    worker = venv._processes[0]
    try:
        venv.reset(seed=0)
        os.kill(worker.pid, signal.SIGSTOP)  # alive, but it will never answer
        hold = np.zeros(venv.action_space.shape, np.float32)
        start = time.perf_counter()
        with pytest.raises(TimeoutError, match="worker 0 sent no reply within 5 s"):
            venv.step(hold)
        assert time.perf_counter() - start < 20
        worker.join(5)
        assert not worker.is_alive()  # the stopped worker was ended, not left behind
    finally:
        if worker.is_alive():
            os.kill(worker.pid, signal.SIGKILL)
        venv.close()
    with pytest.raises(ValueError, match="timeout_s must be positive"):
        DuetVectorEnv([lambda: gym.make("Duet/BoardTilting-v0")], timeout_s=0)


def test_a_worker_that_dies_names_the_main_guard():
    venv = DuetVectorEnv([lambda: gym.make("Duet/BoardTilting-v0")] * 2)
    try:
        venv.reset(seed=0)
        venv._processes[0].kill()
        venv._processes[0].join(5)
        with pytest.raises(RuntimeError, match='if __name__ == "__main__":'):
            venv.step(np.zeros(venv.action_space.shape, np.float32))
    finally:
        venv.close()


def test_duet_vector_env_matches_sync_vector_env_on_the_pettingzoo_view():
    # Nested Dict observations and actions (keyed by agent) through shared memory.
    def make():
        return parallel_to_gym(duet_envs.parallel_env("BoardTilting"))

    venv, sync = DuetVectorEnv([make] * 2), gym.vector.SyncVectorEnv([make] * 2)
    try:
        _assert_same(venv.reset(seed=3), sync.reset(seed=3))
        rng = np.random.default_rng(1)
        for _ in range(4):
            actions = {agent: rng.uniform(space.low, space.high).astype(np.float32)
                       for agent, space in venv.action_space.items()}
            _assert_same(venv.step(actions), sync.step(actions))
    finally:
        venv.close()
        sync.close()


def test_duet_vector_env_refuses_actions_of_the_wrong_shape_and_stays_usable():
    venv = DuetVectorEnv([lambda: gym.make("Duet/BoardTilting-v0")] * 2)
    try:
        venv.reset(seed=0)
        hold = np.stack(venv.call("hold_action"))
        # One env's action would broadcast to both without the check.
        with pytest.raises(ValueError, match=r"shape \(44,\), expected \(2, 44\)"):
            venv.step(hold[0])
        with pytest.raises(ValueError, match="expected"):
            venv.step(np.concatenate([hold, hold]))
        _, rewards, *_ = venv.step(hold)
        assert rewards.shape == (2,)
    finally:
        venv.close()


def test_duet_vector_env_hands_float64_actions_to_the_envs_unrounded():
    # The action space is float32; a float64 policy's numbers must reach the env as they are,
    # as SyncVectorEnv passes them (the shared action buffer is float64).
    venv = DuetVectorEnv([lambda: gym.make("Duet/BoardTilting-v0")] * 2)
    sync = gym.vector.SyncVectorEnv([lambda: gym.make("Duet/BoardTilting-v0")] * 2)
    try:
        _assert_same(venv.reset(seed=2), sync.reset(seed=2))
        rng = np.random.default_rng(3)
        for _ in range(3):
            actions = rng.uniform(venv.action_space.low, venv.action_space.high)  # float64
            assert actions.dtype == np.float64
            _assert_same(venv.step(actions), sync.step(actions))
    finally:
        venv.close()
        sync.close()


@pytest.mark.parametrize("spin_s", [0.0, 0.002])
def test_duet_vector_env_wakes_a_sleeping_worker(spin_s):
    # With no spinning every wait blocks in the pipe and each step needs a wake-up; with the
    # default spin, pauses longer than it between steps put the worker to sleep.
    venv = DuetVectorEnv([lambda: gym.make("CartPole-v1")] * 3, spin_s=spin_s)
    sync = gym.vector.SyncVectorEnv([lambda: gym.make("CartPole-v1")] * 3)
    try:
        _assert_same(venv.reset(seed=4), sync.reset(seed=4))
        for t in range(40):  # through autoresets; Discrete actions (not Box) through shared memory
            actions = np.array([(t + i) % 2 for i in range(3)])
            _assert_same(venv.step(actions), sync.step(actions))
            if t % 10 == 0:
                time.sleep(0.02)
    finally:
        venv.close()
        sync.close()


def test_duet_vector_env_steps_on_after_a_bad_action_in_the_parents_own_env():
    # Env 0 lives in the parent: its ValueError is raised after the worker's reply is read, so
    # the next step's reply is the next step's (no reply is left behind in the pipe).
    venv = DuetVectorEnv([lambda: gym.make("Duet/BoardTilting-v0")] * 2)
    sync = gym.vector.SyncVectorEnv([lambda: gym.make("Duet/BoardTilting-v0")] * 2)
    try:
        venv.reset(seed=0)
        hold = np.stack(venv.call("hold_action"))
        bad = hold.copy()
        bad[0, 0] = np.nan
        with pytest.raises(ValueError, match="NaN"):
            venv.step(bad)
        # Same episodes as a SyncVectorEnv whose env 1 took the hold action once more.
        sync.reset(seed=0)
        sync.envs[1].step(hold[1])
        for _ in range(3):
            ours, theirs = venv.step(hold), sync.step(hold)
            np.testing.assert_array_equal(ours[0]["pose"], theirs[0]["pose"])
    finally:
        venv.close()
        sync.close()


@pytest.mark.parametrize("num_cpus", [0, 2])
def test_supersuit_vector_env_rows_are_the_agents_of_parallel_envs(num_cpus):
    # SuperSuit's usual chain over the PettingZoo env (flatten, pad, agents as rows, copies
    # concatenated, in-process or in its worker processes) must carry each agent's own
    # observation, action and the team reward, row for row, as the ParallelEnv does.
    pytest.importorskip("supersuit")
    from gymnasium import spaces

    penvs = [duet_envs.parallel_env("BoardTilting") for _ in range(2)]
    venv = supersuit_vector_env("BoardTilting", 2, num_cpus=num_cpus)
    try:
        agents = penvs[0].possible_agents
        width = venv.single_observation_space.shape[0] if hasattr(venv, "single_observation_space") \
            else venv.observation_space.shape[-1]

        def expected_rows(observations):
            rows = []
            for obs in observations:
                for agent in agents:
                    flat = spaces.flatten(penvs[0].observation_space(agent), obs[agent])
                    rows.append(np.concatenate([flat, np.zeros(width - flat.size)]))
            return np.stack(rows)

        obs, infos = venv.reset(seed=5)
        assert obs.shape == (4, width)
        if num_cpus == 0:  # (SuperSuit's worker processes return reset infos still compressed)
            assert len(infos) == 4 and infos[0]["steps"] == 0
        observations = [penv.reset(seed=5 + i)[0] for i, penv in enumerate(penvs)]  # copy i: seed + i
        np.testing.assert_array_equal(obs, expected_rows(observations))
        hold = penvs[0].env.hold_action()
        slices = penvs[0].env.layout.agent_slices
        per_agent = {agent: hold[slices[agent]].astype(np.float32) for agent in agents}
        size = max(a.size for a in per_agent.values())
        row_actions = np.stack([np.concatenate([per_agent[agent], np.zeros(size - per_agent[agent].size, np.float32)])
                                for _ in penvs for agent in agents])
        for _ in range(3):
            obs, rewards, terminations, truncations, infos = venv.step(row_actions)
            steps = [penv.step(per_agent) for penv in penvs]
            np.testing.assert_array_equal(obs, expected_rows([o for o, *_ in steps]))
            np.testing.assert_array_equal(rewards, np.array([r[a] for _, r, *_ in steps for a in agents], np.float32))
            assert not terminations.any() and not truncations.any()
    finally:
        venv.close()
        for penv in penvs:
            penv.close()


def test_duet_vector_env_same_step_autoreset_matches_sync_vector_env():
    # SAME_STEP: the ending step resets the env and hands back the episode's last observation and
    # info in infos["final_obs"] / ["final_info"]. CartPole's episodes end at different steps in
    # different envs (only some groups carry those keys); ours end together at the time limit
    # (Dict observations nested under final_obs).
    cases = [(lambda: gym.make("CartPole-v1"), 3, 60, 4),
             (lambda: gym.make("Duet/BoardTilting-v0", max_episode_steps=4), 2, 9, 1)]
    for make, n, steps, seed in cases:
        venv = DuetVectorEnv([make] * n, autoreset_mode="SameStep")
        sync = gym.vector.SyncVectorEnv([make] * n, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
        try:
            assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
            _assert_same(venv.reset(seed=seed), sync.reset(seed=seed))
            probe = make()
            probe.action_space.seed(seed)
            rng = np.random.default_rng(seed)
            ended = 0
            for _ in range(steps):
                actions = np.stack([probe.action_space.sample() for _ in range(n)]) \
                    if isinstance(probe.action_space, gym.spaces.Discrete) else \
                    rng.uniform(venv.action_space.low, venv.action_space.high)
                got, expected = venv.step(actions), sync.step(actions)
                _assert_same(got, expected)
                ended += int("final_obs" in got[4])
            assert ended >= 1  # the test went through at least one same-step reset
            probe.close()
        finally:
            venv.close()
            sync.close()


@pytest.mark.parametrize("mode", ["Disabled", "NextStep"])
def test_duet_vector_env_reset_mask_matches_sync_vector_env(mode):
    # Disabled: the caller resets the envs that ended, and only those, with a reset mask (CartPole's
    # episodes end at different steps, in different groups). NextStep: a masked reset mid-episode.
    make = lambda: gym.make("CartPole-v1")  # noqa: E731
    venv = DuetVectorEnv([make] * 3, autoreset_mode=mode)
    sync = gym.vector.SyncVectorEnv([make] * 3, autoreset_mode=gym.vector.AutoresetMode(mode))
    try:
        _assert_same(venv.reset(seed=7), sync.reset(seed=7))
        rng = np.random.default_rng(7)
        masked_resets = 0
        for t in range(80):
            actions = rng.integers(0, 2, size=3)
            got = venv.step(actions)
            _assert_same(got, sync.step(actions))
            ended = got[2] | got[3]
            mask = ended if mode == "Disabled" else np.array([False, t % 25 == 24, False])
            if mask.any():
                seeds = [100 + t + i for i in range(3)]
                options = {"reset_mask": mask.copy()}
                _assert_same(venv.reset(seed=seeds, options=options), sync.reset(seed=seeds, options={"reset_mask": mask.copy()}))
                assert "reset_mask" in options  # the caller's options are left as they were
                masked_resets += 1
        assert masked_resets >= 2
    finally:
        venv.close()
        sync.close()


def test_duet_vector_env_autoreset_disabled_and_reset_mask_errors():
    with pytest.raises(ValueError, match="autoreset_mode must be one of"):
        DuetVectorEnv([lambda: gym.make("CartPole-v1")], autoreset_mode="sometimes")
    venv = DuetVectorEnv([lambda: gym.make("CartPole-v1", max_episode_steps=2)] * 2, autoreset_mode="Disabled")
    try:
        venv.reset(seed=0)
        for _ in range(2):
            *_, truncated, _ = venv.step(np.zeros(2, dtype=np.int64))
        assert truncated.all()
        with pytest.raises(ValueError, match=r"envs \[0, 1\] ended and have not been reset"):
            venv.step(np.zeros(2, dtype=np.int64))
        with pytest.raises(TypeError, match="must be a numpy array"):
            venv.reset(options={"reset_mask": [True, False]})
        with pytest.raises(ValueError, match="must have shape"):
            venv.reset(options={"reset_mask": np.ones(3, dtype=bool)})
        with pytest.raises(TypeError, match="dtype=np.bool_"):
            venv.reset(options={"reset_mask": np.ones(2, dtype=int)})
        with pytest.raises(ValueError, match="at least one True"):
            venv.reset(options={"reset_mask": np.zeros(2, dtype=bool)})
        venv.reset(options={"reset_mask": np.array([True, False])})
        with pytest.raises(ValueError, match=r"envs \[1\] ended"):
            venv.step(np.zeros(2, dtype=np.int64))
        venv.reset(options={"reset_mask": np.array([False, True])})
        venv.step(np.zeros(2, dtype=np.int64))  # both reset: steps again
    finally:
        venv.close()


def test_duet_vector_env_renders_every_sub_env():
    venv = duet_envs.make_vec("Duet/BoardTilting-v0", num_envs=2, render_mode="rgb_array")
    try:
        assert isinstance(venv, DuetVectorEnv) and venv.render_mode == "rgb_array"
        venv.reset(seed=0)
        frames = venv.render()  # one from the parent's env, one from the worker's
        assert len(frames) == 2
        for frame in frames:
            assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3 and frame.std() > 1
    finally:
        venv.close()


def test_duet_vector_env_gets_and_sets_sub_env_attributes():
    venv = DuetVectorEnv([lambda: gym.make("Duet/BoardTilting-v0")] * 3)
    try:
        assert venv.get_attr("max_episode_steps") == (200, 200, 200)
        venv.set_attr("terminate_on_success", [False, True, False])  # one per env, across processes
        assert venv.get_attr("terminate_on_success") == (False, True, False)
        venv.set_attr("terminate_on_success", True)  # one for all
        assert venv.get_attr("terminate_on_success") == (True, True, True)
        with pytest.raises(ValueError, match="2 values for 3 envs"):
            venv.set_attr("terminate_on_success", [True, False])
    finally:
        venv.close()


def test_gym_make_vec_is_gymnasiums_own_and_takes_wrappers():
    """The ids register no vector entry point: gym.make_vec's modes, wrappers= included, work as
    for any Gymnasium env; duet_envs.make_vec gives a DuetVectorEnv, with wrappers too."""
    from gymnasium.wrappers import FlattenObservation

    venv = gym.make_vec("Duet/BoardTilting-v0", 2, wrappers=[FlattenObservation])
    try:
        assert isinstance(venv, gym.vector.SyncVectorEnv)
        obs, _ = venv.reset(seed=0)
        assert obs.ndim == 2 and obs.shape[0] == 2
    finally:
        venv.close()
    ours = duet_envs.make_vec("BoardTilting", 2, wrappers=[FlattenObservation])
    try:
        assert isinstance(ours, DuetVectorEnv)
        ours_obs, _ = ours.reset(seed=0)
        np.testing.assert_array_equal(ours_obs, obs)
    finally:
        ours.close()


def test_time_limit_owns_truncation_under_gym_make():
    for steps in (3, 250):
        env = gym.make("Duet/BoardTilting-v0", max_episode_steps=steps)
        env.reset(seed=0)
        from tests.conftest import hold_action

        hold = hold_action(env.unwrapped)
        n = 0
        while True:
            _, _, terminated, truncated, _ = env.step(hold)
            n += 1
            if terminated or truncated:
                break
        assert n == steps and env.spec.max_episode_steps == steps
        env.close()


def test_no_spinning_when_the_processes_outnumber_the_usable_cpus(monkeypatch):
    from duet_envs.vector import env as vector_env

    monkeypatch.setattr(vector_env, "usable_cpus", lambda: 1)
    crowded = DuetVectorEnv([lambda: gym.make("CartPole-v1")] * 2, num_workers=1)
    monkeypatch.setattr(vector_env, "usable_cpus", lambda: 4)
    roomy = DuetVectorEnv([lambda: gym.make("CartPole-v1")] * 2, num_workers=1)
    try:
        assert crowded._spin_s == 0.0 and roomy._spin_s == vector_env.SPIN_S
    finally:
        crowded.close()
        roomy.close()
