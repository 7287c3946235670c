"""LeRobotDataset export with lerobot's own writer. Runs where lerobot is installed (the CI's
second environment, `pip install ".[lerobot,test]"`); skipped elsewhere."""

import numpy as np
import pytest

lerobot = pytest.importorskip("lerobot")

from duet_envs.cli import main  # noqa: E402
from duet_envs.datasets import DemoDataset  # noqa: E402
from duet_envs.datasets.record import record  # noqa: E402


def test_export_reads_back_as_a_lerobot_dataset(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    demos = tmp_path / "board.hdf5"
    record("BoardTilting", 1, seed=2, out=demos, image_size=32, progress=False)
    out = tmp_path / "lerobot_board"
    assert main(["demos", "export", str(demos), "--format", "lerobot", "--out", str(out)]) == 0
    ds = LeRobotDataset("duet/boardtilting", root=out, video_backend="pyav")
    assert ds.num_episodes == 1 and ds.num_frames == 200
    item = ds[10]
    assert tuple(item["observation.images.g1"].shape) == (3, 32, 32)
    assert tuple(item["observation.state"].shape) == (41,) and tuple(item["action"].shape) == (44,)
    assert tuple(item["observation.pose"].shape) == (57,)
    with DemoDataset(demos) as src:
        arrays = src.episode(0)
        np.testing.assert_allclose(item["observation.pose"].numpy(), arrays["obs/pose"][10], atol=1e-6)
        want = np.concatenate([arrays[f"obs/{k}"][10] for k in ("g1_qpos", "g1_grasp", "vega1_qpos", "vega1_grasp")])
        np.testing.assert_allclose(item["observation.state"].numpy(), want, atol=1e-6)
        np.testing.assert_allclose(item["action"].numpy(), arrays["actions"][10], atol=1e-6)
        last = ds[199]
        assert bool(last["next.done"]) and not bool(item["next.done"])
        assert float(last["next.reward"]) == pytest.approx(float(arrays["rewards"][199]))
        assert bool(last["next.success"]) == bool(arrays["milestones"][-1].all())
    names = ds.meta.features["observation.state"]["names"]
    assert names[:2] == ["g1.waist_yaw", "g1.waist_roll"] and names[-1] == "vega1.grasp.right" and len(names) == 41
    assert ds.meta.features["observation.pose"]["names"][:3] == ["g1.head.x", "g1.head.y", "g1.head.z"]
    assert "tilt the whiteboard" in item["task"]


def test_export_refuses_an_existing_directory(tmp_path, capsys):
    (tmp_path / "exists").mkdir()
    demos = tmp_path / "d.hdf5"
    record("BoardTilting", 1, seed=2, out=demos, image_size=16, progress=False, max_attempts=1,
           keep_failures=True, policy="zero")
    assert main(["demos", "export", str(demos), "--out", str(tmp_path / "exists")]) == 2
    assert "exists" in capsys.readouterr().err
