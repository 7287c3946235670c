"""Contact queries the milestones share: is a body held by a hand, is it touching something."""

from __future__ import annotations

import mujoco
import numpy as np


def body_geoms(model: mujoco.MjModel, body_ids) -> set[int]:
    """Every geom of the given bodies (ids)."""
    wanted = set(int(b) for b in np.atleast_1d(body_ids))
    return {g for g in range(model.ngeom) if int(model.geom_bodyid[g]) in wanted}


def touching(data: mujoco.MjData, geoms_a: set[int], geoms_b: set[int]) -> bool:
    """Whether any geom of `geoms_a` is in contact with any geom of `geoms_b`."""
    for i in range(data.ncon):
        c = data.contact[i]
        g1, g2 = int(c.geom[0]), int(c.geom[1])
        if (g1 in geoms_a and g2 in geoms_b) or (g2 in geoms_a and g1 in geoms_b):
            return True
    return False


def hand_holds(data: mujoco.MjData, finger_pad_geoms: tuple[int, int], object_geoms: set[int]) -> bool:
    """A hand holds an object when both of its finger pads touch it (a pinch, not a push)."""
    return all(touching(data, {pad}, object_geoms) for pad in finger_pad_geoms)
