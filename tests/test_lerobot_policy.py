"""`--policy lerobot:PATH` end to end: expert demos, exported, trained with lerobot's own trainer
(`lerobot-train`, a few CPU steps of tiny ACT and Diffusion Policy), evaluated on the benchmark.

Runs where lerobot is installed (the CI's second environment, `pip install ".[lerobot,test]"`);
elsewhere only the check that the missing extra is named runs."""

import importlib.util
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from duet_envs.cli import main
from duet_envs.policy import resolve_policy

HAVE_LEROBOT = importlib.util.find_spec("lerobot") is not None
needs_lerobot = pytest.mark.skipif(not HAVE_LEROBOT, reason="lerobot is not installed (the lerobot extra's env)")
needs_plugin = pytest.mark.skipif(importlib.util.find_spec("lerobot_env_duet") is None,
                                  reason="the lerobot env plugin (policies/lerobot_env_duet) is not installed")
TASK = "BoardTilting"
IMAGE = 32
# Tiny models, a few steps: the point is the plumbing (features, normalisation, queues), not skill.
TINY = {
    "act": ["--policy.chunk_size=10", "--policy.n_action_steps=10", "--policy.dim_model=32", "--policy.n_heads=2",
            "--policy.dim_feedforward=64", "--policy.n_encoder_layers=1", "--policy.n_decoder_layers=1",
            "--policy.n_vae_encoder_layers=1", "--policy.latent_dim=8", "--policy.pretrained_backbone_weights=null"],
    "diffusion": ["--policy.horizon=8", "--policy.n_action_steps=4", "--policy.down_dims=[32,64]",
                  "--policy.diffusion_step_embed_dim=32", "--policy.spatial_softmax_num_keypoints=8",
                  "--policy.num_train_timesteps=20", "--policy.num_inference_steps=4",
                  "--policy.pretrained_backbone_weights=null", "--policy.use_group_norm=true"],
}


def lerobot_train(dataset, out, policy_type, steps=4):
    """lerobot's own trainer, as a user runs it (the module behind the `lerobot-train` script)."""
    cmd = [sys.executable, "-m", "lerobot.scripts.lerobot_train", "--dataset.repo_id=duet/boardtilting",
           f"--dataset.root={dataset}", "--dataset.video_backend=pyav", f"--policy.type={policy_type}",
           "--policy.device=cpu", "--policy.push_to_hub=false", "--wandb.enable=false", f"--output_dir={out}",
           f"--steps={steps}", "--batch_size=2", f"--save_freq={steps}", "--num_workers=0", "--env_eval_freq=0",
           "--seed=0", *TINY[policy_type]]
    # Offline (the dataset is local); one thread, since a few steps of a tiny model gain nothing
    # from more on shared cores.
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1"}
    done = subprocess.run(cmd, check=False, capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return out


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    from duet_envs.datasets.record import record

    root = tmp_path_factory.mktemp("lerobot_policy")
    path = root / "board.hdf5"
    record(TASK, 1, seed=0, out=path, image_size=IMAGE, progress=False)
    return path


@pytest.fixture(scope="module")
def act_run(demos):
    """ACT, trained on a PNG-frame export (lossless, so the mapping can be checked exactly)."""
    dataset = demos.parent / "lerobot_images"
    assert main(["demos", "export", str(demos), "--format", "lerobot", "--out", str(dataset), "--images"]) == 0
    return dataset, lerobot_train(dataset, demos.parent / "act_run", "act")


@pytest.fixture(scope="module")
def diffusion_run(demos):
    """Diffusion Policy, trained on the default (video) export."""
    dataset = demos.parent / "lerobot_video"
    assert main(["demos", "export", str(demos), "--format", "lerobot", "--out", str(dataset)]) == 0
    return lerobot_train(dataset, demos.parent / "diffusion_run", "diffusion")


def rollout(policy, seed, max_steps=None):
    from duet_envs.env import DuetEnv

    env = DuetEnv(task=TASK, **policy.env_kwargs)
    obs, _ = env.reset(seed=seed)
    policy.reset(env=env, seed=seed)
    actions = []
    while True:
        action = policy(obs)
        actions.append(action)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated or len(actions) == max_steps:
            break
    steps = env.max_episode_steps
    env.close()
    return np.asarray(actions), info, steps


@needs_lerobot
def test_duet_eval_runs_an_act_checkpoint_reproducibly(act_run, tmp_path):
    _, run = act_run
    results = []
    for name in ("a", "b"):
        out = tmp_path / name
        assert main(["eval", "--task", TASK, "--policy", f"lerobot:{run}", "--episodes", "1", "--seed", "5",
                     "--out", str(out), "--quiet"]) == 0
        results.append(json.loads((out / "results.json").read_text())["tasks"][TASK])
    first, second = results
    assert first["episodes"] == 1 and first["physics_unstable_episodes"] == 0
    assert first["per_episode"][0]["steps"] == 200  # the task's 20 s clip, to its end
    assert first["per_episode"] == second["per_episode"]


@needs_lerobot
@pytest.mark.parametrize("which", ["act", "diffusion"])
def test_actions_have_the_env_shape_are_finite_and_seeded(which, request):
    run = request.getfixturevalue(f"{which}_run")
    run = run[1] if which == "act" else run
    policy = resolve_policy(f"lerobot:{run}", TASK)
    assert policy.env_kwargs == {"obs_mode": "rgb", "image_size": IMAGE}
    actions, info, steps = rollout(policy, seed=3)
    assert actions.shape == (steps, 44) and np.all(np.isfinite(actions))
    assert not info["physics_unstable"]
    assert np.ptp(actions, axis=0).max() > 0  # it reacts: not one action repeated
    again, _, _ = rollout(policy, seed=3)
    np.testing.assert_array_equal(actions, again)
    if which == "diffusion":  # its denoising draws from the generator that reset() seeds
        other, _, _ = rollout(policy, seed=4, max_steps=1)
        assert not np.array_equal(actions[0], other[0])


@needs_lerobot
def test_the_adapter_gives_the_policy_what_lerobot_gave_it_in_training(act_run):
    """The env's raw frame through the adapter == the same frame from lerobot's dataset loader
    through lerobot's own pipeline: the export's mapping, inverted exactly."""
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from duet_envs.datasets import DemoDataset
    from duet_policies.lerobot_export import TASK_TEXT

    dataset, run = act_run
    policy = resolve_policy(f"lerobot:{run}", TASK)
    ds = LeRobotDataset("duet/boardtilting", root=dataset)
    with DemoDataset(dataset.parent / "board.hdf5") as src:
        arrays = src.episode(0)
        g1, vega1 = src.images(0, "g1_rgb", slice(None)), src.images(0, "vega1_rgb", slice(None))
    for t in (0, 77, 199):
        item = ds[t]
        batch = {key: item[key][None] for key in ("observation.images.g1", "observation.images.vega1",
                                                   "observation.state", "observation.pose")
                 if key in policy.config.input_features}
        batch["task"] = [TASK_TEXT[TASK]]
        policy.policy.reset()
        with torch.inference_mode():
            expected = policy.postprocessor(policy.policy.select_action(policy.preprocessor(batch)))
        policy.reset(env=None, seed=0)
        observation = {k[len("obs/"):]: v[t] for k, v in arrays.items() if k.startswith("obs/")}
        got = policy({**observation, "g1_rgb": g1[t], "vega1_rgb": vega1[t]})
        assert got.shape == (44,) and got.dtype == np.float64
        np.testing.assert_allclose(got, expected.numpy()[0], rtol=0, atol=1e-6)


def _edited_checkpoint(run, tmp_path, edit):
    copy = tmp_path / "edited"
    shutil.copytree(run / "checkpoints" / "last" / "pretrained_model", copy)
    config = json.loads((copy / "config.json").read_text())
    edit(config)
    (copy / "config.json").write_text(json.dumps(config))
    return copy


@needs_lerobot
def test_bad_checkpoints_are_named(act_run, tmp_path):
    dataset, run = act_run
    with pytest.raises(FileNotFoundError, match="does not exist"):
        resolve_policy(f"lerobot:{tmp_path / 'nowhere'}", TASK)
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="not a lerobot checkpoint"):
        resolve_policy(f"lerobot:{tmp_path / 'empty'}", TASK)

    def state_50(config):
        config["input_features"]["observation.state"]["shape"] = [50]

    with pytest.raises(ValueError, match=r"observation.state: expected the robots' 41 joint positions and hand "
                                         r"closures, got shape \(50,\)"):
        resolve_policy(f"lerobot:{_edited_checkpoint(run, tmp_path / 's', state_50)}", TASK)

    def action_40(config):
        config["output_features"]["action"]["shape"] = [40]

    with pytest.raises(ValueError, match=r"action: shape \(40,\) is not BoardTilting's action"):
        resolve_policy(f"lerobot:{_edited_checkpoint(run, tmp_path / 'a', action_40)}", TASK)

    def depth_camera(config):
        config["input_features"]["observation.images.depth"] = {"type": "VISUAL", "shape": [3, 32, 32]}

    with pytest.raises(ValueError, match="observation.images.depth: not a feature of the exported datasets"):
        resolve_policy(f"lerobot:{_edited_checkpoint(run, tmp_path / 'd', depth_camera)}", TASK)

    # Trained on a dataset whose actions are laid out otherwise (two joints swapped).
    other = tmp_path / "other_dataset"
    shutil.copytree(dataset / "meta", other / "meta")
    info = json.loads((other / "meta" / "info.json").read_text())
    names = info["features"]["action"]["names"]
    names[3], names[4] = names[4], names[3]
    (other / "meta" / "info.json").write_text(json.dumps(info))
    swapped = _edited_checkpoint(run, tmp_path / "n", lambda config: None)
    train = json.loads((swapped / "train_config.json").read_text())
    train["dataset"]["root"] = str(other)
    (swapped / "train_config.json").write_text(json.dumps(train))
    with pytest.raises(ValueError, match="action names differ from the env's action layout from index 3 on"):
        resolve_policy(f"lerobot:{swapped}", TASK)

    # Trained on another task's demonstrations: told by the dataset's tasks, or by the exporter's
    # repo_id once the dataset is gone. The task's out-of-distribution variant is the same task.
    with pytest.raises(ValueError, match=r"trained on BoardTilting demonstrations .*tasks.parquet.*, not DollPassing's"):
        resolve_policy(f"lerobot:{run}", "DollPassing")
    gone = _edited_checkpoint(run, tmp_path / "g", lambda config: None)
    train = json.loads((gone / "train_config.json").read_text())
    train["dataset"]["root"] = str(tmp_path / "deleted")
    (gone / "train_config.json").write_text(json.dumps(train))
    with pytest.raises(ValueError, match=r"trained on BoardTilting demonstrations .*repo_id 'duet/boardtilting'"):
        resolve_policy(f"lerobot:{gone}", "TrashCollection")
    assert resolve_policy(f"lerobot:{gone}", "BoardTilting-OOD").task == "BoardTilting-OOD"

    policy = resolve_policy(f"lerobot:{run}", TASK)
    step = run / "checkpoints" / "000004"  # one checkpoint of the run names the same model
    assert resolve_policy(f"lerobot:{step}", TASK).path == policy.path.resolve() == (step / "pretrained_model").resolve()
    with pytest.raises(ValueError, match="g1_rgb"):  # an env built without the policy's env_kwargs
        policy({"pose": np.zeros(57)})


@pytest.mark.skipif(HAVE_LEROBOT, reason="checks the message of an environment without lerobot")
def test_without_lerobot_the_extra_is_named(tmp_path):
    with pytest.raises(ImportError, match=r"duet-envs\[lerobot\]"):
        resolve_policy(f"lerobot:{tmp_path}", TASK)


@needs_lerobot
@needs_plugin
def test_the_env_plugin_gives_lerobot_what_the_adapter_gives(act_run):
    """lerobot-eval's path (the plugin env, lerobot's preprocess_observation, the env's own
    pre-processor) gives the policy the same batch as `duet eval --policy lerobot:` does."""
    import torch
    from lerobot.envs.utils import preprocess_observation

    from duet_envs.env import DuetEnv
    from lerobot_env_duet import DuetEnvConfig

    _, run = act_run
    config = DuetEnvConfig(task=TASK, image_size=IMAGE)
    vec = config.create_envs(n_envs=1)["duet"][0]
    env_pre, _ = config.get_env_processors()
    obs, _ = vec.reset(seed=[5])
    via_plugin = env_pre(preprocess_observation(obs))
    vec.close()

    policy = resolve_policy(f"lerobot:{run}", TASK)
    captured = {}
    policy._preprocess_observation = lambda raw, f=policy._preprocess_observation: captured.setdefault("b", f(raw))
    env = DuetEnv(task=TASK, **policy.env_kwargs)
    raw, _ = env.reset(seed=5)
    policy.reset(env=env, seed=5)
    policy(raw)
    env.close()
    direct = captured["b"]
    for key in ("observation.images.g1", "observation.images.vega1", "observation.state"):
        assert torch.equal(via_plugin[key], direct[key]), key
    np.testing.assert_array_equal(via_plugin["observation.pose"].numpy()[0], raw["pose"].astype(np.float32))


@needs_lerobot
@needs_plugin
def test_lerobot_eval_runs_a_checkpoint_on_a_duet_task(act_run, tmp_path):
    """lerobot's own evaluator, as a user runs it, on the env that the plugin registers."""
    _, run = act_run
    out = tmp_path / "eval"
    cmd = [sys.executable, "-m", "lerobot.scripts.lerobot_eval",
           f"--policy.path={run / 'checkpoints' / 'last' / 'pretrained_model'}", "--policy.device=cpu",
           "--env.type=duet", f"--env.task={TASK}", f"--env.image_size={IMAGE}", "--env.episode_length=15",
           "--eval.n_episodes=2", "--eval.batch_size=1", "--seed=3", f"--output_dir={out}"]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1"}
    done = subprocess.run(cmd, check=False, capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    info = json.loads((out / "eval_info.json").read_text())
    overall = info["overall"]
    assert overall["n_episodes"] == 2 and overall["pc_success"] == 0.0  # a 4-step model, 1.5 s episodes
    assert overall["video_paths"]  # lerobot filmed an episode through the env's render()
