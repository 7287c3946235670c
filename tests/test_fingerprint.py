"""Task fingerprints (duet_envs.fingerprint): stable across envs and processes, different between
tasks and after a physics change; stored in datasets, ACT runs and results; stale files refused
by replay, training and evaluation unless --allow-stale."""

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import h5py
import numpy as np
import pytest

try:  # torch and torchvision before any rendering: importing them after an EGL context segfaults
    import duet_policies.act.train  # noqa: F401
except ImportError:  # no `act` extra: the ACT tests skip
    pass

from duet_envs.cli import main
from duet_envs.env import DuetEnv
from duet_envs.fingerprint import (
    StaleFingerprintError,
    StaleFingerprintWarning,
    fingerprint_of,
    task_fingerprint,
)
from duet_envs.scene import compile_task_scene
from duet_envs.errors import DuetValueError
from duet_envs.registration import TASKS, make_task

TASK = "BoardTilting"


def test_same_task_same_fingerprint_in_this_process_and_another():
    fingerprints = {}
    for task in TASKS:
        one, two = DuetEnv(task=task), DuetEnv(task=task, obs_mode="rgb", image_size=16, render_mode="rgb_array")
        assert one.fingerprint == two.fingerprint == fingerprint_of(task)  # no env option changes it
        assert len(one.fingerprint) == 16 and int(one.fingerprint, 16) >= 0
        fingerprints[task] = one.fingerprint
    code = ("import json; from duet_envs.env import DuetEnv; from duet_envs.registration import TASKS; "
            "print(json.dumps({t: DuetEnv(task=t).fingerprint for t in TASKS}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONHASHSEED": "123"})
    assert json.loads(out.stdout.strip().splitlines()[-1]) == fingerprints


def test_different_tasks_and_variants_differ():
    fingerprints = [fingerprint_of(task) for task in TASKS]
    assert len(set(fingerprints)) == len(TASKS)


def test_a_physics_change_changes_it_and_a_render_change_does_not():
    task_cls = make_task(TASK)
    base = task_fingerprint(compile_task_scene(task_cls), task_cls)

    def edited(edit):
        from duet_envs.scene import build_scene

        spec = build_scene(task_cls.scene_file, overview_camera=task_cls.overview_camera)
        task_cls.edit_scene(spec)
        edit(spec)
        return task_fingerprint(spec.compile(), task_cls)

    def floor_friction(spec):
        spec.geom("floor").friction = [0.7, 0.005, 0.0001]

    def board_friction(spec):
        board = next(g for g in spec.geoms if g.parent.name == "board")
        board.friction = np.asarray(board.friction) * np.array([0.5, 1.0, 1.0])

    def colour(spec):
        spec.geom("floor").rgba = [1.0, 0.0, 0.0, 1.0]

    def overview(spec):
        spec.camera("overview").pos = [5.0, 5.0, 5.0]

    assert edited(floor_friction) != base
    assert edited(board_friction) != base
    assert edited(colour) == base
    assert edited(overview) == base

    class Revised(task_cls):
        revision = task_cls.revision + 1

    assert task_fingerprint(compile_task_scene(task_cls), Revised) != base


def test_the_fingerprint_costs_nothing_per_step():
    env = DuetEnv(task=TASK)
    fingerprint = env.fingerprint
    env.reset(seed=0)
    env.step(env.hold_action())
    assert env.fingerprint is fingerprint  # computed once, at construction
    env.close()


# ---------------------------------------------------------------------------------------- datasets
@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A 1-episode expert dataset (16 px), a stale copy (another fingerprint) and an old copy
    (no fingerprint at all)."""
    import shutil

    from duet_envs.datasets.record import record

    root = tmp_path_factory.mktemp("fingerprint")
    fresh = root / "fresh.hdf5"
    record(TASK, 1, 0, fresh, image_size=16, progress=False, max_attempts=3)
    stale, old = root / "stale.hdf5", root / "old.hdf5"
    for path, fingerprint in ((stale, "0123456789abcdef"), (old, None)):
        shutil.copy(fresh, path)
        with h5py.File(path, "a") as f:
            meta = json.loads(f.attrs["meta"])
            if fingerprint is None:
                del meta["fingerprint"]
            else:
                meta["fingerprint"] = fingerprint
            f.attrs["meta"] = json.dumps(meta)
    return {"fresh": str(fresh), "stale": str(stale), "old": str(old), "root": root}


def test_datasets_store_the_env_fingerprint(recorded, tmp_path):
    from duet_envs.datasets import DemoDataset
    from duet_envs.human.pipeline.dataset import write_human_dataset

    with DemoDataset(recorded["fresh"]) as ds:
        assert ds.meta["fingerprint"] == DuetEnv(task=TASK).fingerprint
        assert ds.check_fingerprint() is True
        ep = ds.episode(0)
        episode = {"pose": ep["obs/pose"][:5], "g1_rgb": ds.images(0, "g1_rgb", slice(0, 5)),
                   "vega1_rgb": ds.images(0, "vega1_rgb", slice(0, 5))}
    # Human datasets carry the robots' env fingerprint of the task.
    write_human_dataset(tmp_path / "human.hdf5", TASK, [episode])
    with DemoDataset(tmp_path / "human.hdf5") as ds:
        assert ds.fingerprint == fingerprint_of(TASK)


def test_replay_refuses_a_stale_or_old_dataset_unless_allowed(recorded, capsys):
    from duet_envs.datasets.record import replay

    current = fingerprint_of(TASK)
    with pytest.raises(StaleFingerprintError) as err:
        replay(recorded["stale"], 0)
    message = str(err.value)
    assert isinstance(err.value, DuetValueError) and "\n" not in message
    for part in (recorded["stale"], "0123456789abcdef", current, "re-record it", "--allow-stale"):
        assert part in message
    with pytest.raises(StaleFingerprintError, match="predates fingerprints"):
        replay(recorded["old"], 0)
    with pytest.warns(StaleFingerprintWarning, match="0123456789abcdef"):
        assert replay(recorded["stale"], 0, allow_stale=True)["match"]
    # The command line: one line and exit status 2, or a warning with --allow-stale.
    assert main(["demos", "replay", recorded["stale"]]) == 2
    err_text = capsys.readouterr().err
    assert err_text.startswith("duet: error: ") and err_text.count("\n") == 1 and "--allow-stale" in err_text
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert main(["demos", "replay", recorded["old"], "--allow-stale"]) == 0
    assert any(issubclass(w.category, StaleFingerprintWarning) for w in caught)
    assert "same milestones at every step" in capsys.readouterr().out


def test_info_prints_the_fingerprint_and_whether_it_matches(recorded, capsys):
    current = fingerprint_of(TASK)
    assert main(["demos", "info", recorded["fresh"]]) == 0
    assert f"fingerprint: {current} (matches the current env)" in capsys.readouterr().out
    assert main(["demos", "info", recorded["stale"]]) == 0
    assert f"fingerprint: 0123456789abcdef (STALE: the current env's is {current}" in capsys.readouterr().out
    assert main(["demos", "info", recorded["old"]]) == 0
    assert "fingerprint: none (the file predates fingerprints: stale)" in capsys.readouterr().out


def test_results_hold_the_fingerprint_per_task(tmp_path):
    from duet_envs.evaluation.evaluator import evaluate

    evaluate([TASK], "zero", 1, 0, out=tmp_path, progress=False)
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["tasks"][TASK]["fingerprint"] == DuetEnv(task=TASK).fingerprint


# ---------------------------------------------------------------------------------------- ACT runs
# (32 px: ResNet-18's stride; the 16 px images are resized as training resizes any other size)
TINY = {"image_size": 32, "history": 2, "image_history": 1, "horizon": 4, "dim_model": 16, "n_heads": 2,
        "dim_feedforward": 32, "n_encoder_layers": 1, "n_decoder_layers": 1, "n_vae_encoder_layers": 1,
        "latent_dim": 4, "head_hidden": 16, "batch_size": 2, "pretrained_backbone": False, "warmup_steps": 0,
        "steps": 1, "checkpoint_every": 1, "log_every": 1, "backbone_norm": "batch"}


@pytest.fixture(scope="module")
def runs(recorded):
    """Tiny ACT runs trained on the fresh and (with --allow-stale) the stale dataset."""
    pytest.importorskip("torch")
    import torch

    from duet_policies.act.train import main as train

    torch.set_num_threads(1)
    config = recorded["root"] / "tiny.json"
    config.write_text(json.dumps(TINY))
    out = {}
    for name, extra in (("fresh", []), ("stale", ["--allow-stale"])):
        run = recorded["root"] / f"run_{name}"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", StaleFingerprintWarning)
            assert train(["--stage", "robot-only", "--data", recorded[name], "--config", str(config), "--out", str(run),
                          "--quiet", "--no-pretrained", *extra]) == 0
        out[name] = str(run)
    out["config"] = str(config)
    return out


def test_training_refuses_stale_data_unless_allowed_and_stores_the_fingerprint(recorded, runs, tmp_path, capsys):
    from duet_policies.act.modeling import read_checkpoint
    from duet_policies.act.train import main as train
    from duet_policies.act.train import run_model_path

    current = fingerprint_of(TASK)
    for data, words in (("stale", ("0123456789abcdef", current)), ("old", ("predates fingerprints",))):
        code = train(["--stage", "robot-only", "--data", recorded[data], "--config", runs["config"],
                      "--out", str(tmp_path / data), "--quiet"])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and recorded[data] in err and "--allow-stale" in err
        assert all(w in err for w in words)
        assert not (tmp_path / data).exists()
    for name, fingerprint in (("fresh", current), ("stale", "0123456789abcdef")):
        record = json.loads((Path(runs[name]) / "run.json").read_text())
        assert record["fingerprint"] == fingerprint and record["data_fingerprints"] == [fingerprint]
        assert read_checkpoint(run_model_path(runs[name]))[3]["fingerprint"] == fingerprint


def test_evaluating_a_stale_run_is_refused_unless_allowed(runs, tmp_path, capsys):
    from safetensors import safe_open
    from safetensors.torch import save_file

    from duet_envs.policy import resolve_policy
    from duet_policies.act.train import run_model_path

    current = fingerprint_of(TASK)
    assert resolve_policy(runs["fresh"], TASK) is not None
    with pytest.raises(StaleFingerprintError) as err:
        resolve_policy(runs["stale"], TASK)
    for part in (runs["stale"], "0123456789abcdef", current, "retrain it", "--allow-stale"):
        assert part in str(err.value)
    with pytest.warns(StaleFingerprintWarning):
        assert resolve_policy(runs["stale"], TASK, allow_stale=True) is not None
    # A checkpoint from before fingerprints (its meta without one).
    import shutil

    old = tmp_path / "old_run"
    shutil.copytree(runs["fresh"], old)
    model = run_model_path(old)
    with safe_open(str(model), "pt") as f:
        metadata = dict(f.metadata())
        tensors = {k: f.get_tensor(k) for k in f.keys()}
    meta = json.loads(metadata["meta"])
    del meta["fingerprint"]
    metadata["meta"] = json.dumps(meta)
    save_file(tensors, str(model), metadata=metadata)
    with pytest.raises(StaleFingerprintError, match="predates fingerprints"):
        resolve_policy(str(old), TASK)
    # `duet eval`: one line, exit 2; --allow-stale evaluates with a warning.
    assert main(["eval", "--task", TASK, "--policy", runs["stale"], "--episodes", "1", "--quiet"]) == 2
    err_text = capsys.readouterr().err
    assert err_text.startswith("duet: error: ") and err_text.count("\n") == 1 and "--allow-stale" in err_text
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert main(["eval", "--task", TASK, "--policy", runs["stale"], "--episodes", "1", "--quiet",
                     "--allow-stale", "--out", str(tmp_path / "results")]) == 0
    assert any(issubclass(w.category, StaleFingerprintWarning) for w in caught)
    results = json.loads((tmp_path / "results" / "results.json").read_text())
    assert results["tasks"][TASK]["fingerprint"] == current
