"""Trash Collection's milestone predicates on constructed states, the held bin, the expert."""

import mujoco
import numpy as np
import pytest

import duet_envs
from duet_envs.policy import resolve_policy
from duet_envs.tasks import trash_collection as tc
from duet_envs.tasks.base import set_free_body


@pytest.fixture(scope="module")
def env():
    e = duet_envs.make("TrashCollection")
    yield e
    e.close()


def _put_in_bin(env, pieces, lift=0.0):
    """Place pieces at rest on the bin's floor (bin frame), `lift` metres above it."""
    origin = env.data.xpos[env.task.bin_id]
    rot = env.data.xmat[env.task.bin_id].reshape(3, 3)
    for i, name in enumerate(pieces):
        local = np.array([0.0, -0.06 + 0.12 * i, tc.BIN_FLOOR_TOP + tc.TRASH_HALF[2] + 0.001 + lift])
        set_free_body(env.model, env.data, name, origin + rot @ local, np.array([1.0, 0, 0, 0]))
    mujoco.mj_forward(env.model, env.data)


def test_start_scores_nothing(env):
    env.reset(seed=0)
    assert env.task.predicates(env.data) == {"single_item": False, "both_items": False}
    assert tc.bin_upright(env.task, env.data)


@pytest.mark.parametrize("n_in, expected", [(0, (False, False)), (1, (True, False)), (2, (True, True))])
def test_pieces_in_the_bin(env, n_in, expected):
    env.reset(seed=1)
    _put_in_bin(env, tc.TRASH[:n_in])
    assert tc.trash_in_bin(env.task, env.data) == n_in
    p = env.task.predicates(env.data)
    assert (p["single_item"], p["both_items"]) == expected


def test_piece_above_the_rim_or_beside_the_bin_does_not_count(env):
    env.reset(seed=2)
    _put_in_bin(env, tc.TRASH[:1], lift=0.3)
    assert tc.trash_in_bin(env.task, env.data) == 0
    origin = env.data.xpos[env.task.bin_id]
    set_free_body(env.model, env.data, tc.TRASH[0], origin + np.array([0.4, 0.0, 0.05]), np.array([1.0, 0, 0, 0]))
    mujoco.mj_forward(env.model, env.data)
    assert tc.trash_in_bin(env.task, env.data) == 0


def test_pieces_in_a_tipped_bin_do_not_count(env):
    env.reset(seed=3)
    _put_in_bin(env, tc.TRASH)
    assert tc.trash_in_bin(env.task, env.data) == 2
    tipped = np.array([np.cos(0.6), np.sin(0.6), 0.0, 0.0])  # 69 degrees about x
    set_free_body(env.model, env.data, "bin", env.data.xpos[env.task.bin_id].copy(), tipped)
    mujoco.mj_forward(env.model, env.data)
    assert not tc.bin_upright(env.task, env.data)
    assert tc.trash_in_bin(env.task, env.data) == 0


def test_piece_moving_through_the_bin_does_not_count(env):
    env.reset(seed=4)
    _put_in_bin(env, tc.TRASH[:1])
    dof = env.task.trash_dofs[0]
    env.data.qvel[dof:dof + 3] = [0.0, 0.0, -1.5]
    assert tc.trash_in_bin(env.task, env.data) == 0


def test_reset_draws_within_the_named_ranges(env):
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        ys = sorted(env.data.body(n).xpos[1] for n in tc.TRASH)
        assert tc.TRASH_Y_RANGE[0] - 1e-9 <= ys[0] and ys[1] <= tc.TRASH_Y_RANGE[1] + 1e-9
        assert ys[1] - ys[0] >= tc.TRASH_GAP_Y - 1e-9
        base = obs["vega1_base"]
        assert tc.VEGA1_WORK.y - 1.8 - 1e-9 <= base[1] <= tc.VEGA1_WORK.y - 1.2 + 1e-9


def test_vega1_starts_away_holding_the_bin(env):
    env.reset(seed=5)
    start = env.data.xpos[env.task.bin_id].copy()
    assert np.linalg.norm(start[:2] - np.array(tc.BIN_GOAL_XY)) > 1.0
    action = env.hold_action()
    for _ in range(30):
        env.step(action)
    sag = start[2] - env.data.xpos[env.task.bin_id][2]
    assert 0.0 <= sag < 0.02, f"bin slipped {sag * 1000:.1f} mm in Vega1's grippers"
    for name in tc.TRASH:  # the trash rests where it was put
        assert abs(env.data.body(name).xpos[2] - (tc.TABLE_TOP_Z + tc.TRASH_HALF[2])) < 1e-3


def test_expert_scores_when_the_bin_is_in_place():
    env = duet_envs.make("TrashCollection")
    expert = resolve_policy("expert", "TrashCollection")
    obs, info = env.reset(seed=21)
    expert.reset(env=env, seed=21)
    for _ in range(160):
        obs, reward, terminated, truncated, info = env.step(expert(obs))
    assert expert.sweep_start is not None and expert.sweep_start >= expert.plan.sweep_earliest
    assert info["milestones"]["single_item"], info
    env.close()
