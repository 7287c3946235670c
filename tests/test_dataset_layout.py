"""A recorded robot dataset holds robomimic's layout (checked against robomimic's documented schema:
data attrs total and env_args, per demo actions, rewards, dones, states, obs/*, num_samples,
mask/train and mask/valid), complete per-step state, and MuJoCo states that restore an episode
bit for bit; --image-size 0 records none of the images."""

import json

import h5py
import numpy as np
import pytest

from duet_envs.datasets.reader import DatasetError, DemoDataset
from duet_envs.datasets.record import STATE_OBS_KEYS, record, restore_physics_state
from duet_envs.env import DuetEnv

TASK = "DollPassing"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    root = tmp_path_factory.mktemp("layout")
    with_images, without = root / "images.hdf5", root / "state.hdf5"
    record(TASK, 3, 0, with_images, image_size=16, progress=False)
    record(TASK, 2, 0, without, image_size=0, progress=False)
    return with_images, without


def test_robomimic_file_level_keys(recorded):
    path = recorded[0]
    with h5py.File(path, "r") as f:
        demos = sorted(f["data"], key=lambda n: int(n.split("_")[1]))
        assert demos == ["demo_0", "demo_1", "demo_2"]
        assert f["data"].attrs["total"] == sum(f["data"][d].attrs["num_samples"] for d in demos)
        env_args = json.loads(f["data"].attrs["env_args"])
        assert env_args == {"env_name": f"Duet/{TASK}-v0", "type": 2,
                            "env_kwargs": {"obs_mode": "rgb", "image_size": [16, 16], "control_mode": "joint"}}
        train = [n.decode() for n in f["mask/train"][()]]
        valid = [n.decode() for n in f["mask/valid"][()]]
        assert valid == ["demo_2"] and train == ["demo_0", "demo_1"]


def test_every_demo_has_robomimics_arrays_and_the_env_state(recorded):
    with h5py.File(recorded[0], "r") as f:
        meta = json.loads(f.attrs["meta"])
        for name in f["data"]:
            g = f["data"][name]
            n = int(g.attrs["num_samples"])
            assert n == g.attrs["length"] and g["actions"].shape == (n, 44) and g["states"].shape[0] == n
            assert np.array_equal(g["actions"][()], g["action/full"][()])
            dones = g["dones"][()]
            assert dones.shape == (n,) and dones[-1] == 1 and not dones[:-1].any()
            assert g["rewards"].shape == (n,) and g["rewards"][()].sum() == pytest.approx(g.attrs["points"])
            for key in [f"obs/{k}" for k in STATE_OBS_KEYS] + ["obs/objects", "obs/pose", "obs/g1_rgb", "states"]:
                assert g[key].shape == (n, *meta["features"][key]), key
                assert np.isfinite(g[key][()]).all() if g[key].dtype.kind == "f" else True


def test_states_restore_an_episode_bit_for_bit(recorded):
    with DemoDataset(recorded[0]) as ds:
        arrays, states, seed = ds.episode(1), ds.states(1), int(ds.episode_attrs(1)["seed"])
    env = DuetEnv(task=TASK, obs_mode="state")
    env.reset(seed=seed)
    for start in (0, 137):
        restore_physics_state(env, states[start])
        for t in range(start, start + 5):
            obs, *_ = env.step(arrays["actions"][t])
            for robot in ("g1", "vega1"):
                assert np.array_equal(obs[f"{robot}_qpos"], arrays[f"obs/{robot}_qpos"][t + 1]), (start, t, robot)
            assert np.array_equal(obs["objects"], arrays["obs/objects"][t + 1])
    env.close()


def test_image_size_zero_records_no_images(recorded):
    path = recorded[1]
    with h5py.File(path, "r") as f:
        assert "g1_rgb" not in f["data/demo_0/obs"] and "pose" in f["data/demo_0/obs"]
        assert json.loads(f["data"].attrs["env_args"])["env_kwargs"] == {"obs_mode": "state", "control_mode": "joint"}
        assert "obs/g1_rgb" not in json.loads(f.attrs["meta"])["features"]
    with DemoDataset(path) as ds:
        assert not ds.has_images and len(ds) == 2
        with pytest.raises(DatasetError, match="has no images"):
            ds.window(0, 5, 3, 4)
    with DemoDataset(recorded[0]) as ds:
        assert ds.has_images and ds.window(0, 5, 3, 4)["images"].shape == (3, 2, 16, 16, 3)


def test_minari_export_loads_with_minari_and_matches_the_source(recorded, tmp_path, monkeypatch):
    minari = pytest.importorskip("minari")
    from duet_envs.cli import main

    root = tmp_path / "minari"
    monkeypatch.chdir(tmp_path)  # a relative --out, as the README writes it
    assert main(["demos", "export", str(recorded[0]), "--format", "minari", "--out", "minari",
                 "--dataset-id", "duet/DollPassing-test-v0"]) == 0
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    dataset = minari.load_dataset("duet/DollPassing-test-v0")
    assert dataset.total_episodes == 3
    with DemoDataset(recorded[0]) as ds:
        for i, episode in enumerate(dataset.iterate_episodes()):
            arrays = ds.episode(i)
            n = len(arrays["actions"])
            # In the action space's dtype (float32); the HDF5 keeps float64 for bit-exact replays.
            assert np.array_equal(episode.actions, arrays["actions"].astype(np.float32)) and len(episode.rewards) == n
            for key in (*STATE_OBS_KEYS, "objects", "pose"):
                assert episode.observations[key].shape[0] == n + 1
                assert np.allclose(episode.observations[key][:n], arrays[f"obs/{key}"]), key
            assert episode.truncations[-1] and not episode.terminations.any()
            assert episode.rewards.sum() == pytest.approx(ds.episode_attrs(i)["points"])
    env = dataset.recover_environment()
    assert env.spec.id == f"Duet/{TASK}-v0" and env.unwrapped.obs_mode == "state"
    obs, _ = env.reset(seed=0)
    assert set(obs) == set(dataset.observation_space.spaces)
    env.close()


def test_a_corrupted_array_is_an_error_that_names_the_episode(recorded, tmp_path):
    import shutil

    path = tmp_path / "corrupt.hdf5"
    shutil.copy(recorded[1], path)
    with h5py.File(path, "r") as f:
        array = f["data/demo_1/actions"]
        assert array.fletcher32
        offset = array.id.get_chunk_info(0).byte_offset
    with open(path, "r+b") as raw:  # flip 8 bytes inside the array's first chunk
        raw.seek(offset + 64)
        chunk = bytearray(raw.read(8))
        raw.seek(offset + 64)
        raw.write(bytes(b ^ 0xFF for b in chunk))
    with pytest.raises(DatasetError, match=r"episode demo_1: /data/demo_1/actions cannot be read back .* corrupt"):
        DemoDataset(path)
