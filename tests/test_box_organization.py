"""Box Organization's milestone predicates on constructed states, its reset ranges, its OOD variant
and a short expert rollout."""

import mujoco
import numpy as np
import pytest

import duet_envs
from duet_envs.policy import resolve_policy
from duet_envs.robots import ROBOTS
from duet_envs.tasks import box_organization as bo
from duet_envs.tasks.base import set_free_body
from tests.conftest import hold_action

LEVEL = np.array([1.0, 0.0, 0.0, 0.0])
# Vega1's grasp site axes in the box's frame when it pinches a tab (approach -x, closing -z).
GRIP_ROT = np.diag([-1.0, 1.0, -1.0])
# A closure that squeezes a tab centred on the grasp site by 0.5 mm at each pad.
GRIPPER = ROBOTS["vega1"].gripper
PINCH = (GRIPPER.q_open - (bo.TAB_HALF[2] - 0.0005)) / (GRIPPER.q_open - GRIPPER.q_close)


@pytest.fixture(scope="module")
def env():
    e = duet_envs.make("BoxOrganization")
    yield e
    e.close()


@pytest.fixture
def fresh(env):
    env.reset(seed=0)
    return env


def _score(env):
    mujoco.mj_forward(env.model, env.data)
    env.task.update(env.data)
    return env.task.predicates(env.data)


def _clear_object(env, y=0.27):
    """Put G1's object at rest on the table, beyond the region's +y edge."""
    set_free_body(env.model, env.data, "object", np.array([-0.03, y, bo.TABLE_TOP_Z + bo.OBJECT_HALF[2]]), LEVEL)
    mujoco.mj_forward(env.model, env.data)


def _box_on_table(env, near_x, y=0.0):
    """Put the box at rest on the table top (0.5 mm into it, so that the contact is there), its
    near (-x) face at `near_x`, with G1's object cleared out of its way."""
    _clear_object(env)
    pos = np.array([near_x + bo.BOX_HALF[0], y, bo.TABLE_TOP_Z + bo.BOX_HALF[2] - 0.0005])
    set_free_body(env.model, env.data, "box", pos, LEVEL)
    mujoco.mj_forward(env.model, env.data)


# How far (m, along the hand's approach axis) the box wall stays in front of the finger pads when
# a tab is put between them: a real gap, so that no contact test turns on a rounding error.
WALL_CLEARANCE = 0.01


def _box_in_left_hand(env, grasp):
    """Close Vega1's left hand to `grasp` and put the box's tab on that side between its pads,
    the box in the air in front of Vega1, its wall WALL_CLEARANCE beyond the pads' tips (the tab
    reaches 4.5 cm out of the wall; the pads grip its outer part)."""
    name, h = "vega1", env.robots["vega1"]
    env.set_robot_joints(name, env.data.qpos[h.joint_qpos], grasp=np.array([grasp, 0.0]))
    mujoco.mj_forward(env.model, env.data)
    site = h.grasp_sites[0]
    site_pos, site_rot = env.data.site_xpos[site], env.data.site_xmat[site].reshape(3, 3)
    box_rot = site_rot @ GRIP_ROT.T
    base_rot = env.root_pose(name)[1]
    tab = max(bo.TAB_CENTERS, key=lambda c: (base_rot.T @ box_rot @ np.array(c))[1])
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, box_rot.ravel())
    approach = site_rot[:, 0]
    set_free_body(env.model, env.data, "box", site_pos - box_rot @ np.array(tab) + WALL_CLEARANCE * approach, quat)
    mujoco.mj_forward(env.model, env.data)


def _pad_gaps(env):
    """Signed distance (m) from each pad of Vega1's left hand to the nearest box geom."""
    pads = env.robots["vega1"].finger_pads[0]
    return [min(mujoco.mj_geomDistance(env.model, env.data, int(p), int(g), 0.1, None)
                for g in env.task.box_geom_set) for p in pads]


def test_start_scores_nothing(fresh):
    assert _score(fresh) == {"clear_and_secure": False, "in_bound_placement": False}
    assert not bo.object_cleared(fresh.task, fresh.data)
    assert not bo.vega1_holds_box(fresh.task, fresh.data)


def test_cleared_object_and_held_box_secure(fresh):
    _clear_object(fresh)
    _box_in_left_hand(fresh, PINCH)
    assert max(_pad_gaps(fresh)) < -0.0003  # both pads squeeze the tab by a fraction of a millimetre
    assert bo.object_cleared(fresh.task, fresh.data) and bo.vega1_holds_box(fresh.task, fresh.data)
    assert _score(fresh)["clear_and_secure"]


def test_object_still_in_the_region_is_not_cleared(fresh):
    pos = np.array([0.0, 0.2, bo.TABLE_TOP_Z + bo.OBJECT_HALF[2]])
    set_free_body(fresh.model, fresh.data, "object", pos, LEVEL)
    _box_in_left_hand(fresh, PINCH)  # runs mj_forward
    assert bo.vega1_holds_box(fresh.task, fresh.data)
    assert not bo.object_cleared(fresh.task, fresh.data)  # 1 cm of it still inside the +y edge
    assert not _score(fresh)["clear_and_secure"]


def test_object_knocked_off_the_table_is_not_cleared(fresh):
    set_free_body(fresh.model, fresh.data, "object", np.array([0.0, 0.6, bo.OBJECT_HALF[2]]), LEVEL)
    mujoco.mj_forward(fresh.model, fresh.data)
    assert not bo.object_cleared(fresh.task, fresh.data)


def _box_touching_object(env):
    """The box at rest on the table beside G1's object (where the reset put it), its -x face
    0.5 mm into the object's +x face."""
    obj = env.data.body("object").xpos.copy()
    set_free_body(env.model, env.data, "object", obj, LEVEL)
    pos = np.array([obj[0] + bo.OBJECT_HALF[0] + bo.BOX_HALF[0] - 0.0005, obj[1], bo.TABLE_TOP_Z + bo.BOX_HALF[2]])
    set_free_body(env.model, env.data, "box", pos, LEVEL)
    mujoco.mj_forward(env.model, env.data)
    assert bo.touching(env.data, env.task.box_geom_set, set(env.task.object_geoms))


def test_box_touching_the_object_before_the_clear_voids_it(fresh):
    _box_touching_object(fresh)
    fresh.task.physics_step(fresh.data)
    assert fresh.task.vega1_interfered and not fresh.task.g1_cleared
    # The object then cleared and the box held: not G1's clear, so nothing is secured.
    _clear_object(fresh)
    _box_in_left_hand(fresh, PINCH)
    assert bo.object_cleared(fresh.task, fresh.data) and bo.vega1_holds_box(fresh.task, fresh.data)
    assert not _score(fresh)["clear_and_secure"] and not fresh.task.g1_cleared


def test_vega1_touching_g1_before_the_clear_voids_it(fresh):
    # G1 moved (its mocap pelvis) until its right hand's grasp site meets Vega1's left hand's.
    vega1, g1 = fresh.robots["vega1"], fresh.robots["g1"]
    v_site, g_site = vega1.grasp_sites[0], g1.grasp_sites[1]
    fresh.data.mocap_pos[g1.mocap] += fresh.data.site_xpos[v_site] - fresh.data.site_xpos[g_site]
    mujoco.mj_forward(fresh.model, fresh.data)
    touching = bo.touching(fresh.data, fresh.task.vega1_geoms, bo.robot_geoms(fresh.model, "g1"))
    assert touching
    fresh.task.physics_step(fresh.data)
    assert fresh.task.vega1_interfered


def test_contact_after_the_clear_is_allowed(fresh):
    _clear_object(fresh)
    fresh.task.update(fresh.data)
    assert fresh.task.g1_cleared
    # The box pushed against the cleared object, then held: the clear stands.
    _box_touching_object(fresh)
    fresh.task.physics_step(fresh.data)
    assert not fresh.task.vega1_interfered
    _box_in_left_hand(fresh, PINCH)
    assert _score(fresh)["clear_and_secure"]


def test_env_watches_every_physics_step(fresh, monkeypatch):
    calls = []
    monkeypatch.setattr(fresh.task, "physics_step", lambda data: calls.append(data.time))
    fresh.step(hold_action(fresh))
    assert len(calls) == fresh.n_substeps
    assert np.allclose(np.diff(calls), fresh.model.opt.timestep)


def test_open_hand_or_box_on_its_stand_is_not_secure(fresh):
    _clear_object(fresh)
    _box_in_left_hand(fresh, 0.0)  # open
    assert min(_pad_gaps(fresh)) > 0.005  # both pads clear of the box by millimetres
    assert not _score(fresh)["clear_and_secure"]
    fresh.reset(seed=0)
    _clear_object(fresh)
    assert not _score(fresh)["clear_and_secure"]  # the box is still on its stand


def test_box_resting_inside_the_region_is_placed(fresh):
    _box_on_table(fresh, bo.REGION_LOW[0] + 0.02)
    assert bo.box_inside_region(fresh.task, fresh.data)
    assert _score(fresh)["in_bound_placement"]


def test_box_past_the_line_is_not_placed(fresh):
    _box_on_table(fresh, bo.REGION_LOW[0] - 0.01)
    assert not bo.box_inside_region(fresh.task, fresh.data)
    assert not _score(fresh)["in_bound_placement"]


def test_box_on_the_floor_under_the_region_is_not_placed(fresh):
    pos = np.array([bo.REGION_LOW[0] + 0.02 + bo.BOX_HALF[0], 0.0, bo.BOX_HALF[2] - 0.0005])
    set_free_body(fresh.model, fresh.data, "box", pos, LEVEL)
    mujoco.mj_forward(fresh.model, fresh.data)
    assert bo.box_inside_region(fresh.task, fresh.data)  # its footprint is, but not on the table
    assert not _score(fresh)["in_bound_placement"]


def test_sliding_box_is_not_placed_yet(fresh):
    _box_on_table(fresh, bo.REGION_LOW[0] + 0.02)
    dof = fresh.task.box_dof
    fresh.data.qvel[dof:dof + 3] = [0.2, 0.0, 0.0]
    assert not _score(fresh)["in_bound_placement"]


def test_placement_counts_only_after_clear_and_secure(fresh):
    # The box rests inside the region, but G1's object is still there and Vega1 never held the
    # box: the paper scores milestones in order, so the placement earns nothing.
    _box_on_table(fresh, bo.REGION_LOW[0] + 0.02)
    set_free_body(fresh.model, fresh.data, "object", np.array([0.05, 0.0, bo.TABLE_TOP_Z + bo.OBJECT_HALF[2]]), LEVEL)
    obs, reward, terminated, truncated, info = fresh.step(hold_action(fresh))
    assert info["box_inside_region"]
    assert info["milestones"] == {"clear_and_secure": False, "in_bound_placement": False}
    assert info["points"] == 0.0 and reward == 0.0


def test_info_reports_latched_milestones_and_points(fresh):
    _clear_object(fresh)
    _box_in_left_hand(fresh, PINCH)
    obs, reward, terminated, truncated, info = fresh.step(hold_action(fresh))
    assert info["milestones"] == {"clear_and_secure": True, "in_bound_placement": False}
    assert info["points"] == 0.5 and reward == 0.5 and info["is_success"] is False
    # Latched: the box put down in the region (Vega1's hand opened and away) adds the second.
    fresh.set_robot_joints("vega1", fresh.robots["vega1"].robot.home_qpos())
    _box_on_table(fresh, bo.REGION_LOW[0] + 0.02)
    obs, reward, *_, info = fresh.step(hold_action(fresh))
    assert info["milestones"] == {"clear_and_secure": True, "in_bound_placement": True}
    assert info["points"] == 1.0 and reward == 0.5 and info["is_success"] is True
    # Knocking the box out again (onto the floor beyond the table's +y side, clear of
    # everything) keeps both and earns nothing twice.
    set_free_body(fresh.model, fresh.data, "box", np.array([0.0, 0.9, bo.BOX_HALF[2]]), LEVEL)
    obs, reward, *_, info = fresh.step(hold_action(fresh))
    assert info["milestones"]["in_bound_placement"] and reward == 0.0 and not info["box_inside_region"]


def _within(value, box: bo.UniformBox, offset=0.0):
    return bool(np.all(np.asarray(value) >= np.asarray(box.low) + offset - 1e-9)
                and np.all(np.asarray(value) <= np.asarray(box.high) + offset + 1e-9))


def test_reset_draws_within_the_named_ranges(env):
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        d = env.data
        stand = d.mocap_pos[env.task.stand_mocap]
        assert _within(stand[:2], bo.STAND_OFFSET, np.array(bo.STAND_NOMINAL_XY))
        box, obj = d.body("box"), d.body("object")
        box_yaw = np.arctan2(box.xmat[3], box.xmat[0])
        assert _within([*(box.xpos[:2] - stand[:2]), box_yaw], bo.BOX_ON_STAND_OFFSET)
        assert box.xpos[2] == pytest.approx(bo.STAND_TOP_Z + bo.BOX_HALF[2])
        assert _within([*obj.xpos[:2], np.arctan2(obj.xmat[3], obj.xmat[0])], bo.OBJECT_POSE)
        assert obj.xpos[2] == pytest.approx(bo.TABLE_TOP_Z + bo.OBJECT_HALF[2])
        g1_pos, g1_rot = env.root_pose("g1")
        g1 = [g1_pos[0] - bo.G1_NOMINAL.x, g1_pos[1] - bo.G1_NOMINAL.y, np.arctan2(g1_rot[1, 0], g1_rot[0, 0])]
        assert _within(g1, bo.G1_OFFSET)
        base = obs["vega1_base"]
        assert _within([*(base[:2] - stand[:2]), base[2]], bo.VEGA1_START_FROM_STAND)


def test_ood_variant_differs_in_colour_mass_and_friction(env):
    ood = duet_envs.make("BoxOrganization-OOD")
    a, b = env.model, ood.model
    for material in ("cardboard", "object_light"):
        assert not np.allclose(a.mat_rgba[a.material(material).id], b.mat_rgba[b.material(material).id])
    assert b.body("box").mass[0] < a.body("box").mass[0]
    assert b.geom("box").friction[0] > a.geom("box").friction[0]
    assert b.body("object").mass[0] != a.body("object").mass[0]
    assert b.geom("object").friction[0] != a.geom("object").friction[0]
    assert ood.task.name == "BoxOrganization-OOD" and ood.task.milestones == env.task.milestones
    ood.close()


def test_expert_reaches_the_first_milestone(env):
    expert = resolve_policy("expert", "BoxOrganization")
    obs, info = env.reset(seed=11)
    expert.reset(env=env, seed=11)
    for _ in range(130):
        obs, reward, terminated, truncated, info = env.step(expert(obs))
        if info["milestones"]["clear_and_secure"]:
            break
    assert info["milestones"]["clear_and_secure"], info
    assert info["object_cleared"] and info["box_held"] and info["g1_cleared"] and not info["vega1_interfered"]


def test_box_bounds_hold_its_tabs(env):
    """contacts.body_bounds: the box's collision box in its own frame reaches from its -x face to
    its tabs' ends (what ee_objects' "surface" nearness measures from)."""
    from duet_envs.tasks.contacts import body_bounds

    centre, half = body_bounds(env.model, env.model.body("box").id)
    low_x, high_x = -bo.BOX_HALF[0], bo.TAB_CENTERS[0][0] + bo.TAB_HALF[0]
    np.testing.assert_allclose(centre, [(low_x + high_x) / 2, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(half, [(high_x - low_x) / 2, bo.BOX_HALF[1], bo.BOX_HALF[2]], atol=1e-9)
    centre, half = body_bounds(env.model, env.model.body("object").id)  # its black band is visual only
    np.testing.assert_allclose(half, bo.OBJECT_HALF, atol=1e-9)


def test_expert_sweeps_with_one_hand_unless_told_the_nearer(env):
    """The expert sweeps with its left hand toward +y wherever the object lies (one mode for a
    learner to copy); sweep_hand="nearer" picks the hand on the side of the region's nearer edge."""
    from duet_policies.experts.box_organization import BoxOrganizationExpert, BoxOrganizationPlan

    sides = {}
    for seed in range(8):
        env.reset(seed=seed)
        y = env.data.body("object").xpos[1]
        for rule in ("left", "nearer"):
            expert = BoxOrganizationExpert(plan=BoxOrganizationPlan(sweep_hand=rule))
            expert.reset(env=env, seed=seed)
            sides[rule, y >= 0] = sides.get((rule, y >= 0), set()) | {expert.sweep_hand}
    assert sides == {("left", True): {0}, ("left", False): {0}, ("nearer", True): {0}, ("nearer", False): {1}}
    with pytest.raises(ValueError, match="sweep_hand"):
        BoxOrganizationExpert(plan=BoxOrganizationPlan(sweep_hand="both")).reset(env=env, seed=0)
