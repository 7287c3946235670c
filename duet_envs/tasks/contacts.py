"""Contact queries the milestones share: is a body held by a hand, is it touching something."""

from __future__ import annotations

import mujoco
import numpy as np


def body_geoms(model: mujoco.MjModel, body_ids) -> set[int]:
    """Every geom of the given bodies (ids)."""
    wanted = set(int(b) for b in np.atleast_1d(body_ids))
    return {g for g in range(model.ngeom) if int(model.geom_bodyid[g]) in wanted}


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
