"""Collection effort: the paper's table reproduced from its amortised times."""

import pytest

from duet_envs.evaluation import effort
from duet_envs.cli import main


def test_paper_effort_table_to_the_hundredth_of_a_minute():
    table = effort.effort_table(effort.PAPER_AT_ROBOT_S, effort.PAPER_AT_HUMAN_S)
    for recipe, row in effort.PAPER_EFFORT_MIN.items():
        for task, minutes in row.items():
            assert round(table[recipe][task], 2) == pytest.approx(minutes, abs=0.006), (recipe, task)


def test_paper_average_speedup():
    assert round(effort.average_speedup(effort.PAPER_AT_ROBOT_S, effort.PAPER_AT_HUMAN_S), 1) == 5.4


def test_cli(capsys):
    assert main(["effort", "--paper"]) == 0
    out = capsys.readouterr().out
    assert "| DUET (60 human + 30 robot) | 200.95 | 206.50 | 111.65 | 106.20 |" in out
    assert "5.4x" in out
    with pytest.raises(ValueError, match="non-negative"):
        effort.effort_seconds(-1, 1.0, 1, 1.0)


def test_effort_from_a_recorded_dataset(tmp_path, capsys):
    from duet_envs.datasets.record import record

    path = tmp_path / "board.hdf5"
    summary = record("BoardTilting", 1, seed=0, out=path, image_size=16, progress=False)
    assert main(["effort", "--robot", str(path), "--human", "20"]) == 0
    out = capsys.readouterr().out
    duet = (60 * 20 + 30 * summary["amortised_time_per_success_s"]) / 60
    assert f"| DUET (60 human + 30 robot) | {duet:.2f} |" in out
