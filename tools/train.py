#!/usr/bin/env python3
"""Train PartDexTOG (the PyTorch reference) on the synthetic dataset of ``tools/make_dataset.py``.

  tools/.venv/bin/python tools/train.py [--data tools/data] [--run tools/data/run] [--minutes 120]
                                        [--resume] [--config compact] [--batch 64] [--lr 1e-4]

Recipe (SPEC §3): ε-prediction with the L1 loss and antithetic t, Adam at 1e-4, batch 64,
dropout on as in the reference modules. Each ground-truth grasp — found on the part its task calls
for — is paired with the object, the category/task description and *one part of the object drawn
uniformly* (its geometry and its description), the task's part or any other: the network learns
where the task puts the hand from the object and the task text, whatever part it is conditioned
on, so at inference every part's candidates land on the task's part and the geometric-consistency
measure (SPEC §5), not the supervision, decides which candidate wins. Description variants are
drawn at random per sample, as the paper does.

Speed: the FPS and ball-query indices depend only on the points, so every object and part cloud is
resampled (``--resamples`` seeded draws, as the runtime resamples, SPEC §6) and indexed once,
cached in ``{data}/prep-{config}-r{resamples}.pt``; a step then only gathers and runs the
networks. A batch is ``batch / group`` draws of (object, task, conditioning part, clouds,
descriptions), each with ``--group`` ground-truth grasps of that (object, task): the encoders run
once per draw and attn2 projects each draw's context once (both checked against the reference
functions at start-up). About 0.37 s per step of 64 on 2 cores. The
normaliser (``normalizer.offset``/``scale``) is the training grasps' per-dimension mean and
standard deviation (at least 1e-2). An exponential moving average of the weights (decay 0.999) is
kept and is what gets exported.

Later phases of a run (``--resume`` with other settings; each phase is recorded in the checkpoint
and in ``trained_on``): ``--text-lr`` gives the text path (``text_xattn``, ``cond_proj``) its own
rate; ``--freeze-encoders`` freezes the point encoders and caches their features (about 3× faster
steps); ``--consistent-only`` keeps only the ground-truth grasps that SPEC §5's measure assigns to
their own part; ``--decay-minutes`` decays the rates linearly at the end. The shipped model's
phases are in docs/RESULTS.md.

Checkpoints (``{run}/ckpt.pt``, every ``--ckpt-minutes`` and at the end; not committed) hold the
model, EMA, optimiser and RNG states: ``--resume`` continues a run where it stopped. The loss is
logged to ``{run}/loss.csv`` (step, seconds, train loss, held-out loss), and ``--curve`` writes the
training curve PNG. ``--export`` writes the f16 model file through ``tools/export.py``'s writer.
"""

from __future__ import annotations

import argparse
import copy
import csv
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, str(Path(__file__).resolve().parent))

from partdex_ref import rng as prng  # noqa: E402
from partdex_ref.config import get_config  # noqa: E402
from partdex_ref.diffusion import Schedule, training_loss  # noqa: E402
from partdex_ref.io import read_bank, write_model  # noqa: E402
from partdex_ref.model import PartDexTOG, ball_query, fps, pad_tokens  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
MIN_PART_POINTS = 64
LAMBDA = 0.005  # λ of the consistency measure (SPEC §5 default), m
HELD_GROUP = 8  # grasps per draw in the fixed held-out batch


# ---------------------------------------------------------------------------------------------
# Data


def index_cloud(xyz: np.ndarray, cfg: dict, radii) -> list:
    """FPS/ball-query indices of every SA layer for one cloud [n_points, 3] (reference functions)."""
    out, cur = [], xyz[None].astype(np.float32)
    for npoint, r, ns in zip(cfg["sa_npoint"], radii, cfg["sa_nsample"]):
        fidx = fps(cur, npoint)
        centres = cur[np.arange(1)[:, None], fidx]
        gidx = ball_query(cur, centres, r, ns)
        out.append((torch.from_numpy(fidx[0]).to(torch.int16 if cur.shape[1] < 32768 else torch.int32),
                    torch.from_numpy(gidx[0]).to(torch.int16)))
        cur = centres
    return out


def prepare(data: Path, cfg_name: str, cfg: dict, resamples: int, log) -> dict:
    """Resampled clouds and their SA indices for every object and usable part, cached."""
    cache = data / f"prep-{cfg_name}-r{resamples}.pt"
    if cache.exists():
        return torch.load(cache, weights_only=False)
    index = json.loads((data / "index.json").read_text())
    arrays = np.load(data / "dataset.npz")
    n = cfg["n_points"]
    objects = []
    t0 = time.time()
    for oi, o in enumerate(index):
        pts = arrays[f"{o['name']}/points"]
        mask = arrays[f"{o['name']}/mask"].astype(np.uint32)
        clouds = {"object": [], "parts": {}}
        for r in range(resamples):
            seed = 1_000_003 * (oi + 1) + r
            sel = prng.resample_indices(prng.stream_seed(seed, prng.TAG_RESAMPLE_OBJECT), len(pts), n)
            xyz = pts[sel]
            clouds["object"].append((torch.from_numpy(xyz), index_cloud(xyz, cfg, cfg["sa_radius"])))
        for pn, label in enumerate(o["labels"]):
            avail = np.flatnonzero((mask >> pn) & 1)
            if len(avail) < MIN_PART_POINTS:
                continue
            lst = []
            for r in range(resamples):
                seed = 1_000_003 * (oi + 1) + r
                sel = prng.resample_indices(prng.stream_seed(seed, prng.TAG_RESAMPLE_PART, pn), len(avail), n)
                xyz = pts[avail[sel]]
                lst.append((torch.from_numpy(xyz), index_cloud(xyz, cfg, cfg["sa_radius_part"])))
            clouds["parts"][label] = lst
        grasps = {t: torch.from_numpy(arrays[f"{o['name']}/grasps/{t}"]) for t in o["tasks"]}
        objects.append({**o, "clouds": clouds, "grasps": grasps})
        if oi % 20 == 0:
            log(f"prepared {oi + 1}/{len(index)} objects ({time.time() - t0:.0f} s)")
    torch.save(objects, cache)
    return objects


def consistent_grasps(data: Path, hand_path: Path, log) -> dict:
    """For every ground-truth grasp, whether the consistency measure (SPEC §5: λ = 5 mm, parts
    of ≥ 64 points, ties to the lowest part) run on that grasp alone picks the part its task calls
    for. A body grasp of a mug usually scores higher on the rim or the base it also touches (a
    larger share of a smaller part), so it teaches candidates a grasp the selection then assigns
    to another part. ``{name}/grasps/{task}`` → bool tensor; cached in ``{data}/consistent.pt``."""
    cache = data / "consistent.pt"
    if cache.exists():
        return torch.load(cache, weights_only=False)
    from partdex_ref.hand import HandModel
    from partdex_ref.io import read_hand
    from partdex_ref.select import consistency, select

    _, arrays = read_hand(hand_path)
    hand = HandModel(arrays, dtype=torch.float32)
    index = json.loads((data / "index.json").read_text())
    arrays = np.load(data / "dataset.npz")
    out, t0 = {}, time.time()
    for o in index:
        pts = torch.from_numpy(arrays[f"{o['name']}/points"]).float()
        mask = arrays[f"{o['name']}/mask"].astype(np.int64)
        parts = [np.flatnonzero((mask >> b) & 1) for b in range(len(o["labels"]))]
        for task, target in o["tasks"].items():
            key = f"{o['name']}/grasps/{task}"
            g = torch.from_numpy(arrays[key]).float()
            ok = torch.zeros(len(g), dtype=torch.bool)
            if len(g):
                verts, _ = hand.forward(g)
                surf = hand.surface_points(verts)
                tb = o["labels"].index(target)
                for i in range(len(g)):
                    d = torch.cdist(pts, surf[i]).min(dim=1).values.numpy()
                    e = [consistency(d[p], LAMBDA) if len(p) >= MIN_PART_POINTS else -1.0 for p in parts]
                    ok[i] = select(e) == tb
            out[key] = ok
    n = sum(int(v.sum()) for v in out.values())
    log(f"consistency of the ground truth: {n} of {sum(len(v) for v in out.values())} grasps pick their "
        f"own part ({time.time() - t0:.0f} s)")
    torch.save(out, cache)
    return out


class Texts:
    """Description-bank tokens, padded to text_len, with their validity masks."""

    def __init__(self, path: Path, text_len: int):
        _, entries = read_bank(path)
        self.padded = {k: tuple(map(torch.from_numpy, pad_tokens(v, text_len))) for k, v in entries.items()}
        self.variants = {}
        for k in entries:
            base, _, var = k.rpartition("/")
            self.variants.setdefault(base, []).append(k)

    def draw(self, base: str, gen: np.random.Generator):
        keys = self.variants[base]
        return self.padded[keys[int(gen.integers(len(keys)))]]


def make_batch(objects, texts, samples, gen: np.random.Generator, batch: int, group: int):
    """A batch of ``batch`` grasps in ``batch // group`` groups: a group is one draw of (object,
    task, conditioning part, resampled clouds, description variants) with ``group`` of that
    (object, task)'s ground-truth grasps, so each encoder runs once per group."""
    rows = []
    for p in gen.integers(len(samples), size=max(1, batch // group)):
        oi, task = samples[p][0], samples[p][1]
        o = objects[oi]
        labels = list(o["clouds"]["parts"].keys())
        label = labels[int(gen.integers(len(labels)))]
        obj = o["clouds"]["object"][int(gen.integers(len(o["clouds"]["object"])))]
        part = o["clouds"]["parts"][label][int(gen.integers(len(o["clouds"]["parts"][label])))]
        f_cat, cat_valid = texts.draw(f"cat/{o['category']}/{task}", gen)
        f_part, part_valid = texts.draw(f"part/{o['category']}/{label}", gen)
        g = o["grasps"][task]
        gi = torch.from_numpy(gen.integers(len(g), size=group))
        rows.append((g[gi], obj, part, f_cat, cat_valid, f_part, part_valid))
    return rows


def stack_clouds(clouds):
    xyz = torch.stack([c[0] for c in clouds])
    layers = []
    for k in range(len(clouds[0][1])):
        layers.append((torch.stack([c[1][k][0] for c in clouds]).long(),
                       torch.stack([c[1][k][1] for c in clouds]).long()))
    return xyz, layers


def encode(encoder, xyz, layers):
    """The reference encoder's forward with precomputed indices: the same function (checked
    against it at start-up), computed channels-last, where CPU BatchNorm is several times faster."""
    feats = None
    rows = torch.arange(xyz.shape[0])[:, None]
    for sa, (fidx, gidx) in zip(encoder.sa, layers):
        new_xyz = xyz[rows, fidx]
        r3 = rows[:, :, None]
        grouped = xyz[r3, gidx] - new_xyz[:, :, None, :]
        if feats is not None:
            grouped = torch.cat([grouped, feats[r3, gidx]], dim=-1)
        b, m, ns, c = grouped.shape
        h = grouped.reshape(b * m * ns, c)
        for layer in sa.mlp:  # ConvBN as linear + BatchNorm over rows: the same function, channels last
            bn = layer.bn
            h = F.linear(h, layer.conv.weight[:, :, 0, 0])
            h = F.relu(F.batch_norm(h, bn.running_mean, bn.running_var, bn.weight, bn.bias,
                                    bn.training, bn.momentum, bn.eps))
            if bn.training:
                bn.num_batches_tracked.add_(1)
        feats = h.reshape(b, m, ns, -1).max(dim=2).values
        xyz = new_xyz
    return feats


def _attn2_grouped(self, x, context=None, mask=None):
    """CrossAttention.forward for a context shared by consecutive groups of ``self._group`` rows
    of x: k/v are projected once per group, then repeated — the same function as repeating the
    context first, without the repeated projections."""
    b, n, _ = x.shape
    h, g = self.heads, self._group

    def split(t):  # head-major channels: c = h·dim_head + j
        return t.reshape(t.shape[0], t.shape[1], h, -1).permute(0, 2, 1, 3)

    q = split(self.to_q(x))
    k = split(self.to_k(context)).repeat_interleave(g, dim=0)
    v = split(self.to_v(context)).repeat_interleave(g, dim=0)
    sim = (q @ k.transpose(-1, -2)) * self.scale
    if mask is not None:
        sim = sim.masked_fill(~mask.repeat_interleave(g, dim=0)[:, None, None, :], float("-inf"))
    out = sim.softmax(dim=-1) @ v
    return self.to_out(out.permute(0, 2, 1, 3).reshape(b, n, -1))


def share_context_projections(model, group: int):
    """Make every attn2 take a per-group context (see ``_attn2_grouped``)."""
    import types

    for layer in model.eps_model.layers:
        for blk in getattr(layer, "transformer_blocks", []):
            blk.attn2._group = group
            blk.attn2.forward = types.MethodType(_attn2_grouped, blk.attn2)


def batch_loss(model, schedule, rows, gen_t):
    group = rows[0][0].shape[0]
    g = torch.cat([r[0] for r in rows])
    if len(rows[0][1]) == 3:  # frozen encoders: features cached by freeze_encoders
        obj_geo = torch.stack([r[1][2] for r in rows])
        part_geo = torch.stack([r[2][2] for r in rows])
    else:
        oxyz, olayers = stack_clouds([r[1] for r in rows])
        pxyz, players = stack_clouds([r[2] for r in rows])
        obj_geo = encode(model.obj_encoder, oxyz, olayers)
        enc = model.obj_encoder if model.part_encoder is None else model.part_encoder
        part_geo = encode(enc, pxyz, players)
    f_cat = torch.stack([r[3] for r in rows])
    cat_valid = torch.stack([r[4] for r in rows])
    f_part = torch.stack([r[5] for r in rows])
    part_valid = torch.stack([r[6] for r in rows])
    ctx, mask, _ = model.condition(obj_geo, part_geo, f_cat, f_part, cat_valid, part_valid)
    share_context_projections(model, group)
    return training_loss(model.eps_model, schedule, model.normalizer.normalize(g), ctx, mask, gen_t)


# ---------------------------------------------------------------------------------------------
# Run


def plot_curve(csv_path: Path, png: Path, phases=()):
    """The loss curve; a dashed line marks where each later phase of the run began."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps, tr, te = [], [], []
    with open(csv_path) as f:
        for row in csv.DictReader(f):
            steps.append(int(row["step"]))
            tr.append(float(row["train_loss"]))
            te.append(float(row["heldout_loss"]) if row["heldout_loss"] else float("nan"))
    w = 20
    smooth = np.convolve(tr, np.ones(w) / w, mode="valid") if len(tr) > w else np.array(tr)
    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    ax.plot(steps, tr, color="#bbbbbb", lw=0.6, label="train (per logged step)")
    ax.plot(steps[len(steps) - len(smooth):], smooth, color="#1f77b4", lw=1.5, label=f"train ({w}-point mean)")
    pts = [(s, v) for s, v in zip(steps, te) if not math.isnan(v)]
    if pts:
        ax.plot(*zip(*pts), "o-", color="#d62728", ms=3, lw=1.2, label="held-out objects (fixed t, ε)")
    lo, hi = ax.get_ylim()
    for k, (s0, _) in enumerate(phases[1:], start=2):  # labels staggered: phases can be close
        ax.axvline(s0, color="#555555", ls="--", lw=0.8)
        ax.text(s0, hi - (k - 2) * 0.05 * (hi - lo), f" phase {k}", va="top", fontsize=7, color="#555555")
    ax.set_xlabel("step (batch 64)")
    ax.set_ylabel("L1(ε̂, ε)")
    ax.set_title("PartDexTOG compact on the synthetic set")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(png)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=ROOT / "tools" / "data")
    ap.add_argument("--run", type=Path, default=None, help="run folder (default {data}/run)")
    ap.add_argument("--bank", type=Path, default=ROOT / "weights" / "descriptions-minilm.safetensors")
    ap.add_argument("--config", default="compact")
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--group", type=int, default=8, help="grasps per (object, task, part) draw")
    ap.add_argument("--lr", type=float, default=1e-4)
    ap.add_argument("--text-lr", type=float, default=None,
                    help="learning rate of text_xattn and cond_proj (default: --lr)")
    ap.add_argument("--decay-minutes", type=float, default=0.0,
                    help="decay the learning rates linearly to 10%% over the last M minutes of --minutes")
    ap.add_argument("--ema", type=float, default=0.999)
    ap.add_argument("--consistent-only", action="store_true",
                    help="train only on ground-truth grasps the consistency measure assigns to their own part")
    ap.add_argument("--hand", type=Path, default=ROOT / "weights" / "hand-standin-right.safetensors")
    ap.add_argument("--freeze-encoders", action="store_true",
                    help="a later phase: freeze the point encoders (the EMA's) and cache their features")
    ap.add_argument("--minutes", type=float, default=120.0, help="stop after this much training time")
    ap.add_argument("--max-steps", type=int, default=10 ** 9)
    ap.add_argument("--resamples", type=int, default=3)
    ap.add_argument("--ckpt-minutes", type=float, default=5.0)
    ap.add_argument("--eval-every", type=int, default=250)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--curve", type=Path, default=None, help="write the training curve PNG and exit")
    ap.add_argument("--export", type=Path, default=None, help="write the f16 model file from the EMA and exit")
    ap.add_argument("--model-id", default="partdex-compact-synth")
    args = ap.parse_args(argv)
    run = args.run or args.data / "run"
    run.mkdir(parents=True, exist_ok=True)
    ckpt_path = run / "ckpt.pt"
    if args.threads:
        torch.set_num_threads(args.threads)
    keep_heap()
    t_start = time.time()
    log = lambda s: print(f"[{time.time() - t_start:8.1f}s] {s}", flush=True)  # noqa: E731

    if args.curve:
        phases = torch.load(ckpt_path, weights_only=False).get("phases", []) if ckpt_path.exists() else []
        plot_curve(run / "loss.csv", args.curve, phases)
        print(f"wrote {args.curve}")
        return 0
    if args.export:
        return export(ckpt_path, args)

    cfg = get_config(args.config)
    schedule = Schedule()
    objects = prepare(args.data, args.config, cfg, args.resamples, log)
    texts = Texts(args.bank, cfg["text_len"])
    def grasps(train_split: bool):
        return [(oi, t, gi) for oi, o in enumerate(objects) if (o["split"] == "train") == train_split
                for t, g in o["grasps"].items() for gi in range(len(g))]

    data_note = dataset_text(objects)
    if args.consistent_only:
        ok = consistent_grasps(args.data, args.hand, log)
        for o in objects:  # draw only consistent grasps of an (object, task)
            if o["split"] == "train":
                o["grasps"] = {t: g[ok[f"{o['name']}/grasps/{t}"]] for t, g in o["grasps"].items()}
    train, held = grasps(True), grasps(False)
    log(f"{len(train)} training grasps on {sum(o['split'] == 'train' for o in objects)} objects, "
        f"{len(held)} held-out grasps")

    torch.manual_seed(args.seed)
    model = PartDexTOG(cfg)
    g_all = torch.cat([objects[oi]["grasps"][t][gi:gi + 1] for oi, t, gi in train]).double()
    model.normalizer.offset.copy_(g_all.mean(0).float())
    model.normalizer.scale.copy_(g_all.std(0).clamp(min=1e-2).float())
    self_check(model, objects, cfg)
    ema = copy.deepcopy(model).eval()
    opt = make_optimizer(model, args)
    step, trained_s = 0, 0.0
    phases = []
    gen = np.random.default_rng(args.seed)
    gen_t = torch.Generator().manual_seed(args.seed)
    if args.resume and ckpt_path.exists():
        ck = torch.load(ckpt_path, weights_only=False)
        model.load_state_dict(ck["state_dict"])
        ema.load_state_dict(ck["ema"])
        load_optimizer(opt, model, ck["opt"], args)
        step, trained_s = ck["step"], ck["trained_s"]
        gen.bit_generator.state = ck["np_state"]
        gen_t.set_state(ck["torch_state"])
        log(f"resumed at step {step} ({trained_s / 60:.1f} min trained)")
        # runs from before phases were recorded: the recipe's defaults
        phases = ck.get("phases") or [[0, "batch 64, group 8, Adam 0.0001, EMA 0.999"]]
    elif not args.resume:
        with open(run / "loss.csv", "w") as f:
            f.write("step,seconds,train_loss,heldout_loss\n")

    if args.freeze_encoders:
        freeze_encoders(model, ema, objects, log)
    phase = phase_text(args, len(train))
    if not phases or phases[-1][1] != phase:
        phases.append([step, phase])

    # fixed held-out batch: fixed pairing, t and ε, so its loss is comparable across steps
    # (always in groups of 8, whatever --group is, so that phases are comparable)
    hgen = np.random.default_rng(12345)
    held_rows = make_batch(objects, texts, held, hgen, 128, HELD_GROUP) if held else []

    def save():
        torch.save({"state_dict": model.state_dict(), "ema": ema.state_dict(), "opt": opt.state_dict(),
                    "step": step, "trained_s": trained_s, "np_state": gen.bit_generator.state,
                    "torch_state": gen_t.get_state(), "config": args.config, "phases": phases,
                    "trained_on": trained_on(data_note, step, phases)}, ckpt_path)

    last_ckpt = time.time()
    budget = args.minutes * 60
    model.train()
    logf = open(run / "loss.csv", "a")
    base_lrs = [g["lr"] for g in opt.param_groups]
    while trained_s < budget and step < args.max_steps:
        t0 = time.time()
        if args.decay_minutes > 0:
            left = min(1.0, max(0.0, (budget - trained_s) / (args.decay_minutes * 60)))
            for g, lr in zip(opt.param_groups, base_lrs):
                g["lr"] = lr * (0.1 + 0.9 * left)
        rows = make_batch(objects, texts, train, gen, args.batch, args.group)
        loss = batch_loss(model, schedule, rows, gen_t)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        with torch.no_grad():
            for pe, pm in zip(ema.parameters(), model.parameters()):
                pe.mul_(args.ema).add_(pm.detach(), alpha=1 - args.ema)
            for be, bm in zip(ema.buffers(), model.buffers()):
                be.copy_(bm)
        step += 1
        trained_s += time.time() - t0
        held_loss = ""
        if held_rows and step % args.eval_every == 0:
            with torch.no_grad():
                ema.eval()
                held_loss = f"{batch_loss(ema, schedule, held_rows, torch.Generator().manual_seed(7)).item():.5f}"
        if step % 10 == 0 or held_loss:
            logf.write(f"{step},{trained_s:.1f},{loss.item():.5f},{held_loss}\n")
            logf.flush()
        if step % 50 == 0:
            log(f"step {step}  loss {loss.item():.4f}  {held_loss and 'held-out ' + held_loss}  "
                f"{trained_s / step:.2f} s/step, {trained_s / 60:.1f}/{args.minutes:.0f} min")
        if time.time() - last_ckpt > args.ckpt_minutes * 60:
            save()
            last_ckpt = time.time()
    save()
    log(f"done: {step} steps, {trained_s / 60:.1f} min; checkpoint {ckpt_path}")
    return 0


def freeze_encoders(model, ema, objects, log):
    """A later phase of a run: the point encoders stop training. The model takes the EMA's
    encoders (weights and BatchNorm statistics, so training and the exported EMA see the same
    features), both are frozen in eval mode, and every cloud's 16 tokens are computed once and
    cached beside it (a 3-tuple ``(xyz, indices, features)``): a step then runs only the text path
    and the denoiser, about 3× faster than a step that trains the encoders."""
    encoders = ["obj_encoder"] + (["part_encoder"] if model.part_encoder is not None else [])
    for name in encoders:
        getattr(model, name).load_state_dict(getattr(ema, name).state_dict())
        for m in (model, ema):
            getattr(m, name).eval().requires_grad_(False)
    part_enc = model.obj_encoder if model.part_encoder is None else model.part_encoder
    t0 = time.time()

    def cached(encoder, clouds):
        xyz, layers = stack_clouds(clouds)
        feats = encode(encoder, xyz, layers)
        return [(c[0], c[1], f) for c, f in zip(clouds, feats)]

    with torch.no_grad():
        for o in objects:
            c = o["clouds"]
            c["object"] = cached(model.obj_encoder, c["object"])
            for label in c["parts"]:
                c["parts"][label] = cached(part_enc, c["parts"][label])
    log(f"encoders frozen; features of {len(objects)} objects' clouds cached ({time.time() - t0:.0f} s)")


def text_params(model):
    """The text path (category–part cross-attention and its projection), for ``--text-lr``."""
    return list(model.text_xattn.parameters()) + list(model.cond_proj.parameters())


def make_optimizer(model, args):
    """Adam over two groups: the text path at ``--text-lr``, everything else at ``--lr``."""
    text = {id(p) for p in text_params(model)}
    rest = [p for p in model.parameters() if id(p) not in text]
    text_lr = args.lr if args.text_lr is None else args.text_lr
    return torch.optim.Adam([{"params": rest, "lr": args.lr},
                             {"params": text_params(model), "lr": text_lr}])


def load_optimizer(opt, model, state, args):
    """Restore Adam's moments from a checkpoint, also one saved with a single parameter group
    (runs before ``--text-lr``): moments are matched per parameter; learning rates come from the
    command line."""
    if len(state["param_groups"]) == 1:
        old = torch.optim.Adam(model.parameters(), lr=args.lr)
        old.load_state_dict(state)
        for p, st in old.state.items():
            opt.state[p] = st
    else:
        lrs = [g["lr"] for g in opt.param_groups]
        opt.load_state_dict(state)
        for g, lr in zip(opt.param_groups, lrs):
            g["lr"] = lr


def keep_heap():
    """glibc: serve the encoders' ~30 MB activations from a heap kept across steps instead of fresh
    mmaps (whose page faults took half of every step's CPU time here)."""
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(-3, 32 * 1024 * 1024)  # M_MMAP_THRESHOLD
        libc.mallopt(-1, 1 << 34)  # M_TRIM_THRESHOLD
    except (OSError, AttributeError):
        pass


def phase_text(args, n_train: int) -> str:
    """One phase of a run (its settings), as recorded in the checkpoint and ``trained_on``."""
    return (f"batch {args.batch}, group {args.group}, Adam {args.lr:g}"
            + (f" (text path {args.text_lr:g})" if args.text_lr is not None else "")
            + (f", decay to 10% over the last {args.decay_minutes:g} min" if args.decay_minutes else "")
            + (", encoders frozen" if args.freeze_encoders else "")
            + (f", consistent ground truth only ({n_train} grasps)" if args.consistent_only else "")
            + f", EMA {args.ema}")


def dataset_text(objects) -> str:
    """The training split as ``trained_on`` names it (all of its grasps, before any filter)."""
    n_obj = sum(o["split"] == "train" for o in objects)
    n_g = sum(len(g) for o in objects if o["split"] == "train" for g in o["grasps"].values())
    cats = sorted({o["category"] for o in objects if o["split"] == "train"})
    return (f"synthetic task-oriented grasps (tools/make_dataset.py): {n_g} grasps on {n_obj} objects of "
            f"{', '.join(cats)}; stand-in hand")


def trained_on(data_note: str, step: int, phases) -> str:
    runs = "; ".join(f"from step {s}: {p}" for s, p in phases)
    return f"{data_note}; tools/train.py {step} steps ({runs})"


def self_check(model, objects, cfg):
    """The index-cached encoder equals the reference encoder on one cloud (eval mode)."""
    model.eval()
    xyz, layers = stack_clouds([objects[0]["clouds"]["object"][0]])
    with torch.no_grad():
        a = encode(model.obj_encoder, xyz, layers)
        b = model.encode_object(xyz)
    err = (a - b).abs().max().item()
    if err > 1e-5:
        raise RuntimeError(f"cached-index encoder differs from the reference by {err}")
    # grouped attn2 == attn2 on the repeated context
    gen = torch.Generator().manual_seed(0)
    m_tok = 32 + cfg["text_len"]
    ctx = torch.randn(2, m_tok, cfg["context_dim"], generator=gen)
    mask = torch.ones(2, m_tok, dtype=torch.bool)
    mask[:, 40:] = False
    x = torch.randn(8, cfg["d_x"], generator=gen)
    t = torch.tensor([0, 5, 17, 33, 50, 71, 90, 99])
    with torch.no_grad():
        ref = model.eps_model(x, t, ctx.repeat_interleave(4, dim=0), mask.repeat_interleave(4, dim=0))
        share_context_projections(model, 4)
        got = model.eps_model(x, t, ctx, mask)
    for layer in model.eps_model.layers:
        for blk in getattr(layer, "transformer_blocks", []):
            del blk.attn2.forward
    model.train()
    err = (ref - got).abs().max().item()
    if err > 1e-5:
        raise RuntimeError(f"grouped attn2 differs from the reference by {err}")


def export(ckpt_path: Path, args) -> int:
    ck = torch.load(ckpt_path, weights_only=False)
    cfg = get_config(ck["config"])
    tensors = {k: v.detach().float().numpy() for k, v in ck["ema"].items()
               if not k.endswith("num_batches_tracked")}
    import hashlib

    src = hashlib.sha256(ckpt_path.read_bytes()).hexdigest()
    rows = write_model(args.export, cfg, tensors, dtype="f16", text_encoder="all-MiniLM-L6-v2",
                       trained_on=ck["trained_on"], source_sha256=src, model_id=args.model_id,
                       extra={"config_name": ck["config"], "train_steps": str(ck["step"]),
                              "normalizer": "per-dimension mean / std (>= 1e-2) of the training grasps"})
    print(f"wrote {args.export}: model_id {args.model_id}, {len(rows)} tensors, step {ck['step']}")
    print(f"  trained_on {ck['trained_on']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
