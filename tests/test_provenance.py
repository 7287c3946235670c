"""Provenance: results, leaderboards, datasets and runs say which code and packages made them."""

import re
from pathlib import Path

import duet_envs
from duet_envs.evaluation.evaluator import evaluate
from duet_envs.provenance import provenance


def test_provenance_names_versions_git_and_time():
    p = provenance()
    for name in ("duet_envs", "mujoco", "gymnasium", "pettingzoo", "numpy"):
        assert p["versions"][name] not in ("", "absent"), name
    assert p["versions"]["duet_envs"] == duet_envs.__version__
    checkout = (Path(duet_envs.__file__).resolve().parents[1] / ".git").exists()
    if checkout:
        assert re.fullmatch(r"[0-9a-f]{40}", p["git"]["commit"]) and isinstance(p["git"]["dirty"], bool)
    else:  # an installed package: no commit to name
        assert p["git"] is None
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\+00:00", p["created_utc"])


def test_results_say_where_they_came_from(tmp_path):
    import json

    evaluate(["DollPassing"], "zero", 1, 0, out=tmp_path, progress=False)
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["provenance"]["versions"]["mujoco"]
    assert results["tasks"]["DollPassing"]["env"] == {"obs_mode": "state", "control_mode": "joint",
                                                      "reward": "sparse points", "image_size": [224, 224]}
    assert len(results["tasks"]["DollPassing"]["fingerprint"]) == 16


def test_datasets_say_where_they_came_from(tmp_path):
    from duet_envs.datasets.reader import DemoDataset
    from duet_envs.datasets.record import record

    out = tmp_path / "d.hdf5"
    record("DollPassing", 1, 0, out, policy="zero", image_size=16, keep_failures=True, progress=False)
    meta = DemoDataset(out).meta
    assert meta["provenance"]["versions"]["duet_envs"] == duet_envs.__version__
    assert meta["versions"]["mujoco"] == meta["provenance"]["versions"]["mujoco"]
