"""Contact queries the milestones share (is a body held by a hand, is it touching something), and
the extent of a body's collision geometry."""

from __future__ import annotations

import mujoco
import numpy as np


def body_geoms(model: mujoco.MjModel, body_ids) -> set[int]:
    """Every geom of the given bodies (ids)."""
    wanted = set(int(b) for b in np.atleast_1d(body_ids))
    return {g for g in range(model.ngeom) if int(model.geom_bodyid[g]) in wanted}


def body_bounds(model: mujoco.MjModel, body_id: int) -> tuple[np.ndarray, np.ndarray]:
    """Centre and half-sizes (m, (3,) each) of the box in the body's own frame that holds every
    collision geom (contype or conaffinity set) of the body itself, children excluded. Each geom
    contributes the corners of its own bounding box (MuJoCo's geom_aabb); a body without collision
    geoms gives a zero-size box at its origin."""
    corners = []
    for g in body_geoms(model, body_id):
        if not (model.geom_contype[g] or model.geom_conaffinity[g]):
            continue
        centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, model.geom_quat[g])
        corners.append(model.geom_pos[g] + (centre + signs * half) @ rot.reshape(3, 3).T)
    if not corners:
        return np.zeros(3), np.zeros(3)
    points = np.concatenate(corners)
    low, high = points.min(0), points.max(0)
    return (low + high) / 2, (high - low) / 2


def robot_geoms(model: mujoco.MjModel, robot: str) -> set[int]:
    """Every geom of one robot (its bodies carry the prefix "<robot>/")."""
    prefix = f"{robot}/"
    return {g for g in range(model.ngeom) if model.body(int(model.geom_bodyid[g])).name.startswith(prefix)}


def finger_pad_geoms(model: mujoco.MjModel, robot: str) -> tuple[tuple[int, int], ...]:
    """Per hand of `robot`, the pad geoms of its two fingers (each finger body's only geom)."""
    from duet_envs.robots import ROBOTS

    return tuple(tuple(int(model.body(f"{robot}/{finger}").geomadr[0]) for finger in pair)
                 for pair in ROBOTS[robot].finger_joints)


def touching(data: mujoco.MjData, geoms_a: set[int], geoms_b: set[int]) -> bool:
    """Whether any geom of `geoms_a` is in contact with any geom of `geoms_b`."""
    if data.ncon == 0:
        return False
    # One read of the (ncon, 2) pair array; a plain loop over a few dozen pairs beats np.isin.
    for g1, g2 in data.contact.geom[:data.ncon].tolist():
        if (g1 in geoms_a and g2 in geoms_b) or (g2 in geoms_a and g1 in geoms_b):
            return True
    return False


def hand_holds(data: mujoco.MjData, finger_pad_geoms: tuple[int, int], object_geoms: set[int]) -> bool:
    """A hand holds an object when both of its finger pads touch it (a pinch, not a push)."""
    return all(touching(data, {pad}, object_geoms) for pad in finger_pad_geoms)
