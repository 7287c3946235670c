"""Demonstration datasets: recording, the HDF5 layout, training windows, replay, bad files."""

import os
import signal

import h5py
import numpy as np
import pytest

from duet_envs.cli import main
from duet_envs.datasets import DatasetError, DatasetWriter, DemoDataset
from duet_envs.datasets.record import record, replay
from duet_envs.datasets.writer import _sigint_deferred


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("demos") / "board.hdf5"
    summary = record("BoardTilting", 1, seed=3, out=path, image_size=32, progress=False)
    return path, summary


def test_recording_keeps_successes_and_reports_amortised_time(recorded):
    path, summary = recorded
    assert summary["episodes_kept"] == 1 and summary["successes"] >= 1
    assert summary["amortised_time_per_success_s"] == pytest.approx(summary["wall_time_s"] / summary["successes"])
    with DemoDataset(path, task="BoardTilting") as ds:
        assert len(ds) == 1 and ds.lengths.tolist() == [200]
        assert ds.meta["modality"] == "robot" and ds.meta["fps"] == 10
        assert ds.meta["recording"]["attempts"] == summary["attempts"]
        attrs = ds.episode_attrs(0)
        assert attrs["seed"] == 3 and attrs["success"] and attrs["points"] == 1.0
        ep = ds.episode(0)
        assert ep["obs/pose"].shape == (200, 57) and ep["action/joints"].shape == (200, 41)
        assert ep["milestones"][-1].all() and not ep["milestones"][0].any()
        assert ds.images(0, "g1_rgb", slice(0, 2)).shape == (2, 32, 32, 3)
        assert set(ds.stats) == {"obs_pose", "action_joints"}
        assert np.all(ds.stats["obs_pose"]["std"] > 0)


def test_windows_pad_history_and_mask_the_chunk(recorded):
    path, _ = recorded
    with DemoDataset(path) as ds:
        w = ds.window(0, 0, history=3, horizon=40)
        assert w["images"].shape == (3, 2, 32, 32, 3) and w["images"].dtype == np.uint8
        assert w["pose"].shape == (3, 57) and w["action_pose"].shape == (40, 57)
        assert w["action_joints"].shape == (40, 41)
        assert w["history_mask"].tolist() == [False, False, True]
        np.testing.assert_array_equal(w["images"][0], w["images"][2])  # padded with step 0
        end = ds.window(0, 190, history=3, horizon=40)
        assert end["action_mask"].sum() == 9  # steps 191..199 exist
        ep = ds.episode(0)
        np.testing.assert_array_equal(end["action_pose"][0], ep["obs/pose"][191])
        np.testing.assert_array_equal(end["action_joints"][0], ep["action/joints"][190])
        with pytest.raises(IndexError, match="outside episode 0 of length 200"):
            ds.window(0, 200, 3, 40)


def test_a_window_decodes_only_the_image_steps_asked_for(recorded):
    path, _ = recorded
    with DemoDataset(path) as ds:
        for t in (0, 1, 50):
            full = ds.window(0, t, history=3, horizon=4)
            for n in (1, 2, 3):
                latest = ds.window(0, t, history=3, horizon=4, images=n)
                np.testing.assert_array_equal(latest["images"], full["images"][3 - n:])
                np.testing.assert_array_equal(latest["pose"], full["pose"])
        assert "images" not in ds.window(0, 5, 3, 4, images=False)
        for bad in (0, 4, -1, 1.5):
            with pytest.raises(ValueError, match="a bool or a step count in 1..history"):
                ds.window(0, 5, 3, 4, images=bad)


def test_replay_reaches_the_recorded_milestones(recorded):
    path, _ = recorded
    result = replay(path, 0)
    assert result["match"] and result["replayed_final"] == {"partial_containment": True, "full_containment": True}


def test_cli_info_and_replay(recorded, capsys):
    path, _ = recorded
    assert main(["demos", "info", str(path)]) == 0
    assert "episodes 1, steps 200" in capsys.readouterr().out
    assert main(["demos", "replay", str(path), "--episode", "0"]) == 0
    assert "same milestones at every step" in capsys.readouterr().out


def test_corrupt_and_truncated_files_are_named(recorded, tmp_path):
    garbage = tmp_path / "garbage.hdf5"
    garbage.write_bytes(b"not an hdf5 file at all" * 100)
    with pytest.raises(DatasetError, match="not a readable HDF5 file"):
        DemoDataset(garbage)
    path, _ = recorded
    truncated = tmp_path / "truncated.hdf5"
    truncated.write_bytes(path.read_bytes()[: path.stat().st_size // 3])
    with pytest.raises(DatasetError):
        DemoDataset(truncated)
    with pytest.raises(DatasetError, match="no such dataset file"):
        DemoDataset(tmp_path / "missing.hdf5")


def test_wrong_format_or_task_is_named(recorded, tmp_path):
    other = tmp_path / "other.hdf5"
    with h5py.File(other, "w") as f:
        f.attrs["format"] = "something-else"
    with pytest.raises(DatasetError, match="not a duet-demos dataset"):
        DemoDataset(other)
    path, _ = recorded
    with pytest.raises(DatasetError, match="holds task 'BoardTilting', not 'DollPassing'"):
        DemoDataset(path, task="DollPassing")


def _arrays(n=5):
    return {"obs/pose": np.zeros((n, 57), np.float32), "action/joints": np.zeros((n, 41), np.float32),
            "action/base_velocity": np.zeros((n, 3), np.float32), "action/full": np.zeros((n, 44)),
            "milestones": np.zeros((n, 2), bool), "obs/g1_rgb": np.zeros((n, 8, 8, 3), np.uint8), "obs/vega1_rgb": np.zeros((n, 8, 8, 3), np.uint8)}


def test_incomplete_episode_is_ignored_and_mismatched_lengths_named(tmp_path):
    path = tmp_path / "d.hdf5"
    writer = DatasetWriter(path, {"task": "BoardTilting", "milestones": ["a", "b"], "features": {}})
    writer.add_episode(_arrays(), {"seed": 0, "success": True})
    with h5py.File(path, "a") as f:  # what a hard kill in the middle of a write leaves
        f["data"].create_group("demo_1").create_dataset("obs/pose", data=np.zeros((3, 57)))
    with DemoDataset(path) as ds:
        assert len(ds) == 1
    bad = _arrays()
    bad["obs/pose"] = np.zeros((4, 57), np.float32)
    with pytest.raises(ValueError, match="different lengths"):
        writer.add_episode(bad, {"seed": 1})
    with pytest.raises(FileExistsError, match="exists"):
        DatasetWriter(path, {})


def test_ctrl_c_during_a_write_waits_for_the_episode(tmp_path):
    path = tmp_path / "d.hdf5"
    writer = DatasetWriter(path, {"task": "BoardTilting", "milestones": ["a", "b"], "features": {}})
    with pytest.raises(KeyboardInterrupt):
        with _sigint_deferred():
            os.kill(os.getpid(), signal.SIGINT)  # arrives mid-write...
            writer.add_episode(_arrays(), {"seed": 0, "success": True})  # ...and the episode still lands
    with DemoDataset(path) as ds:
        assert len(ds) == 1


def _hold_open(path, seconds):
    """Another process with `path` open for reading (as `duet demos info` on a growing recording),
    once it has the file open."""
    import subprocess
    import sys

    code = ("import h5py, sys, time; f = h5py.File(sys.argv[1], 'r'); print('open', flush=True); "
            "time.sleep(float(sys.argv[2]))")
    proc = subprocess.Popen([sys.executable, "-c", code, str(path), str(seconds)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "open"
    return proc


def test_a_write_waits_for_another_reader_and_else_names_it_keeping_the_episodes(tmp_path, monkeypatch):
    import time

    from duet_envs.datasets import writer as writer_module

    path = tmp_path / "d.hdf5"
    writer = DatasetWriter(path, {"task": "BoardTilting", "milestones": ["a", "b"], "features": {}})
    writer.add_episode(_arrays(), {"seed": 0, "success": True})
    reader = _hold_open(path, 1.0)
    start = time.monotonic()
    writer.add_episode(_arrays(), {"seed": 1, "success": True})  # waits for the reader to close it
    assert time.monotonic() - start > 0.3 and reader.wait(5) == 0
    monkeypatch.setattr(writer_module, "LOCK_WAIT_S", 0.5)
    reader = _hold_open(path, 30.0)
    try:
        with pytest.raises(DatasetError, match="another process has the file open.*the 2 finished episodes are kept"):
            writer.add_episode(_arrays(), {"seed": 2, "success": True})
    finally:
        reader.kill()
        reader.wait(5)
    with DemoDataset(path) as ds:
        assert len(ds) == 2


def test_plan_variation_keeps_phase_order_and_is_seeded():
    from duet_policies.experts.board_tilting import BoardTiltingPlan
    from duet_policies.experts.variation import vary_plan

    base = BoardTiltingPlan()
    a = vary_plan(base, np.random.default_rng(1), tempo=0.1, waypoints=0.03)
    b = vary_plan(base, np.random.default_rng(1), tempo=0.1, waypoints=0.03)
    assert a == b and a != base
    times = ["reach_end", "approach_end", "close_end", "tilt_end", "hold_end", "lower_end", "release_end"]
    assert [getattr(a, t) for t in times] == sorted(getattr(a, t) for t in times)
    ratio = a.tilt_end / base.tilt_end
    assert 0.9 <= ratio <= 1.1 and a.hold_end / base.hold_end == pytest.approx(ratio)
    assert 0.97 <= a.tilt_deg / base.tilt_deg <= 1.03


def test_dart_records_the_corrected_action_and_replays_the_executed_one(tmp_path):
    path = tmp_path / "dart.hdf5"
    # keep_failures: the recording's mechanics are under test, not whether the noisy episode
    # succeeds (the 9 kg board seldom survives 0.02 rad of joint noise).
    record("BoardTilting", 1, seed=5, out=path, image_size=16, progress=False, vary_tempo=0.05,
           vary_waypoints=0.02, perturb=0.02, keep_failures=True)
    with DemoDataset(path) as ds:
        group = ds._file["data"][ds.episode_names[0]]
        clean, executed = group["action/full"][()], group["action/executed"][()]
        assert 0.005 < np.abs(executed - clean).mean() < 0.05
        assert ds.meta["diversity"] == {"vary_tempo": 0.05, "vary_waypoints": 0.02, "perturb": 0.02}
    assert replay(path, 0)["match"]


def test_base_dart_noise_moves_the_base_and_the_chunk_learns_the_clean_command(tmp_path):
    """--perturb-base: the executed base command carries the noise (so does the pose, which holds
    the executed command), the dataset's action and the training chunk's base entries hold the
    expert's clean command, the joints are untouched, and the episode replays."""
    from duet_envs.constants import BASE_VELOCITY_SLICE
    from duet_envs.datasets.meta import base_velocity_indices, joint_block_indices
    from duet_envs.env import DuetEnv

    path = tmp_path / "dart_base.hdf5"
    record("DollPassing", 1, seed=2, out=path, image_size=0, progress=False, perturb_base=0.05, keep_failures=True)
    env = DuetEnv(task="DollPassing")
    base, joints = base_velocity_indices(env.layout), joint_block_indices(env.layout)
    env.close()
    with DemoDataset(path) as ds:
        assert ds.meta["diversity"]["perturb_base"] == 0.05
        group = ds._file["data"][ds.episode_names[0]]
        clean, executed = group["action/full"][()], group["action/executed"][()]
        assert np.array_equal(clean[:, joints], executed[:, joints])
        noise = executed[:, base] - clean[:, base]
        assert 0.02 < np.abs(noise).mean() < 0.06
        ep = ds.episode(0)
        np.testing.assert_array_equal(ep["obs/pose"][1:, BASE_VELOCITY_SLICE], executed[:-1, base].astype(np.float32))
        window = ds.window(0, 10, history=2, horizon=5, images=False)
        np.testing.assert_array_equal(window["action_pose"][:, BASE_VELOCITY_SLICE], ep["action/base_velocity"][10:15])
        assert not np.array_equal(window["action_pose"][:, BASE_VELOCITY_SLICE],
                                  ep["obs/pose"][11:16, BASE_VELOCITY_SLICE])
        np.testing.assert_array_equal(np.delete(window["action_pose"], BASE_VELOCITY_SLICE, axis=1),
                                      np.delete(ep["obs/pose"][11:16], BASE_VELOCITY_SLICE, axis=1))
    assert replay(path, 0)["match"]


def test_video_puts_both_cameras_side_by_side(recorded, tmp_path):
    av = pytest.importorskip("av")
    path, _ = recorded
    out = tmp_path / "ep0.mp4"
    assert main(["demos", "video", str(path), "--episode", "0", "--out", str(out)]) == 0
    with av.open(str(out)) as container:
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
    assert len(frames) == 200 and frames[0].shape == (32, 64, 3)
    with DemoDataset(path) as ds:
        first = np.concatenate([ds.images(0, "g1_rgb", 0), ds.images(0, "vega1_rgb", 0)], axis=1)
    assert np.abs(frames[0].astype(int) - first).mean() < 12  # lossy, but the same picture


def test_an_interrupted_recording_resumes_to_the_uninterrupted_one(tmp_path):
    settings = dict(image_size=0, progress=False, perturb=0.01, keep_failures=True)
    whole, parts = tmp_path / "whole.hdf5", tmp_path / "parts.hdf5"
    record("BoardTilting", 2, seed=7, out=whole, **settings)
    record("BoardTilting", 1, seed=7, out=parts, **settings)
    with h5py.File(parts, "a") as f:  # a kill in the middle of the second episode's write
        f["data"].create_group("demo_1").create_dataset("obs/pose", data=np.zeros((3, 57)))
    summary = record("BoardTilting", 2, seed=7, out=parts, resume=True, **settings)
    assert summary["attempts"] == 2 and summary["episodes_kept"] == 2
    with DemoDataset(whole) as a, DemoDataset(parts) as b:
        assert a.episode_names == b.episode_names == ["demo_0", "demo_1"]
        for name in a.episode_names:
            ga, gb = a._file["data"][name], b._file["data"][name]
            keys = []
            ga.visit(lambda k: keys.append(k) if isinstance(ga[k], h5py.Dataset) else None)
            assert keys and sorted(keys) == sorted(k for k in keys if k in gb)
            for key in keys:
                np.testing.assert_array_equal(ga[key][()], gb[key][()], err_msg=f"{name}/{key}")
            assert ga.attrs["seed"] == gb.attrs["seed"]
        for key in ("obs_pose", "action_joints"):
            np.testing.assert_array_equal(a._file["stats"][key]["mean"][()], b._file["stats"][key]["mean"][()])
    # Another recording's settings are refused, naming what differs; nothing is lost.
    with pytest.raises(DatasetError, match="image_size"):
        record("BoardTilting", 3, seed=7, out=parts, resume=True, **{**settings, "image_size": 16})
    with pytest.raises(DatasetError, match="below --seed 8"):
        record("BoardTilting", 3, seed=8, out=parts, resume=True, **settings)
    with DemoDataset(parts) as ds:
        assert len(ds) == 2


def test_a_full_disk_stops_a_recording_with_one_line_and_keeps_what_was_done(tmp_path, monkeypatch, capsys):
    """Injected: the disk reports room for the first episode only (HDF5 may crash the process
    when a write fails for want of space, so the writer checks first)."""
    import shutil
    from collections import namedtuple

    from duet_envs.datasets import writer

    real = shutil.disk_usage
    calls = []

    def filling(path):
        calls.append(path)
        usage = real(path)
        return usage if len(calls) == 1 else namedtuple("usage", "total used free")(usage.total, usage.total, 10_000)

    monkeypatch.setattr(writer.shutil, "disk_usage", filling)
    out = tmp_path / "d.hdf5"
    assert main(["demos", "record", "--task", "BoardTilting", "--episodes", "3", "--seed", "7", "--image-size", "0",
                 "--keep-failures", "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "episode 1 needs up to" in err[0] and "the 1 finished episodes are kept" in err[0]
    with DemoDataset(out) as ds:
        assert len(ds) == 1 and ds.meta["recording"]["episodes_kept"] == 1
    monkeypatch.setattr(writer.shutil, "disk_usage", real)  # space freed: the recording continues
    assert main(["demos", "record", "--task", "BoardTilting", "--episodes", "2", "--seed", "7", "--image-size", "0",
                 "--keep-failures", "--quiet", "--out", str(out), "--resume"]) in (0, 1)
    with DemoDataset(out) as ds:
        assert len(ds) == 2


def test_a_full_disk_while_eval_writes_its_results_is_one_line(tmp_path, monkeypatch, capsys):
    import errno

    from duet_envs.evaluation import evaluator

    def full(path, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(evaluator, "write_json_atomic", full)
    assert main(["eval", "--task", "BoardTilting", "--policy", "zero", "--episodes", "1", "--out",
                 str(tmp_path / "r"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("duet: error: ") and "No space left on device" in err[0]


def _del_meta_key(key):
    import json

    def edit(f):
        f.attrs["meta"] = json.dumps({k: v for k, v in json.loads(f.attrs["meta"]).items() if k != key})
    return edit


ODD_FILES = {
    "no data group": (lambda f: f.__delitem__("data"), "has no data group"),
    "no image": (lambda f: f["data/demo_0/obs"].__delitem__("g1_rgb"), r"lacks \['obs/g1_rgb'\]"),
    "no meta": (lambda f: f.attrs.__delitem__("meta"), "has no metadata"),
    "meta a list": (lambda f: f.attrs.__setitem__("meta", "[1, 2]"), "metadata is a list, not a JSON object"),
    "meta not JSON": (lambda f: f.attrs.__setitem__("meta", "{oops"), "metadata is not JSON"),
    "no success": (lambda f: f["data/demo_0"].attrs.__delitem__("success"), "lacks .*attribute 'success'"),
    "no task": (_del_meta_key("task"), "metadata names no task"),
    "demo_x": (lambda f: f["data"].move("demo_0", "demo_x"), "data/demo_x is not an episode"),
}


@pytest.mark.parametrize("case", sorted(ODD_FILES))
def test_odd_dataset_files_give_one_line_naming_the_file(recorded, tmp_path, capsys, case):
    import shutil

    edit, message = ODD_FILES[case]
    path = tmp_path / "odd.hdf5"
    shutil.copy(recorded[0], path)
    with h5py.File(path, "a") as f:
        edit(f)
    with pytest.raises(DatasetError, match=message):
        DemoDataset(path)
    assert main(["demos", "info", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0]


def test_a_dataset_with_no_complete_episode_is_described_not_crashed_on(recorded, tmp_path, capsys):
    import shutil

    path = tmp_path / "empty.hdf5"
    shutil.copy(recorded[0], path)
    with h5py.File(path, "a") as f:
        f["data/demo_0"].attrs["complete"] = False
    assert main(["demos", "info", str(path)]) == 0
    assert "episodes 0: no complete episode" in capsys.readouterr().out


def test_replaying_an_episode_without_its_actions_names_what_is_missing(recorded, tmp_path, capsys):
    import shutil

    path = tmp_path / "no_actions.hdf5"
    shutil.copy(recorded[0], path)
    with h5py.File(path, "a") as f:
        del f["data/demo_0/action/full"]
    assert main(["demos", "replay", str(path), "--episode", "0"]) == 2
    assert "lacks action/full, the actions to replay" in capsys.readouterr().err
