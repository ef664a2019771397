"""The PyTorch baselines of docs/PERFORMANCE.md, on the same request as `partdex-infer bench`.

  (a) `reference`: the reference as written, like public diffusion code — eager modules, numpy
      FPS/ball query, the condition computed once per request but the cross-attention keys and
      values of the context recomputed inside every denoiser step.
  (b) `best`: PyTorch at its best for this model — inference_mode, all threads, context k/v
      cached once per request, attn1 collapsed (exact for one token), the time-embedding path
      tabulated, torch-vectorised FPS; optionally torch.compile of the step (`--compile`).

Same weights (synthesised `paper-minilm`, seed 0), bank, object, seeds and sweep as the Rust
bench. Prints a markdown table (or JSON with --json) of p50/p90/p99/max per stage.

  tools/.venv/bin/python tools/bench_torch.py --mode best --sweep 5x1 --reps 5
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch
import torch.nn.functional as F

from partdex_ref import rng
from partdex_ref.config import SCHEDULE, get_config
from partdex_ref.diffusion import Schedule
from partdex_ref.hand import HandModel
from partdex_ref.io import read_bank, read_hand
from partdex_ref.model import PartDexTOG, load_weights, pad_tokens, timestep_embedding
from partdex_ref.pipeline import part_points, resample
from partdex_ref.select import consistency, min_distances
from partdex_ref.synth import synthesize

from .make_objects import read_ply
from .paths import ROOT


def ball_query_torch(xyz, centres, radius, nsample):
    """Vectorised ball query with the reference's semantics (first hits by index, strict <)."""
    xyz, centres = torch.as_tensor(xyz), torch.as_tensor(centres)
    d = centres[:, :, None, :] - xyz[:, None, :, :]
    d2 = (d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]) + d[..., 2] * d[..., 2]
    n = xyz.shape[1]
    r2 = torch.tensor(radius, dtype=torch.float32) ** 2
    idx = torch.where(d2 < r2, torch.arange(n), torch.full_like(d2, n, dtype=torch.long))
    idx = idx.sort(dim=-1).values[..., :nsample]
    first = idx[..., :1]
    idx = torch.where(idx == n, first, idx)
    return torch.where(idx == n, torch.zeros_like(idx), idx).numpy()


def ball_query_topk(xyz, centres, radius, nsample, chunk=64):
    """The reference's ball query (first ``nsample`` hits by index, strict <, unfilled slots
    repeat the first hit, index 0 when none) vectorised: squared distances per coordinate with
    in-place products, a chunk of centres at a time (the temporaries stay in cache), and the
    first hits found by ``topk`` of the hit indices instead of a sort. Same arithmetic for d²
    as the reference, (dx² + dy²) + dz², so the same hits. Measured for 5 × 1024 centres of 2048
    points: the first vectorised form (whole [B, m, N, 3] difference, full sort) 340 ms, this 87 ms."""
    xyz, centres = torch.as_tensor(xyz), torch.as_tensor(centres)
    n = xyz.shape[1]
    r2 = torch.tensor(radius, dtype=torch.float32) ** 2
    ar = torch.arange(n, dtype=torch.int32)
    coords = [xyz[:, None, :, k] for k in range(3)]
    outs = []
    for c0 in range(0, centres.shape[1], chunk):
        c = centres[:, c0:c0 + chunk]
        d2 = c[:, :, None, 0] - coords[0]
        d2.mul_(d2)
        dy = c[:, :, None, 1] - coords[1]
        d2.add_(dy.mul_(dy))
        dz = c[:, :, None, 2] - coords[2]
        d2.add_(dz.mul_(dz))
        idx = torch.where(d2 < r2, ar, n)
        if nsample > n:  # more slots than points: the extra slots are misses
            idx = torch.cat([idx, torch.full((*idx.shape[:2], nsample - n), n, dtype=idx.dtype)], -1)
        outs.append(torch.topk(idx, nsample, dim=-1, largest=False, sorted=True).values)
    idx = torch.cat(outs, 1).long()
    first = idx[..., :1]
    idx = torch.where(idx == n, first, idx)
    return torch.where(idx == n, torch.zeros_like(idx), idx)


def fps_fast(xyz, m):
    """The reference's farthest point sampling (start 0, running minimum from 1e10, first index
    on ties) with the coordinates split once and every per-step array written in place: the
    same arithmetic, (dx² + dy²) + dz², so the same indices. 5 × 2048 points → 1024: reference
    loop 223 ms, this 60 ms (a torch loop was slower than either)."""
    xyz = np.asarray(xyz, dtype=np.float32)
    b, n, _ = xyz.shape
    X, Y, Z = (np.ascontiguousarray(xyz[..., k]) for k in range(3))
    idx = np.zeros((b, m), dtype=np.int64)
    dist = np.full((b, n), np.float32(1e10), dtype=np.float32)
    rows = np.arange(b)
    last = np.zeros(b, dtype=np.int64)
    dx, dy, dz = (np.empty((b, n), np.float32) for _ in range(3))
    for j in range(1, m):
        np.subtract(X, X[rows, last][:, None], out=dx)
        np.multiply(dx, dx, out=dx)
        np.subtract(Y, Y[rows, last][:, None], out=dy)
        np.multiply(dy, dy, out=dy)
        np.subtract(Z, Z[rows, last][:, None], out=dz)
        np.multiply(dz, dz, out=dz)
        np.add(dx, dy, out=dx)
        np.add(dx, dz, out=dx)
        np.minimum(dist, dx, out=dist)
        last = dist.argmax(axis=1)
        idx[:, j] = last
    return idx


class FastEncoder:
    """A PointNet++ encoder at its best in PyTorch: BatchNorm folded into each 1×1 convolution
    (exact in eval mode up to rounding), channels-last ``F.linear`` on the grouped points instead
    of NCHW ``Conv2d``, the chunked ``topk`` ball query and the in-place numpy FPS (a batched
    torch loop was slower); every cloud of a request that shares the encoder runs as one batch."""

    def __init__(self, enc):
        self.layers = []
        for sa in enc.sa:
            mlp = []
            for cb in sa.mlp:
                bn = cb.bn
                scale = bn.weight / torch.sqrt(bn.running_var + bn.eps)
                w = cb.conv.weight[:, :, 0, 0] * scale[:, None]
                b = bn.bias - bn.running_mean * scale
                mlp.append((w.contiguous(), b.contiguous()))
            self.layers.append((sa.npoint, sa.nsample, mlp))
        self.mlp = _shared_mlp

    def compile(self):
        """torch.compile the shared MLPs (fuses bias, ReLU and the max: SA1 110 → 91 ms here)."""
        self.mlp = torch.compile(_shared_mlp, dynamic=False)

    def __call__(self, xyz, radii):
        feats = None
        for (npoint, nsample, mlp), r in zip(self.layers, radii):
            fidx = torch.from_numpy(fps_fast(xyz.numpy(), npoint))
            rows = torch.arange(xyz.shape[0])[:, None]
            new_xyz = xyz[rows, fidx]
            gidx = ball_query_topk(xyz, new_xyz, r, nsample)
            r3 = rows[:, :, None]
            h = xyz[r3, gidx] - new_xyz[:, :, None, :]  # [B, m, s, 3]
            if feats is not None:
                h = torch.cat([h, feats[r3, gidx]], dim=-1)
            feats = self.mlp(h, mlp)
            xyz = new_xyz
        return feats


def _shared_mlp(h, mlp):
    """One SA layer's shared MLP on grouped points [B, m, s, C] and the max over s."""
    for w, b in mlp:
        h = F.relu(F.linear(h, w, b))
    return h.amax(dim=2)


def lin(conv):
    """A 1×1 Conv1d as (weight [out, in], bias) for F.linear."""
    return conv.weight[:, :, 0], conv.bias


class FastEps:
    """eps_model with cached context k/v, collapsed attn1 and a time table (exact shortcuts)."""

    def __init__(self, eps, T):
        self.eps = eps
        with torch.inference_mode():
            te = eps.time_embed(timestep_embedding(torch.arange(T), eps.d_model))
            self.emb = [eps.layers[2 * i].emb_layers(te) for i in range(len(eps.layers) // 2)]  # [T, d] each
            self.attn1 = []
            for i in range(len(eps.layers) // 2):
                a = eps.layers[2 * i + 1].transformer_blocks[0].attn1
                w = a.to_out[0].weight @ a.to_v.weight
                self.attn1.append((w, a.to_out[0].bias))

    def cache(self, context, mask):
        self.kv = []
        for i in range(len(self.eps.layers) // 2):
            a2 = self.eps.layers[2 * i + 1].transformer_blocks[0].attn2
            b, m, _ = context.shape
            h = a2.heads
            k = a2.to_k(context).reshape(b, m, h, -1).permute(0, 2, 1, 3)
            v = a2.to_v(context).reshape(b, m, h, -1).permute(0, 2, 1, 3)
            self.kv.append((k, v))
        self.mask = mask[:, None, None, :]

    def __call__(self, x, t):
        e = self.eps
        h = F.linear(x, *lin(e.in_layers[0]))
        for i in range(len(e.layers) // 2):
            r = e.layers[2 * i]
            g1, c1, g2, c2 = r.in_layers[0], r.in_layers[2], r.out_layers[0], r.out_layers[3]
            hh = F.linear(F.silu(F.group_norm(h, 32, g1.weight, g1.bias, g1.eps)), *lin(c1)) + self.emb[i][t]
            h = h + F.linear(F.silu(F.group_norm(hh, 32, g2.weight, g2.bias, g2.eps)), *lin(c2))
            s = e.layers[2 * i + 1]
            blk = s.transformer_blocks[0]
            z = F.linear(F.group_norm(h, 32, s.norm.weight, s.norm.bias, s.norm.eps), *lin(s.proj_in))
            w, b = self.attn1[i]
            z = z + F.linear(blk.norm1(z), w, b)
            a2 = blk.attn2
            q = a2.to_q(blk.norm2(z)).reshape(z.shape[0], 1, a2.heads, -1).permute(0, 2, 1, 3)
            k, v = self.kv[i]
            o = F.scaled_dot_product_attention(q, k, v, attn_mask=self.mask)
            z = z + a2.to_out[0](o.permute(0, 2, 1, 3).reshape(z.shape[0], -1))
            z = z + blk.ff(blk.norm3(z))
            h = h + F.linear(z, *lin(s.proj_out))
        g = e.out_layers[0]
        return F.linear(F.silu(F.group_norm(h, 32, g.weight, g.bias, g.eps)), *lin(e.out_layers[2]))


def run(model, sched, hand, bank, obj, parts, samples, seed, mode, step_fn=None):
    cfg = model.cfg
    pts, mask, cat, labels = obj
    t = {}
    t0 = time.perf_counter()
    keep = (1 << parts) - 1
    mask = mask & keep
    obj_sel, obj_xyz = resample(pts, np.arange(len(pts)), rng.stream_seed(seed, rng.TAG_RESAMPLE_OBJECT), cfg["n_points"])
    xyzs, used = [torch.from_numpy(obj_xyz)], []
    for n in range(parts):
        avail = part_points(pts, mask, n)
        if len(avail) < 32:
            continue
        used.append((n, avail))
        xyzs.append(torch.from_numpy(resample(pts, avail, rng.stream_seed(seed, rng.TAG_RESAMPLE_PART, n), cfg["n_points"])[1]))
    t1 = time.perf_counter()
    if mode == "best":
        # the parts share one encoder: one batch of every part (and one of the object)
        obj_geo = step_fn.obj_enc(xyzs[0][None], cfg["sa_radius"])
        part_geo = list(step_fn.part_enc(torch.stack(xyzs[1:]), cfg["sa_radius_part"])[:, None]) if used else []
    else:
        obj_geo = model.encode_object(xyzs[0][None])
        part_geo = [model.encode_part(x[None]) for x in xyzs[1:]]
    t2 = time.perf_counter()
    var = seed % 3
    f_cat, cat_valid = pad_tokens(bank[f"cat/{cat}/use/{var}"], cfg["text_len"])
    ctxs, masks = [], []
    for (n, _), g in zip(used, part_geo):
        f_part, pv = pad_tokens(bank[f"part/{cat}/{labels[n]}/{var}"], cfg["text_len"])
        c, m, _ = model.condition(obj_geo, g, torch.from_numpy(f_cat)[None], torch.from_numpy(f_part)[None],
                                  torch.from_numpy(cat_valid)[None], torch.from_numpy(pv)[None])
        ctxs.append(c[0])
        masks.append(m[0])
    cands = [(n, k) for n, _ in used for k in range(samples)]
    ctx = torch.stack([ctxs[[u[0] for u in used].index(n)] for n, _ in cands])
    msk = torch.stack([masks[[u[0] for u in used].index(n)] for n, _ in cands])
    noise = torch.from_numpy(np.stack([rng.candidate_noise(seed, n, k, sched.T, 61) for n, k in cands]))
    t3 = time.perf_counter()
    x = noise[:, 0].clone()
    if mode == "best":
        step_fn.cache(ctx, msk)
    for s, tt in enumerate(range(sched.T - 1, -1, -1)):
        tv = torch.full((x.shape[0],), tt, dtype=torch.long)
        eps = (getattr(step_fn, "forward", None) or step_fn)(x, tv) if mode == "best" else model.eps_model(x, tv, ctx, msk)
        x = sched.step(x, eps, tt, noise[:, s + 1] if tt > 0 else None)
    t4 = time.perf_counter()
    g = model.normalizer.denormalize(x)
    verts, _ = hand.forward(g)
    surface = hand.surface_points(verts)
    for i, (n, _) in enumerate(cands):
        p = pts[part_points(pts, mask, n)]
        if mode == "best":
            d = torch.cdist(torch.from_numpy(p)[None], surface[i].float()[None])[0].min(dim=1).values.numpy()
        else:
            d = min_distances(p, surface[i])
        consistency(d, 0.005)
    t5 = time.perf_counter()
    us = lambda a, b: (b - a) * 1e6  # noqa: E731
    return {"resample": us(t0, t1), "encode": us(t1, t2), "context": us(t2, t3), "denoise": us(t3, t4),
            "select": us(t4, t5), "total": us(t0, t5)}


def q(v, p):
    v = sorted(v)
    return v[round((len(v) - 1) * p)] / 1000.0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mode", choices=["reference", "best"], default="best")
    ap.add_argument("--object", default=str(ROOT / "weights/objects/trigger_sprayer.ply"))
    ap.add_argument("--sweep", default="5x1")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--warmup", type=int, default=1)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--compile", action="store_true", help="torch.compile the best-mode step and encoder MLPs")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    cfg = get_config("paper-minilm")
    model = PartDexTOG(cfg)
    load_weights(model, synthesize(cfg, 0))
    model.eval()
    sched = Schedule.from_dict(SCHEDULE)
    _, hand_arr = read_hand(ROOT / "weights/hand-standin-right.safetensors")
    hand = HandModel({k: v for k, v in hand_arr.items()}, dtype=torch.float32)
    _, bank = read_bank(ROOT / "weights/descriptions-minilm.safetensors")
    obj = read_ply(args.object)
    step = FastEps(model.eps_model, sched.T) if args.mode == "best" else None
    if step is not None:
        step.obj_enc = FastEncoder(model.obj_encoder)
        step.part_enc = FastEncoder(model.part_encoder or model.obj_encoder)
    if step is not None and args.compile:
        step.forward = torch.compile(step.__call__)
        step.obj_enc.compile()
        step.part_enc.compile()
    rows = []
    ctx = torch.inference_mode() if args.mode == "best" else torch.no_grad()
    with ctx:
        for pair in args.sweep.split(","):
            p, k = (int(v) for v in pair.split("x"))
            times = [run(model, sched, hand, bank, obj, p, k, i, args.mode, step) for i in range(args.warmup + args.reps)]
            times = times[args.warmup:]
            rows.append({"parts": p, "samples": k, "reps": len(times),
                         **{f"{s}_ms": {"p50": q([t[s] for t in times], 0.5), "p90": q([t[s] for t in times], 0.9),
                                        "p99": q([t[s] for t in times], 0.99), "max": q([t[s] for t in times], 1.0)}
                            for s in ("total", "encode", "context", "denoise", "select")}})
    out = {"machine": {"torch": torch.__version__, "threads": args.threads, "mode": args.mode}, "rows": rows}
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print(f"PyTorch baseline ({args.mode}) — torch {torch.__version__}, {args.threads} threads\n")
        print("| parts | samples | reps | p50 ms | p90 ms | p99 ms | max ms | encode p50 | context p50 | denoise p50 | hand+E p50 |")
        print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        for r in rows:
            t = r["total_ms"]
            print(f"| {r['parts']} | {r['samples']} | {r['reps']} | {t['p50']:.1f} | {t['p90']:.1f} | {t['p99']:.1f} | {t['max']:.1f} | "
                  f"{r['encode_ms']['p50']:.1f} | {r['context_ms']['p50']:.1f} | {r['denoise_ms']['p50']:.1f} | {r['select_ms']['p50']:.1f} |")


if __name__ == "__main__":
    main()
