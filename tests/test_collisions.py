"""The robots' bodies touch the world: contact bitmasks, link coverage, no self-collision, masses.

The scheme (duet_envs.robots.base): world geoms contype = conaffinity = 1, G1's 2 / 1|4, Vega1's
4 / 1|2, so robot-world and G1-Vega1 pairs collide and no robot collides with itself.
"""

import itertools

import mujoco
import numpy as np
import pytest

from duet_envs.robots import ROBOTS
from duet_envs.robots.base import (COLLISION_GROUP, G1_CONTACT, VEGA1_CONTACT, WORLD_CONTACT, ContactBits,
                                   GripperSpec, add_parallel_gripper)
from duet_envs.scene import build_scene

BITS = {"g1": G1_CONTACT, "vega1": VEGA1_CONTACT}
# Total masses (kg) of the models, as built before their links collided: colliding changes no mass.
TOTAL_MASS = {"g1": 34.669, "vega1": 133.74}
# G1's pelvis and legs hang rigidly from its mocap pelvis: MuJoCo never collides them with static
# world geoms (tables, the floor); they meet free objects and Vega1 (see duet_envs.robots.base).
WELDED_TO_MOCAP = {"g1/pelvis", "g1/left_hip_pitch_link", "g1/right_hip_pitch_link"}


def _collides(m, g1, g2) -> bool:
    return bool((m.geom_contype[g1] & m.geom_conaffinity[g2]) or (m.geom_contype[g2] & m.geom_conaffinity[g1]))


@pytest.fixture(scope="module")
def scene():
    model = build_scene("scenes/trash_collection.xml").compile()
    return model, mujoco.MjData(model)


def _robot_geoms(m, name):
    return [g for g in range(m.ngeom) if m.body(int(m.geom_bodyid[g])).name.startswith(f"{name}/")]


def _colliding(m, g) -> bool:
    return bool(m.geom_contype[g] or m.geom_conaffinity[g])


def test_bit_scheme():
    assert G1_CONTACT.collides_with(WORLD_CONTACT) and VEGA1_CONTACT.collides_with(WORLD_CONTACT)
    assert G1_CONTACT.collides_with(VEGA1_CONTACT)
    assert not G1_CONTACT.collides_with(G1_CONTACT) and not VEGA1_CONTACT.collides_with(VEGA1_CONTACT)


@pytest.mark.parametrize("name", ["g1", "vega1"])
def test_every_link_with_geoms_collides(name):
    m = ROBOTS[name].build().compile()
    for b in range(1, m.nbody):
        geoms = range(m.body_geomadr[b], m.body_geomadr[b] + m.body_geomnum[b])
        if len(geoms):
            assert any(_colliding(m, g) for g in geoms), m.body(b).name
    # Every colliding geom carries the robot's bits; visual-only ones are drawn duplicates.
    bits = BITS[name]
    for g in range(m.ngeom):
        if _colliding(m, g):
            assert (m.geom_contype[g], m.geom_conaffinity[g]) == (bits.contype, bits.conaffinity), g
        else:
            assert m.geom_group[g] != COLLISION_GROUP


def test_no_self_collision_and_robots_collide_with_each_other(scene):
    m, _ = scene
    geoms = {name: [g for g in _robot_geoms(m, name) if _colliding(m, g)] for name in ROBOTS}
    for name, gs in geoms.items():
        assert len(gs) > 10
        for a, b in itertools.combinations(gs, 2):
            assert not (m.geom_contype[a] & m.geom_conaffinity[b]) and not (m.geom_contype[b] & m.geom_conaffinity[a])
    for a, b in itertools.product(geoms["g1"], geoms["vega1"]):
        assert _collides(m, a, b)
    table_top = m.geom("table_top").id
    assert all(_collides(m, g, table_top) for gs in geoms.values() for g in gs)


def _contact_bodies(m, d, geom):
    """Names of the bodies whose geoms touch `geom`."""
    out = set()
    for c in d.contact[:d.ncon]:
        if geom in (c.geom1, c.geom2):
            other = c.geom2 if c.geom1 == geom else c.geom1
            out.add(m.body(int(m.geom_bodyid[other])).name)
    return out


@pytest.mark.parametrize("forearm", ["g1/left_elbow_link", "g1/right_elbow_link", "vega1/L_arm_l4", "vega1/R_arm_l4"])
def test_forearm_in_the_table_top_touches_it(scene, forearm):
    """The table moved so that its top's centre sits on the forearm capsule's centre: contact."""
    m, d = scene
    table, top = m.body("table").id, m.geom("table_top").id
    saved = m.body_pos[table].copy()
    try:
        mujoco.mj_forward(m, d)
        capsule = int(m.body(forearm).geomadr[0])
        m.body_pos[table] = d.geom_xpos[capsule] - m.geom_pos[top]
        mujoco.mj_forward(m, d)
        assert forearm in _contact_bodies(m, d, top)
    finally:
        m.body_pos[table] = saved
        mujoco.mj_forward(m, d)


def test_every_jointed_link_touches_a_table_top_through_it(scene):
    m, d = scene
    table, top = m.body("table").id, m.geom("table_top").id
    saved = m.body_pos[table].copy()
    try:
        for name in ROBOTS:
            bodies = {m.body(int(m.geom_bodyid[g])).name for g in _robot_geoms(m, name)}
            for body in sorted(bodies - WELDED_TO_MOCAP):
                mujoco.mj_kinematics(m, d)
                b = m.body(body).id
                g = next(g for g in range(m.body_geomadr[b], m.body_geomadr[b] + m.body_geomnum[b]) if _colliding(m, g))
                m.body_pos[table] = d.geom_xpos[g] - m.geom_pos[top]
                mujoco.mj_forward(m, d)
                assert body in _contact_bodies(m, d, top), body
    finally:
        m.body_pos[table] = saved
        mujoco.mj_forward(m, d)


@pytest.mark.parametrize("name", ["g1", "vega1"])
def test_masses_and_inertias_unchanged(name):
    """Collision-only geoms carry no mass: the model without them has the same inertials."""
    robot = ROBOTS[name]
    m = robot.build().compile()
    spec = robot.build()
    for geom in list(spec.geoms):
        if geom.group == COLLISION_GROUP:
            spec.delete(geom)
    ref = spec.compile()
    assert ref.ngeom <= m.ngeom
    np.testing.assert_array_equal(m.body_mass, ref.body_mass)
    np.testing.assert_array_equal(m.body_inertia, ref.body_inertia)
    np.testing.assert_array_equal(m.body_ipos, ref.body_ipos)
    assert sum(m.body_mass) == pytest.approx(TOTAL_MASS[name], abs=1e-6)


def test_grip_default_keeps_the_world_bits():
    """The simulated people's grips (the default bits) collide with the world as before."""
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body(name="hand")
    add_parallel_gripper(body, "h_", GripperSpec(q_open=0.04, q_close=0.0, force=10.0, kp=100.0),
                         origin=(0, 0, 0), approach=(1, 0, 0), closing=(0, 0, 1), rgba=(1, 1, 1, 1))
    m = spec.compile()
    assert m.ngeom == 3
    assert all((m.geom_contype[g], m.geom_conaffinity[g]) == (1, 1) for g in range(m.ngeom))
    assert ContactBits(1, 1) == WORLD_CONTACT


def test_legs_meet_free_objects(scene):
    """G1's legs (on its mocap pelvis) skip static geoms but touch a free object: the bin at a shin."""
    m, d = scene
    mujoco.mj_forward(m, d)
    shin = next(g for g in range(m.ngeom) if m.body(int(m.geom_bodyid[g])).name == "g1/left_hip_pitch_link"
                and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE and m.geom_size[g][0] < 0.0425)
    adr = m.jnt_qposadr[m.joint("bin").id]
    saved = d.qpos.copy()
    try:
        floor = m.geom("bin_floor").id
        d.qpos[adr:adr + 3] = d.geom_xpos[shin] - m.geom_pos[floor]
        d.qpos[adr + 3:adr + 7] = [1, 0, 0, 0]
        mujoco.mj_forward(m, d)
        assert "g1/left_hip_pitch_link" in _contact_bodies(m, d, floor)
        # The feet sink 1 cm into the floor yet never touch it (both static).
        assert "g1/left_hip_pitch_link" not in _contact_bodies(m, d, m.geom("floor").id)
    finally:
        d.qpos[:] = saved
        mujoco.mj_forward(m, d)
