"""Demonstration datasets: one HDF5 file per dataset, episodes under `data/demo_N/`.

Layout (format version 1):

    /                        attrs: format "duet-demos", format_version, meta (JSON, below)
    /data/demo_N/            attrs: seed, task, success, points, length (steps)
        obs/g1_rgb           (T, H, W, 3) uint8, chunked per frame, lzf-compressed
        obs/vega1_rgb        (T, H, W, 3) uint8
        obs/pose             (T, 57) float32: the paper's pose at each step (observation)
        action/joints        (T, 41) float32: the joint block, G1's 17 and Vega1's 20 joint
                             targets (rad) and the 4 grasp commands, in action order
        action/base_velocity (T, 3) float32: Vega1's base command (vx, vy m/s, wz rad/s)
        action/full          (T, A) float64: the env action as the robots received it (A = 44),
                             full precision so that a replay reproduces the episode bit for bit
        action/executed      (T, A) float64, only with DART noise (`--perturb`): what the robots
                             executed; action/full then holds the expert's corrected action
        milestones           (T, M) bool: each milestone as achieved so far, after the step
    /stats/<name>/mean, std  per-dimension statistics of obs/pose and action/joints over the
                             dataset (the ACT trainer standardises with them; images use ImageNet's)

`meta` holds: task, fps (Hz), modality ("robot" or "human"), source, image_size (px), milestone
names, the action layout's and the joint block's names, feature shapes, package versions, the
task fingerprint of the env the episodes were made in (`duet_envs.fingerprint`: replay and
training refuse a dataset of another, or of none, unless --allow-stale), the writer's own keys,
and the recording's attempts, successes and amortised time per success (the paper's AT, s);
`duet_envs.datasets.meta` builds it and documents each key.
The paper's prediction target is pose (57) + joint block; here the joint block is 37 joints + 4
grasp commands = 41, the paper's size by coincidence (its 23 + 18).
"""

from duet_envs.datasets.reader import DemoDataset, DatasetError
from duet_envs.datasets.writer import DatasetWriter

__all__ = ["DemoDataset", "DatasetError", "DatasetWriter"]
