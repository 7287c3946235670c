"""The dual-head ACT (the paper's appendix "Architecture Detail"), and its checkpoints.

Inputs (normalised, see processing.py):
    images: (B, Ki, C, 3, S, S) float, the latest Ki = image_history steps (oldest first) of the
            C cameras (config.cameras order: G1, Vega1), ImageNet-normalised.
    pose:   (B, K, 57) the pose history t-K+1 .. t, z-scored per dimension.
Outputs: the chunk of H steps: pose (B, H, 57) and joint block (B, H, joint_dim), z-scored; with
    config.ee_targets also "ee" (B, H, ee_dim), the commanded hand poses, z-scored (the joint
    head's last ee_dim outputs).

Layout (ACT, as lerobot writes it, with the paper's two changes: pose-only CVAE and two heads):
- Per camera a torchvision ResNet-18 (layers 1-4, stride 32, 512 channels; the cpu config's is
  narrower, see make_backbone); one 1x1 conv mixes its
  features to D; each feature cell is a token with a fixed 2-D sinusoidal position (DETR's).
- The K x 57 pose history, flattened, projected to one token; the CVAE latent z (32) projected to
  one token; a learned embedding over these two tokens.
- A post-norm encoder (positions added to queries and keys at every layer, DETR style), a post-norm
  decoder over H learned queries with a zero content input and a final LayerNorm, then two sibling
  MLPs D -> hidden -> hidden -> d (ReLU), pose (57) and joint block.
- The training-only CVAE encoder: [CLS, pose-history token, H pose-only action tokens] with fixed
  1-D sinusoidal positions, the action padding masked, a post-norm encoder; CLS -> (mu, log var)
  of a 32-d Gaussian. At inference (eval mode) it is bypassed and z = 0.

Where the history steps and the cameras are told apart (the paper is silent; lerobot's ACT has no
history, and it tells cameras apart only by their order in the token sequence, to which attention
is blind): every image token also gets a learned embedding of its (history step, camera) pair,
added with the 2-D sinusoidal position at every layer. Without it the tokens of the G1 camera at
t-2 and of the Vega1 camera at t would be interchangeable to the encoder (the sinusoidal positions
repeat per frame), so the policy could not tell which robot saw what, nor when. The backbones are
per camera (each robot's camera has its own optics and viewpoint) and shared across the history
steps (a frame is a frame; the step embedding says when).
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

# Imported here, not lazily: torchvision.ops pulls in torch._dynamo and triton, whose native
# library segfaults when first loaded after MuJoCo has opened an EGL context (seen with
# torch 2.14 / triton 3.8); importing the model module first loads it safely.
import torchvision.models
import torchvision.ops  # noqa: F401
from torch import nn

from duet_envs.constants import BASE_VELOCITY_SLICE
from duet_envs.errors import DuetError
from duet_envs.io import atomic_path
from duet_policies.act.configuration import ACTConfig

IMAGENET_NOTE_SHOWN = False


class CheckpointError(DuetError, ValueError):
    """A checkpoint that is missing, corrupt, or does not match what loads it."""


# ---------------------------------------------------------------------------------- backbone
def imagenet_weights_file() -> Path:
    """Where torchvision keeps ResNet-18's ImageNet weights (the torch hub cache); it downloads
    them there the first time `resnet18(weights="IMAGENET1K_V1")` runs online."""
    from torchvision.models import ResNet18_Weights

    return Path(torch.hub.get_dir()) / "checkpoints" / os.path.basename(ResNet18_Weights.IMAGENET1K_V1.url)


IMAGENET_HOWTO = ("run once online: python -c \"import torchvision; torchvision.models.resnet18(weights='IMAGENET1K_V1')\" "
                  "(or copy resnet18-f37072fd.pth into the torch hub cache's checkpoints/)")


def _imagenet_resnet18(norm_layer) -> nn.Module:
    """torchvision's ResNet-18 with its ImageNet weights when they are in the torch hub cache;
    otherwise (offline, never downloaded) one clear message and random init. Never downloads:
    put resnet18-f37072fd.pth into the cache (or run torchvision once online) to use them."""
    global IMAGENET_NOTE_SHOWN
    from torchvision.models import ResNet18_Weights, resnet18

    weights = ResNet18_Weights.IMAGENET1K_V1
    cached = imagenet_weights_file()
    if cached.is_file():
        try:
            return resnet18(weights=weights, norm_layer=norm_layer)
        except Exception as err:  # noqa: BLE001 (a corrupt cache file, whatever torch raises: say so, random init)
            reason = f"cannot load {cached}: {err}"
    else:
        reason = f"not in the torch hub cache ({cached})"
    if not IMAGENET_NOTE_SHOWN:
        print(f"ACT: ImageNet weights for ResNet-18 {reason}; the backbones start from random init. "
              f"To use them, {IMAGENET_HOWTO}", file=sys.stderr)
        IMAGENET_NOTE_SHOWN = True
    return resnet18(weights=None, norm_layer=norm_layer)


def make_backbone(config: ACTConfig, pretrained: bool) -> nn.Module:
    """A ResNet-18 trunk (no pooling, no classifier): (N, 3, S, S) -> (N, 8 w, S/32, S/32), w the
    config's backbone_width. At w = 64 it is torchvision's ResNet-18 (ImageNet weights possible);
    another w keeps ResNet-18's layout (a 7 x 7 stride-2 stem, max pool, four stages of two
    torchvision BasicBlocks, widths w, 2w, 4w, 8w) with every width scaled, from random init: the
    cpu config's lighter encoder (at w = 16, 1/16 of the convolutions' multiply-adds)."""
    from torchvision.models import resnet18
    from torchvision.models.resnet import BasicBlock
    from torchvision.ops.misc import FrozenBatchNorm2d

    norm = FrozenBatchNorm2d if config.backbone_norm == "frozen" else nn.BatchNorm2d
    w = config.backbone_width
    if w == 64:
        net = _imagenet_resnet18(norm) if pretrained else resnet18(weights=None, norm_layer=norm)
        return nn.Sequential(net.conv1, net.bn1, net.relu, net.maxpool, net.layer1, net.layer2, net.layer3, net.layer4)

    def stage(cin: int, cout: int, stride: int) -> nn.Sequential:
        down = (nn.Sequential(nn.Conv2d(cin, cout, 1, stride=stride, bias=False), norm(cout))
                if stride != 1 or cin != cout else None)
        return nn.Sequential(BasicBlock(cin, cout, stride, down, norm_layer=norm), BasicBlock(cout, cout, norm_layer=norm))

    net = nn.Sequential(nn.Conv2d(3, w, 7, stride=2, padding=3, bias=False), norm(w), nn.ReLU(inplace=True),
                        nn.MaxPool2d(3, stride=2, padding=1),
                        stage(w, w, 1), stage(w, 2 * w, 2), stage(2 * w, 4 * w, 2), stage(4 * w, 8 * w, 2))
    for m in net.modules():  # torchvision's ResNet init
        if isinstance(m, nn.Conv2d):
            nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
    return net


# ---------------------------------------------------------------------------------- positions
def sinusoidal_1d(length: int, dim: int) -> torch.Tensor:
    """(length, dim) fixed sinusoidal positions (Vaswani et al.; ACT's CVAE encoder)."""
    pos = torch.arange(length, dtype=torch.float64)[:, None]
    rate = torch.pow(10000.0, -2 * (torch.arange(dim, dtype=torch.float64) // 2) / dim)
    table = pos * rate
    table[:, 0::2] = torch.sin(table[:, 0::2])
    table[:, 1::2] = torch.cos(table[:, 1::2])
    return table.float()


# The clock token's features of the clip's phase p = t / clip length: p itself and
# sin, cos(pi f p) for these frequencies (a phase step of 1/f is then a full turn of one pair).
CLOCK_FREQUENCIES = (1.0, 2.0, 4.0, 8.0, 16.0)
CLOCK_FEATURES = 1 + 2 * len(CLOCK_FREQUENCIES)


def clock_features(phase: torch.Tensor) -> torch.Tensor:
    """(B,) phases (fraction of the clip elapsed, 0 at reset) -> (B, CLOCK_FEATURES)."""
    angles = torch.pi * phase[:, None] * torch.tensor(CLOCK_FREQUENCIES, dtype=phase.dtype, device=phase.device)
    return torch.cat([phase[:, None], torch.sin(angles), torch.cos(angles)], dim=1)


def sinusoidal_2d(height: int, width: int, dim: int) -> torch.Tensor:
    """(height * width, dim) DETR's fixed 2-D sine positions (normalised to 2 pi), row-major:
    the first dim/2 channels encode the row, the rest the column."""
    half = dim // 2
    eps = 1e-6
    ys = torch.arange(1, height + 1, dtype=torch.float64) / (height + eps) * 2 * math.pi
    xs = torch.arange(1, width + 1, dtype=torch.float64) / (width + eps) * 2 * math.pi
    rate = torch.pow(10000.0, 2 * (torch.arange(half, dtype=torch.float64) // 2) / half)

    def enc(v):
        t = v[:, None] / rate
        return torch.stack([t[:, 0::2].sin(), t[:, 1::2].cos()], dim=2).flatten(1)

    py, px = enc(ys), enc(xs)
    grid = torch.cat([py[:, None, :].expand(height, width, half), px[None, :, :].expand(height, width, half)], dim=2)
    return grid.reshape(height * width, dim).float()


# ---------------------------------------------------------------------------------- layers
class EncoderLayer(nn.Module):
    """Post-norm transformer encoder layer; positions added to queries and keys (DETR)."""

    def __init__(self, dim: int, heads: int, ffn: int, dropout: float):
        super().__init__()
        self.self_attn = nn.MultiheadAttention(dim, heads, dropout=dropout, batch_first=True)
        self.linear1, self.linear2 = nn.Linear(dim, ffn), nn.Linear(ffn, dim)
        self.norm1, self.norm2 = nn.LayerNorm(dim), nn.LayerNorm(dim)
        self.drop, self.drop1, self.drop2 = nn.Dropout(dropout), nn.Dropout(dropout), nn.Dropout(dropout)

    def forward(self, x, pos=None, key_padding_mask=None):
        q = k = x if pos is None else x + pos
        x = self.norm1(x + self.drop1(self.self_attn(q, k, x, key_padding_mask=key_padding_mask, need_weights=False)[0]))
        return self.norm2(x + self.drop2(self.linear2(self.drop(F.relu(self.linear1(x))))))


class DecoderLayer(nn.Module):
    """Post-norm decoder layer: self-attention over the queries, cross-attention onto the memory, FFN."""

    def __init__(self, dim: int, heads: int, ffn: int, dropout: float):
        super().__init__()
        self.self_attn = nn.MultiheadAttention(dim, heads, dropout=dropout, batch_first=True)
        self.cross_attn = nn.MultiheadAttention(dim, heads, dropout=dropout, batch_first=True)
        self.linear1, self.linear2 = nn.Linear(dim, ffn), nn.Linear(ffn, dim)
        self.norm1, self.norm2, self.norm3 = nn.LayerNorm(dim), nn.LayerNorm(dim), nn.LayerNorm(dim)
        self.drop, self.drop1, self.drop2, self.drop3 = (nn.Dropout(dropout) for _ in range(4))

    def forward(self, x, memory, query_pos, memory_pos):
        q = k = x + query_pos
        x = self.norm1(x + self.drop1(self.self_attn(q, k, x, need_weights=False)[0]))
        x = self.norm2(x + self.drop2(self.cross_attn(x + query_pos, memory + memory_pos, memory, need_weights=False)[0]))
        return self.norm3(x + self.drop3(self.linear2(self.drop(F.relu(self.linear1(x))))))


def mlp_head(dim: int, hidden: int, out: int) -> nn.Sequential:
    """The paper's 3-layer head: dim -> hidden -> hidden -> out, ReLU between."""
    return nn.Sequential(nn.Linear(dim, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, out))


# ---------------------------------------------------------------------------------- model
class DualHeadACT(nn.Module):
    """The paper's ACT with a pose head and a joint head (see the module docstring)."""

    def __init__(self, config: ACTConfig, pretrained: bool | None = None):
        super().__init__()
        self.config = config
        c = config
        pretrained = c.pretrained_backbone if pretrained is None else pretrained
        d = c.dim_model
        n_cams = len(c.cameras)
        self.backbones = nn.ModuleList(make_backbone(c, pretrained) for _ in c.cameras)
        if n_cams:
            self.input_proj = nn.Conv2d(8 * c.backbone_width, d, kernel_size=1)
            self.view_embed = nn.Embedding(c.image_history * n_cams, d)  # (history step, camera)
        self.pose_proj = nn.Linear(c.history * c.pose_dim, d)
        self.latent_proj = nn.Linear(c.latent_dim, d)
        if c.object_dim:
            self.object_proj = nn.Linear(c.objects_input_dim, d)
        if c.proprio_dim:
            self.proprio_proj = nn.Linear(c.proprio_dim, d)
            self.proprio_absent = nn.Embedding(1, d)  # the token of data without proprioception (people)
        if c.clock:
            self.clock_proj = nn.Linear(CLOCK_FEATURES, d)
        # latent token, pose token (, objects token) (, proprioception token) (, clock token)
        self.token_pos = nn.Embedding(2 + bool(c.object_dim) + bool(c.proprio_dim) + c.clock, d)
        self.encoder = nn.ModuleList(EncoderLayer(d, c.n_heads, c.dim_feedforward, c.dropout)
                                     for _ in range(c.n_encoder_layers))
        self.decoder = nn.ModuleList(DecoderLayer(d, c.n_heads, c.dim_feedforward, c.dropout)
                                     for _ in range(c.n_decoder_layers))
        self.decoder_norm = nn.LayerNorm(d)
        self.query_pos = nn.Embedding(c.horizon, d)
        self.pose_head = mlp_head(d, c.head_hidden, c.pose_dim)
        self.joint_head = mlp_head(d, c.head_hidden, c.joint_dim + c.ee_dim)
        # The training-only CVAE encoder.
        self.vae_cls = nn.Embedding(1, d)
        self.vae_pose_proj = nn.Linear(c.history * c.pose_dim, d)
        self.vae_action_proj = nn.Linear(c.pose_dim, d)
        self.vae_encoder = nn.ModuleList(EncoderLayer(d, c.n_heads, c.dim_feedforward, c.dropout)
                                         for _ in range(c.n_vae_encoder_layers))
        self.vae_out = nn.Linear(d, 2 * c.latent_dim)
        self.register_buffer("vae_pos", sinusoidal_1d(c.horizon + 2, d), persistent=False)
        feat = math.ceil(c.image_size / 32)
        self.register_buffer("image_pos", sinusoidal_2d(feat, feat, d), persistent=False)
        for module in (self.encoder, self.decoder, self.vae_encoder):  # as ACT: Xavier on the transformers
            for p in module.parameters():
                if p.dim() > 1:
                    nn.init.xavier_uniform_(p)

    def init_joint_head(self, seed: int) -> None:
        """Re-initialise the joint head (stage 2's fresh head), reproducibly from `seed`."""
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            for layer in self.joint_head:
                if isinstance(layer, nn.Linear):
                    layer.reset_parameters()

    def backbone_parameters(self):
        return self.backbones.parameters()

    def encode_latent(self, pose: torch.Tensor, action_pose: torch.Tensor, action_mask: torch.Tensor):
        """The CVAE encoder on the pose history and the pose part of the chunk only: (mu, log var)."""
        b = pose.shape[0]
        tokens = torch.cat([self.vae_cls.weight[None].expand(b, -1, -1),
                            self.vae_pose_proj(pose.flatten(1))[:, None],
                            self.vae_action_proj(action_pose)], dim=1) + self.vae_pos[None]
        padding = torch.cat([torch.zeros(b, 2, dtype=torch.bool, device=pose.device), ~action_mask.bool()], dim=1)
        for layer in self.vae_encoder:
            tokens = layer(tokens, key_padding_mask=padding)
        stats = self.vae_out(tokens[:, 0])
        return stats[:, :self.config.latent_dim], stats[:, self.config.latent_dim:]

    def image_tokens(self, images: torch.Tensor):
        """(B, Ki, C, 3, S, S) -> tokens (B, Ki*C*cells, D) and their positions (1, same, D)."""
        b, ki, n_cams = images.shape[:3]
        tokens, positions = [], []
        for cam, backbone in enumerate(self.backbones):
            feat = self.input_proj(backbone(images[:, :, cam].flatten(0, 1)))  # (B*Ki, D, h, w)
            cells = feat.shape[2] * feat.shape[3]
            if cells != self.image_pos.shape[0]:
                raise ValueError(f"images give {feat.shape[2]}x{feat.shape[3]} feature cells, the model was built "
                                 f"for {self.config.image_size} px images")
            tokens.append(feat.flatten(2).transpose(1, 2).reshape(b, ki, cells, -1))
            view = self.view_embed.weight.view(ki, n_cams, -1)[:, cam]  # (Ki, D)
            positions.append((self.image_pos[None] + view[:, None]).expand(ki, cells, -1))
        tokens = torch.stack(tokens, dim=2).flatten(1, 3)  # (B, Ki*C*cells, D), step-major then camera
        positions = torch.stack(positions, dim=1).flatten(0, 2)[None]
        return tokens, positions

    def forward(self, images: torch.Tensor | None, pose: torch.Tensor, action_pose: torch.Tensor | None = None,
                action_mask: torch.Tensor | None = None, heads: tuple[str, ...] = ("pose", "joints"),
                z: torch.Tensor | None = None, objects: torch.Tensor | None = None,
                proprio: torch.Tensor | None = None, phase: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """The chunk. In training mode with the chunk's pose given, z is sampled from the CVAE
        (mu and log_var returned for the KL); otherwise (eval mode: inference) z = 0, or the z
        passed. `heads` names the heads to run: a human batch runs only "pose", so that no
        gradient reaches the joint head. images: None in the state track (no cameras); objects:
        (B, object_dim), the objects' poses at the current step, where the config has them
        (B, 2 object_dim) with base_frame_objects: the world poses, then those in Vega1's base frame
        (config.objects_input_dim: with g1_root, G1's root is one more object in each);
        proprio: (B, proprio_dim), the robots' proprioception at the current step, or None for data
        without it (a human batch), which takes the learned absent token; phase: (B,), the fraction
        of the clip elapsed (t / clip length), where the config has a clock token."""
        c = self.config
        b = pose.shape[0]
        if c.cameras:
            expected = (c.image_history, len(c.cameras), 3, c.image_size, c.image_size)
            if images is None or tuple(images.shape[1:]) != expected or images.shape[0] != b:
                got = None if images is None else tuple(images.shape)
                raise ValueError(f"images have shape {got}, expected (B={b}, {', '.join(map(str, expected))})")
        if tuple(pose.shape[1:]) != (c.history, c.pose_dim):
            raise ValueError(f"pose has shape {tuple(pose.shape)}, expected (B, {c.history}, {c.pose_dim})")
        if c.object_dim and (objects is None or tuple(objects.shape) != (b, c.objects_input_dim)):
            got = None if objects is None else tuple(objects.shape)
            raise ValueError(f"objects have shape {got}, expected (B={b}, {c.objects_input_dim})")
        if proprio is not None and tuple(proprio.shape) != (b, c.proprio_dim):
            raise ValueError(f"proprio has shape {tuple(proprio.shape)}, expected (B={b}, {c.proprio_dim})"
                             + ("" if c.proprio_dim else ": this model has no proprioception token"))
        if c.clock and (phase is None or tuple(phase.shape) != (b,)):
            got = None if phase is None else tuple(phase.shape)
            raise ValueError(f"phase has shape {got}, expected (B={b},): this model has a clock token")
        out: dict[str, torch.Tensor] = {}
        if z is None:
            if self.training and action_pose is not None:
                if action_mask is None:
                    action_mask = torch.ones(action_pose.shape[:2], dtype=torch.bool, device=pose.device)
                mu, log_var = self.encode_latent(pose, action_pose, action_mask)
                z = mu + torch.exp(0.5 * log_var) * torch.randn_like(mu)
                out["mu"], out["log_var"] = mu, log_var
            else:
                z = torch.zeros(b, c.latent_dim, dtype=pose.dtype, device=pose.device)
        if not c.history_base_velocity:  # the previous base command left out (ACTConfig: copycat)
            pose = pose.clone()
            pose[..., BASE_VELOCITY_SLICE] = 0.0
        state = [self.latent_proj(z)[:, None], self.pose_proj(pose.flatten(1))[:, None]]
        if c.object_dim:
            state.append(self.object_proj(objects)[:, None])
        if c.proprio_dim:
            state.append(self.proprio_proj(proprio)[:, None] if proprio is not None
                         else self.proprio_absent.weight[None].expand(b, -1, -1))
        if c.clock:
            state.append(self.clock_proj(clock_features(phase.to(pose.dtype)))[:, None])
        tokens, pos = torch.cat(state, dim=1), self.token_pos.weight[None]
        if c.cameras:
            img_tokens, img_pos = self.image_tokens(images)
            tokens, pos = torch.cat([tokens, img_tokens], dim=1), torch.cat([pos, img_pos], dim=1)
        for layer in self.encoder:
            tokens = layer(tokens, pos=pos)
        x = torch.zeros(b, c.horizon, c.dim_model, dtype=tokens.dtype, device=tokens.device)
        query_pos = self.query_pos.weight[None]
        for layer in self.decoder:
            x = layer(x, tokens, query_pos, pos)
        x = self.decoder_norm(x)
        unknown = set(heads) - {"pose", "joints"}
        if unknown:
            raise ValueError(f"unknown heads {sorted(unknown)}; expected 'pose' and/or 'joints'")
        if "pose" in heads:
            out["pose"] = self.pose_head(x)
        if "joints" in heads:
            joints = self.joint_head(x)
            out["joints"] = joints[..., :self.config.joint_dim]
            if self.config.ee_dim:
                out["ee"] = joints[..., self.config.joint_dim:]
        return out


def kl_divergence(mu: torch.Tensor, log_var: torch.Tensor) -> torch.Tensor:
    """KL(N(mu, sigma) || N(0, 1)), summed over the latent and averaged over the batch (ACT's)."""
    return (-0.5 * (1 + log_var - mu.pow(2) - log_var.exp())).sum(-1).mean()


# ---------------------------------------------------------------------------------- checkpoints
def _stats_tensors(stats: dict[str, dict[str, np.ndarray]]) -> dict[str, torch.Tensor]:
    return {f"stats/{modality}/{key}": torch.as_tensor(np.asarray(value, np.float32))
            for modality, entries in stats.items() for key, value in entries.items()}


def save_model(path: str | Path, model: DualHeadACT, stats: dict[str, dict[str, np.ndarray]],
               meta: dict[str, Any] | None = None) -> Path:
    """Weights, config, normalisation stats (and `meta`) in one safetensors file, written atomically."""
    from safetensors.torch import save_file

    path = Path(path)
    tensors = {f"model/{k}": v.detach().contiguous().cpu() for k, v in model.state_dict().items()}
    tensors.update(_stats_tensors(stats))
    metadata = {"format": "duet-act", "format_version": "1", "config": json.dumps(model.config.to_dict()),
                "meta": json.dumps(meta or {}), "digests": json.dumps({k: tensor_digest(v) for k, v in tensors.items()})}
    with atomic_path(path) as tmp:
        save_file(tensors, str(tmp), metadata=metadata)
    return path


def read_checkpoint(path: str | Path) -> tuple[ACTConfig, dict[str, torch.Tensor], dict[str, dict[str, np.ndarray]], dict]:
    """(config, model state dict, stats, meta) of a model file; CheckpointError if it is not one."""
    from safetensors import safe_open

    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    try:
        with safe_open(str(path), framework="pt") as f:
            metadata = f.metadata() or {}
            tensors = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118 (safe_open is no dict)
    except Exception as err:  # noqa: BLE001 (safetensors' own error type, OSError, ...)
        raise CheckpointError(f"{path}: not a readable safetensors file (corrupt or truncated?): {err}") from None
    if metadata.get("format") != "duet-act":
        raise CheckpointError(f"{path}: not a dual-head ACT checkpoint (format {metadata.get('format')!r})")
    try:
        config = ACTConfig.from_dict(json.loads(metadata["config"]))
        meta = json.loads(metadata.get("meta", "{}"))
        digests = json.loads(metadata["digests"]) if "digests" in metadata else None
    except KeyError:
        raise CheckpointError(f"{path}: the checkpoint has no config") from None
    except (ValueError, TypeError) as err:
        raise CheckpointError(f"{path}: its stored config or metadata is invalid: {err}") from None
    # Corruption: every tensor against the digest stored when it was written (checkpoints written
    # before digests have none), then finiteness.
    for key, tensor in tensors.items():
        if digests is not None and digests.get(key) != tensor_digest(tensor):
            raise CheckpointError(f"{path}: tensor {key} does not match its stored digest; the file is corrupt")
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
            raise CheckpointError(f"{path}: tensor {key} holds NaN or inf")
    state = {k[len("model/"):]: v for k, v in tensors.items() if k.startswith("model/")}
    # The config must describe these weights, checked on the meta device (nothing is allocated,
    # so a config with absurd sizes costs nothing).
    try:
        with torch.device("meta"):
            expected = {k: tuple(v.shape) for k, v in DualHeadACT(config, pretrained=False).state_dict().items()}
    except (ValueError, RuntimeError) as err:
        raise CheckpointError(f"{path}: its stored config does not build a model: {err}") from None
    wrong = [k for k in expected if k not in state or tuple(state[k].shape) != expected[k]]
    extra = sorted(set(state) - set(expected))
    if wrong or extra:
        first = wrong[0] if wrong else extra[0]
        got = tuple(state[first].shape) if first in state else "missing"
        raise CheckpointError(f"{path}: its weights do not fit its stored config ({len(wrong) + len(extra)} tensors; "
                              f"first {first}: {got}, the config gives {expected.get(first, 'none')})")
    stats: dict[str, dict[str, np.ndarray]] = {}
    for k, v in tensors.items():
        if k.startswith("stats/"):
            parts = k.split("/", 2)
            if len(parts) != 3:
                raise CheckpointError(f"{path}: stats tensor {k} is not named stats/<modality>/<key>")
            stats.setdefault(parts[1], {})[parts[2]] = v.numpy()
    for modality, entries in stats.items():
        for key, value in entries.items():
            dims = _stat_dims(config, key)
            if dims is not None and value.shape != (dims,):
                raise CheckpointError(f"{path}: stats {modality}/{key} has shape {value.shape}, the config gives "
                                      f"({dims},)")
    return config, state, stats, meta


def tensor_digest(tensor: torch.Tensor) -> str:
    """A tensor's content digest (sha256 of dtype, shape and bytes; 16 hex characters)."""
    import hashlib

    t = tensor.detach().contiguous().cpu()
    h = hashlib.sha256(f"{t.dtype}{tuple(t.shape)}".encode())
    h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    return h.hexdigest()[:16]


def _stat_dims(config: ACTConfig, key: str) -> int | None:
    """The length a normalisation statistic must have (None for a key not checked)."""
    if key.startswith("pose"):
        return config.pose_dim
    if key.startswith("joints"):
        return config.joint_dim
    if key.startswith("ee_"):
        return config.ee_dim
    if key.startswith("objects_hand"):
        return config.hand_features // 2
    if key.startswith("objects"):
        return config.object_dim + 7 * config.g1_root  # per frame: world, Vega1's base, the first step
    if key.startswith("proprio"):
        return config.proprio_dim
    return None


def load_model(path: str | Path) -> tuple[DualHeadACT, dict[str, dict[str, np.ndarray]], dict]:
    """The model of a checkpoint file (eval mode), its stats and meta."""
    config, state, stats, meta = read_checkpoint(path)
    model = DualHeadACT(config, pretrained=False)
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as err:
        raise CheckpointError(f"{path}: weights do not fit the config stored with them: {err}") from None
    return model.eval(), stats, meta
