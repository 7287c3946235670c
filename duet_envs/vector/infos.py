"""Batching sub-envs' infos the way `gymnasium.vector.VectorEnv._add_info` does.

Each process batches its own group's infos (`merge_infos`); the parent joins the groups' batches
(`concatenate_infos`) into what one VectorEnv over all the envs would have built.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class _InfoBatcher(gym.vector.VectorEnv):
    """Only for `VectorEnv._add_info` (gymnasium's info batching, `_key` masks included) over a
    group of `num_envs` envs."""

    def __init__(self, num_envs: int):
        self.num_envs = num_envs


def merge_infos(infos: list[dict | None]) -> dict:
    """The envs' infos batched as a VectorEnv of len(infos) envs batches them (None: an env that
    gave none, as one left out of a masked reset)."""
    batcher, merged = _InfoBatcher(len(infos)), {}
    for i, info in enumerate(infos):
        if info is not None:
            merged = batcher._add_info(merged, info, i)
    return merged


def concatenate_infos(parts: list[dict], sizes: list[int]) -> dict:
    """Batched infos of consecutive groups of envs (sizes[k] envs in parts[k]) as one batch, the
    same arrays `VectorEnv._add_info` builds over all the envs: a key missing from a group is
    zeros there (None for object arrays) and False in its mask; the dtype and shape are those of
    the first group holding the key."""
    total = sum(sizes)
    keys = list(dict.fromkeys(key for part in parts for key in part))
    out = {}
    for key in keys:
        values = [part.get(key) for part in parts]
        first = next(v for v in values if v is not None)
        if isinstance(first, dict):
            out[key] = concatenate_infos([v if isinstance(v, dict) else {} for v in values], sizes)
            continue
        if first.dtype == object:
            array = np.full((total, *first.shape[1:]), None, dtype=object)
        else:
            array = np.zeros((total, *first.shape[1:]), dtype=first.dtype)
        start = 0
        for value, size in zip(values, sizes):
            if value is not None:
                array[start:start + size] = value
            start += size
        out[key] = array
    return out
