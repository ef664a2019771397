"""Model configurations (docs/MODEL.md, "Configuration") and the list of tensors a configuration implies.

One registry holds every named configuration: ``paper`` (the paper's sizes), ``tiny`` (every code
path at toy widths, for fast tests) and ``compact`` (a CPU-trainable size). The JSON form of a
config is what the weights file stores in ``__metadata__["config"]``; every consumer reads it from
there.
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass

GN_GROUPS = 32  # GroupNorm groups everywhere in the denoiser (docs/MODEL.md, "Denoiser")

CONFIG_KEYS = [
    "n_points", "sa_npoint", "sa_radius", "sa_radius_part", "sa_nsample", "sa_mlps",
    "text_dim", "text_len", "xattn_dim", "text_mask", "d_x", "d_model", "time_embed_mult",
    "n_blocks", "heads", "dim_head", "ff_mult", "context_dim", "share_encoders",
]

PAPER = {
    "n_points": 2048,
    "sa_npoint": [1024, 256, 64, 16],
    "sa_radius": [0.02, 0.04, 0.06, 0.08],
    "sa_radius_part": [0.02, 0.04, 0.06, 0.08],
    "sa_nsample": [32, 32, 16, 16],
    "sa_mlps": [[32, 32, 64], [64, 64, 128], [128, 128, 256], [256, 256, 512]],
    "text_dim": 768,
    "text_len": 200,
    "xattn_dim": 128,
    "text_mask": True,
    "d_x": 61,
    "d_model": 512,
    "time_embed_mult": 2,
    "n_blocks": 4,
    "heads": 8,
    "dim_head": 64,
    "ff_mult": 2,
    "context_dim": 512,
    "share_encoders": False,
}

# d_model 128 keeps 4 channels per GroupNorm group: with 2 (d_model 64) the normalised pairs are
# ±1 and the sampler becomes chaotic (a 1e-6 change of the context moves the final grasp by 2e-2).
TINY = {
    "n_points": 256,
    "sa_npoint": [64, 32, 16, 8],
    "sa_radius": [0.03, 0.05, 0.08, 0.12],
    "sa_radius_part": [0.02, 0.04, 0.06, 0.1],
    "sa_nsample": [8, 8, 8, 4],
    "sa_mlps": [[8, 8, 16], [16, 16, 32], [32, 32, 48], [48, 48, 64]],
    "text_dim": 24,
    "text_len": 16,
    "xattn_dim": 16,
    "text_mask": True,
    "d_x": 61,
    "d_model": 128,
    "time_embed_mult": 2,
    "n_blocks": 2,
    "heads": 2,
    "dim_head": 32,
    "ff_mult": 2,
    "context_dim": 64,
    "share_encoders": False,
}

COMPACT = {
    "n_points": 1024,
    "sa_npoint": [512, 128, 32, 16],
    "sa_radius": [0.02, 0.04, 0.06, 0.08],
    "sa_radius_part": [0.015, 0.03, 0.05, 0.08],
    "sa_nsample": [32, 32, 16, 16],
    "sa_mlps": [[16, 16, 32], [32, 32, 64], [64, 64, 128], [128, 128, 256]],
    "text_dim": 384,
    "text_len": 64,
    "xattn_dim": 128,
    "text_mask": True,
    "d_x": 61,
    "d_model": 256,
    "time_embed_mult": 2,
    "n_blocks": 4,
    "heads": 4,
    "dim_head": 64,
    "ff_mult": 2,
    "context_dim": 256,
    "share_encoders": False,
}

# The paper's sizes reading a MiniLM (384-wide) bank, like the shipped one.
PAPER_MINILM = dict(PAPER, text_dim=384)

REGISTRY = {"paper": PAPER, "paper-minilm": PAPER_MINILM, "tiny": TINY, "compact": COMPACT}

SCHEDULE = {"T": 100, "beta_start": 1e-4, "beta_end": 1e-2, "kind": "linear"}


@dataclass(frozen=True)
class TensorSpec:
    """One expected tensor: its name, shape and the synthesiser's role for it.

    kind is one of: weight, bias, norm_weight, norm_bias, bn_mean, bn_var, offset, scale.
    fan_in is the weight's fan-in (in * kernel) for weight/bias, else 0.
    """

    name: str
    shape: tuple
    kind: str
    fan_in: int = 0


def get_config(name: str) -> dict:
    """A deep copy of the registered configuration ``name`` (validated)."""
    if name not in REGISTRY:
        raise KeyError(f"unknown config {name!r}; known: {sorted(REGISTRY)}")
    cfg = copy.deepcopy(REGISTRY[name])
    validate_config(cfg)
    return cfg


def validate_config(cfg: dict) -> None:
    """Raise ValueError if ``cfg`` is missing keys or is internally inconsistent."""
    missing = [k for k in CONFIG_KEYS if k not in cfg]
    if missing:
        raise ValueError(f"config is missing keys {missing}")
    n = len(cfg["sa_npoint"])
    for k in ("sa_radius", "sa_radius_part", "sa_nsample", "sa_mlps"):
        if len(cfg[k]) != n:
            raise ValueError(f"config {k} has {len(cfg[k])} layers, sa_npoint has {n}")
    if cfg["sa_npoint"][0] > cfg["n_points"]:
        raise ValueError("sa_npoint[0] exceeds n_points")
    if cfg["sa_mlps"][-1][-1] != cfg["context_dim"]:
        raise ValueError("last SA width must equal context_dim (geometry tokens join the context)")
    if cfg["d_model"] % GN_GROUPS:
        raise ValueError(f"d_model must be a multiple of {GN_GROUPS} (GroupNorm groups)")


def config_json(cfg: dict) -> str:
    """Canonical JSON of a config (keys in CONFIG_KEYS order, compact separators)."""
    return json.dumps({k: cfg[k] for k in CONFIG_KEYS}, separators=(",", ":"))


def _linear(name: str, out: int, inp: int, conv_dims: int = 0, bias: bool = True):
    shape = (out, inp) + (1,) * conv_dims
    specs = [TensorSpec(f"{name}.weight", shape, "weight", inp)]
    if bias:
        specs.append(TensorSpec(f"{name}.bias", (out,), "bias", inp))
    return specs


def _norm(name: str, c: int):
    return [TensorSpec(f"{name}.weight", (c,), "norm_weight"),
            TensorSpec(f"{name}.bias", (c,), "norm_bias")]


def encoder_specs(prefix: str, cfg: dict):
    specs = []
    c_prev = 0
    for k, widths in enumerate(cfg["sa_mlps"]):
        c_in = 3 + c_prev
        for j, c_out in enumerate(widths):
            base = f"{prefix}.sa.{k}.mlp.{j}"
            specs += _linear(f"{base}.conv", c_out, c_in, conv_dims=2, bias=False)
            specs += _norm(f"{base}.bn", c_out)
            specs += [TensorSpec(f"{base}.bn.running_mean", (c_out,), "bn_mean"),
                      TensorSpec(f"{base}.bn.running_var", (c_out,), "bn_var")]
            c_in = c_out
        c_prev = widths[-1]
    return specs


def tensor_specs(cfg: dict):
    """Every tensor of a model file for ``cfg``, in module order (docs/MODEL.md; docs/FORMATS.md,
    "Model weights")."""
    d, te = cfg["d_model"], cfg["d_model"] * cfg["time_embed_mult"]
    inner = cfg["heads"] * cfg["dim_head"]
    ff = inner * cfg["ff_mult"]
    ctx, xd, td = cfg["context_dim"], cfg["xattn_dim"], cfg["text_dim"]
    specs = encoder_specs("obj_encoder", cfg)
    if not cfg["share_encoders"]:
        specs += encoder_specs("part_encoder", cfg)
    for m in ("mlp_q", "mlp_k", "mlp_v"):
        specs += _linear(f"text_xattn.{m}.0", xd, td)
        specs += _linear(f"text_xattn.{m}.2", xd, xd)
    specs += _linear("cond_proj", ctx, xd)
    e = "eps_model"
    specs += _linear(f"{e}.time_embed.0", te, d)
    specs += _linear(f"{e}.time_embed.2", te, te)
    specs += _linear(f"{e}.in_layers.0", d, cfg["d_x"], conv_dims=1)
    for i in range(cfg["n_blocks"]):
        r = f"{e}.layers.{2 * i}"
        specs += _norm(f"{r}.in_layers.0", d)
        specs += _linear(f"{r}.in_layers.2", d, d, conv_dims=1)
        specs += _linear(f"{r}.emb_layers.1", d, te)
        specs += _norm(f"{r}.out_layers.0", d)
        specs += _linear(f"{r}.out_layers.3", d, d, conv_dims=1)
        s = f"{e}.layers.{2 * i + 1}"
        specs += _norm(f"{s}.norm", d)
        specs += _linear(f"{s}.proj_in", inner, d, conv_dims=1)
        b = f"{s}.transformer_blocks.0"
        for a, kv in (("attn1", inner), ("attn2", ctx)):
            specs += _linear(f"{b}.{a}.to_q", inner, inner, bias=False)
            specs += _linear(f"{b}.{a}.to_k", inner, kv, bias=False)
            specs += _linear(f"{b}.{a}.to_v", inner, kv, bias=False)
            specs += _linear(f"{b}.{a}.to_out.0", inner, inner)
        specs += _linear(f"{b}.ff.net.0.proj", 2 * ff, inner)
        specs += _linear(f"{b}.ff.net.2", inner, ff)
        for nrm in ("norm1", "norm2", "norm3"):
            specs += _norm(f"{b}.{nrm}", inner)
        specs += _linear(f"{s}.proj_out", d, inner, conv_dims=1)
    specs += _norm(f"{e}.out_layers.0", d)
    specs += _linear(f"{e}.out_layers.2", cfg["d_x"], d, conv_dims=1)
    specs += [TensorSpec("normalizer.offset", (cfg["d_x"],), "offset"),
              TensorSpec("normalizer.scale", (cfg["d_x"],), "scale")]
    return specs


def param_count(cfg: dict) -> int:
    """Learned parameters (BatchNorm running statistics excluded)."""
    return sum(math.prod(s.shape) for s in tensor_specs(cfg)
               if s.kind not in ("bn_mean", "bn_var", "offset", "scale"))
