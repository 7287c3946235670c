"""Demonstration datasets: one HDF5 file per dataset, episodes under `data/demo_N/`.

Layout (format version 1):

    /                        attrs: format "duet-demos", format_version, meta (JSON, below)
    /data/                   attrs: total (steps over all episodes), env_args (JSON: env_name
                             "Duet/<Task>-v0", type 2, env_kwargs), as robomimic reads them
    /data/demo_N/            attrs: seed, task, success, points, length and num_samples (steps)
        obs/g1_rgb           (T, H, W, 3) uint8, chunked per frame, lzf-compressed (absent in a
                             dataset recorded with --image-size 0)
        obs/vega1_rgb        (T, H, W, 3) uint8
        obs/pose             (T, 57) float32: the paper's pose at each step (observation)
        obs/g1_qpos ...      (T, n) float64, robot datasets recorded by `duet demos record`: the
                             env's proprioception (g1_qpos, g1_qvel, g1_grasp, g1_hands,
                             g1_root, vega1_qpos, vega1_qvel, vega1_grasp, vega1_hands,
                             vega1_base; units as the env's observation; datasets recorded
                             before g1_root and the hands existed lack them)
        obs/objects          (T, 7 n) float64: each task object's position (m) and quaternion
                             (robot datasets, and human ones recorded from the simulated people;
                             a real human recording has none)
        states               (T, S) float64: MuJoCo's integration state (mj_getState,
                             mjSTATE_INTEGRATION) before the step: restore it with
                             `duet_envs.datasets.record.restore_physics_state`, step the recorded
                             actions, and the episode continues bit for bit
        actions              (T, A) float64: action/full under robomimic's name
        rewards              (T,) float64: the env's reward for the step (points gained)
        dones                (T,) uint8: 1 at the episode's last step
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
    /mask/train, mask/valid  demo names (bytes), robomimic's filter keys: every tenth episode
                             validates (a dataset of 2 to 9 episodes: its last one)

Every episode array is written with HDF5's fletcher32 checksum, verified on every read: a
corrupted array raises a DatasetError that names the episode and the array, never returns
altered data (files written before the checksum read as before, unchecked).

Observations, actions, rewards and dones follow robomimic's convention: row t is the observation
before step t, the action taken at it, and that step's reward and end flag.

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
