"""Synthetic task-oriented grasp dataset for training and evaluating the compact model.

Objects: procedurally varied instances of the sample categories (``make_objects.BUILDERS`` with
random proportion factors k ∈ [0.78, 1.25]³ and their own point draws), each with its multi-scale
part mask. Grasps: for every (object, task) the stand-in hand is placed on the part the task calls
for (``tools/descriptions/{category}.json`` → ``targets``) by a small optimiser:

1. pick a surface point c of the target part; its outward normal n from a local PCA of the object
   points within 12 mm, oriented away from the centroid of the points within 30 mm;
2. turn the hand so that the palm faces −n and the fingers point along a random direction u ⊥ n
   (for elongated parts u is mostly across the part's long axis, ±30°, so the fingers wrap it);
   random shape β ~ N(0, 0.5²), random finger spread; palm surface placed a random 3–15 mm off c;
3. close every finger (thumb included) along its own curl path in 8 levels and stop each one at
   its first contact (< 3 mm), or one level before it would penetrate the object by > 2 mm;
4. keep the grasp if the hand penetrates the object by at most 5 mm, touches it with ≥ 3 of its six
   segments (palm, five fingers) and ≥ 50 % of the object points it touches (< 5 mm) belong to the
   target part.

Penetration here is the generator's fast test (an object point is inside when it lies behind the
outward normal of its nearest hand vertex); ``partdex-lab eval`` measures it exactly on the
wrist-closed mesh. Objects float free (no table), as in hand–object datasets.

Splits: train = 30 objects of each training category; test = 4 new objects of each training
category (held-out objects) and 6 of the held-out category ``bottle``.

  tools/.venv/bin/python tools/make_dataset.py [--out tools/data] [--eval-out weights/eval|weights/eval-wide]
                                              [--train-per-cat 36] [--stats-md docs/DATASET.md]

Writes ``{out}/dataset.npz`` (training data, not committed), the test split as ``{eval-out}``
(binary PLY objects + ``ground-truth.safetensors``, committed: ``partdex-lab eval`` reads it) and
the statistics as Markdown.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import torch

from partdex_ref.hand import HandModel
from partdex_ref.io import read_hand
from partdex_ref.st import save as save_st

from .make_objects import WORLD_HELD_OUT, WORLD_TRAIN, make_object_k, make_solid_k, write_obj, write_ply
from .paths import ROOT, TOOLS

TRAIN_CATEGORIES = ["mug", "knife", "trigger_sprayer", "pen", "scissors"]
HELD_OUT_CATEGORY = "bottle"
N_POINTS = 3000
SUB_POINTS = 700  # object points the optimiser tests contacts and penetration against
LEVELS = 8
CANDIDATES = 24
MAX_GRASPS = 12
# finger groups: (name, first joint); thumb first like the tip order
FINGERS = [("thumb", 13), ("index", 1), ("middle", 4), ("ring", 10), ("pinky", 7)]
CURL = (1.45, 1.75, 1.2)  # MCP, PIP, DIP flexion (rad) about the local +z at full curl
CONTACT, STOP_PEN, MAX_PEN, TOUCH, ON_TARGET = 0.003, 0.002, 0.005, 0.005, 0.5
D_GRASP = 61  # θ (48), β (10), τ (3)
GRASP_FORMAT = "partdex-grasps/1"


def load_targets():
    out = {}
    for f in sorted((TOOLS / "descriptions").glob("*.json")):
        d = json.loads(f.read_text())
        for task, part in d["targets"].items():
            if not isinstance(part, str):  # the bank takes lists; the data and the eval one label
                raise ValueError(f"{f.name}: task {task!r}: the dataset takes one target part label")
        out[d["category"]] = d["targets"]
    return out


class Hand:
    """The stand-in hand, its vertex groups and the curl paths of its fingers."""

    def __init__(self, path: Path):
        _, arrays = read_hand(path)
        self.model = HandModel(arrays, dtype=torch.float32)
        self.faces = self.model.faces
        dom = np.argmax(arrays["weights"], axis=1)
        group = np.zeros(len(dom), dtype=np.int64)  # 0 palm, 1..5 fingers in FINGERS order
        for gi, (_, j0) in enumerate(FINGERS):
            group[(dom >= j0) & (dom < j0 + 3)] = gi + 1
        self.group = torch.from_numpy(group)
        v = arrays["v_template"]
        palm = np.flatnonzero((group == 0) & (v[:, 1] < 0))
        # palmar anchor vertices along the mid line, from near the knuckles to the palm centre
        self.anchors = []
        for x in (0.004, 0.012, 0.020, 0.028, 0.036):
            score = np.abs(v[palm, 0] - x) + np.abs(v[palm, 2] + 0.004) + 0.5 * v[palm, 1]
            self.anchors.append(int(palm[np.argmin(score)]))
        self.palm_vertex = self.anchors[-1]
        self.thumb_axes = self._thumb_axes()

    def forward(self, theta, beta, tau):
        g = torch.cat([theta.reshape(theta.shape[0], 48), beta, tau], dim=1)
        verts, _ = self.model.forward(g)
        return verts

    def _thumb_axes(self):
        """Per thumb joint, the rotation axis (from 400 directions) that brings the thumb tip
        closest to a point in front of the palm between the index and middle fingers."""
        target = torch.tensor([-0.005, -0.045, 0.010])
        dirs = fibonacci_sphere(400)
        axes, mags = [], (0.9, 0.7, 0.7)
        tip = int(self.model.tips[0])
        base = torch.zeros(1, 16, 3)
        for i, j in enumerate((13, 14, 15)):
            th = base.repeat(len(dirs), 1, 1)
            th[:, j] = dirs * mags[i]
            v = self.forward(th, torch.zeros(len(dirs), 10), torch.zeros(len(dirs), 3))
            best = torch.argmin((v[:, tip] - target).norm(dim=1))
            axes.append(dirs[best] * mags[i])
            base = base.clone()
            base[0, j] = axes[-1]
        return torch.stack(axes)  # [3, 3] full-curl axis-angle per thumb joint

    def pose(self, curl, spread):
        """Finger axis-angles [B, 15, 3] for curls [B, 5] in [0, 1] (FINGERS order), spread [B, 4]."""
        b = curl.shape[0]
        th = torch.zeros(b, 16, 3)
        for gi, (_, j0) in enumerate(FINGERS):
            c = curl[:, gi]
            if j0 == 13:
                for i in range(3):
                    th[:, 13 + i] = c[:, None] * self.thumb_axes[i]
            else:
                for i in range(3):
                    th[:, j0 + i, 2] = c * CURL[i]
                th[:, j0, 1] = spread[:, gi - 1]
        return th[:, 1:]


def fibonacci_sphere(n):
    i = torch.arange(n, dtype=torch.float64) + 0.5
    phi = torch.acos(1 - 2 * i / n)
    th = math.pi * (1 + 5 ** 0.5) * i
    return torch.stack([torch.cos(th) * torch.sin(phi), torch.sin(th) * torch.sin(phi), torch.cos(phi)], 1).float()


def rot_to_axis_angle(R):
    """Rotation matrices [B,3,3] -> axis-angle [B,3] through quaternions (stable near π)."""
    m = R.double()
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    qw = torch.sqrt(torch.clamp(1 + tr, min=0)) / 2
    qx = torch.sqrt(torch.clamp(1 + m[:, 0, 0] - m[:, 1, 1] - m[:, 2, 2], min=0)) / 2
    qy = torch.sqrt(torch.clamp(1 - m[:, 0, 0] + m[:, 1, 1] - m[:, 2, 2], min=0)) / 2
    qz = torch.sqrt(torch.clamp(1 - m[:, 0, 0] - m[:, 1, 1] + m[:, 2, 2], min=0)) / 2
    qx = torch.copysign(qx, m[:, 2, 1] - m[:, 1, 2])
    qy = torch.copysign(qy, m[:, 0, 2] - m[:, 2, 0])
    qz = torch.copysign(qz, m[:, 1, 0] - m[:, 0, 1])
    v = torch.stack([qx, qy, qz], 1)
    s = v.norm(dim=1).clamp(min=1e-12)
    ang = 2 * torch.atan2(s, qw)
    return (v / s[:, None] * ang[:, None]).float()


def vertex_normals(verts, faces):
    tri = verts[:, faces]  # [B, F, 3, 3]
    fn = torch.cross(tri[:, :, 1] - tri[:, :, 0], tri[:, :, 2] - tri[:, :, 0], dim=-1)
    vn = torch.zeros_like(verts)
    for k in range(3):
        vn.index_add_(1, faces[:, k], fn)
    return vn / vn.norm(dim=-1, keepdim=True).clamp(min=1e-12)


def contact_stats(hand: Hand, verts, obj):
    """Per hand [B]: min distance of each group to the object [B, 6], penetration depth of each
    group [B, 6] and the min distance of every object point to the hand [B, P]."""
    b = verts.shape[0]
    vn = vertex_normals(verts, hand.faces)
    d = torch.cdist(verts, obj[None].expand(b, -1, -1))  # [B, V, P]
    dmin_pt, near = d.min(dim=1)  # [B, P]
    nv = torch.gather(verts, 1, near[..., None].expand(-1, -1, 3))
    nn_ = torch.gather(vn, 1, near[..., None].expand(-1, -1, 3))
    signed = ((obj[None] - nv) * nn_).sum(-1)
    depth = torch.where((signed < 0) & (dmin_pt < 0.02), dmin_pt, torch.zeros_like(dmin_pt))
    ngroup = hand.group[near]  # [B, P]
    pen = torch.zeros(b, 6)
    pen.scatter_reduce_(1, ngroup, depth, reduce="amax")
    dmin_v = d.min(dim=2).values  # [B, V]
    gmin = torch.full((b, 6), 1e9)
    gmin.scatter_reduce_(1, hand.group[None].expand(b, -1), dmin_v, reduce="amin")
    return gmin, pen, dmin_pt


def local_frame(pts, c_idx, target_pts, rng):
    """Outward normals [M,3] at pts[c_idx] and finger directions [M,3] ⊥ normal."""
    c = pts[c_idx]
    normals, us = [], []
    ev, evec = np.linalg.eigh(np.cov((target_pts - target_pts.mean(0)).T))
    axis, elongated = evec[:, 2], ev[2] > 2.5 * ev[1]
    gcent = pts.mean(0)
    for ci in c:
        d = np.linalg.norm(pts - ci, axis=1)
        dt = np.linalg.norm(target_pts - ci, axis=1)
        nb = target_pts[dt < 0.012]
        if len(nb) < 8:
            nb = target_pts[np.argsort(dt)[:12]]
        lam, vec = np.linalg.eigh(np.cov((nb - nb.mean(0)).T))
        towards = ci - target_pts[dt < 0.015].mean(0)
        if lam[0] < 0.1 * lam[1] or np.linalg.norm(towards) < 2e-3:
            n = vec[:, 0]  # locally flat: the plane's normal, turned away from the object
            away = ci - pts[d < 0.03].mean(0)
            if np.linalg.norm(away) < 2e-3:
                away = ci - gcent
            if np.dot(n, away) < 0:
                n = -n
        else:  # thin curved part (a handle's tube): away from its local centre line
            n = towards / np.linalg.norm(towards)
        if elongated and rng.random() < 0.8:
            u = np.cross(axis, n)
            if np.linalg.norm(u) < 1e-3:
                u = np.cross(n, [1.0, 0, 0]) if abs(n[0]) < 0.9 else np.cross(n, [0, 1.0, 0])
            u /= np.linalg.norm(u)
            ang = rng.uniform(-math.pi / 6, math.pi / 6) + (math.pi if rng.random() < 0.5 else 0)
        else:
            u = np.cross(n, [1.0, 0, 0]) if abs(n[0]) < 0.9 else np.cross(n, [0, 1.0, 0])
            u /= np.linalg.norm(u)
            ang = rng.uniform(0, 2 * math.pi)
        w = np.cross(n, u)
        normals.append(n)
        us.append(math.cos(ang) * u + math.sin(ang) * w)
    return c, np.array(normals), np.array(us)


def synthesize_grasps(hand: Hand, pts, mask, target_bit, rng, m=CANDIDATES):
    """Candidate grasps on part ``target_bit``: (accepted g [G,61], stats dict)."""
    tgt = np.flatnonzero((mask >> target_bit) & 1)
    sub = rng.choice(len(pts), size=min(SUB_POINTS, len(pts)), replace=False)
    obj = torch.from_numpy(pts[sub].astype(np.float32))
    on_target = torch.from_numpy(((mask[sub] >> target_bit) & 1).astype(bool))
    # approach from outside: keep surface points whose normal faces away from the object's axis
    c_idx = rng.choice(tgt, size=3 * m, replace=True)
    c, n, u = local_frame(pts.astype(np.float64), c_idx, pts[tgt].astype(np.float64), rng)
    radial = c - pts.mean(0)
    radial[:, 2] *= 0.5
    radial /= np.linalg.norm(radial, axis=1, keepdims=True).clip(1e-9)
    order = np.argsort(-(n * radial).sum(1) + rng.uniform(0, 0.6, len(c)), kind="stable")[:m]
    c, n, u = c[order], n[order], u[order]
    # hand frame: fingers −x, palm −y  ->  R e_x = −u, R e_y = n, R e_z = −u × n
    R = np.stack([-u, n, np.cross(-u, n)], axis=2)
    R = torch.from_numpy(R).float()
    root = rot_to_axis_angle(R)
    beta = torch.from_numpy(rng.normal(0, 0.5, (m, 10))).float()
    spread = torch.from_numpy(rng.uniform(-0.12, 0.12, (m, 4))).float()
    v_s = hand.model.v_template + torch.einsum("vcl,bl->bvc", hand.model.shapedirs, beta)
    j0 = torch.einsum("v,bvc->bc", hand.model.J_regressor[0], v_s)
    anchor = torch.from_numpy(np.asarray(hand.anchors)[rng.integers(0, len(hand.anchors), m)])
    ps = v_s[torch.arange(m), anchor]
    gap = torch.from_numpy(rng.uniform(0.003, 0.015, m)).float()
    cn = torch.from_numpy(c).float() + torch.from_numpy(n).float() * gap[:, None]
    tau = cn - j0 - torch.einsum("bij,bj->bi", R, ps - j0)

    # every level with all fingers at the same curl; each finger's path is independent of the others
    lv = torch.linspace(0, 1, LEVELS)
    gmins, pens = [], []
    for li in range(LEVELS):
        curl = torch.full((m, 5), float(lv[li]))
        th = torch.cat([root[:, None], hand.pose(curl, spread)], dim=1)
        verts = hand.forward(th, beta, tau)
        gmin, pen, _ = contact_stats(hand, verts, obj)
        gmins.append(gmin)
        pens.append(pen)
    gmins, pens = torch.stack(gmins, 1), torch.stack(pens, 1)  # [M, L, 6]
    chosen = torch.zeros(m, 5)
    for gi in range(5):
        for bi in range(m):
            level = LEVELS // 2
            for li in range(LEVELS):
                if pens[bi, li, gi + 1] > STOP_PEN:
                    level = max(li - 1, 0)
                    break
                if gmins[bi, li, gi + 1] < CONTACT:
                    level = li
                    break
            chosen[bi, gi] = lv[level]
    th = torch.cat([root[:, None], hand.pose(chosen, spread)], dim=1)
    verts = hand.forward(th, beta, tau)
    gmin, pen, dpt = contact_stats(hand, verts, obj)
    touched = dpt < TOUCH
    n_touch = touched.sum(1)
    on_share = (touched & on_target[None]).sum(1) / n_touch.clamp(min=1)
    ok = (pen.max(1).values <= MAX_PEN) & ((gmin < 0.004).sum(1) >= 3) & (n_touch >= 10) & (on_share >= ON_TARGET)
    g = torch.cat([th.reshape(m, 48), beta, tau], dim=1)
    stats = {"tried": m, "accepted": int(ok.sum()),
             "pen_mm": pen.max(1).values[ok].mul(1000).tolist(),
             "groups_touching": (gmin < 0.004).sum(1)[ok].tolist(),
             "on_target": on_share[ok].tolist()}
    return g[ok].numpy(), stats


_WORKER = {}


def _init_worker(hand_path, known=None):
    torch.set_num_threads(1)
    _WORKER["hand"] = Hand(hand_path)
    _WORKER["targets"] = load_targets()
    _WORKER["known"] = known


def _known_object(spec):
    """Object of one spec with its grasps from the grasp file (``--from-grasps``): the same object
    and the same grasp bits as ``_one_object``, without the optimiser."""
    name, cat, k, seed, _run_seed = spec
    known, targets = _WORKER["known"], _WORKER["targets"]
    grasps = {(name, task): _known_grasps(known, name, task) for task in targets[cat]}
    return _object(name, cat, k, seed), grasps, [], f"{name:<24} from the grasp file"


def _object(name, cat, k, seed) -> dict:
    """The procedural object of one spec with its part mask (no random numbers but its seed's)."""
    pts, mask, labels = make_object_k(cat, k, seed, N_POINTS)
    return {"name": name, "category": cat, "points": pts, "mask": mask, "labels": labels,
            "k": list(map(float, k)), "seed": int(seed)}


def _known_grasps(known: dict, name: str, task: str) -> np.ndarray:
    """A grasp file's grasps of (object, task): f32 [n, 61], none when the file has no array."""
    return known.get(f"{name}/{task}", np.zeros((0, D_GRASP), np.float32))


def _one_object(spec):
    """Object and grasps of one spec; its random numbers come from its own seed only, so the
    result does not depend on the number of workers."""
    name, cat, k, seed, run_seed = spec
    hand, targets = _WORKER["hand"], _WORKER["targets"]
    rng = np.random.default_rng([run_seed, seed])
    t0 = time.time()
    obj = _object(name, cat, k, seed)
    pts, mask, labels = obj["points"], obj["mask"], obj["labels"]
    grasps, stats, lines = {}, [], []
    for task, part in targets[cat].items():
        bit = labels.index(part)
        acc, tried, st_all = [], 0, {"pen_mm": [], "groups_touching": [], "on_target": []}
        for _round in range(3):
            g, st = synthesize_grasps(hand, pts, mask, bit, rng)
            tried += st["tried"]
            acc.append(g)
            for key in st_all:
                st_all[key] += st[key]
            if sum(len(a) for a in acc) >= MAX_GRASPS:
                break
        g = np.concatenate(acc)[:MAX_GRASPS]
        grasps[(name, task)] = g
        stats.append({"object": name, "category": cat, "task": task, "part": part, "tried": tried,
                      "accepted": sum(len(a) for a in acc), "kept": len(g), **st_all})
        lines.append(f"{task}->{part} {len(g)}/{tried}")
    return obj, grasps, stats, f"{name:<24} {time.time() - t0:5.1f}s  " + ", ".join(lines)


def _specs(rng, cats, n, split, base):
    out = []
    for ci, cat in enumerate(cats):
        for i in range(n):
            k = rng.uniform(0.78, 1.25, 3)
            out.append((f"{split}-{cat}-{i:02d}", cat, k, base + 1000 * ci + i))
    return out


def world_categories(world: str):
    """(training categories, held-out categories) of a world: ``six`` — the six-category model's five
    training categories and the held-out bottle; ``wide`` — the 14 + 4 categories of
    docs/DATASET.md, "The wider world"."""
    if world == "six":
        return TRAIN_CATEGORIES, [HELD_OUT_CATEGORY]
    if world == "wide":
        return WORLD_TRAIN, WORLD_HELD_OUT
    raise ValueError(f"unknown world {world!r} (six or wide)")


def split_specs(seed=7, train_per_cat=30, test_per_cat=4, held_out_objects=6, world="six"):
    """The (name, category, k, object seed) of every training and test object, as ``main``
    draws them from ``seed``: (train, test). ``tools/make_partial_split.py`` replays it to
    render views of the test objects."""
    train_cats, held_cats = world_categories(world)
    rng = np.random.default_rng(seed)
    train = _specs(rng, train_cats, train_per_cat, "train", 100000)
    test = _specs(rng, train_cats, test_per_cat, "test", 200000)
    test += _specs(rng, held_cats, held_out_objects, "novel", 300000)
    return train, test


def make_split(hand_path, specs, run_seed, workers, log, known=None):
    """specs: list of (name, category, k, seed). Returns objects, grasps and statistics (none when
    the grasps come from ``known``, a grasp file's ``{name}/{task}`` arrays)."""
    import multiprocessing as mp

    objects, grasps, stats = [], {}, []
    jobs = [(*sp, run_seed) for sp in specs]
    work = _one_object if known is None else _known_object
    with mp.get_context("fork").Pool(workers, initializer=_init_worker, initargs=(hand_path, known)) as pool:
        for obj, g, st, line in pool.imap(work, jobs):
            objects.append(obj)
            grasps.update(g)
            stats += st
            log("  " + line)
    return objects, grasps, stats


def summarise(stats, split):
    rows = {}
    for s in stats:
        r = rows.setdefault(s["category"], {"pairs": 0, "empty": 0, "kept": 0, "tried": 0, "accepted": 0,
                                            "pen": [], "touch": [], "on": []})
        r["pairs"] += 1
        r["empty"] += s["kept"] == 0
        r["kept"] += s["kept"]
        r["tried"] += s["tried"]
        r["accepted"] += s["accepted"]
        r["pen"] += s["pen_mm"]
        r["touch"] += s["groups_touching"]
        r["on"] += s["on_target"]
    lines = [f"| {split} category | (object, task) pairs | without a grasp | grasps kept | acceptance |"
             " mean pen. (mm, fast test) | mean segments touching | mean on-target share |",
             "|---|---|---|---|---|---|---|---|"]
    for cat, r in rows.items():
        mean = lambda a: sum(a) / len(a) if a else float("nan")  # noqa: E731
        lines.append(f"| {cat} | {r['pairs']} | {r['empty']} | {r['kept']} | {r['accepted'] / r['tried']:.1%} |"
                     f" {mean(r['pen']):.2f} | {mean(r['touch']):.2f} | {mean(r['on']):.2f} |")
    return "\n".join(lines)


# The grasp file: the optimiser's output (hours on 2 cores), committed so that the training data can
# be rebuilt in minutes (docs/DATASET.md, "The grasp file")

def grasp_meta(args, train, test) -> dict:
    """What a grasp file must have been made with to serve these arguments."""
    import hashlib

    return {"format": GRASP_FORMAT, "generator": "tools/make_dataset.py", "world": args.world,
            "seed": str(args.seed), "train_objects": str(len(train)), "test_objects": str(len(test)),
            "hand_sha256": hashlib.sha256(Path(args.hand).read_bytes()).hexdigest()}


def write_grasps(path: Path, grasps: dict, meta: dict, log) -> None:
    """Every (object, task)'s grasps as ``{name}/{task}`` f32 [n, 61] (none for n = 0)."""
    tensors = {f"{name}/{task}": np.ascontiguousarray(g, dtype=np.float32)
               for (name, task), g in sorted(grasps.items()) if len(g)}
    n = sum(len(g) for g in tensors.values())
    save_st(tensors, str(path), metadata={**meta, "grasps": str(n)})
    log(f"wrote {path}: {len(tensors)} (object, task) arrays, {n} grasps, f32 [n, {D_GRASP}]; "
        + ", ".join(f"{k}={v}" for k, v in sorted(meta.items())))


def read_grasps(path: Path, want: dict, specs=None) -> dict:
    """A grasp file's arrays, after checking that its metadata matches ``want``, that it holds
    the number of grasps its metadata says and, given the object ``specs``, no array of an
    object or task they do not have."""
    from safetensors import safe_open
    from safetensors.numpy import load_file

    with safe_open(str(path), framework="np") as f:
        meta = f.metadata() or {}
    for key, value in want.items():
        if meta.get(key) != value:
            raise SystemExit(f"{path}: metadata {key} is {meta.get(key)!r}, these arguments need {value!r}")
    arrays = load_file(str(path))
    for key, a in arrays.items():
        if a.dtype != np.float32 or a.ndim != 2 or a.shape[1] != D_GRASP:
            raise SystemExit(f"{path}: tensor {key} is {a.dtype} {list(a.shape)}, expected f32 [n, {D_GRASP}]")
    n = sum(len(a) for a in arrays.values())
    if str(n) != meta.get("grasps"):
        raise SystemExit(f"{path}: holds {n} grasps, its metadata says {meta.get('grasps')!r}")
    if specs is not None:
        targets = load_targets()
        known = {f"{name}/{task}" for name, cat, *_ in specs for task in targets[cat]}
        extra = sorted(set(arrays) - known)
        if extra:
            raise SystemExit(f"{path}: tensor {extra[0]} (and {len(extra) - 1} more) names no object and task "
                             "of these arguments")
    return arrays


CHECK_TOLERANCE = 1e-6  # the optimiser's floats differ across CPUs in the last bits (≤ 2.3e-8 seen)


def check_grasps(args, train, test, log) -> int:
    """Run the optimiser on a slice (the first ``--check-objects`` of each split) and compare its
    grasps with the grasp file: the same number of grasps for every (object, task) and every
    value within ``CHECK_TOLERANCE``. 0 when they agree, 1 (naming the arrays) otherwise. The
    same machine reproduces the bits; another CPU's vector paths may move the last ones."""
    known = read_grasps(args.check_grasps, grasp_meta(args, train, test), train + test)
    specs = train[:args.check_objects] + test[:args.check_objects]
    _, grasps, _ = make_split(args.hand, specs, args.seed, args.workers, log)
    bad, worst, same = [], 0.0, 0
    for (name, task), g in sorted(grasps.items()):
        ref = _known_grasps(known, name, task)
        g = np.ascontiguousarray(g, dtype=np.float32)
        if g.shape != ref.shape:
            bad.append(f"{name}/{task} ({list(g.shape)} vs {list(ref.shape)} in the file)")
            continue
        diff = float(np.abs(g - ref).max()) if len(g) else 0.0
        worst, same = max(worst, diff), same + (g.tobytes() == ref.tobytes())
        if not diff <= CHECK_TOLERANCE:
            bad.append(f"{name}/{task} (max |difference| {diff:.3g})")
    n = sum(len(g) for g in grasps.values())
    if bad:
        print(f"grasp file {args.check_grasps} differs from the optimiser on: " + ", ".join(bad))
        return 1
    print(f"grasp file {args.check_grasps}: {len(specs)} objects, {len(grasps)} (object, task) pairs, {n} grasps "
          f"agree ({same} pairs bit for bit, max |difference| {worst:.3g} ≤ {CHECK_TOLERANCE:g})")
    return 0


def check_eval_folder(folder: Path, test) -> None:
    """Refuse (SystemExit, before anything is written) to write the test split ``test`` (specs of
    ``split_specs``) into ``folder`` when it already holds PLY objects whose names are not this
    split's: the folder is another split (e.g. the six-category ``weights/eval`` under ``--world wide``),
    which writing would overwrite in part and leave mixed with the new one. Names only: a split of
    the same world and counts made with another ``--seed`` has the same names and is overwritten."""
    if not folder.is_dir():
        return
    ours = {f"{name}.ply" for name, *_ in test}
    stray = sorted(p.name for p in folder.glob("*.ply") if p.name not in ours)
    if stray:
        raise SystemExit(f"--eval-out {folder} holds {len(stray)} objects of another split (e.g. {stray[0]}); "
                         "nothing written: name an empty folder or the split's own (weights/eval for --world six, "
                         "weights/eval-wide for --world wide)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=TOOLS / "data")
    ap.add_argument("--eval-out", type=Path, default=None,
                    help="the test split's folder (default: weights/eval for --world six, weights/eval-wide for "
                         "--world wide); a folder that holds another split's objects is refused")
    ap.add_argument("--hand", type=Path, default=ROOT / "weights" / "hand-standin-right.safetensors")
    ap.add_argument("--train-per-cat", type=int, default=30)
    ap.add_argument("--test-per-cat", type=int, default=4)
    ap.add_argument("--held-out-objects", type=int, default=6)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--world", choices=["six", "wide"], default="six",
                    help="six: the six-category model's categories; wide: the 18 of docs/DATASET.md, \"The wider world\"")
    ap.add_argument("--stats-md", type=Path, default=None)
    ap.add_argument("--workers", type=int, default=2, help="processes (results do not depend on it)")
    ap.add_argument("--only", default=None, help="debug: one category, a few objects, nothing written")
    ap.add_argument("--grasps-out", type=Path, default=None,
                    help="also write every object's grasps (f32, bit for bit) to this grasp file")
    ap.add_argument("--from-grasps", type=Path, default=None,
                    help="take the grasps from this grasp file instead of the optimiser (minutes, not hours)")
    ap.add_argument("--check-grasps", type=Path, default=None,
                    help="run the optimiser on the first --check-objects objects of each split and compare "
                         "with this grasp file (same counts, values within 1e-6); nothing written")
    ap.add_argument("--check-objects", type=int, default=1)
    args = ap.parse_args(argv)
    if args.eval_out is None:
        args.eval_out = ROOT / "weights" / ("eval-wide" if args.world == "wide" else "eval")
    targets = load_targets()
    t0 = time.time()
    log = lambda s: print(f"[{time.time() - t0:7.1f}s] {s}", flush=True)  # noqa: E731

    hand = Hand(args.hand)
    log(f"thumb curl axes {hand.thumb_axes.tolist()}, palm anchors {hand.anchors}")
    if args.only:
        rng = np.random.default_rng(args.seed)
        specs = _specs(rng, [args.only], 2, "dbg", 90000)
        _, _, stats = make_split(args.hand, specs, args.seed, args.workers, log)
        print(summarise(stats, "debug"))
        return 0
    train, test = split_specs(args.seed, args.train_per_cat, args.test_per_cat, args.held_out_objects, args.world)
    held_cats = set(world_categories(args.world)[1])
    if args.check_grasps and (args.from_grasps or args.grasps_out):
        raise SystemExit("--check-grasps writes nothing: it takes neither --from-grasps nor --grasps-out")
    if args.check_grasps:
        return check_grasps(args, train, test, log)
    known = read_grasps(args.from_grasps, grasp_meta(args, train, test), train + test) if args.from_grasps else None
    check_eval_folder(args.eval_out, test)
    log(f"train: {len(train)} objects")
    tr_objs, tr_grasps, tr_stats = make_split(args.hand, train, args.seed, args.workers, log, known)
    log(f"test: {len(test)} objects")
    te_objs, te_grasps, te_stats = make_split(args.hand, test, args.seed, args.workers, log, known)
    if args.grasps_out:
        write_grasps(args.grasps_out, {**tr_grasps, **te_grasps}, grasp_meta(args, train, test), log)

    args.out.mkdir(parents=True, exist_ok=True)
    arrays, index = {}, []
    for split, objs, grs in (("train", tr_objs, tr_grasps), ("test", te_objs, te_grasps)):
        for o in objs:
            arrays[f"{o['name']}/points"] = o["points"]
            arrays[f"{o['name']}/mask"] = o["mask"].astype(np.int32)
            tasks = {}
            for task in targets[o["category"]]:
                g = grs[(o["name"], task)]
                if len(g):
                    arrays[f"{o['name']}/grasps/{task}"] = g.astype(np.float32)
                    tasks[task] = targets[o["category"]][task]
            index.append({"name": o["name"], "category": o["category"], "labels": o["labels"],
                          "tasks": tasks, "split": split, "k": o["k"], "seed": o["seed"]})
    np.savez_compressed(args.out / "dataset.npz", **arrays)
    (args.out / "index.json").write_text(json.dumps(index, indent=1))

    args.eval_out.mkdir(parents=True, exist_ok=True)
    gt, meta_objs = {}, []
    for o in te_objs:
        fname = f"{o['name']}.ply"
        write_ply(args.eval_out / fname, o["points"], o["mask"], o["category"], o["labels"], binary=True)
        # the object's solid beside it, for the grasp-success simulation (docs/SIMULATION.md)
        write_obj((args.eval_out / fname).with_suffix(".obj"), make_solid_k(o["category"], o["k"]),
                  comments=[f"category {o['category']}"])
        tasks = {}
        for task in targets[o["category"]]:
            g = te_grasps[(o["name"], task)]
            tasks[task] = targets[o["category"]][task]
            if len(g):
                gt[f"{o['name']}/{task}"] = torch.from_numpy(g.astype(np.float32))
        split = "held-out category" if o["category"] in held_cats else "held-out object"
        meta_objs.append({"name": o["name"], "file": fname, "category": o["category"], "split": split,
                          "tasks": tasks})
    save_st(gt, str(args.eval_out / "ground-truth.safetensors"),
            metadata={"format": "partdex-eval/1", "objects": json.dumps(meta_objs, separators=(",", ":")),
                      "generator": "tools/make_dataset.py", "seed": str(args.seed)})
    if known is not None:
        log(f"rebuilt from {args.from_grasps}: {sum(len(g) for g in tr_grasps.values())} training grasps, "
            f"{sum(len(g) for g in te_grasps.values())} test grasps (no statistics: the optimiser did not run)")
        return 0
    md = ["## Statistics (generated by `tools/make_dataset.py`)", "",
          f"Seed {args.seed}; {len(tr_objs)} training objects, {len(te_objs)} test objects; "
          f"{sum(len(g) for g in tr_grasps.values())} training grasps, "
          f"{sum(len(g) for g in te_grasps.values())} test grasps; {time.time() - t0:.0f} s on this machine.",
          "", summarise(tr_stats, "train"), "", summarise(te_stats, "test"), ""]
    text = "\n".join(md)
    print(text)
    if args.stats_md:
        args.stats_md.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
