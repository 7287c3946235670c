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
