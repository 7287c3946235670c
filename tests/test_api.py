"""The standard API checks of Gymnasium and PettingZoo, over every registered id and obs mode."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

import duet_envs
from duet_envs.env import OBS_MODES
from tests.conftest import ALL_IDS, ALL_TASKS


@pytest.mark.parametrize("env_id", ALL_IDS)
@pytest.mark.parametrize("obs_mode", OBS_MODES)
def test_gymnasium_check_env(env_id, obs_mode):
    env = gym.make(env_id, obs_mode=obs_mode, image_size=64)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_gymnasium_check_env_end_effector_mode(env_id):
    env = gym.make(env_id, control_mode="ee")
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_registered_with_clip_length(env_id):
    env = gym.make(env_id)
    assert env.spec.max_episode_steps == env.unwrapped.max_episode_steps
    env.close()


@pytest.mark.parametrize("task", ALL_TASKS)
@pytest.mark.parametrize("obs_mode", OBS_MODES)
def test_pettingzoo_parallel_api(task, obs_mode):
    env = duet_envs.parallel_env(task, obs_mode=obs_mode, image_size=32)
    parallel_api_test(env, num_cycles=20)
    env.close()


@pytest.mark.parametrize("task", ALL_TASKS)
def test_pettingzoo_parallel_api_end_effector_mode(task):
    env = duet_envs.parallel_env(task, control_mode="ee")
    parallel_api_test(env, num_cycles=10)
    env.close()


@pytest.mark.parametrize("task", ALL_TASKS)
def test_pettingzoo_parallel_seed(task):
    parallel_seed_test(lambda: duet_envs.parallel_env(task, obs_mode="state"), num_cycles=10)


@pytest.mark.parametrize("task", ALL_TASKS)
def test_agents_act_on_their_own_part(task):
    penv = duet_envs.parallel_env(task)
    obs, _ = penv.reset(seed=0)
    assert penv.agents == ["g1", "vega1"]
    sizes = {a: penv.action_space(a).shape[0] for a in penv.agents}
    assert sum(sizes.values()) == penv.env.action_space.shape[0]
    assert obs["g1"]["pose"].shape == (27,) and obs["vega1"]["pose"].shape == (30,)
    assert "rgb" not in obs["g1"]
    assert penv.state().shape == penv.state_space.shape
    penv.close()


@pytest.mark.parametrize("task", ALL_TASKS)
def test_rgb_observations_are_the_egocentric_cameras(task):
    env = duet_envs.make(task, obs_mode="rgb", image_size=(48, 64))
    obs, _ = env.reset(seed=0)
    for name in ("g1", "vega1"):
        img = obs[f"{name}_rgb"]
        assert img.shape == (48, 64, 3) and img.dtype == np.uint8
        assert img.std() > 5.0, f"{name} camera image is flat"
    assert not np.array_equal(obs["g1_rgb"], obs["vega1_rgb"])
    env.close()


def test_render_third_person():
    env = duet_envs.make(ALL_TASKS[0], render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.std() > 5.0
    env.close()


@pytest.mark.parametrize("task", ALL_TASKS)
def test_points_are_what_the_milestones_imply(task):
    """Every milestone is worth 0.5; a trial scores 0, 0.5 or 1 and succeeds when all are met."""
    import itertools

    from duet_envs.tasks import milestones as ms
    from duet_envs.registration import make_task

    milestones = make_task(task).milestones
    assert len(milestones) == 2 and all(m.points == 0.5 for m in milestones)
    for values in itertools.product([False, True], repeat=len(milestones)):
        achieved = {m.name: v for m, v in zip(milestones, values)}
        assert ms.points(milestones, achieved) == 0.5 * sum(values)
        assert ms.is_success(milestones, achieved) is all(values)


@pytest.mark.parametrize("task", ALL_TASKS)
def test_objects_at_rest_stay_at_rest(task):
    """Every free object that no robot touches at reset stays put (within 1 mm) for 5 s of the
    hold action: no jitter, no creeping, no tunnelling."""
    import mujoco

    from duet_envs.tasks.contacts import body_geoms, robot_geoms, touching

    env = duet_envs.make(task)
    model, data = env.model, env.data
    robots = robot_geoms(model, "g1") | robot_geoms(model, "vega1")
    free = [b for b in range(model.nbody) if model.body_jntnum[b] == 1
            and model.jnt_type[model.body_jntadr[b]] == mujoco.mjtJoint.mjJNT_FREE]
    for seed in range(2):
        env.reset(seed=seed)
        resting = [b for b in free if not touching(data, body_geoms(model, b), robots)]
        assert resting, "no resting object to check"
        start = {b: data.xpos[b].copy() for b in resting}
        action = env.hold_action()
        for _ in range(50):
            env.step(action)
        for b, pos in start.items():
            moved = np.linalg.norm(data.xpos[b] - pos)
            assert moved < 1e-3, f"{model.body(b).name} drifted {moved * 1000:.2f} mm at rest (seed {seed})"
    env.close()


@pytest.mark.parametrize("task", ALL_TASKS)
def test_reset_never_recompiles_the_model(task, monkeypatch):
    # Issue 4: resets re-randomise the episode in the compiled model and data; the scene (and
    # any task's own IK model) compiles when the env is made, never again.
    import mujoco

    compiles = []
    original = mujoco.MjSpec.compile

    def counted(spec, *args, **kwargs):
        compiles.append(spec)
        return original(spec, *args, **kwargs)

    monkeypatch.setattr(mujoco.MjSpec, "compile", counted)
    env = duet_envs.make(task).unwrapped
    made = len(compiles)
    assert made >= 1
    model, data = env.model, env.data
    first = env.reset(seed=0)[0]
    for seed in (1, 2, 0):
        obs, _ = env.reset(seed=seed)
    assert len(compiles) == made and env.model is model and env.data is data
    np.testing.assert_array_equal(obs["objects"], first["objects"])  # the same seed, the same episode
    env.close()


def _assert_normalised_and_finite(env):
    """The action Box is [-1, 1] and check_env warns neither of the action's nor of the
    observation's bounds (normalised, finite)."""
    import warnings

    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    assert not [w for w in caught if "symmetric and normalized" in str(w.message) or "infinity" in str(w.message)]


def test_joint_delta_control_is_normalised_and_moves_targets_by_bounded_steps():
    from duet_envs.constants import JOINT_DELTA_RAD

    env = duet_envs.make("BoardTilting", control_mode="joint_delta")
    _assert_normalised_and_finite(env)
    env.reset(seed=0)
    hold = env.hold_action()
    joints = env.layout.segments[0]  # G1's joint block
    act = env.robots["g1"].joint_act
    before = env.data.ctrl[act].copy()
    env.step(hold)
    np.testing.assert_allclose(env.data.ctrl[act], before, atol=1e-12)  # zero deltas hold the targets
    push = hold.copy()
    push[joints.start] = 5.0  # clipped to 1: one JOINT_DELTA_RAD step
    for k in range(1, 3):
        env.step(push)
        expected = min(before[0] + k * JOINT_DELTA_RAD, env._target_high[joints.start])
        assert env.data.ctrl[act][0] == pytest.approx(expected)
    base = [s for s in env.layout.segments if s.kind == "base"][0]
    full = hold.copy()
    full[base.start] = 1.0
    env.step(full)
    vega1 = env.robots["vega1"]
    assert env.data.ctrl[vega1.base_act][0] == pytest.approx(vega1.robot.base_velocity_limits[0])
    with pytest.raises(ValueError, match="joint_delta"):
        duet_envs.make("BoardTilting", control_mode="delta")


@pytest.mark.parametrize("task", ["DollPassing", "BoxOrganization"])
def test_ee_delta_control_moves_and_turns_the_held_hand_targets(task):
    from duet_envs.constants import EE_DELTA_M, EE_DELTA_RAD

    env = duet_envs.make(task, control_mode="ee_delta")
    assert env.action_space.shape == (31,)  # 2 hands x 6 + 2 grasps per robot, and Vega1's base
    _assert_normalised_and_finite(env)
    env.reset(seed=0)
    hold = env.hold_action()
    start = env.hand_poses("vega1").copy()
    for _ in range(5):
        env.step(hold)
    np.testing.assert_allclose(env.hand_poses("vega1"), start, atol=2e-3)  # zero changes hold the hands
    seg = next(s for s in env.layout.segments if s.robot == "vega1" and s.kind == "ee_delta")
    assert env.layout.names[seg.start:seg.start + 6] == [f"vega1/left_{a}" for a in ("dx", "dy", "dz", "drx", "dry", "drz")]
    lift = hold.copy()
    lift[seg.start + 2] = 3.0  # clipped to 1: EE_DELTA_M up per step
    for _ in range(4):
        env.step(lift)
    for _ in range(10):  # the arm settles on the held target
        env.step(hold)
    moved = env.hand_poses("vega1")[0, :3] - start[0, :3]
    assert moved[2] == pytest.approx(4 * EE_DELTA_M, abs=0.01)
    assert np.abs(moved[:2]).max() < 0.01
    assert np.abs(env.hand_poses("vega1")[1, :3] - start[1, :3]).max() < 0.01  # the other hand stays
    before = env.hand_poses("vega1")[0, 3:].copy()
    turn = hold.copy()
    turn[seg.start + 5] = 1.0  # about the root's z: EE_DELTA_RAD per step
    for _ in range(2):
        env.step(turn)
    for _ in range(10):
        env.step(hold)
    after = env.hand_poses("vega1")[0, 3:]
    angle = 2 * np.arccos(min(1.0, abs(float(before @ after))))
    assert angle == pytest.approx(2 * EE_DELTA_RAD, abs=0.05)
    base = next(s for s in env.layout.segments if s.kind == "base")
    full = hold.copy()
    full[base.start] = 1.0
    env.step(full)
    vega1 = env.robots["vega1"]
    assert env.data.ctrl[vega1.base_act][0] == pytest.approx(vega1.robot.base_velocity_limits[0])


@pytest.mark.parametrize("task", ALL_TASKS)
def test_observation_bounds_are_finite_and_far_from_what_episodes_reach(task):
    """Every Box is finite, and the raw (unclipped) state of an expert and of a random episode
    stays well inside the bounds, so the clip changes nothing a stable episode sees."""
    from duet_envs.policy import resolve_policy

    env = duet_envs.make(task, control_mode="joint_delta")
    for key, space in env.observation_space.spaces.items():
        assert np.isfinite(space.low).all() and np.isfinite(space.high).all(), key
    expert = duet_envs.make(task)
    worst = {}

    def raw(e):
        out = {}
        for name in e.robots:
            out.update(e.proprioception(name))
        # The parts whose bounds are not exact: keypoints (not the base command, bounded by its
        # limits) and object positions (not their quaternions, within [-1, 1] by definition).
        out["keypoints"] = e.pose()[:-3]
        out["object_positions"] = e.task.object_observation(e.data).reshape(-1, 7)[:, :3].ravel()
        return out

    for e, policy in ((expert, resolve_policy("expert", task)), (env, resolve_policy("random", task))):
        obs, _ = e.reset(seed=3)
        policy.reset(env=e, seed=3)
        for _ in range(80):
            obs, *_ = e.step(policy(obs))
            for key, value in raw(e).items():
                if key == "object_positions":
                    space = env.observation_space["objects"]
                    low, high = (b.reshape(-1, 7)[:, :3].ravel() for b in (space.low, space.high))
                else:
                    space = env.observation_space["pose" if key == "keypoints" else key]
                    low, high = space.low[:value.size], space.high[:value.size]
                span = high - low
                # The fraction of the way into the margin beyond the middle: 1 at the bound.
                worst[key] = max(worst.get(key, 0.0), float(np.max(np.abs(value - (low + high) / 2) / (span / 2))))
    assert worst["keypoints"] < 0.9 and worst["object_positions"] < 0.5, worst
    assert worst["vega1_qvel"] < 0.5 and worst["g1_qvel"] < 0.5, worst
    assert worst["vega1_base"] < 0.5, worst
    # Joint positions may press on their limits (the margin's job), never through the margin.
    for name, robot in ((n, env.robots[n].robot) for n in env.robots):
        limits = robot.joint_limits
        q = raw(env)[f"{name}_qpos"]
        assert np.all(q >= limits[:, 0] - 0.1) and np.all(q <= limits[:, 1] + 0.1), name
