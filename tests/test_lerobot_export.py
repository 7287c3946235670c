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
    assert tuple(item["observation.state"].shape) == (57,) and tuple(item["action"].shape) == (44,)
    with DemoDataset(demos) as src:
        np.testing.assert_allclose(item["observation.state"].numpy(), src.episode(0)["obs/pose"][10], atol=1e-6)
    assert "tilt the whiteboard" in item["task"]


def test_export_refuses_an_existing_directory(tmp_path, capsys):
    (tmp_path / "exists").mkdir()
    demos = tmp_path / "d.hdf5"
    record("BoardTilting", 1, seed=2, out=demos, image_size=16, progress=False, max_attempts=1,
           keep_failures=True, policy="zero")
    assert main(["demos", "export", str(demos), "--out", str(tmp_path / "exists")]) == 2
    assert "exists" in capsys.readouterr().err
