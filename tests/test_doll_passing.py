"""Doll Passing's milestone predicates on constructed states, reset ranges, rest, and the expert."""

import mujoco
import numpy as np
import pytest

import duet_envs
from duet_envs.policy import resolve_policy
from duet_envs.tasks import doll_passing as dp
from duet_envs.tasks.base import set_free_body

NOTHING = {"initial_grasp": False, "successful_handover": False}
# The doll's axes in a grasp site's frame (x approach, y side, z closing): its thickness (x) along
# the closing axis, its width (y) against the approach, as both robots grasp it.
DOLL_IN_SITE = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


@pytest.fixture
def env():
    e = duet_envs.make("DollPassing")
    e.reset(seed=0)
    yield e
    e.close()


def _score(env):
    env.task.update(env.data)
    return env.task.predicates(env.data)


def _put_in_hand(env, robot: str, hand: int = 0, pads: int = 2):
    """Place the doll between `robot`'s finger pads as they are, and close `pads` of them on it."""
    h = env.robots[robot]
    site = env.data.site(h.grasp_sites[hand])
    rot = site.xmat.reshape(3, 3) @ DOLL_IN_SITE
    pos = site.xpos - rot @ np.array([0.0, 0.01, 0.0])
    set_free_body(env.model, env.data, "doll", pos, _quat(rot))
    for finger in h.finger_qpos[hand][:pads]:
        env.data.qpos[finger] = dp.TORSO_HALF[0] - 5e-4  # 0.5 mm into the torso's face
    mujoco.mj_forward(env.model, env.data)


def _quat(rot):
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, rot.ravel())
    return q


def _gap(env, geoms_a, geoms_b, distmax=0.1):
    """Signed distance (m) between the nearest geoms of two sets (`distmax` where farther apart):
    the states below assert their geometric premises with it, so that no contact test turns on a
    rounding error."""
    return min(mujoco.mj_geomDistance(env.model, env.data, int(a), int(b), distmax, None)
               for a in geoms_a for b in geoms_b)


def _pad_gaps(env, robot: str, hand: int = 0):
    """Signed distance (m) from each pad of `robot`'s `hand` to the doll."""
    return [_gap(env, {pad}, env.task.doll_geoms) for pad in env.task.finger_pads[robot][hand]]


def test_doll_on_its_stand_scores_nothing(env):
    assert _score(env) == NOTHING
    assert env.data.body("doll").xpos[2] == pytest.approx(dp.DOLL_REST_Z, abs=1e-9)


def test_doll_held_by_vega1_off_the_stand_is_the_initial_grasp(env):
    _put_in_hand(env, "vega1")
    assert max(_pad_gaps(env, "vega1")) < -0.0003  # both pads 0.5 mm into the torso
    assert _gap(env, env.task.doll_geoms, env.task.stand_geoms) > 0.01  # well clear of the stool
    assert _score(env) == {"initial_grasp": True, "successful_handover": False}


def test_one_pad_touching_is_no_grasp(env):
    _put_in_hand(env, "vega1", pads=1)
    closed, open_ = _pad_gaps(env, "vega1")
    assert closed < -0.0003 and open_ > 0.005  # one pad 0.5 mm into the torso, the other 15 mm off it
    assert _score(env) == NOTHING


def test_doll_held_by_g1_with_vega1_away_is_the_handover(env):
    _put_in_hand(env, "g1")
    assert max(_pad_gaps(env, "g1")) < -0.0003  # both pads 0.5 mm into the torso
    # Clear of Vega1 and of the stool and the floor by centimetres.
    assert _gap(env, env.task.doll_geoms, env.task.robot_geoms["vega1"] | env.task.support_geoms) > 0.01
    assert env.data.body("doll").xpos[2] > dp.HELD_MIN_Z
    assert _score(env) == {"initial_grasp": False, "successful_handover": True}


def test_doll_on_the_floor_scores_no_handover(env):
    torso, floor = {env.model.geom("doll_torso").id}, {env.model.geom("floor").id}
    # Lying on its back (belly up, limbs in the air), the torso 0.5 mm into the floor.
    set_free_body(env.model, env.data, "doll", np.array([0.3, 0.6, dp.TORSO_HALF[0] - 5e-4]),
                  np.array([np.sqrt(0.5), 0.0, -np.sqrt(0.5), 0.0]))
    mujoco.mj_forward(env.model, env.data)
    assert _gap(env, torso, floor) < -0.0003
    assert _score(env) == NOTHING
    # Held by G1 but pressed down onto the floor (G1's pelvis lowered): still no handover.
    g1 = env.robots["g1"]
    env.data.mocap_pos[g1.mocap, 2] -= env.data.site(g1.grasp_sites[0]).xpos[2] - 0.035
    mujoco.mj_forward(env.model, env.data)
    _put_in_hand(env, "g1")
    assert max(_pad_gaps(env, "g1")) < -0.0003  # held: both pads 0.5 mm into the torso
    assert _gap(env, torso, floor) < -0.005      # and the torso pressed into the floor (by 16 mm)
    assert env.task.predicates(env.data)["successful_handover"] is False


def _yaw(rot):
    return float(np.arctan2(rot[1, 0], rot[0, 0]))


def _within(value, nominal, box, index):
    return nominal + box.low[index] - 1e-9 <= value <= nominal + box.high[index] + 1e-9


def test_reset_draws_within_the_named_ranges():
    env = duet_envs.make("DollPassing")
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        stand = env.data.mocap_pos[env.task.stand_mocap]
        assert all(_within(stand[i], dp.STAND_NOMINAL_XY[i], dp.STAND_OFFSET, i) for i in range(2))
        doll = env.data.body("doll")
        assert all(_within(doll.xpos[i], stand[i] + dp.DOLL_ON_STAND[i], dp.DOLL_OFFSET, i) for i in range(2))
        assert _within(_yaw(doll.xmat.reshape(3, 3)), dp.DOLL_NOMINAL_YAW, dp.DOLL_OFFSET, 2)
        assert doll.xpos[2] == pytest.approx(dp.DOLL_REST_Z, abs=1e-9)
        base = obs["vega1_base"]
        start = (dp.VEGA1_START.x, dp.VEGA1_START.y, dp.VEGA1_START.yaw)
        assert all(_within(base[i], start[i], dp.VEGA1_START_OFFSET, i) for i in range(3))
        g1_pos, g1_rot = env.root_pose("g1")
        nominal = (dp.G1_NOMINAL.x, dp.G1_NOMINAL.y, dp.G1_NOMINAL.yaw)
        assert all(_within(v, nominal[i], dp.G1_OFFSET, i) for i, v in enumerate((*g1_pos[:2], _yaw(g1_rot))))
    env.close()


def test_expert_lifts_the_doll_and_hands_it_over():
    env = duet_envs.make("DollPassing")
    expert = resolve_policy("expert", "DollPassing")
    obs, info = env.reset(seed=3)
    expert.reset(env=env, seed=3)
    first = None
    for step in range(190):
        obs, reward, terminated, truncated, info = env.step(expert(obs))
        if first is None and info["milestones"]["initial_grasp"]:
            first = step
        if info["milestones"]["successful_handover"]:
            break
    assert first is not None and first < 100, info
    assert info["milestones"] == {"initial_grasp": True, "successful_handover": True}, info
    # Latched: Vega1 has let go, and its grasp still counts.
    assert not info["vega1_holds_doll"] and info["g1_holds_doll"] and info["points"] == 1.0
    env.close()


def test_expert_puts_vegas_hand_where_the_plan_does_in_the_world_from_a_base_off_its_spot():
    """Near its planned spot, Vega1's hand target moves into the frame of the base where it
    stands: the same world pose as planned. Far from it, the plan's own frame (the arm holds
    still in transit); in between, a blend."""
    from duet_envs.tasks.base import RootPose
    from duet_policies.experts.common import rot_z

    env = duet_envs.make("DollPassing")
    expert = resolve_policy("expert", "DollPassing")
    env.reset(seed=3)
    expert.reset(env=env, seed=3)
    planned = RootPose(0.3, -0.2, 2.5)
    target = (np.array([0.46, 0.12, 0.3]), rot_z(0.4))

    def world(pose, base):
        return rot_z(base[2]) @ pose[0] + [base[0], base[1], 0.0], rot_z(base[2]) @ pose[1]

    near = np.array([0.3 + 0.02, -0.2 - 0.03, 2.5 + 0.05, 0, 0, 0])
    moved = expert._on_actual_base(target, planned, near)
    for got, want in zip(world(moved, near), world(target, (planned.x, planned.y, planned.yaw))):
        np.testing.assert_allclose(got, want, atol=1e-12)
    far = np.array([0.3 + 0.2, -0.2, 2.5, 0, 0, 0])
    assert all(np.array_equal(a, b) for a, b in zip(expert._on_actual_base(target, planned, far), target))
    between = np.array([0.3 + 0.1, -0.2, 2.5, 0, 0, 0])
    shift = expert._on_actual_base(target, planned, between)[0] - target[0]
    full = rot_z(-2.5) @ [-0.1, 0.0, 0.0]  # the planned origin seen from the actual base
    np.testing.assert_allclose(shift, 0.5 * full, atol=1e-12)  # halfway between near and far: half
    env.close()


def test_random_actions_within_the_bounds_keep_the_doll_stable():
    """A fast arm's strike once spun the light doll into divergence (6 of 100 random episodes);
    the doll's damped tumbling keeps every episode finite, as the other tasks are."""
    from duet_envs.evaluation.evaluator import evaluate_task

    result = evaluate_task("DollPassing", "random", 20, seed=0, progress=False)
    assert result["physics_unstable_episodes"] == 0
