"""The dual-head ACT (policies/act): shapes, the CVAE's inputs, the two heads' gradients, the
two-stage warm start, checkpoints, inference, and that training learns. Tiny configs, 32 px
images, one recorded episode; random init (no ImageNet download)."""

import csv
import json
import time

import numpy as np
import pytest

torch = pytest.importorskip("torch")
# Tiny tensors: one thread is as fast, and two OpenMP threads on cores shared with other
# processes (pytest -n 2) spin against each other.
torch.set_num_threads(1)

from duet_policies.act.configuration import ACTConfig, cpu_config, paper_config
from duet_policies.act.modeling import CheckpointError, DualHeadACT, load_model, save_model
from duet_policies.act.processing import Normalizer, collate
from duet_envs.datasets import DatasetError
from duet_envs.datasets.meta import PROPRIO_KEYS, proprio_size
from duet_policies.act.train import Trainer, build_parser, main, run_model_path

TINY = {"image_size": 32, "history": 2, "image_history": 2, "horizon": 8, "dim_model": 32, "n_heads": 2,
        "dim_feedforward": 64, "n_encoder_layers": 1, "n_decoder_layers": 1, "n_vae_encoder_layers": 1,
        "latent_dim": 8, "head_hidden": 32, "batch_size": 4, "lr": 1e-3, "lr_backbone": 1e-3,
        "backbone_norm": "batch", "pretrained_backbone": False, "warmup_steps": 0, "steps": 4,
        "checkpoint_every": 2, "log_every": 1, "dropout": 0.0}


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """One recorded BoardTilting episode (32 px), its human-modality twin, and a tiny config file."""
    from duet_envs.datasets import DemoDataset
    from duet_envs.datasets.record import record
    from duet_envs.human.pipeline.dataset import write_human_dataset

    root = tmp_path_factory.mktemp("act")
    robot = root / "robot.hdf5"
    record("BoardTilting", 1, 0, robot, image_size=32, progress=False, max_attempts=3)
    with DemoDataset(robot) as ds:
        ep = ds.episode(0)
        episode = {"pose": ep["obs/pose"][:60] * 1.1 + 0.01,  # a person's scale and offset differ
                   "g1_rgb": ds.images(0, "g1_rgb", slice(0, 60)), "vega1_rgb": ds.images(0, "vega1_rgb", slice(0, 60))}
    human = root / "human.hdf5"
    write_human_dataset(human, "BoardTilting", [episode])
    # A few frames of it (the first 2 s), for a training run that must fit them.
    from duet_envs.datasets import DatasetWriter

    with DemoDataset(robot) as ds:
        few = {k: v[:20] for k, v in ds.episode(0).items()}
        few.update({f"obs/{cam}": ds.images(0, cam, slice(0, 20)) for cam in ("g1_rgb", "vega1_rgb")})
        writer = DatasetWriter(root / "few.hdf5", ds.meta)
    writer.add_episode(few, {"task": "BoardTilting", "seed": 0, "success": True, "points": 1.0})
    writer.finalize()
    config = root / "tiny.json"
    config.write_text(json.dumps(TINY))
    return {"robot": str(robot), "human": str(human), "few": str(root / "few.hdf5"), "config": str(config), "root": root}


@pytest.fixture(scope="module")
def state_data(tmp_path_factory):
    """One recorded BoardTilting episode without images (a state-only dataset, --image-size 0)."""
    from duet_envs.datasets.record import record

    path = tmp_path_factory.mktemp("state") / "state.hdf5"
    record("BoardTilting", 1, seed=0, out=path, image_size=0, progress=False)
    return path


def _trainer(data, out, stage="robot-only", source="robot", extra=()):
    args = build_parser().parse_args(["--stage", stage, "--data", data[source], "--config", data["config"],
                                      "--out", str(out), "--quiet", *extra])
    trainer = Trainer(args)
    trainer.prepare_run_dir()
    return trainer


def _state_trainer(state_data, run, *options):
    """A 4-step state-track trainer on `state_data` with `options`, its config and robot normaliser."""
    trainer = _trainer({"robot": str(state_data), "config": "state"}, run,
                       extra=("--steps", "4", "--batch-size", "4", "--checkpoint-every", "100", *options))
    return trainer, trainer.config, trainer.normalizers["robot"]


def _acting(run, seed=3):
    """The trained run's policy (one action per chunk) on a BoardTilting env made for it, both
    reset with `seed`, and the first observation."""
    from duet_envs.env import DuetEnv
    from duet_policies.act.policy import make_policy

    policy = make_policy("BoardTilting", run, n_action_steps=1)
    env = DuetEnv(task="BoardTilting", **policy.env_kwargs)
    obs, _ = env.reset(seed=seed)
    policy.reset(env=env, seed=seed)
    return policy, env, obs


def _people_from(ep, tmp_path, *options):
    """A stage-1 (state config) trainer on a person made of a robot episode's first 6 s (its pose
    and objects; blank images), and that person's window at step 26 as a batch."""
    from duet_envs.datasets import DemoDataset
    from duet_envs.human.pipeline.dataset import write_human_dataset
    from duet_policies.act.processing import collate

    person = {"pose": ep["obs/pose"][:60], "objects": ep["obs/objects"][:60],
              "g1_rgb": np.zeros((60, 8, 8, 3), np.uint8), "vega1_rgb": np.zeros((60, 8, 8, 3), np.uint8)}
    human = tmp_path / "human.hdf5"
    write_human_dataset(human, "BoardTilting", [person])
    people = _trainer({"human": str(human), "config": "state"}, tmp_path / "people", stage="pretrain",
                      source="human", extra=("--steps", "2", "--batch-size", "4", *options))
    with DemoDataset(human) as ds:
        batch = collate([ds.window(0, 26, people.config.history, people.config.horizon, images=False)],
                        people.config, people.normalizers["human"])
    return people, batch


def _tiny_model(**changes):
    torch.manual_seed(0)
    return DualHeadACT(ACTConfig(task="BoardTilting", **{**TINY, **changes}))


def _inputs(config, b=3, seed=0):
    g = torch.Generator().manual_seed(seed)
    images = torch.randn(b, config.image_history, 2, 3, config.image_size, config.image_size, generator=g)
    pose = torch.randn(b, config.history, 57, generator=g)
    action_pose = torch.randn(b, config.horizon, 57, generator=g)
    mask = torch.ones(b, config.horizon, dtype=torch.bool)
    mask[0, 5:] = False
    return images, pose, action_pose, mask


def test_output_shapes_and_the_named_configs():
    model = _tiny_model().train()
    c = model.config
    out = model(*_inputs(c))
    assert out["pose"].shape == (3, c.horizon, 57) and out["joints"].shape == (3, c.horizon, 41)
    assert out["mu"].shape == out["log_var"].shape == (3, c.latent_dim)
    assert set(model(*_inputs(c), heads=("pose",))) == {"pose", "mu", "log_var"}
    with pytest.raises(ValueError, match="images have shape"):
        model(torch.zeros(3, 1, 2, 3, 32, 32), torch.zeros(3, c.history, 57))
    with pytest.raises(ValueError, match="pose has shape"):
        model(torch.zeros(3, 2, 2, 3, 32, 32), torch.zeros(3, c.history, 50))
    # The paper's numbers, and the CPU config's smaller ones.
    p = paper_config("BoardTilting")
    assert (p.image_size, p.history, p.horizon, p.batch_size, p.dim_model, p.n_heads, p.dim_feedforward,
            p.n_encoder_layers, p.n_decoder_layers, p.n_vae_encoder_layers, p.latent_dim) == \
        (224, 3, 40, 32, 512, 8, 3200, 4, 1, 4, 32)
    assert (paper_config("DollPassing").history, paper_config("DollPassing").horizon) == (5, 400)
    assert cpu_config("BoardTilting").image_size < 224
    with pytest.raises(ValueError, match="image_history"):
        ACTConfig(history=2, image_history=3)


def test_a_config_file_can_start_from_a_named_config_and_the_recipes_do(tmp_path):
    from pathlib import Path

    from duet_policies.act.configuration import named_config, state_config

    path = tmp_path / "recipe.json"
    path.write_text(json.dumps({"base": "state", "horizon": 40, "clock": True}))
    assert named_config(str(path), "DollPassing") == state_config("DollPassing").replace(horizon=40, clock=True)
    # Without "base", the fields left out take ACTConfig's defaults (the paper's sizes).
    path.write_text(json.dumps({"horizon": 40}))
    assert named_config(str(path), "DollPassing") == ACTConfig(task="DollPassing", horizon=40)
    for text, message in (('{"base": "tiny"}', r"base 'tiny' is not one of \['cpu', 'paper', 'state'\]"),
                          ("[1, 2]", "expected a JSON object"), ('{"base": "state", "width": 3}', "unknown fields")):
        path.write_text(text)
        with pytest.raises(ValueError, match=message):
            named_config(str(path), "BoardTilting")
    # The state-track recipes named in benchmarks/recipes/README.md load for their tasks.
    recipes = Path(__file__).resolve().parents[1] / "benchmarks" / "recipes"
    readme = (recipes / "README.md").read_text()
    for name, task in (("box_organization_state.json", "BoxOrganization"), ("doll_passing_state.json", "DollPassing")):
        assert f"benchmarks/recipes/{name}" in readme
        values = json.loads((recipes / name).read_text())
        config = named_config(str(recipes / name), task)
        assert values.pop("base") == "state" and config == state_config(task).replace(**values)
        assert config.ee_objects and config.base_frame_objects


def test_the_narrow_backbone_keeps_resnet18s_layout_at_a_fraction_of_its_width():
    from torchvision.models import resnet18

    from duet_policies.act.modeling import make_backbone

    full = ACTConfig(pretrained_backbone=False, backbone_norm="batch")
    trunk = make_backbone(full, pretrained=False)
    ref = resnet18(weights=None)
    assert sum(p.numel() for p in trunk.parameters()) == sum(
        p.numel() for n, p in ref.named_parameters() if not n.startswith("fc."))
    narrow = full.replace(backbone_width=16)
    net = make_backbone(narrow, pretrained=False)
    convs = [m for m in net.modules() if isinstance(m, torch.nn.Conv2d)]
    assert len(convs) == len([m for m in trunk.modules() if isinstance(m, torch.nn.Conv2d)])  # ResNet-18's 20
    assert net(torch.zeros(2, 3, 64, 64)).shape == (2, 128, 2, 2)  # 8 w channels, stride 32
    assert sum(p.numel() for p in net.parameters()) < sum(p.numel() for p in trunk.parameters()) / 10
    model = _tiny_model(backbone_width=8)
    c = model.config
    assert model(*_inputs(c))["pose"].shape == (3, c.horizon, 57)
    # The cpu config uses it; the paper's ResNet-18 stays, and only it can take ImageNet weights.
    assert cpu_config("BoardTilting").backbone_width == 16 and paper_config("BoardTilting").backbone_width == 64
    with pytest.raises(ValueError, match="pretrained_backbone needs backbone_width 64"):
        ACTConfig(backbone_width=32)
    # A checkpoint written before the field existed reads as the full-width ResNet-18.
    old = {k: v for k, v in cpu_config("BoardTilting").to_dict().items() if k != "backbone_width"}
    assert ACTConfig.from_dict(old).backbone_width == 64


def test_cvae_sees_only_the_pose_part_of_the_chunk():
    model = _tiny_model().train()
    c = model.config
    seen = []
    model.vae_action_proj.register_forward_hook(lambda mod, inp, out: seen.append(inp[0].detach().clone()))
    images, pose, action_pose, mask = _inputs(c)
    model(images, pose, action_pose, mask)
    assert model.vae_action_proj.in_features == 57
    assert len(seen) == 1 and torch.equal(seen[0], action_pose)  # the pose chunk, nothing else
    # H + 2 tokens, the padding masked: chunk steps past the episode's end change nothing.
    model.eval()
    mu, _ = model.encode_latent(pose, action_pose, mask)
    changed = action_pose.clone()
    changed[0, 5:] += 100.0
    mu2, _ = model.encode_latent(pose, changed, mask)
    assert torch.allclose(mu, mu2, atol=1e-5)
    changed[0, 2] += 1.0
    assert not torch.allclose(mu[0], model.encode_latent(pose, changed, mask)[0][0])


def test_z_is_zero_at_inference():
    model = _tiny_model().eval()
    c = model.config
    calls = []
    model.vae_out.register_forward_hook(lambda *a: calls.append(1))
    images, pose, action_pose, mask = _inputs(c)
    with torch.no_grad():
        out = model(images, pose, action_pose, mask)  # the chunk given: still bypassed in eval mode
        zero = model(images, pose, z=torch.zeros(3, c.latent_dim))
        other = model(images, pose, z=torch.ones(3, c.latent_dim))
    assert not calls and "mu" not in out
    assert torch.equal(out["pose"], zero["pose"]) and torch.equal(out["joints"], zero["joints"])
    assert not torch.allclose(out["pose"], other["pose"])  # z is used: zero is a choice


def test_no_gradient_reaches_the_joint_head_on_a_human_batch(data, tmp_path):
    trainer = _trainer(data, tmp_path / "pre", stage="pretrain", source="human")
    before = {k: v.clone() for k, v in trainer.model.joint_head.state_dict().items()}
    other = trainer.model.pose_head[0].weight.clone()
    trainer.train_step("human")
    assert all(p.grad is None for p in trainer.model.joint_head.parameters())
    assert all(torch.equal(v, trainer.model.joint_head.state_dict()[k]) for k, v in before.items())
    assert trainer.model.pose_head[0].weight.grad is not None and not torch.equal(other, trainer.model.pose_head[0].weight)
    # A robot batch trains both heads.
    robot = _trainer(data, tmp_path / "robot")
    robot.train_step("robot")
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in robot.model.joint_head.parameters())
    assert set(trainer.stats) == {"human"} and set(robot.stats) == {"robot"}


def test_stage_two_warm_starts_all_but_a_fresh_joint_head(data, tmp_path):
    pre = _trainer(data, tmp_path / "pre", stage="pretrain", source="human")
    pre.run(progress=False)
    stage1 = {k: v.clone() for k, v in pre.model.state_dict().items()}
    fine = _trainer(data, tmp_path / "fine", stage="finetune",
                    extra=("--init", str(tmp_path / "pre"), "--seed", "3"))
    state = fine.model.state_dict()
    joint = [k for k in state if k.startswith("joint_head.")]
    assert joint and all(torch.equal(state[k], stage1[k]) for k in state if k not in joint)
    fresh = _tiny_model()
    fresh.init_joint_head(3)
    for k in joint:
        assert not torch.equal(state[k], stage1[k])
        assert torch.equal(state[k], fresh.state_dict()[k])  # a fresh init, seeded by --seed
    # Both modalities' stats travel; the human ones from stage 1 as they were.
    assert set(fine.stats) == {"human", "robot"}
    np.testing.assert_array_equal(fine.stats["human"]["pose_mean"], pre.stats["human"]["pose_mean"])
    with pytest.raises(ValueError, match="needs --init"):
        _trainer(data, tmp_path / "x", stage="finetune")
    with pytest.raises(ValueError, match="trains on robot data"):
        _trainer(data, tmp_path / "y", stage="robot-only", source="human")


def test_save_and_load_give_identical_outputs(tmp_path):
    model = _tiny_model(joint_dim=41)
    with torch.no_grad():  # a trained-looking BatchNorm: running stats away from their init
        for m in model.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.uniform_(-0.1, 0.1)
    model.eval()
    stats = {"robot": {"pose_mean": np.ones(57, np.float32), "pose_std": np.ones(57, np.float32)}}
    path = save_model(tmp_path / "m.safetensors", model, stats, {"step": 7})
    loaded, stats2, meta = load_model(path)
    images, pose, _, _ = _inputs(model.config)
    with torch.no_grad():
        a, b = model(images, pose), loaded(images, pose)
    assert torch.equal(a["pose"], b["pose"]) and torch.equal(a["joints"], b["joints"])
    assert meta == {"step": 7} and loaded.config == model.config
    np.testing.assert_array_equal(stats2["robot"]["pose_std"], stats["robot"]["pose_std"])
    (tmp_path / "bad.safetensors").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="not a readable safetensors"):
        load_model(tmp_path / "bad.safetensors")


def test_a_tiny_training_run_lowers_the_loss(data, tmp_path):
    trainer = _trainer(data, tmp_path / "run", source="few",
                       extra=("--steps", "30", "--checkpoint-every", "100", "--lr", "3e-3"))
    from duet_envs.datasets import DemoDataset
    from duet_policies.act.processing import masked_l1

    with DemoDataset(data["few"]) as ds:
        windows = [ds.window(0, t, trainer.config.history, trainer.config.horizon) for t in range(0, 20, 3)]
    batch = collate(windows, trainer.config, Normalizer(trainer.stats, "robot"))

    def loss():
        trainer.model.eval()
        with torch.no_grad():
            out = trainer.model(batch["images"], batch["pose"])
        trainer.model.train()
        return (masked_l1(out["pose"], batch["action_pose"], batch["action_mask"])
                + masked_l1(out["joints"], batch["action_joints"], batch["action_mask"])).item()

    first = loss()
    summary = trainer.run(progress=False)
    assert summary["step"] == 30
    last = loss()
    print(f"fixed-batch L1 {first:.3f} -> {last:.3f}")
    assert last < 0.6 * first
    rows = (tmp_path / "run" / "log.csv").read_text().splitlines()
    assert rows[0].startswith("step,modality,loss") and len(rows) == 31


def test_resume_continues_bit_for_bit(data, tmp_path):
    straight = _trainer(data, tmp_path / "a")
    straight.run(progress=False)
    half = _trainer(data, tmp_path / "b", extra=("--steps", "2"))
    half.run(progress=False)
    resumed = _trainer(data, tmp_path / "b", extra=("--steps", "4", "--resume"))
    assert resumed.step == 2
    resumed.run(progress=False)
    a, b = straight.model.state_dict(), resumed.model.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert main(["--stage", "robot-only", "--data", data["robot"], "--config", data["config"],
                 "--out", str(tmp_path / "a"), "--quiet"]) == 2  # exists: no silent overwrite
    assert json.loads((tmp_path / "b" / "checkpoints" / "last.json").read_text())["step"] == 4
    rows = list(csv.DictReader((tmp_path / "b" / "log.csv").open()))
    walls = [float(r["wall_s"]) for r in rows]
    assert [int(r["step"]) for r in rows] == [1, 2, 3, 4]  # log_every 1 in the test config
    assert walls == sorted(walls)  # the resumed command adds to the run's time, not restarts it


def test_the_cosine_schedule_decays_to_zero_resumes_bit_for_bit_and_old_runs_still_resume(data, tmp_path):
    from duet_policies.act.train import lr_factor

    cfg = ACTConfig(task="BoardTilting", **{**TINY, "warmup_steps": 2, "steps": 10, "lr_schedule": "cosine"})
    factors = [lr_factor(cfg, s) for s in range(11)]
    assert factors[:2] == [0.5, 1.0]  # the linear warm-up, as with the constant schedule
    assert factors[2] == 1.0 and factors[6] == pytest.approx(0.5) and factors[10] == pytest.approx(0.0, abs=1e-12)
    assert all(a >= b for a, b in zip(factors[1:], factors[2:]))
    assert [lr_factor(cfg.replace(lr_schedule="constant"), s) for s in range(11)] == [0.5] + [1.0] * 10
    with pytest.raises(ValueError, match="lr_schedule 'linear'"):
        cfg.replace(lr_schedule="linear")
    # In a run: the logged rate follows the cosine of its budget, and a resume lands on the same weights.
    straight = _trainer(data, tmp_path / "a", extra=("--lr-schedule", "cosine"))
    straight.run(progress=False)
    lrs = [float(r["lr"]) for r in csv.DictReader((tmp_path / "a" / "log.csv").open())]
    assert lrs[0] == pytest.approx(TINY["lr"]) and lrs[-1] < lrs[1] < lrs[0]
    half = _trainer(data, tmp_path / "b", extra=("--lr-schedule", "cosine", "--steps", "4"))
    half.save_checkpoint()  # step 0
    resumed = _trainer(data, tmp_path / "b", extra=("--lr-schedule", "cosine", "--resume"))
    resumed.run(progress=False)
    a, b = straight.model.state_dict(), resumed.model.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    with pytest.raises(ValueError, match="lr_schedule"):  # a resume must keep the run's schedule
        _trainer(data, tmp_path / "b", extra=("--steps", "6", "--resume"))
    # A run recorded before the field existed took the constant schedule, and resumes so.
    run_json = tmp_path / "a" / "run.json"
    old = json.loads(run_json.read_text())
    del old["config"]["lr_schedule"]
    run_json.write_text(json.dumps(old))
    assert _trainer(data, tmp_path / "a", extra=("--steps", "6", "--resume")).step == 4
    # The base-velocity weight from the command line, as a config file gives it.
    assert _trainer(data, tmp_path / "c", extra=("--base-velocity-l2", "10")).config.base_velocity_l2 == 10.0


def test_as_a_policy_it_acts_and_refuses_a_mismatch(data, tmp_path):
    from duet_envs.env import DuetEnv
    from duet_policies.act.policy import make_policy

    trainer = _trainer(data, tmp_path / "run", extra=("--steps", "1"))
    trainer.run(progress=False)
    run = str(tmp_path / "run")
    policy = make_policy(task="BoardTilting", path=run)
    assert policy.env_kwargs == {"obs_mode": "rgb", "image_size": 32}
    env = DuetEnv(task="BoardTilting", **policy.env_kwargs)
    obs, _ = env.reset(seed=0)
    policy.reset(env=env, seed=0)
    actions = []
    for _ in range(3):
        actions.append(policy(obs))
        obs, *_ = env.step(actions[-1])
    assert actions[0].shape == env.action_space.shape == (44,)
    # The base command is the pose head's base velocity, unnormalised.
    chunk = policy.predict_chunk()
    from duet_policies.act.processing import images_to_tensor

    norm = Normalizer(policy.stats, "robot")
    with torch.no_grad():
        out = policy.model(images_to_tensor(np.stack(policy.frames)[None], 32),
                           torch.from_numpy(norm.pose(np.stack(policy.poses)))[None])
    assert np.isfinite(chunk).all() and chunk.shape == (trainer.config.horizon, 44)
    np.testing.assert_allclose(chunk[:, 41:44], norm.unpose(out["pose"][0].numpy())[:, 54:57], rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(chunk[:, policy.joint_idx], norm.unjoints(out["joints"][0].numpy()), rtol=1e-5, atol=1e-6)
    stepping = make_policy(task="BoardTilting", path=run, n_action_steps=4)
    stepping.reset(env=env, seed=0)
    obs, _ = env.reset(seed=0)
    first = stepping(obs)
    np.testing.assert_allclose(first, stepping.predict_chunk()[0])  # the same history, the same chunk
    with pytest.raises(ValueError, match="trained for BoardTilting, not DollPassing"):
        make_policy(task="DollPassing", path=run)
    # The OOD variant (the paper's generalisation test) takes the same weights unchanged.
    ood = make_policy(task="BoardTilting-OOD", path=run)
    ood_env = DuetEnv(task="BoardTilting-OOD", **ood.env_kwargs)
    obs, _ = ood_env.reset(seed=0)
    ood.reset(env=ood_env, seed=0)
    action = ood(obs)
    assert action.shape == (44,) and np.isfinite(action).all()
    ood_env.close()
    big = DuetEnv(task="BoardTilting", obs_mode="rgb", image_size=48)
    obs, _ = big.reset(seed=0)
    policy.reset(env=big, seed=0)
    with pytest.raises(ValueError, match="trained on \\(32, 32, 3\\)"):
        policy(obs)
    with pytest.raises(CheckpointError, match="no checkpoint"):
        run_model_path(tmp_path)
    env.close()
    big.close()


def _saved_tiny(tmp_path):
    model = _tiny_model(joint_dim=41)
    stats = {"robot": {"pose_mean": np.zeros(57, np.float32), "pose_std": np.ones(57, np.float32)}}
    return save_model(tmp_path / "m.safetensors", model, stats, {"step": 1}), model, stats


def _rewrite(path, out, tensors=None, metadata=None):
    """A copy of a checkpoint with some tensors or metadata entries replaced (None deletes)."""
    from safetensors import safe_open
    from safetensors.torch import save_file

    with safe_open(str(path), framework="pt") as f:
        meta = dict(f.metadata())
        all_tensors = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118
    for k, v in (tensors or {}).items():
        all_tensors.pop(k) if v is None else all_tensors.__setitem__(k, v)
    for k, v in (metadata or {}).items():
        meta.pop(k) if v is None else meta.__setitem__(k, v)
    save_file(all_tensors, str(out), metadata=meta)
    return out


def test_a_corrupt_checkpoint_is_refused_naming_the_tensor(tmp_path):
    path, model, _ = _saved_tiny(tmp_path)
    raw = bytearray(path.read_bytes())
    header = 8 + int.from_bytes(raw[:8], "little")
    for i in range(200):  # 200 bytes flipped well inside the weights
        raw[header + 4096 + 37 * i] ^= 0xFF
    bad = tmp_path / "flipped.safetensors"
    bad.write_bytes(bytes(raw))
    with pytest.raises(CheckpointError, match=r"tensor model/\S+ does not match its stored digest"):
        load_model(bad)
    key = next(iter(model.state_dict()))
    nan = torch.full_like(model.state_dict()[key], float("nan"))
    with pytest.raises(CheckpointError, match=f"tensor model/{key} holds NaN"):
        load_model(_rewrite(path, tmp_path / "nan.safetensors", {f"model/{key}": nan}, {"digests": None}))


@pytest.mark.parametrize("case, message", [
    ("no config", "has no config"),
    ("huge config", "do not fit its stored config"),
    ("unknown field", "config or metadata is invalid"),
    ("bad stats", r"stats robot/pose_std has shape \(3,\)"),
])
def test_odd_checkpoints_give_one_clear_error(tmp_path, case, message):
    path, model, _ = _saved_tiny(tmp_path)
    config = model.config.to_dict()
    edits = {"no config": ({}, {"config": None}),
             "huge config": ({}, {"config": json.dumps({**config, "dim_feedforward": 2**34})}),
             "unknown field": ({}, {"config": json.dumps({**config, "warp": 9})}),
             "bad stats": ({"stats/robot/pose_std": torch.ones(3)}, {"digests": None})}[case]
    bad = _rewrite(path, tmp_path / "odd.safetensors", *edits)
    with pytest.raises(CheckpointError, match=message):
        load_model(bad)


def test_a_run_killed_before_its_first_checkpoint_resumes_and_last_json_stays_inside(data, tmp_path):
    from duet_policies.act.train import run_model_path

    run = tmp_path / "run"
    _trainer(data, run, extra=("--steps", "2"))  # run.json and log.csv, then a kill
    (run / "checkpoints" / ".tmp-0000001-999").mkdir(parents=True)  # a kill during a checkpoint write
    assert main(["--stage", "robot-only", "--data", data["robot"], "--config", data["config"], "--out", str(run),
                 "--steps", "2", "--quiet"]) == 2  # without --resume: refused, nothing lost
    resumed = _trainer(data, run, extra=("--steps", "2", "--resume"))
    assert resumed.step == 0 and not list((run / "checkpoints").glob(".tmp-*"))
    resumed.run(progress=False)
    assert json.loads((run / "checkpoints" / "last.json").read_text())["step"] == 2
    (run / "checkpoints" / "last.json").write_text(json.dumps({"step": 2, "dir": "../../.."}))
    with pytest.raises(CheckpointError, match="must name a checkpoint directory"):
        run_model_path(run)


def test_a_full_disk_at_a_checkpoint_is_one_error_and_leaves_no_partial_write(data, tmp_path, monkeypatch):
    import shutil as shutil_module
    from collections import namedtuple

    from duet_policies.act import train as train_module

    trainer = _trainer(data, tmp_path / "run", extra=("--steps", "2"))
    real = shutil_module.disk_usage
    monkeypatch.setattr(train_module.shutil, "disk_usage",
                        lambda p: namedtuple("usage", "total used free")(real(p).total, real(p).total, 1000))
    with pytest.raises(CheckpointError, match="needs about .* MB and 0 MB are free"):
        trainer.run(progress=False)
    assert not list((tmp_path / "run" / "checkpoints").glob(".tmp-*"))


def test_the_paper_config_without_imagenet_weights_is_an_error_unless_random_init(data, tmp_path, capsys):
    from duet_policies.act.modeling import imagenet_weights_file

    if imagenet_weights_file().is_file():
        pytest.skip("ImageNet weights are in this machine's torch hub cache")
    argv = ["--stage", "robot-only", "--data", data["few"], "--config", "paper", "--steps", "1", "--quiet"]
    assert main([*argv, "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err
    assert "ImageNet weights" in err and "--random-init" in err and not (tmp_path / "a").exists()
    trainer = _trainer(data, tmp_path / "b", source="few", extra=("--config", "paper", "--random-init"))
    assert not trainer.config.pretrained_backbone and trainer.device.type in ("cpu", "cuda")  # recorded in the run


def test_device_cuda_without_a_gpu_is_named(data, tmp_path, capsys):
    if torch.cuda.is_available():
        pytest.skip("this machine has a GPU")
    assert main(["--stage", "robot-only", "--data", data["few"], "--config", data["config"], "--steps", "1",
                 "--device", "cuda", "--out", str(tmp_path / "c"), "--quiet"]) == 2
    assert "--device cuda: torch sees no CUDA GPU" in capsys.readouterr().err


def test_the_state_track_takes_the_papers_history_and_caps_its_chunk():
    from duet_policies.act.configuration import STATE_MAX_HORIZON, paper_task_params, state_config

    for task in ("TrashCollection", "BoxOrganization", "BoardTilting", "DollPassing"):
        _, history, horizon = paper_task_params(task)
        config = state_config(task)
        assert config.history == history and config.horizon == min(horizon, STATE_MAX_HORIZON)
        assert paper_config(task).horizon == horizon  # the image track keeps the paper's
    assert state_config("DollPassing").horizon == 100 and state_config("BoardTilting").horizon == 40


def test_the_state_track_trains_fast_and_acts_on_the_state_observation(tmp_path, state_data):
    """The dual-head ACT without images: tokens from the pose history and the objects' poses,
    trained on a state-only dataset (recorded with --image-size 0), acting on obs_mode="state"."""
    from duet_envs.env import DuetEnv
    from duet_policies.act.policy import make_policy

    data = state_data
    run = tmp_path / "run"
    trainer = _trainer({"robot": str(data), "config": "state"}, run,
                       extra=("--steps", "30", "--batch-size", "16", "--checkpoint-every", "100", "--lr", "1e-3"))
    assert not trainer.config.cameras and trainer.config.object_dim == 35 and not trainer.model.backbones
    start = time.perf_counter()
    trainer.run(progress=False)
    rate = 30 * 16 / (time.perf_counter() - start)
    print(f"state track: {rate:.0f} samples/s")
    rows = list(csv.DictReader((run / "log.csv").open()))
    losses = [float(r["loss"]) for r in rows]
    assert losses[-1] < losses[0]
    # The base-velocity squared error is logged and is in the loss (the state config weighs it 1).
    assert trainer.config.base_velocity_l2 == 1.0
    assert all(float(r["loss"]) > float(r["l1_pose"]) + float(r["l1_joints"]) + float(r["l2_base"]) > 0 for r in rows)
    policy = make_policy("BoardTilting", run)
    assert policy.env_kwargs == {"obs_mode": "state"}
    env = DuetEnv(task="BoardTilting", **policy.env_kwargs)
    obs, _ = env.reset(seed=3)
    # The proprioception token reads exactly the env's joint positions, hand closures and base.
    assert trainer.config.proprio_dim == proprio_size() == sum(np.size(obs[k]) for k in PROPRIO_KEYS) == 47
    policy.reset(env=env, seed=3)
    for _ in range(5):
        action = policy(obs)
        assert action.shape == env.action_space.shape and np.isfinite(action).all()
        obs, *_ = env.step(action)
    with pytest.raises(ValueError, match="proprioception"):
        policy({k: v for k, v in obs.items() if k != "vega1_base"})
    env.close()
    # The token matters, and data without proprioception (people) takes the learned absent token.
    model = trainer.model.eval()
    pose, objects = torch.zeros(2, model.config.history, 57), torch.zeros(2, 35)
    with torch.no_grad():
        zero = model(None, pose, objects=objects, proprio=torch.zeros(2, 47))["pose"]
        moved = model(None, pose, objects=objects, proprio=torch.ones(2, 47))["pose"]
        absent = model(None, pose, objects=objects)["pose"]
    assert not torch.allclose(zero, moved) and not torch.allclose(absent, zero)
    # The pose history's base-velocity pseudo-joint (the previous base command) does not enter the
    # state track's model: it would copy its last command instead of reading the base's pose.
    assert not model.config.history_base_velocity
    commanded = pose.clone()
    commanded[..., 54:57] = 3.0
    with torch.no_grad():
        assert torch.equal(model(None, commanded, objects=objects, proprio=torch.zeros(2, 47))["pose"], zero)
    with pytest.raises(ValueError, match="proprio has shape"):
        model(None, pose, objects=objects, proprio=torch.zeros(2, 46))
    with pytest.raises(DatasetError, match="reads the egocentric images"):
        _trainer({"robot": str(data), "config": "cpu"}, tmp_path / "cpu")
    # The two stages in the state track: a stage-1 run's objects token carries into stage 2.
    source = {"robot": str(data), "config": "state"}
    stage1 = _trainer(source, tmp_path / "stage1", stage="pretrain", extra=("--steps", "2"))
    stage1.run(progress=False)
    stage2 = _trainer(source, tmp_path / "stage2", stage="finetune",
                      extra=("--steps", "2", "--init", str(tmp_path / "stage1")))
    assert stage2.config.object_dim == stage1.config.object_dim == 35
    stage2.run(progress=False)
    # Stage 1 on people (no proprioception: the absent token), stage 2 on the robot data with it.
    from duet_envs.datasets import DemoDataset
    from duet_envs.human.pipeline.dataset import write_human_dataset

    with DemoDataset(data) as ds:
        ep = ds.episode(0)
        frames = np.zeros((60, 8, 8, 3), np.uint8)
        person = {"pose": ep["obs/pose"][:60] * 1.1 + 0.01, "objects": ep["obs/objects"][:60],
                  "g1_rgb": frames, "vega1_rgb": frames}
    human = tmp_path / "human.hdf5"
    write_human_dataset(human, "BoardTilting", [person])
    people = _trainer({"human": str(human), "config": "state"}, tmp_path / "people", stage="pretrain",
                      source="human", extra=("--steps", "2", "--batch-size", "4"))
    assert "proprio_mean" not in people.stats["human"]
    people.run(progress=False)
    robots = _trainer(source, tmp_path / "robots", stage="finetune",
                      extra=("--steps", "2", "--batch-size", "4", "--init", str(tmp_path / "people")))
    assert robots.config.proprio_dim == 47 and "proprio_mean" in robots.stats["robot"]
    robots.run(progress=False)


def test_validation_scores_checkpoints_keeps_the_best_and_leaves_training_unchanged(data, tmp_path):
    from duet_policies.act.train import best_checkpoint

    plain = _trainer(data, tmp_path / "plain")
    plain.run(progress=False)
    validated = _trainer(data, tmp_path / "val", extra=("--val-every", "2", "--val-episodes", "1", "--steps", "2"))
    validated.run(progress=False)
    resumed = _trainer(data, tmp_path / "val", extra=("--val-every", "2", "--val-episodes", "1", "--steps", "4",
                                                      "--resume"))
    assert resumed.step == 2 and sorted(resumed.validated) == [2]
    summary = resumed.run(progress=False)
    a, b = plain.model.state_dict(), resumed.model.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)  # validation draws nothing from the training's RNG
    rows = list(csv.DictReader((tmp_path / "val" / "validation.csv").open()))
    assert [int(r["step"]) for r in rows] == [2, 4]
    assert all(r["episodes"] == "1" and r["seed"] == "400000" and 0 <= float(r["success_rate"]) <= 1 for r in rows)
    best = json.loads((tmp_path / "val" / "checkpoints" / "best.json").read_text())
    assert best["step"] == summary["best_step"] in (2, 4)
    chosen = best_checkpoint(tmp_path / "val")
    assert chosen.name == f"{best['step']:07d}" and (chosen / "model.safetensors").is_file()
    assert run_model_path(chosen) == chosen / "model.safetensors"  # a checkpoint directory is a policy
    assert (tmp_path / "val" / "curves.png").stat().st_size > 0
    with pytest.raises(ValueError, match="stage-1"):
        _trainer(data, tmp_path / "pre", stage="pretrain", source="human", extra=("--val-every", "2"))


def test_shuffled_pose_targets_come_from_another_episode(data, tmp_path):
    from duet_envs.datasets import DemoDataset
    from duet_envs.human.pipeline.dataset import write_human_dataset

    with DemoDataset(data["human"]) as ds:
        ep = ds.episode(0)
        frames = {cam: ds.images(0, cam, slice(0, 30)) for cam in ("g1_rgb", "vega1_rgb")}
    # Two episodes whose poses are constant and different: a window's episode shows in its values.
    episodes = [{"pose": np.full((30, 57), value), **frames} for value in (0.1, 0.9)]
    human = tmp_path / "two.hdf5"
    write_human_dataset(human, "BoardTilting", episodes)
    trainer = _trainer({"human": str(human), "config": data["config"]}, tmp_path / "run", stage="pretrain",
                       source="human", extra=("--shuffle-pose-targets",))
    with DemoDataset(human) as ds:
        for _ in range(10):
            window = trainer._shuffled_window(ds, images=True)
            seen, target = np.unique(window["pose"]), np.unique(window["action_pose"])
            assert len(seen) == 1 and len(target) == 1 and seen[0] != target[0]
    trainer.run(progress=False)
    assert json.loads((tmp_path / "run" / "run.json").read_text())["shuffle_pose_targets"] is True
    with pytest.raises(ValueError, match="stage 1 ablation|stage-1 ablation|--stage pretrain"):
        _trainer(data, tmp_path / "robot", extra=("--shuffle-pose-targets",))
    with pytest.raises(DatasetError, match="hold one"):
        _trainer(data, tmp_path / "one", stage="pretrain", source="human", extra=("--shuffle-pose-targets",))


def test_the_clock_token_reads_each_modalitys_phase_and_the_policy_gives_its_own(tmp_path, state_data):
    """--clock: the phase of the clip (t over the modality's clip length) enters as a token; the
    policy gives the steps since reset over the robot clip, as the training windows do."""
    from duet_envs.datasets import DemoDataset
    from duet_policies.act.processing import clip_steps, collate

    # The clips: Board Tilting's robots 20 s, its people 13 s (the paper's 1.5x shorter), at 10 Hz.
    assert (clip_steps("BoardTilting", "robot"), clip_steps("BoardTilting", "human")) == (200, 130)
    data = state_data
    run = tmp_path / "run"
    trainer = _trainer({"robot": str(data), "config": "state"}, run,
                       extra=("--steps", "4", "--batch-size", "4", "--checkpoint-every", "100", "--clock"))
    assert trainer.config.clock
    with DemoDataset(data) as ds:
        windows = [ds.window(0, t, trainer.config.history, trainer.config.horizon, images=False) for t in (0, 50, 199)]
        batch = collate(windows, trainer.config, trainer.normalizers["robot"])
        assert torch.equal(batch["phase"], torch.tensor([0.0, 0.25, 0.995]))
        ep = ds.episode(0)
    _, batch = _people_from(ep, tmp_path, "--clock")
    assert torch.equal(batch["phase"], torch.tensor([0.2]))  # step 26 of the people's 130
    trainer.run(progress=False)
    # The token matters, and a clock model refuses to run without its phase.
    model = trainer.model.eval()
    b = 2
    pose, objects, proprio = torch.zeros(b, model.config.history, 57), torch.zeros(b, 35), torch.zeros(b, 47)
    with torch.no_grad():
        early = model(None, pose, objects=objects, proprio=proprio, phase=torch.zeros(b))["pose"]
        late = model(None, pose, objects=objects, proprio=proprio, phase=torch.full((b,), 0.5))["pose"]
    assert not torch.allclose(early, late)
    with pytest.raises(ValueError, match="clock token"):
        model(None, pose, objects=objects, proprio=proprio)
    # A model without the clock has no such weights (the paper's inputs, the configs' default).
    assert not hasattr(_tiny_model(), "clock_proj") and hasattr(model, "clock_proj")
    # The policy's phase is its step count over the robot clip: the same observation at step 0 and
    # at step 100 gives the chunks the model gives at phases 0 and 0.5.
    policy, env, obs = _acting(run)
    policy.poses.append(np.asarray(obs["pose"], np.float32))
    policy.objects = np.asarray(obs["objects"], np.float64)
    policy.proprio = np.concatenate([np.asarray(obs[k], np.float64) for k in PROPRIO_KEYS])
    first = policy.predict_chunk()
    policy.t = 100
    later = policy.predict_chunk()
    policy.t = 0
    assert np.array_equal(policy.predict_chunk(), first) and not np.allclose(first, later)
    env.close()


def test_base_frame_objects_are_the_world_poses_seen_from_vega1s_base_in_training_and_acting(tmp_path, state_data):
    """--base-frame-objects: the objects token also reads each object's pose in Vega1's base
    frame, from the world poses and the base pose of the proprioception; people (no base pose)
    read zeros there; the policy builds the same input from the env's observation."""
    from duet_envs.datasets import DemoDataset
    from duet_envs.datasets.meta import proprio_rows, proprio_slice
    from duet_policies.act.processing import collate, objects_in_base_frame, objects_input

    # The transform on a constructed case: the base at (1, 2) heading +y (yaw pi/2); an object
    # 1 m ahead of it, turned as the base is, and one 1 m to its right, unturned.
    proprio = np.zeros(proprio_size())
    base_pose = slice(proprio_slice("vega1_base").start, proprio_slice("vega1_base").start + 3)  # x, y, yaw
    proprio[base_pose] = [1.0, 2.0, np.pi / 2]
    objects = np.array([1.0, 3.0, 0.5, np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4), 2.0, 2.0, 0.1, 1, 0, 0, 0])
    np.testing.assert_allclose(objects_in_base_frame(objects, proprio),
                               [1, 0, 0.5, 1, 0, 0, 0, 0, -1, 0.1, np.sqrt(0.5), 0, 0, -np.sqrt(0.5)], atol=1e-12)
    run = tmp_path / "run"
    trainer, cfg, norm = _state_trainer(state_data, run, "--base-frame-objects")
    assert cfg.base_frame_objects and cfg.objects_input_dim == 2 * cfg.object_dim == 70
    with DemoDataset(state_data) as ds:
        ep = ds.episode(0)
        windows = [ds.window(0, t, cfg.history, cfg.horizon, images=False) for t in (0, 120)]
        base = objects_in_base_frame(ep["obs/objects"], proprio_rows(ep))
        np.testing.assert_allclose(norm.stats["objects_base_mean"], base.mean(0), rtol=1e-5, atol=1e-6)
    batch = collate(windows, cfg, norm)["objects"].numpy()
    np.testing.assert_allclose(batch[1, 35:], norm.objects_base(base[120]), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(batch[1, :35], norm.objects(ep["obs/objects"][120]), rtol=1e-5, atol=1e-5)
    people, batch = _people_from(ep, tmp_path, "--base-frame-objects")
    batch = batch["objects"].numpy()
    assert batch.shape == (1, 70) and not batch[0, 35:].any() and batch[0, :35].any()
    people.run(progress=False)  # a stage-1 run trains on it
    trainer.run(progress=False)
    # The policy: the same input from the observation, and the chunk depends on the base frame.
    policy, env, obs = _acting(run)
    policy(obs)
    want = objects_input(policy.objects[None], policy.proprio[None], cfg, policy.normalizer)
    np.testing.assert_allclose(want[0, 35:], norm.objects_base(objects_in_base_frame(obs["objects"], policy.proprio)),
                               rtol=1e-5, atol=1e-5)
    turned = policy.proprio.copy()
    turned[base_pose] += [0.0, 0.0, 0.3]  # the same world seen from a base turned by 0.3 rad
    other = objects_input(policy.objects[None], turned[None], cfg, policy.normalizer)
    assert np.array_equal(other[0, :35], want[0, :35]) and not np.allclose(other[0, 35:], want[0, 35:])
    assert policy.predict_chunk().shape == (cfg.horizon, env.action_space.shape[0])
    env.close()


def test_g1_root_is_one_more_object_from_the_env_through_training_to_acting(tmp_path, state_data):
    """--g1-root: the env observes where G1 was placed (g1_root: x, y, yaw), the recorder stores
    it, and the objects token reads it as one more pose, in the world and in Vega1's base frame;
    people (no G1) read a constant; data recorded without it is refused in one line."""
    import h5py

    from duet_envs.datasets import DemoDataset
    from duet_envs.datasets.meta import proprio_slice
    from duet_envs.env import DuetEnv
    from duet_policies.act.processing import objects_in_base_frame, with_g1_root

    # The env: the root the task drew at reset, constant over the episode (G1 stands on its mocap).
    env = DuetEnv(task="BoardTilting", obs_mode="state")
    obs, _ = env.reset(seed=3)
    pos, rot = env.root_pose("g1")
    np.testing.assert_allclose(obs["g1_root"], [pos[0], pos[1], np.arctan2(rot[1, 0], rot[0, 0])])
    assert obs["g1_root"] in env.observation_space["g1_root"]
    later, *_ = env.step(env.action_space.sample() * 0)
    assert np.array_equal(later["g1_root"], obs["g1_root"])
    assert not np.array_equal(env.reset(seed=4)[0]["g1_root"], obs["g1_root"])  # drawn per episode
    # The pose: the yaw's quaternion, z = 0; seen from a base at the origin turned by the same yaw,
    # it faces the base's way.
    root = with_g1_root(np.zeros(7), np.array([1.0, -2.0, 0.6]))
    np.testing.assert_allclose(root[7:], [1.0, -2.0, 0.0, np.cos(0.3), 0, 0, np.sin(0.3)])
    proprio = np.zeros(proprio_size())
    proprio[proprio_slice("vega1_base").start + 2] = 0.6
    np.testing.assert_allclose(objects_in_base_frame(root, proprio)[10:], [1, 0, 0, 0], atol=1e-12)
    np.testing.assert_array_equal(with_g1_root(np.zeros((2, 7)), None)[:, 7:], [[0, 0, 0, 1, 0, 0, 0]] * 2)

    run = tmp_path / "run"
    trainer, cfg, norm = _state_trainer(state_data, run, "--base-frame-objects", "--g1-root")
    assert cfg.g1_root and cfg.object_dim == 35 and cfg.objects_input_dim == 2 * 42
    with DemoDataset(state_data) as ds:
        ep = ds.episode(0)
        window = ds.window(0, 50, cfg.history, cfg.horizon, images=False)
    assert np.array_equal(window["g1_root"], ep["obs/g1_root"][50])
    objects = with_g1_root(ep["obs/objects"][50], ep["obs/g1_root"][50])
    batch = collate([window], cfg, norm)["objects"].numpy()
    np.testing.assert_allclose(batch[0, :42], norm.objects(objects), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(batch[0, 42:], norm.objects_base(objects_in_base_frame(objects, window["proprio"])),
                               rtol=1e-5, atol=1e-5)
    people, batch = _people_from(ep, tmp_path, "--base-frame-objects", "--g1-root")
    assert batch["objects"].shape == (1, 84) and not batch["objects"][0, 35:42].any()
    trainer.run(progress=False)
    # The policy reads the env's g1_root, and refuses an observation without it.
    policy, env, obs = _acting(run)
    policy(obs)
    np.testing.assert_array_equal(policy.objects, with_g1_root(obs["objects"], obs["g1_root"]))
    with pytest.raises(ValueError, match="g1_root"):
        policy({k: v for k, v in obs.items() if k != "g1_root"})
    env.close()
    # A dataset recorded before the env observed G1's root: one line, and the file is untouched.
    old = tmp_path / "old.hdf5"
    old.write_bytes(state_data.read_bytes())
    with h5py.File(old, "a") as f:
        del f["data/demo_0/obs/g1_root"]
    before = old.read_bytes()
    with pytest.raises(DatasetError, match="obs/g1_root"):
        _trainer({"robot": str(old), "config": "state"}, tmp_path / "refused", extra=("--g1-root",))
    assert old.read_bytes() == before


def test_start_objects_are_the_first_steps_poses_with_their_own_stats(tmp_path, state_data):
    """--start-objects: the objects token also reads the objects' poses at the episode's first
    step, z-scored with the first steps' stats; the policy keeps its episode's first observation."""
    from duet_envs.datasets import DemoDataset
    from duet_policies.act.processing import objects_input

    run = tmp_path / "run"
    trainer, cfg, norm = _state_trainer(state_data, run, "--start-objects")
    assert cfg.start_objects and cfg.objects_input_dim == 2 * cfg.object_dim == 70
    with DemoDataset(state_data) as ds:
        ep = ds.episode(0)
        window = ds.window(0, 150, cfg.history, cfg.horizon, images=False)
    first = ep["obs/objects"][0]
    assert np.array_equal(window["objects_start"], first) and not np.array_equal(window["objects"], first)
    np.testing.assert_allclose(norm.stats["objects_start_mean"], first, rtol=1e-6)  # one episode: its first step
    batch = collate([window], cfg, norm)["objects"].numpy()
    np.testing.assert_allclose(batch[0, :35], norm.objects(ep["obs/objects"][150]), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(batch[0, 35:], norm.objects_start(first), rtol=1e-5, atol=1e-5)
    with pytest.raises(ValueError, match="first step"):
        objects_input(first[None], None, cfg, norm)
    trainer.run(progress=False)
    policy, env, obs = _acting(run)
    start = obs["objects"].copy()
    for _ in range(30):
        obs, *_ = env.step(policy(obs))
    policy(obs)
    assert np.array_equal(policy.objects_start, start) and not np.array_equal(policy.objects, start)
    policy.reset(env=env, seed=4)
    obs, _ = env.reset(seed=4)
    policy(obs)
    assert np.array_equal(policy.objects_start, obs["objects"])  # a new episode, a new start
    env.close()


def test_hand_objects_are_each_object_seen_from_each_hand(tmp_path, state_data):
    """--hand-objects: the env observes each hand's grasp-site frame, and the objects token reads
    each object's position in each hand's frame, z-scored and squashed; people read zeros."""
    from duet_envs.datasets import DemoDataset
    from duet_envs.env import DuetEnv
    from duet_envs.robots import ROBOTS
    from duet_policies.act.configuration import HAND_NEAR_M, N_HANDS
    from duet_envs.datasets.meta import HAND_KEYS
    from duet_policies.act.processing import objects_in_hand_frames, quat_to_matrix

    assert N_HANDS == sum(r.n_grasp for r in ROBOTS.values())
    # A hand at (1, 0, 0) turned 90 degrees about z sees an object at (1, 1, 0.5) straight ahead
    # of it (its x), 0.5 above; a second hand, unturned at the origin, sees it where it is.
    h = np.sqrt(0.5)
    hands = np.array([1.0, 0, 0, h, 0, 0, h, 0, 0, 0, 1, 0, 0, 0])
    np.testing.assert_allclose(objects_in_hand_frames(np.array([1.0, 1, 0.5, 1, 0, 0, 0]), hands),
                               [1, 0, 0.5, 1, 1, 0.5], atol=1e-12)
    env = DuetEnv(task="BoardTilting", obs_mode="state")
    obs, _ = env.reset(seed=3)
    vega = env.robots["vega1"]
    np.testing.assert_allclose(obs["vega1_hands"].reshape(2, 7)[:, :3], env.data.site_xpos[vega.grasp_sites])
    rot = obs["vega1_hands"].reshape(2, 7)[0, 3:]
    site = env.data.site_xmat[vega.grasp_sites[0]].reshape(3, 3)
    np.testing.assert_allclose(quat_to_matrix(rot), site, atol=1e-9)
    env.close()

    run = tmp_path / "run"
    trainer, cfg, norm = _state_trainer(state_data, run, "--hand-objects")
    assert cfg.hand_features == 2 * 3 * 4 * 5 and cfg.objects_input_dim == 35 + 120
    with DemoDataset(state_data) as ds:
        ep = ds.episode(0)
        window = ds.window(0, 80, cfg.history, cfg.horizon, images=False)
    frames = np.concatenate([ep[f"obs/{k}"][80] for k in HAND_KEYS])
    assert np.array_equal(window["hands"], frames)
    local = objects_in_hand_frames(ep["obs/objects"][80], frames)
    batch = collate([window], cfg, norm)["objects"].numpy()[0]
    np.testing.assert_allclose(batch[35:95], norm.objects_hand(local), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(batch[95:], np.tanh(local / HAND_NEAR_M), rtol=1e-5, atol=1e-6)
    people, batch = _people_from(ep, tmp_path, "--hand-objects")
    assert batch["objects"].shape == (1, 155) and not batch["objects"][0, 35:].any()
    trainer.run(progress=False)
    policy, env, obs = _acting(run)
    policy(obs)
    assert np.array_equal(policy.hands, np.concatenate([obs[k] for k in HAND_KEYS]))
    with pytest.raises(ValueError, match="hands"):
        policy({k: v for k, v in obs.items() if k != "vega1_hands"})
    env.close()


def test_ee_targets_are_the_commanded_hand_poses_and_ik_moves_the_arms_to_them(tmp_path, state_data):
    """--ee-targets: the joint head also predicts the hand poses the joint targets command (the
    forward kinematics of the recorded targets, root frame, as the experts' IK commanded them);
    acting, the arms are moved toward the predicted poses from the predicted joint targets."""
    from duet_envs.datasets import DemoDataset
    from duet_envs.datasets.meta import joint_block_indices
    from duet_envs.robots import ROBOTS
    from duet_envs.robots.ik import ArmIK
    from duet_policies.act.configuration import EE_FEATURES, N_HANDS
    from duet_policies.act.policy import make_policy
    from duet_policies.act.processing import commanded_hand_poses, hand_targets

    run = tmp_path / "run"
    trainer, cfg, norm = _state_trainer(state_data, run, "--ee-targets")
    assert cfg.ee_targets and cfg.ee_dim == EE_FEATURES * N_HANDS == 36
    with DemoDataset(state_data) as ds:
        ep = ds.episode(0)
        window = ds.window(0, 80, cfg.history, cfg.horizon, images=False)
    assert window["episode"] == 0
    ee = commanded_hand_poses(ep["action/joints"])
    # The features are the poses the expert's IK held when it sent those joint targets.
    g1, vega = ROBOTS["g1"], ROBOTS["vega1"]
    ik = ArmIK(vega)
    ik.reset(ep["action/joints"][80, g1.n_joints + g1.n_grasp:][:vega.n_joints])
    targets = hand_targets(ee[80])
    assert [(name, hand) for name, hand, *_ in targets] == [("g1", 0), ("g1", 1), ("vega1", 0), ("vega1", 1)]
    for hand in (0, 1):
        position, rotation = ik.hand_pose(hand)
        np.testing.assert_allclose(targets[2 + hand][2], position, atol=1e-12)
        np.testing.assert_allclose(targets[2 + hand][3], rotation, atol=1e-9)
    np.testing.assert_allclose(norm.stats["ee_mean"], ee.mean(0), rtol=1e-5, atol=1e-6)
    batch = trainer.sample("robot")
    assert batch["action_ee"].shape == (4, cfg.horizon, 36)
    trainer.run(progress=False)
    assert float(open(run / "log.csv").read().splitlines()[-1].split(",")[-1]) > 0  # l1_ee is logged

    policy, env, obs = _acting(run)
    assert policy(obs).shape == env.action_space.shape and policy.predict_chunk().shape == (cfg.horizon, 44 + 36)
    jidx = joint_block_indices(env.layout)
    row = np.concatenate([env.hold_action(), ee[80]])
    row[jidx] = ep["action/joints"][80]
    np.testing.assert_array_equal(policy._toward_hands(row)[jidx], ep["action/joints"][80])  # at the poses: as is
    arm = policy.robot_joint_idx["vega1"][np.isin(vega.joints, vega.arm_joints)]
    off = row.copy()
    off[arm] += 0.05
    moved = policy._toward_hands(off)
    reached = commanded_hand_poses(moved[jidx][None])[0]
    assert np.abs(commanded_hand_poses(off[jidx][None])[0][18:21] - ee[80][18:21]).max() > 0.01
    np.testing.assert_allclose(reached[18:21], ee[80][18:21], atol=1e-3)  # Vega1's left hand back on its pose
    torso = policy.robot_joint_idx["vega1"][~np.isin(vega.joints, vega.arm_joints)]
    np.testing.assert_array_equal(moved[torso], off[torso])  # torso and head as predicted
    plain = make_policy("BoardTilting", run, ee_correction=False)  # the joint targets as predicted
    plain.reset(env=env, seed=3)
    np.testing.assert_array_equal(plain._toward_hands(off), off[:44])
    env.close()
    # Stage 2 starts its joint head afresh, so a finetune may add the hand poses to a stage-1 run.
    people, _ = _people_from(ep, tmp_path)
    people.run(progress=False)
    tuned = _trainer({"robot": str(state_data), "config": "state"}, tmp_path / "tuned", stage="finetune",
                     extra=("--init", str(tmp_path / "people"), "--steps", "2", "--batch-size", "4", "--ee-targets"))
    assert tuned.config.ee_targets and tuned.model.joint_head[-1].out_features == 41 + 36
    with pytest.raises(ValueError, match="architecture"):  # an input the stage-1 run lacks is still refused
        _trainer({"robot": str(state_data), "config": "state"}, tmp_path / "other", stage="finetune",
                 extra=("--init", str(tmp_path / "people"), "--steps", "2", "--hand-objects"))


@pytest.fixture(scope="module")
def doll_data(tmp_path_factory):
    """One recorded Doll Passing episode without images (its hands reach a small object)."""
    from duet_envs.datasets.record import record

    path = tmp_path_factory.mktemp("doll") / "doll.hdf5"
    record("DollPassing", 1, seed=0, out=path, image_size=0, progress=False)
    return path


def test_ee_objects_take_a_near_hands_pose_from_the_objects_frame(tmp_path, doll_data):
    """--ee-objects: the labels are each commanded hand pose in each object's frame; acting, a
    hand near an object takes its pose from that object's frame where the object is now, a far
    one keeps its root-frame pose, and a closed hand holds the correction it had."""
    from duet_envs.datasets import DemoDataset
    from duet_envs.env import DuetEnv
    from duet_policies.act.configuration import EE_OBJECT_FAR_M, EE_OBJECT_NEAR_M
    from duet_policies.act.policy import EE_OBJECT_LATCH, make_policy
    from duet_policies.act.processing import ee_labels, hand_targets, root_frames

    run = tmp_path / "run"
    trainer, cfg, norm = _state_trainer(doll_data, run, "--ee-targets", "--ee-objects")
    n_objects = cfg.object_dim // 7
    assert cfg.ee_dim == 36 * (1 + n_objects)
    with DemoDataset(doll_data) as ds:
        ep, proprio = ds.episode(0), ds.proprio(0)
        labels = ee_labels(ds, 0, cfg)
    trainer.run(progress=False)
    policy = make_policy("DollPassing", run)
    env = DuetEnv(task="DollPassing", **policy.env_kwargs)
    env.reset(seed=0)
    policy.reset(env=env, seed=0)
    grasp = ep["action/joints"][:, [17, 18, 39, 40]]  # G1 left, right, Vega1 left, right
    # A step with an open hand within EE_OBJECT_FAR_M of an object, and one far from all.
    near = far = None
    for t in range(len(labels)):
        policy.raw_objects = ep["obs/objects"][t]
        policy.roots = {k: (p[0], r[0]) for k, (p, r) in root_frames(proprio[t][None], ep["obs/g1_root"][t][None]).items()}
        objects = policy.raw_objects.reshape(-1, 7)[:, :3]
        for i, (name, _, position, _) in enumerate(hand_targets(labels[t, :36])):
            root_pos, root_rot = policy.roots[name]
            d = np.linalg.norm(objects - (root_pos + root_rot @ position), axis=1).min()
            if (near is None or d < near[2]) and grasp[t, i] <= EE_OBJECT_LATCH:
                near = (t, i, d)
            if far is None and d > 0.5:
                far = (t, i, d)
    assert near[2] < EE_OBJECT_FAR_M - 0.03 and far is not None
    action = env.hold_action()
    shift = np.array([0.01, -0.01, 0.0])  # the root-frame prediction 1.4 cm off
    for t, i, _ in (near, far):
        policy.corrections = {}
        policy.raw_objects = ep["obs/objects"][t]
        policy.roots = {k: (p[0], r[0]) for k, (p, r) in root_frames(proprio[t][None], ep["obs/g1_root"][t][None]).items()}
        action[policy.grasp_idx] = grasp[t]
        exact = hand_targets(labels[t, :36])
        off = labels[t].copy()
        off[9 * i:9 * i + 3] += shift
        d = np.linalg.norm(off[36:].reshape(4, n_objects, 9)[i, :, :3], axis=1).min()  # as predicted in the objects' frames
        weight = np.clip((EE_OBJECT_FAR_M - d) / (EE_OBJECT_FAR_M - EE_OBJECT_NEAR_M), 0, 1)
        got = policy._near_objects(hand_targets(off[:36]), off[36:], action)
        np.testing.assert_allclose(got[i][2], exact[i][2] + (1 - weight) * shift, atol=1e-9)  # pulled back by weight
        np.testing.assert_allclose(got[i][3], exact[i][3], atol=1e-9)
        assert (weight > 0.3) == (t == near[0] and i == near[1])
    # Closed: the correction of the last open step is held, whatever the object's frame says now.
    t, i, _ = near
    policy.corrections = {}
    policy.raw_objects = ep["obs/objects"][t]
    policy.roots = {k: (p[0], r[0]) for k, (p, r) in root_frames(proprio[t][None], ep["obs/g1_root"][t][None]).items()}
    off = labels[t].copy()
    off[9 * i:9 * i + 3] += shift
    action[policy.grasp_idx] = 0.0
    policy._near_objects(hand_targets(off[:36]), off[36:], action)
    held = policy.corrections[i][1].copy()
    action[policy.grasp_idx] = 1.0
    moved = off.copy()
    moved[36:] += 0.05
    got = policy._near_objects(hand_targets(off[:36]), moved[36:], action)
    np.testing.assert_allclose(got[i][2], hand_targets(off[:36])[i][2] + held, atol=1e-12)
    assert np.abs(held).max() > 0.003

    # ee_object_near "surface": near is measured from each object's collision box, and a closed hand
    # takes each nearer correction, keeps it while it moves off, and lets it go when far from all.
    policy = make_policy("DollPassing", run, ee_object_near="surface")
    policy.reset(env=env, seed=0)
    policy.raw_objects = ep["obs/objects"][t]
    policy.roots = {k: (p[0], r[0]) for k, (p, r) in root_frames(proprio[t][None], ep["obs/g1_root"][t][None]).items()}
    centre, half = policy.bounds[:, 0], policy.bounds[:, 1]
    from duet_envs.tasks.contacts import body_bounds

    np.testing.assert_array_equal(policy.bounds[0], body_bounds(env.model, env.model.body("doll").id))
    targets = hand_targets(off[:36])
    relative = off[36:].reshape(4, n_objects, 9)

    def at(position):  # hand i predicted at `position` in the doll's frame, far from the stand
        r = relative.copy()
        r[i, :, :3] = 1.0
        r[i, 0, :3] = position
        return r.ravel()

    def shift_now():
        return policy._near_objects(targets, at(position), action)[i][2] - targets[i][2]

    for position, expected_weight in ((centre[0] + half[0] + [0.02, 0, 0], 1.0),   # 2 cm off its box: near
                                      (centre[0] + [0, 0, half[0][2] + 0.10], 0.5),  # 10 cm above it
                                      (centre[0] + [0.30, 0, 0], 0.0)):
        action[policy.grasp_idx] = 0.0
        shift_now()
        assert policy.corrections[i][0] == pytest.approx(expected_weight)
    action[policy.grasp_idx] = 1.0
    position = centre[0] + [0, 0, half[0][2] + 0.10]
    half_way = shift_now()  # closed far from the doll, then nearer: the nearer correction is taken
    assert policy.corrections[i][0] == pytest.approx(0.5) and np.abs(half_way).max() > 1e-3
    position = centre[0] + [0, 0, half[0][2] + 0.13]
    np.testing.assert_allclose(shift_now(), half_way, atol=1e-12)  # farther, not far: held
    position = centre[0] + [0.30, 0, 0]
    np.testing.assert_allclose(shift_now(), 0.0, atol=1e-12)  # far from every object: let go
    env.close()
