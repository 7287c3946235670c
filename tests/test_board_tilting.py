"""Board Tilting's milestone predicates on constructed states, and points from milestones."""

import mujoco
import numpy as np
import pytest

import duet_envs
from duet_envs.tasks import milestones as ms
from duet_envs.tasks import board_tilting as bt
from duet_envs.tasks.base import set_free_body
from tests.conftest import hold_action


@pytest.fixture
def env():
    e = duet_envs.make("BoardTilting")
    e.reset(seed=0)
    yield e
    e.close()


def _put_in_bin(env, items, dz=0.0):
    """Place `items` at rest on the bin's floor, spread along x."""
    cx, cy, _ = env.data.mocap_pos[env.task.bin_mocap]
    for i, name in enumerate(items):
        pos = np.array([cx - 0.25 + 0.25 * i, cy, 0.06 + bt.ITEM_HALF_HEIGHT[name] + 0.001 + dz])
        set_free_body(env.model, env.data, name, pos, np.array([1.0, 0, 0, 0]))
    mujoco.mj_forward(env.model, env.data)


def _score(env):
    env.task.update(env.data)
    return env.task.predicates(env.data)


def test_start_scores_nothing(env):
    assert _score(env) == {"partial_containment": False, "full_containment": False}
    assert bt.board_on_table(env.task, env.data)
    assert bt.items_in_bin(env.task, env.data) == 0


@pytest.mark.parametrize("n_in, expected", [(0, (False, False)), (1, (True, False)), (2, (True, False)),
                                             (3, (True, True))])
def test_containment_counts_items_in_the_bin(env, n_in, expected):
    _put_in_bin(env, bt.ITEMS[:n_in])
    assert bt.items_in_bin(env.task, env.data) == n_in
    p = _score(env)
    assert (p["partial_containment"], p["full_containment"]) == expected


def test_item_outside_the_bin_walls_does_not_count(env):
    cx, cy, _ = env.data.mocap_pos[env.task.bin_mocap]
    set_free_body(env.model, env.data, "item_block", np.array([cx + 0.6, cy, 0.03]), np.array([1.0, 0, 0, 0]))
    mujoco.mj_forward(env.model, env.data)
    assert bt.items_in_bin(env.task, env.data) == 0


def test_item_falling_through_the_bin_does_not_count(env):
    _put_in_bin(env, bt.ITEMS)
    dof = env.task.item_dofs[0]
    env.data.qvel[dof:dof + 3] = [0.0, 0.0, -2.0]  # still moving: not yet landed
    assert bt.items_in_bin(env.task, env.data) == 2


def test_board_off_the_table_scores_nothing_even_with_items_in(env):
    _put_in_bin(env, bt.ITEMS)
    set_free_body(env.model, env.data, "board", np.array([0.0, -0.9, 0.3]), np.array([1.0, 0, 0, 0]))
    mujoco.mj_forward(env.model, env.data)
    assert not bt.board_on_table(env.task, env.data)
    assert _score(env) == {"partial_containment": False, "full_containment": False}


def test_board_that_left_the_table_once_never_counts_again(env):
    set_free_body(env.model, env.data, "board", np.array([0.0, -0.9, 0.3]), np.array([1.0, 0, 0, 0]))
    mujoco.mj_forward(env.model, env.data)
    env.task.update(env.data)
    set_free_body(env.model, env.data, "board", np.array([0.0, -0.13, 0.769]), np.array([1.0, 0, 0, 0]))
    _put_in_bin(env, bt.ITEMS)
    assert bt.board_on_table(env.task, env.data)
    assert _score(env)["full_containment"] is False


def test_tilted_board_is_still_on_the_table(env):
    pivot_rot = np.array([np.cos(np.radians(15)), np.sin(np.radians(15)), 0.0, 0.0])
    set_free_body(env.model, env.data, "board", np.array([0.0, -0.14, 0.83]), pivot_rot)
    mujoco.mj_forward(env.model, env.data)
    assert bt.board_on_table(env.task, env.data)


def test_info_reports_latched_milestones_and_points(env):
    _put_in_bin(env, bt.ITEMS[:1])
    obs, reward, terminated, truncated, info = env.step(hold_action(env))
    assert info["milestones"] == {"partial_containment": True, "full_containment": False}
    assert info["points"] == 0.5 and reward == 0.5 and info["is_success"] is False
    # Latched: taking the item out again keeps the milestone, and earns no reward twice.
    set_free_body(env.model, env.data, bt.ITEMS[0], np.array([0.0, 0.0, 0.8]), np.array([1.0, 0, 0, 0]))
    obs, reward, *_, info = env.step(hold_action(env))
    assert info["milestones"]["partial_containment"] and reward == 0.0
    assert info["points"] == ms.points(env.task.milestones, info["milestones"])


def test_reset_draws_within_the_named_ranges():
    env = duet_envs.make("BoardTilting")
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        board = env.data.body("board").xpos
        assert abs(board[0]) <= 0.03 + 1e-9 and abs(board[1] - bt.BOARD_NOMINAL_XY[1]) <= 0.01 + 1e-9
        base = obs["vega1_base"]
        assert bt.VEGA1_WORK.x + 0.05 - 1e-9 <= base[0] <= bt.VEGA1_WORK.x + 0.30 + 1e-9
        for name in bt.ITEMS:
            assert bt.board_on_table(env.task, env.data)
            assert env.data.body(name).xpos[2] > bt.TABLE_TOP_Z
    env.close()



def test_losing_the_board_later_forfeits_the_points_already_latched(env):
    _put_in_bin(env, bt.ITEMS)
    obs, reward, terminated, truncated, info = env.step(hold_action(env))
    assert info["is_success"] and info["points"] == 1.0 and reward == 1.0 and not info["forfeited"]
    # The board leaves the table after the items are in: every point goes, for good.
    set_free_body(env.model, env.data, "board", np.array([0.0, -0.9, 0.3]), np.array([1.0, 0, 0, 0]))
    obs, reward, *_, info = env.step(hold_action(env))
    assert info["forfeited"] and info["points"] == 0.0 and reward == -1.0 and not info["is_success"]
    assert info["milestones"] == {"partial_containment": False, "full_containment": False}
    # Back on the table with the items still in the bin: nothing comes back.
    set_free_body(env.model, env.data, "board", np.array([0.0, -0.13, 0.769]), np.array([1.0, 0, 0, 0]))
    obs, reward, *_, info = env.step(hold_action(env))
    assert info["points"] == 0.0 and reward == 0.0 and info["forfeited"]
