"""PyTorch reference of the PartDexTOG network (docs/MODEL.md).

The module tree mirrors the tensor names of the weights file (docs/FORMATS.md, "Model weights"):
``obj_encoder``, ``part_encoder``, ``text_xattn``, ``cond_proj``, ``eps_model`` and ``normalizer``.
Written the way public diffusion code is written (plain eager modules, the denoiser recomputes the
context's cross-attention keys/values at every call); it is the ground truth, not the fast path.

Shapes: B batch, N points, M context tokens, L text_len. Lengths in metres.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from .config import GN_GROUPS, validate_config

# ---------------------------------------------------------------------------------------------
# Point operations (index computations in numpy f32, exactly as docs/MODEL.md, "Point encoders",
# states them)


def sq_dist(points: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Squared distances ``(dx² + dy²) + dz²`` in f32 from ``c`` [..., 3] to ``points`` [N, 3]."""
    d = points.astype(np.float32) - c.astype(np.float32)[..., None, :]
    return (d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]) + d[..., 2] * d[..., 2]


def fps(xyz: np.ndarray, m: int) -> np.ndarray:
    """Farthest point sampling of ``m`` indices from ``xyz`` [B, N, 3] (f32) -> int64 [B, m].

    Starts at index 0; running minimum squared distance initialised to 1e10; argmax with the
    first index on ties; no origin skip.
    """
    xyz = np.asarray(xyz, dtype=np.float32)
    b, n, _ = xyz.shape
    idx = np.zeros((b, m), dtype=np.int64)
    dist = np.full((b, n), np.float32(1e10), dtype=np.float32)
    rows = np.arange(b)
    last = np.zeros(b, dtype=np.int64)
    for j in range(1, m):
        p = xyz[rows, last]  # [B, 3]
        d = xyz - p[:, None, :]
        d2 = (d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]) + d[..., 2] * d[..., 2]
        np.minimum(dist, d2, out=dist)
        last = np.argmax(dist, axis=1)
        idx[:, j] = last
    return idx


def ball_query(xyz: np.ndarray, centres: np.ndarray, radius: float, nsample: int) -> np.ndarray:
    """First ``nsample`` point indices (by index) with squared distance < r·r (f32, strict).

    xyz [B, N, 3], centres [B, m, 3] -> int64 [B, m, nsample]; unfilled slots repeat the first
    hit; a centre with no hit gets index 0 everywhere.
    """
    xyz = np.asarray(xyz, dtype=np.float32)
    centres = np.asarray(centres, dtype=np.float32)
    r2 = np.float32(radius) * np.float32(radius)
    b, m, _ = centres.shape
    out = np.zeros((b, m, nsample), dtype=np.int64)
    for bi in range(b):
        d = xyz[bi][None, :, :] - centres[bi][:, None, :]  # [m, N, 3]
        d2 = (d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]) + d[..., 2] * d[..., 2]
        inside = d2 < r2
        for j in range(m):
            hits = np.flatnonzero(inside[j])[:nsample]
            if hits.size:
                out[bi, j, :] = hits[0]
                out[bi, j, : hits.size] = hits
    return out


# ---------------------------------------------------------------------------------------------
# Point encoders (PointNet++ SSG)


class ConvBN(nn.Module):
    """1×1 Conv2d (no bias) → BatchNorm2d(eps 1e-5) → ReLU."""

    def __init__(self, c_in: int, c_out: int):
        super().__init__()
        self.conv = nn.Conv2d(c_in, c_out, 1, bias=False)
        self.bn = nn.BatchNorm2d(c_out, eps=1e-5)

    def forward(self, x):
        return F.relu(self.bn(self.conv(x)))


class SetAbstraction(nn.Module):
    """One SA layer: FPS → ball query → group [rel xyz, feats] → shared MLP → max."""

    def __init__(self, npoint: int, nsample: int, c_prev: int, widths):
        super().__init__()
        self.npoint, self.nsample = npoint, nsample
        layers, c_in = [], 3 + c_prev
        for w in widths:
            layers.append(ConvBN(c_in, w))
            c_in = w
        self.mlp = nn.ModuleList(layers)

    def forward(self, xyz: torch.Tensor, feats, radius: float):
        """xyz [B, N, 3], feats [B, N, C] or None -> (new_xyz [B, m, 3], new_feats [B, m, C'])."""
        xyz_np = xyz.detach().cpu().numpy()
        fidx = torch.from_numpy(fps(xyz_np, self.npoint))
        rows = torch.arange(xyz.shape[0])[:, None]
        new_xyz = xyz[rows, fidx]  # [B, m, 3]
        gidx = torch.from_numpy(ball_query(xyz_np, new_xyz.detach().cpu().numpy(), radius,
                                           self.nsample))
        r3 = rows[:, :, None]
        grouped = xyz[r3, gidx] - new_xyz[:, :, None, :]  # [B, m, s, 3]
        if feats is not None:
            grouped = torch.cat([grouped, feats[r3, gidx]], dim=-1)
        h = grouped.permute(0, 3, 1, 2)  # [B, C, m, s]
        for layer in self.mlp:
            h = layer(h)
        return new_xyz, h.max(dim=-1).values.permute(0, 2, 1).contiguous()


class PointNet2Encoder(nn.Module):
    """Four (or len(sa_npoint)) SA layers; output: the last layer's tokens [B, npoint_last, C]."""

    def __init__(self, cfg: dict):
        super().__init__()
        layers, c_prev = [], 0
        for npoint, ns, widths in zip(cfg["sa_npoint"], cfg["sa_nsample"], cfg["sa_mlps"]):
            layers.append(SetAbstraction(npoint, ns, c_prev, widths))
            c_prev = widths[-1]
        self.sa = nn.ModuleList(layers)

    def forward(self, xyz: torch.Tensor, radii, return_all: bool = False):
        feats, outs = None, []
        for layer, r in zip(self.sa, radii):
            xyz, feats = layer(xyz, feats, r)
            outs.append((xyz, feats))
        return outs if return_all else feats


# ---------------------------------------------------------------------------------------------
# Category–part text cross-attention


def _mlp(c_in: int, c: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(c_in, c), nn.ReLU(), nn.Linear(c, c))


class TextCrossAttention(nn.Module):
    """Single-head attention of category tokens (queries) over part tokens (keys/values)."""

    def __init__(self, text_dim: int, dim: int):
        super().__init__()
        self.dim = dim
        self.mlp_q, self.mlp_k, self.mlp_v = _mlp(text_dim, dim), _mlp(text_dim, dim), _mlp(text_dim, dim)

    def forward(self, f_cat, f_part, part_valid=None):
        """f_cat, f_part [B, L, T_d]; part_valid [B, L] bool (keys kept) -> [B, L, dim]."""
        q, k, v = self.mlp_q(f_cat), self.mlp_k(f_part), self.mlp_v(f_part)
        sim = q @ k.transpose(1, 2) / math.sqrt(self.dim)
        if part_valid is not None:
            sim = sim.masked_fill(~part_valid[:, None, :], float("-inf"))
        return sim.softmax(dim=-1) @ v


# ---------------------------------------------------------------------------------------------
# Denoiser (Scene-Diffuser-style flat stack)


def timestep_embedding(t: torch.Tensor, dim: int, max_period: float = 10000.0) -> torch.Tensor:
    """Sinusoid of integer steps t [B] -> [B, dim], cosines first (f32)."""
    half = dim // 2
    freqs = torch.exp(-math.log(max_period) * torch.arange(half, dtype=torch.float32) / half)
    args = t.to(torch.float32)[:, None] * freqs[None]
    emb = torch.cat([torch.cos(args), torch.sin(args)], dim=-1)
    if dim % 2:
        emb = torch.cat([emb, torch.zeros_like(emb[:, :1])], dim=-1)
    return emb


class ResBlock(nn.Module):
    def __init__(self, c: int, emb: int):
        super().__init__()
        self.in_layers = nn.Sequential(nn.GroupNorm(GN_GROUPS, c, eps=1e-5), nn.SiLU(), nn.Conv1d(c, c, 1))
        self.emb_layers = nn.Sequential(nn.SiLU(), nn.Linear(emb, c))
        self.out_layers = nn.Sequential(nn.GroupNorm(GN_GROUPS, c, eps=1e-5), nn.SiLU(),
                                        nn.Dropout(0.0), nn.Conv1d(c, c, 1))

    def forward(self, x, emb):
        h = self.in_layers(x) + self.emb_layers(emb)[:, :, None]
        return x + self.out_layers(h)


class CrossAttention(nn.Module):
    def __init__(self, query_dim: int, context_dim: int, heads: int, dim_head: int):
        super().__init__()
        inner = heads * dim_head
        self.heads, self.scale = heads, dim_head ** -0.5
        self.to_q = nn.Linear(query_dim, inner, bias=False)
        self.to_k = nn.Linear(context_dim, inner, bias=False)
        self.to_v = nn.Linear(context_dim, inner, bias=False)
        self.to_out = nn.Sequential(nn.Linear(inner, query_dim), nn.Dropout(0.1))

    def forward(self, x, context=None, mask=None, context_group: int = 1):
        """x [B, n, q], context [B, M, c], mask [B, M] bool (keys kept).

        ``context_group`` g > 1 (training's shortcut): context [B/g, M, c] and mask [B/g, M] are
        shared by consecutive groups of g rows of x; keys and values are projected once per group
        and then repeated — the same function as repeating the context g times first.
        """
        context = x if context is None else context
        b, n, _ = x.shape
        h = self.heads

        def split(t):  # head-major channels: c = h·dim_head + j
            return t.reshape(t.shape[0], t.shape[1], h, -1).permute(0, 2, 1, 3)

        q, k, v = split(self.to_q(x)), split(self.to_k(context)), split(self.to_v(context))
        if context_group != 1:
            k, v = k.repeat_interleave(context_group, dim=0), v.repeat_interleave(context_group, dim=0)
            mask = None if mask is None else mask.repeat_interleave(context_group, dim=0)
        sim = (q @ k.transpose(-1, -2)) * self.scale
        if mask is not None:
            sim = sim.masked_fill(~mask[:, None, None, :], float("-inf"))
        out = sim.softmax(dim=-1) @ v
        return self.to_out(out.permute(0, 2, 1, 3).reshape(b, n, -1))


class GEGLU(nn.Module):
    def __init__(self, dim_in: int, dim_out: int):
        super().__init__()
        self.proj = nn.Linear(dim_in, dim_out * 2)

    def forward(self, x):
        value, gate = self.proj(x).chunk(2, dim=-1)
        return value * F.gelu(gate)


class FeedForward(nn.Module):
    def __init__(self, dim: int, mult: int):
        super().__init__()
        inner = dim * mult
        self.net = nn.Sequential(GEGLU(dim, inner), nn.Dropout(0.1), nn.Linear(inner, dim))

    def forward(self, x):
        return self.net(x)


class BasicTransformerBlock(nn.Module):
    def __init__(self, dim: int, heads: int, dim_head: int, context_dim: int, ff_mult: int):
        super().__init__()
        self.attn1 = CrossAttention(dim, dim, heads, dim_head)
        self.ff = FeedForward(dim, ff_mult)
        self.attn2 = CrossAttention(dim, context_dim, heads, dim_head)
        self.norm1, self.norm2, self.norm3 = nn.LayerNorm(dim), nn.LayerNorm(dim), nn.LayerNorm(dim)

    def forward(self, z, context, mask=None, context_group: int = 1):
        z = z + self.attn1(self.norm1(z))
        z = z + self.attn2(self.norm2(z), context, mask, context_group)
        return z + self.ff(self.norm3(z))


class SpatialTransformer(nn.Module):
    def __init__(self, c: int, heads: int, dim_head: int, context_dim: int, ff_mult: int):
        super().__init__()
        inner = heads * dim_head
        self.norm = nn.GroupNorm(GN_GROUPS, c, eps=1e-6)
        self.proj_in = nn.Conv1d(c, inner, 1)
        self.transformer_blocks = nn.ModuleList(
            [BasicTransformerBlock(inner, heads, dim_head, context_dim, ff_mult)])
        self.proj_out = nn.Conv1d(inner, c, 1)

    def forward(self, x, context, mask=None, context_group: int = 1):
        h = self.proj_in(self.norm(x)).permute(0, 2, 1)  # [B, L, inner]
        for blk in self.transformer_blocks:
            h = blk(h, context, mask, context_group)
        return x + self.proj_out(h.permute(0, 2, 1))


class EpsModel(nn.Module):
    """ε-prediction network: one grasp token through n_blocks × [ResBlock, SpatialTransformer]."""

    def __init__(self, cfg: dict):
        super().__init__()
        d, te = cfg["d_model"], cfg["d_model"] * cfg["time_embed_mult"]
        self.d_model = d
        self.time_embed = nn.Sequential(nn.Linear(d, te), nn.SiLU(), nn.Linear(te, te))
        self.in_layers = nn.Sequential(nn.Conv1d(cfg["d_x"], d, 1))
        layers = []
        for _ in range(cfg["n_blocks"]):
            layers.append(ResBlock(d, te))
            layers.append(SpatialTransformer(d, cfg["heads"], cfg["dim_head"], cfg["context_dim"],
                                             cfg["ff_mult"]))
        self.layers = nn.ModuleList(layers)
        self.out_layers = nn.Sequential(nn.GroupNorm(GN_GROUPS, d, eps=1e-5), nn.SiLU(),
                                        nn.Conv1d(d, cfg["d_x"], 1))

    def forward(self, x, t, context, mask=None, context_group: int = 1):
        """x [B, d_x] (normalised grasp), t [B] int, context [B, M, C], mask [B, M] -> ε̂ [B, d_x].

        ``context_group`` g > 1: context [B/g, M, C] and mask [B/g, M] serve consecutive groups of
        g rows of x (see ``CrossAttention.forward``); the result equals the repeated context's.
        """
        emb = self.time_embed(timestep_embedding(t, self.d_model))
        h = self.in_layers(x[:, :, None])
        for i, layer in enumerate(self.layers):
            h = layer(h, emb) if i % 2 == 0 else layer(h, context, mask, context_group)
        return self.out_layers(h)[:, :, 0]


class Normalizer(nn.Module):
    """g = g_norm · scale + offset (per dimension, 61 each)."""

    def __init__(self, d_x: int):
        super().__init__()
        self.register_buffer("offset", torch.zeros(d_x))
        self.register_buffer("scale", torch.ones(d_x))

    def normalize(self, g):
        return (g - self.offset) / self.scale

    def denormalize(self, g_norm):
        return g_norm * self.scale + self.offset


class PartDexTOG(nn.Module):
    """The whole network; see ``partdex_ref.pipeline`` for a request end to end."""

    def __init__(self, cfg: dict):
        super().__init__()
        validate_config(cfg)
        self.cfg = cfg
        self.obj_encoder = PointNet2Encoder(cfg)
        self.part_encoder = None if cfg["share_encoders"] else PointNet2Encoder(cfg)
        self.text_xattn = TextCrossAttention(cfg["text_dim"], cfg["xattn_dim"])
        self.cond_proj = nn.Linear(cfg["xattn_dim"], cfg["context_dim"])
        self.eps_model = EpsModel(cfg)
        self.normalizer = Normalizer(cfg["d_x"])

    def encode_object(self, xyz, return_all=False):
        return self.obj_encoder(xyz, self.cfg["sa_radius"], return_all)

    def encode_part(self, xyz, return_all=False):
        enc = self.obj_encoder if self.part_encoder is None else self.part_encoder
        return enc(xyz, self.cfg["sa_radius_part"], return_all)

    def condition(self, obj_geo, part_geo, f_cat, f_part, cat_valid, part_valid):
        """Context [B, 32 + L, C] and its key mask [B, 32 + L] (docs/MODEL.md, "Condition").

        f_cat, f_part are padded to text_len with zero rows; *_valid mark real tokens.
        """
        use_mask = self.cfg["text_mask"]
        f_cp = self.text_xattn(f_cat, f_part, part_valid if use_mask else None)
        ctx = torch.cat([obj_geo, part_geo, self.cond_proj(f_cp)], dim=1)
        geo_valid = torch.ones(ctx.shape[0], obj_geo.shape[1] + part_geo.shape[1], dtype=torch.bool)
        if use_mask:
            mask = torch.cat([geo_valid, cat_valid], dim=1)
        else:
            mask = torch.ones(ctx.shape[:2], dtype=torch.bool)
        return ctx, mask, f_cp


def pad_tokens(f: np.ndarray, text_len: int):
    """Pad/truncate token features [T, T_d] to [text_len, T_d] with zero rows; (padded, valid)."""
    f = np.asarray(f, dtype=np.float32)
    t = min(f.shape[0], text_len)
    out = np.zeros((text_len, f.shape[1]), dtype=np.float32)
    out[:t] = f[:t]
    valid = np.zeros(text_len, dtype=bool)
    valid[:t] = True
    return out, valid


def load_weights(model: PartDexTOG, tensors: dict) -> None:
    """Load name -> numpy/tensor arrays into ``model`` (strict; BN num_batches_tracked ignored)."""
    sd = {k: torch.as_tensor(np.asarray(v, dtype=np.float32)) for k, v in tensors.items()}
    missing, unexpected = model.load_state_dict(sd, strict=False)
    missing = [m for m in missing if not m.endswith("num_batches_tracked")]
    if missing or unexpected:
        raise ValueError(f"weights do not match the model: missing {missing}, unexpected {unexpected}")
