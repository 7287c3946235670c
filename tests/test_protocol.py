"""The experiment's protocol (benchmarks/reproduce_paper.py): the paired test between recipes and
the table over training seeds, on constructed results."""

import math
import sys
from pathlib import Path

import pytest

from duet_envs.constants import HUMAN_DEMO_SEED, RL_TRAIN_SEED, ROBOT_DEMO_SEED, SEED_RANGE_SIZE, TEST_SEED, VALIDATION_SEED
from duet_envs.evaluation.evaluator import mcnemar_exact

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks import reproduce_paper  # noqa: E402


def test_mcnemar_exact_matches_the_binomial_tail():
    assert mcnemar_exact(0, 0) == 1.0
    assert mcnemar_exact(0, 6) == pytest.approx(2 / 64)  # six discordant pairs, all one way
    assert mcnemar_exact(6, 0) == mcnemar_exact(0, 6)  # two-sided
    assert mcnemar_exact(3, 3) == 1.0
    assert mcnemar_exact(2, 10) == pytest.approx(2 * sum(math.comb(12, i) for i in range(3)) / 2 ** 12)


def test_the_seed_ranges_are_disjoint():
    starts = sorted([ROBOT_DEMO_SEED, TEST_SEED, HUMAN_DEMO_SEED, RL_TRAIN_SEED, VALIDATION_SEED])
    assert all(b - a >= SEED_RANGE_SIZE for a, b in zip(starts, starts[1:]))


def _results(successes: list[bool], seed0: int = 100000) -> dict:
    return {"episodes": len(successes), "success_rate": sum(successes) / len(successes),
            "points_total": float(sum(successes)),
            "per_episode": [{"seed": seed0 + i, "success": s} for i, s in enumerate(successes)]}


def test_recipes_are_pooled_over_seeds_and_compared_on_the_same_trials():
    duet = {"seed0": _results([True] * 8 + [False] * 2), "seed1": _results([True] * 6 + [False] * 4)}
    robot = {"seed0": _results([False] * 10), "seed1": _results([True] * 2 + [False] * 8)}
    a, b = reproduce_paper.pooled(duet), reproduce_paper.pooled(robot)
    assert a["seeds"] == 2 and a["episodes"] == 20 and a["success_pooled"] == pytest.approx(0.7)
    assert a["success_mean"] == pytest.approx(0.7) and a["success_sd"] == pytest.approx(math.sqrt(0.02))
    # Discordant trials: DUET alone succeeds on 8 + 4 = 12, the other alone on none.
    assert reproduce_paper.paired_p(a, b) == pytest.approx(mcnemar_exact(12, 0))
    entry = {"results": {"DUET": duet, "Robot-only (50)": robot}, "best_steps": {"DUET": {"seed0": 10, "seed1": 20},
             "Robot-only (50)": {"seed0": 10, "seed1": 10}}, "at_robot_s": None, "at_human_s": None}
    text = reproduce_paper.table({"BoardTilting": entry})
    rows = [line for line in text.splitlines() if line.startswith("| BoardTilting")]
    assert len(rows) == 2  # recipes without results are left out
    assert "| 70 % (14) | 70 % (48-85 %) of 20 |" in rows[0]
    assert f"| {mcnemar_exact(12, 0):.3g} |" in rows[1] and "| 10, 10 |" in rows[1]
    # The same models scored on the task's OOD variant: rows of their own, no paper numbers.
    assert reproduce_paper.variants_of("BoardTilting") == ["BoardTilting-OOD"]
    assert reproduce_paper.variants_of("DollPassing") == []
    entry["variants"] = {"BoardTilting-OOD": {"DUET": robot}}
    text = reproduce_paper.table({"BoardTilting": entry})
    ood = [line for line in text.splitlines() if line.startswith("| BoardTilting-OOD |")]
    assert len(ood) == 1 and "| 10 % (14) | 10 % (3-30 %) of 20 |" in ood[0]
    assert "| 7/10 |" in text.splitlines()[2] and "/10 |" not in ood[0]


def test_the_training_wall_time_is_read_by_column_name(tmp_path):
    pytest.importorskip("torch")
    from duet_policies.act.train import LOG_FIELDS

    rows = [dict(zip(LOG_FIELDS, ["20", "robot", "1.0", "0.5", "0.4", "0.01", "3e-4", "250", "12.5", "0.03"])),
            dict(zip(LOG_FIELDS, ["40", "robot", "0.9", "0.4", "0.4", "0.01", "3e-4", "250", "25.0", "0.02"]))]
    (tmp_path / "log.csv").write_text(",".join(LOG_FIELDS) + "\n" + "".join(",".join(r.values()) + "\n" for r in rows))
    assert reproduce_paper._train_wall(tmp_path) == 25.0
    assert reproduce_paper._train_wall(tmp_path / "none") is None


def test_a_robot_dataset_recorded_with_other_options_is_refused(tmp_path):
    from duet_envs.datasets.record import record

    path = tmp_path / "robot_1.hdf5"
    record("BoardTilting", 1, seed=0, out=path, image_size=0, progress=False, vary_tempo=0.0, perturb_base=0.05)
    same = {"vary_tempo": 0.0, "perturb_base": 0.05}
    assert reproduce_paper.dataset_complete(path, 1, "BoardTilting", same)
    assert not reproduce_paper.dataset_complete(path, 2, "BoardTilting", same)  # too few: recording resumes
    with pytest.raises(SystemExit, match=r"recorded with \{'vary_tempo': 0.0\}, not \{'vary_tempo': 0.1\}"):
        reproduce_paper.dataset_complete(path, 1, "BoardTilting", {"vary_tempo": 0.1, "perturb_base": 0.05})
    with pytest.raises(SystemExit, match="perturb_base"):
        reproduce_paper.dataset_complete(path, 1, "BoardTilting", {"vary_tempo": 0.0, "perturb_base": 0.0})
    assert path.is_file()  # left where it is
