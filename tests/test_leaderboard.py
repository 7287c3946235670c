"""The leaderboard: entries on tasks with the same seeds, table, JSON and chart."""

import json

from duet_envs.cli import main


def test_leaderboard_writes_table_json_and_chart(tmp_path, capsys):
    assert main(["leaderboard", "--entry", "zero", "--entry", "random", "--task", "BoardTilting", "DollPassing",
                 "--episodes", "1", "--seed", "4", "--out", str(tmp_path), "--quiet"]) == 0
    board = json.loads((tmp_path / "leaderboard.json").read_text())
    assert list(board["entries"]) == ["zero", "random"] and board["tasks"] == ["BoardTilting", "DollPassing"]
    for entry in board["entries"].values():
        assert [e["seed"] for e in entry["BoardTilting"]["per_episode"]] == [4]
    table = (tmp_path / "leaderboard.md").read_text()
    assert "| zero |" in table and "| random |" in table
    png = (tmp_path / "leaderboard.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
    assert "| entry | BoardTilting | DollPassing | mean success |" in capsys.readouterr().out


def test_leaderboard_says_plainly_when_it_cannot_draw(tmp_path, capsys, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_matplotlib(name, *args, **kwargs):
        if name == "matplotlib" or name.startswith("matplotlib."):
            raise ImportError("No module named 'matplotlib'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_matplotlib)
    assert main(["leaderboard", "--entry", "zero", "--task", "DollPassing", "--episodes", "1",
                 "--out", str(tmp_path), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert not (tmp_path / "leaderboard.png").exists()
    assert "no chart: matplotlib is not installed" in out and ".png" not in out


def test_leaderboard_without_entries_ranks_the_built_in_baselines(tmp_path):
    assert main(["leaderboard", "--task", "DollPassing", "--episodes", "1", "--out", str(tmp_path), "--quiet"]) == 0
    board = json.loads((tmp_path / "leaderboard.json").read_text())
    assert list(board["entries"]) == ["expert", "random", "zero"]
    assert board["entries"]["expert"]["DollPassing"]["success_rate"] == 1.0
