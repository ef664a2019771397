"""The training data: prepared clouds of every object and part, the description tokens, the
ground-truth filter and the batches (see ``partdex_tools.train.cli`` for the recipe)."""

from __future__ import annotations

import json
import os
import pickle
import time
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple, Optional

import numpy as np
import torch

from partdex_ref import rng as prng
from partdex_ref.model import ball_query, fps, pad_tokens

MIN_PART_POINTS = 64
LAMBDA = 0.005  # λ of the consistency measure (docs/MODEL.md, "Consistency and selection" default), m


class SALayer(NamedTuple):
    """The reference's FPS and ball-query indices of one set-abstraction layer of one cloud."""

    fps: torch.Tensor  # [npoint] int16 (int32 for clouds of ≥ 32768 points)
    group: torch.Tensor  # [npoint, nsample] int16


@dataclass(frozen=True)
class Cloud:
    """One resampled cloud, its SA indices and, once the encoders are frozen, its tokens."""

    xyz: torch.Tensor  # [n_points, 3]
    layers: list  # [SALayer] per SA layer
    features: Optional[torch.Tensor] = None  # [npoint_last, C], cached by ``step.freeze_encoders``


@dataclass
class TrainObject:
    """One object of the dataset with its clouds and ground-truth grasps."""

    entry: dict  # its ``index.json`` entry: name, category, labels, tasks, split, k
    object_clouds: list  # [Cloud] per resample
    part_clouds: dict  # part label -> [Cloud] per resample (parts of ≥ MIN_PART_POINTS points)
    grasps: dict  # task -> [n, d_x] f32
    views: list = None  # [View] single-view partial clouds (``--partial-views``; training objects)
    centre: torch.Tensor = None  # [3] (``add_hand_centres``, for ``--pairing task-or-off``)
    hand_centres: dict = None  # task -> [n, 3] posed hands' centres (``add_hand_centres``)

    @property
    def name(self) -> str:
        return self.entry["name"]

    @property
    def category(self) -> str:
        return self.entry["category"]

    @property
    def split(self) -> str:
        return self.entry["split"]


@dataclass
class View:
    """One single-view partial cloud of an object (docs/DATASET.md, "Partial views"): its
    resampled object cloud and the clouds of the parts it shows with ≥ MIN_PART_POINTS points."""

    object_cloud: Cloud
    part_clouds: dict  # part label -> Cloud


class Tokens(NamedTuple):
    """Description-bank tokens padded to text_len and their validity mask."""

    feats: torch.Tensor  # [text_len, text_dim]
    valid: torch.Tensor  # [text_len] bool


class GraspRef(NamedTuple):
    """One ground-truth grasp: ``objects[obj].grasps[task][grasp]``."""

    obj: int
    task: str
    grasp: int


@dataclass(frozen=True)
class Draw:
    """One draw of a batch: (object, task, conditioning part, resampled clouds, description
    variants) and ``group`` ground-truth grasps of that (object, task)."""

    grasps: torch.Tensor  # [group, d_x]
    obj: Cloud
    part: Cloud
    cat_text: Tokens
    part_text: Tokens


# ---------------------------------------------------------------------------------------------
# Clouds and their indices, cached


def index_cloud(xyz: np.ndarray, cfg: dict, radii) -> list:
    """FPS/ball-query indices of every SA layer for one cloud [n_points, 3] (reference functions)."""
    out, cur = [], xyz[None].astype(np.float32)
    for npoint, r, ns in zip(cfg["sa_npoint"], radii, cfg["sa_nsample"]):
        fidx = fps(cur, npoint)
        centres = cur[np.arange(1)[:, None], fidx]
        gidx = ball_query(cur, centres, r, ns)
        out.append(SALayer(torch.from_numpy(fidx[0]).to(torch.int16 if cur.shape[1] < 32768 else torch.int32),
                           torch.from_numpy(gidx[0]).to(torch.int16)))
        cur = centres
    return out


def _prepare_object(oi: int, entry: dict, arrays, cfg: dict, resamples: int) -> TrainObject:
    """The object's ``resamples`` seeded draws of its cloud and of every usable part's cloud
    (as the runtime resamples, docs/ENGINE.md), indexed."""
    pts = arrays[f"{entry['name']}/points"]
    mask = arrays[f"{entry['name']}/mask"].astype(np.uint32)
    n = cfg["n_points"]
    object_clouds = []
    for r in range(resamples):
        seed = 1_000_003 * (oi + 1) + r
        sel = prng.resample_indices(prng.stream_seed(seed, prng.TAG_RESAMPLE_OBJECT), len(pts), n)
        xyz = pts[sel]
        object_clouds.append(Cloud(torch.from_numpy(xyz), index_cloud(xyz, cfg, cfg["sa_radius"])))
    part_clouds = {}
    for pn, label in enumerate(entry["labels"]):
        avail = np.flatnonzero((mask >> pn) & 1)
        if len(avail) < MIN_PART_POINTS:
            continue
        lst = []
        for r in range(resamples):
            seed = 1_000_003 * (oi + 1) + r
            sel = prng.resample_indices(prng.stream_seed(seed, prng.TAG_RESAMPLE_PART, pn), len(avail), n)
            xyz = pts[avail[sel]]
            lst.append(Cloud(torch.from_numpy(xyz), index_cloud(xyz, cfg, cfg["sa_radius_part"])))
        part_clouds[label] = lst
    grasps = {t: torch.from_numpy(arrays[f"{entry['name']}/grasps/{t}"]) for t in entry["tasks"]}
    return TrainObject(entry, object_clouds, part_clouds, grasps)


VIEW_SEED = 13  # the views' own stream, apart from the eval split's (seed 11)


def prepare_views(oi: int, entry: dict, cfg: dict, views: int) -> list:
    """``views`` single-view partial clouds of a training object (``partial_view.random_view``
    and ``render`` on a dense sample of the same object: its category, proportions ``k`` and
    seed from ``index.json``), each resampled once as the runtime resamples and indexed."""
    from ..make_objects import make_object_k
    from ..partial_view import DENSE_POINTS, random_view, render

    dense, dmask, labels = make_object_k(entry["category"], entry["k"], entry["seed"], DENSE_POINTS)
    rng = np.random.default_rng([VIEW_SEED, entry["seed"]])
    n, out = cfg["n_points"], []
    for v in range(views):
        az, el, dist = random_view(rng)
        pts, mask, _ = render(dense, dmask, azimuth=az, elevation=el, distance=dist, rng=rng)
        mask = mask.astype(np.uint32)
        seed = 1_000_003 * (oi + 1) + 7919 * (v + 1)
        sel = prng.resample_indices(prng.stream_seed(seed, prng.TAG_RESAMPLE_OBJECT), len(pts), n)
        xyz = pts[sel]
        obj = Cloud(torch.from_numpy(xyz), index_cloud(xyz, cfg, cfg["sa_radius"]))
        parts = {}
        for pn, label in enumerate(labels):
            avail = np.flatnonzero((mask >> pn) & 1)
            if len(avail) < MIN_PART_POINTS:
                continue
            sel = prng.resample_indices(prng.stream_seed(seed, prng.TAG_RESAMPLE_PART, pn), len(avail), n)
            xyz = pts[avail[sel]]
            parts[label] = Cloud(torch.from_numpy(xyz), index_cloud(xyz, cfg, cfg["sa_radius_part"]))
        out.append(View(obj, parts))
    return out


def _cloud_to_cache(c: Cloud):
    return (c.xyz, [(layer.fps, layer.group) for layer in c.layers])


def _cloud_from_cache(c) -> Cloud:
    xyz, layers = c
    return Cloud(xyz, [SALayer(f, g) for f, g in layers])


def _to_cache(objects) -> list:
    """The cache's plain form (dicts, tuples and tensors; unchanged since the first runs)."""
    return [{**o.entry,
             "clouds": {"object": [_cloud_to_cache(c) for c in o.object_clouds],
                        "parts": {k: [_cloud_to_cache(c) for c in v] for k, v in o.part_clouds.items()}},
             "grasps": o.grasps} for o in objects]


def _from_cache(cached) -> list:
    objects = []
    for d in cached:
        entry = {k: v for k, v in d.items() if k not in ("clouds", "grasps")}
        clouds = d["clouds"]
        objects.append(TrainObject(entry, [_cloud_from_cache(c) for c in clouds["object"]],
                                   {k: [_cloud_from_cache(c) for c in v] for k, v in clouds["parts"].items()},
                                   d["grasps"]))
    return objects


def prepare(data: Path, cfg_name: str, cfg: dict, resamples: int, log, views: int = 0) -> list:
    """Resampled clouds and their SA indices for every object and usable part, cached in
    ``{data}/prep-{cfg_name}-r{resamples}.pt``: [TrainObject] in ``index.json``'s order. With
    ``views`` > 0, also that many partial views of every training object (``prepare_views``),
    cached in ``{data}/views-{cfg_name}-v{views}.pt``."""
    objects = _prepare_complete(data, cfg_name, cfg, resamples, log)
    if views:
        cache = data / f"views-{cfg_name}-v{views}.pt"
        if cache.exists():
            cached = torch.load(cache, weights_only=False)
        else:
            cached, t0 = {}, time.time()
            jobs = [(oi, o.entry, cfg, views) for oi, o in enumerate(objects) if o.split == "train"]
            for done, ((oi, *_), vs) in enumerate(zip(jobs, _in_parallel(_views_job, jobs))):
                cached[objects[oi].name] = vs
                if done % 20 == 0:
                    log(f"rendered views of {done + 1}/{len(jobs)} training objects ({time.time() - t0:.0f} s)")
            torch.save(cached, cache)
        for o in objects:
            if o.name in cached:
                o.views = [View(_cloud_from_cache(oc), {k: _cloud_from_cache(c) for k, c in pc.items()})
                           for oc, pc in cached[o.name]]
    return objects


def _views_job(job):
    """``prepare_views`` of one object, in the cache's plain form."""
    return [(_cloud_to_cache(v.object_cloud), {k: _cloud_to_cache(c) for k, c in v.part_clouds.items()})
            for v in prepare_views(*job)]


def _init_worker():
    """A preparation worker: one torch thread (the workers already use every core)."""
    torch.set_num_threads(1)


def _pickled(fn, job) -> bytes:
    """``fn(job)`` pickled plainly, so its tensors travel as bytes, not as shared-memory handles."""
    return pickle.dumps(fn(job))


def _in_parallel(fn, jobs, workers: int | None = None):
    """``fn`` over ``jobs`` in order, in ``workers`` forked processes (default: one per core this
    process may run on): each job is a pure function of its arguments (seeded per object), so
    the results do not depend on the worker count."""
    import functools
    import multiprocessing as mp

    workers = min(len(jobs), workers or len(os.sched_getaffinity(0)))
    if workers <= 1:
        yield from map(fn, jobs)
        return
    with mp.get_context("fork").Pool(workers, initializer=_init_worker) as pool:
        for out in pool.imap(functools.partial(_pickled, fn), jobs):
            yield pickle.loads(out)


def _object_job(job):
    """``_prepare_object`` of one object of the dataset folder ``job[0]``."""
    data, oi, entry, cfg, resamples = job
    return _prepare_object(oi, entry, np.load(data / "dataset.npz"), cfg, resamples)


def _prepare_complete(data: Path, cfg_name: str, cfg: dict, resamples: int, log) -> list:
    cache = data / f"prep-{cfg_name}-r{resamples}.pt"
    if cache.exists():
        return _from_cache(torch.load(cache, weights_only=False))
    index = json.loads((data / "index.json").read_text())
    objects = []
    t0 = time.time()
    jobs = [(data, oi, entry, cfg, resamples) for oi, entry in enumerate(index)]
    for oi, o in enumerate(_in_parallel(_object_job, jobs)):
        objects.append(o)
        if oi % 20 == 0:
            log(f"prepared {oi + 1}/{len(index)} objects ({time.time() - t0:.0f} s)")
    torch.save(_to_cache(objects), cache)
    return objects


# ---------------------------------------------------------------------------------------------
# The ground-truth filter of --consistent-only


def _own_part_flags(hand, pts: torch.Tensor, parts: list, grasps: torch.Tensor, target: int) -> list:
    """For each grasp [n, d_x], whether the consistency measure run on it alone selects part
    ``target`` among ``parts`` (point indices per part): [bool]."""
    from partdex_ref.select import consistency, select

    ok = []
    if len(grasps):
        verts, _ = hand.forward(grasps)
        surf = hand.surface_points(verts)
        for i in range(len(grasps)):
            d = torch.cdist(pts, surf[i]).min(dim=1).values.numpy()
            e = [consistency(d[p], LAMBDA) if len(p) >= MIN_PART_POINTS else -1.0 for p in parts]
            ok.append(select(e) == target)
    return ok


_HAND = {}  # hand path -> HandModel, loaded once per process by ``_consistency_job``


def _consistency_job(job) -> dict:
    """``_own_part_flags`` for every task of one object of the dataset folder ``job[0]``:
    ``{task: [bool]}`` (plain lists: see ``consistent_grasps``)."""
    data, hand_path, entry = job
    if hand_path not in _HAND:
        from partdex_ref.hand import HandModel
        from partdex_ref.io import read_hand

        _, arrays = read_hand(hand_path)
        _HAND[hand_path] = HandModel(arrays, dtype=torch.float32)
    arrays = np.load(data / "dataset.npz")
    pts = torch.from_numpy(arrays[f"{entry['name']}/points"]).float()
    mask = arrays[f"{entry['name']}/mask"].astype(np.int64)
    parts = [np.flatnonzero((mask >> b) & 1) for b in range(len(entry["labels"]))]
    return {task: _own_part_flags(_HAND[hand_path], pts, parts,
                                  torch.from_numpy(arrays[f"{entry['name']}/grasps/{task}"]).float(),
                                  entry["labels"].index(target))
            for task, target in entry["tasks"].items()}


def consistent_grasps(data: Path, hand_path: Path, log, workers: int | None = None) -> dict:
    """For every ground-truth grasp, whether the consistency measure (docs/MODEL.md, "Consistency
    and selection": λ = 5 mm, parts of ≥ 64 points, ties to the lowest part) run on that grasp
    alone picks the part its task calls for. A body grasp of a mug usually scores higher on the
    rim or the base it also touches (a larger share of a smaller part), so it teaches candidates a
    grasp the selection then assigns to another part. ``{name}/grasps/{task}`` → bool tensor;
    cached in ``{data}/consistent.pt``.

    One job per object in ``workers`` forked processes (``_in_parallel``; default one per core),
    whose memory goes back when the pool closes; the flags travel and stay as plain lists until
    every object is done. The earlier single-process loop grew by about 20 MB per object on the
    wide world (12 GB after 5 min, about half of its 500 objects, when it was stopped) and stayed
    flat with glibc's ``MALLOC_MMAP_THRESHOLD_=65536``: heap fragmentation between the large
    distance matrices and the small results kept alive."""
    cache = data / "consistent.pt"
    if cache.exists():
        return torch.load(cache, weights_only=False)
    index = json.loads((data / "index.json").read_text())
    flags, t0 = {}, time.time()
    jobs = [(data, hand_path, entry) for entry in index]
    for oi, (entry, per_task) in enumerate(zip(index, _in_parallel(_consistency_job, jobs, workers))):
        for task, ok in per_task.items():
            flags[f"{entry['name']}/grasps/{task}"] = ok
        if oi % 50 == 0:
            log(f"consistency of the ground truth: {oi + 1}/{len(index)} objects ({time.time() - t0:.0f} s)")
    out = {k: torch.tensor(v, dtype=torch.bool) for k, v in flags.items()}
    n = sum(int(v.sum()) for v in out.values())
    log(f"consistency of the ground truth: {n} of {sum(len(v) for v in out.values())} grasps pick their "
        f"own part ({time.time() - t0:.0f} s)")
    torch.save(out, cache)
    return out


def keep_consistent(objects, ok: dict) -> None:
    """Draw only the consistent grasps of each training (object, task) from now on."""
    for o in objects:
        if o.split == "train":
            o.grasps = {t: g[ok[f"{o.name}/grasps/{t}"]] for t, g in o.grasps.items()}


# ---------------------------------------------------------------------------------------------
# Descriptions, grasp lists and batches


class Texts:
    """Description-bank tokens, padded to text_len, with their validity masks."""

    def __init__(self, path: Path, text_len: int):
        from partdex_ref.io import read_bank

        _, entries = read_bank(path)
        self.padded = {k: Tokens(*map(torch.from_numpy, pad_tokens(v, text_len))) for k, v in entries.items()}
        self.variants = {}
        for k in entries:
            base, _, var = k.rpartition("/")
            self.variants.setdefault(base, []).append(k)

    def draw(self, base: str, gen: np.random.Generator) -> Tokens:
        keys = self.variants[base]
        return self.padded[keys[int(gen.integers(len(keys)))]]


def grasp_refs(objects, train_split: bool) -> list:
    """Every grasp of the training (or the held-out) objects, in order: [GraspRef]."""
    return [GraspRef(oi, t, gi) for oi, o in enumerate(objects) if (o.split == "train") == train_split
            for t, g in o.grasps.items() for gi in range(len(g))]


def per_task_weights(objects, refs: list) -> np.ndarray:
    """``--draws per-task``: the probability of drawing each of ``refs`` ([GraspRef]) such that
    every (category, task) of them weighs the same, 1 / (number of pairs), whatever number of
    grasps the generator found for it; within a pair, every grasp alike. [len(refs)] f64, sum 1.
    (Per grasp, the trigger sprayer's ``use`` has 24 of the 10 842 training grasps and its
    ``hold`` 302: docs/DATASET.md, "Draws".)"""
    keys = [(objects[r.obj].category, r.task) for r in refs]
    counts: dict = {}
    for k in keys:
        counts[k] = counts.get(k, 0) + 1
    w = np.array([1.0 / (len(counts) * counts[k]) for k in keys], dtype=np.float64)
    return w / w.sum()


OFF_DISTANCE = 0.10  # m: how far ``--pairing task-or-off`` moves a non-task part's grasps out


def make_batch(objects, texts: Texts, samples, gen: np.random.Generator, batch: int, group: int,
               partial_share: float = 0.0, task_part_share: Optional[float] = None,
               weights: Optional[np.ndarray] = None) -> list:
    """A batch of ``batch`` grasps in ``batch // group`` draws ([Draw]): a draw is one (object,
    task, conditioning part, resampled clouds, description variants) with ``group`` of that
    (object, task)'s ground-truth grasps, so each encoder runs once per draw. The conditioning
    part is any part of the object, drawn uniformly.

    With ``partial_share`` > 0, that share of the draws (of objects with views) sees one of the
    object's partial views instead, among those that show the task's part (its ground truth is
    on that part: a view that hides it would teach grasps of an unseen part); the conditioning
    part is then one the view shows. With 0 the draws are those of a run without views, bit for
    bit (no extra random numbers).

    With ``task_part_share`` (``--pairing task-or-off``), the conditioning part is the task's
    part with that probability and otherwise one of the others, uniformly; a draw conditioned on
    another part gets its grasps moved ``OFF_DISTANCE`` out (``off_part``), so only the task's
    part draws a hand onto the object and the part's text and geometry carry the choice. With
    None the pairing is the uniform one above, bit for bit.

    A draw's (object, task) is that of one of ``samples`` ([GraspRef]), drawn uniformly (every
    grasp alike, ``weights`` None: the draws of earlier runs, bit for bit) or with the
    probabilities ``weights`` [len(samples)] (``per_task_weights``)."""
    rows = []
    n = max(1, batch // group)
    picks = gen.integers(len(samples), size=n) if weights is None else gen.choice(len(samples), size=n, p=weights)
    for p in picks:
        ref = samples[p]
        o = objects[ref.obj]
        target = o.entry["tasks"][ref.task]
        if partial_share > 0 and o.views and gen.random() < partial_share:
            shown = [v for v in o.views if target in v.part_clouds]
            if shown:
                v = shown[int(gen.integers(len(shown)))]
                label = _conditioning_part(list(v.part_clouds.keys()), target, gen, task_part_share)
                obj, part = v.object_cloud, v.part_clouds[label]
                rows.append(_draw(o, ref, label, obj, part, texts, gen, group, task_part_share, target))
                continue
        label = _conditioning_part(list(o.part_clouds.keys()), target, gen, task_part_share)
        obj = o.object_clouds[int(gen.integers(len(o.object_clouds)))]
        part = o.part_clouds[label][int(gen.integers(len(o.part_clouds[label])))]
        rows.append(_draw(o, ref, label, obj, part, texts, gen, group, task_part_share, target))
    return rows


def _conditioning_part(labels: list, target: str, gen: np.random.Generator, task_part_share) -> str:
    """The conditioning part of one draw: uniform over ``labels`` (``task_part_share`` None), or
    the task's part ``target`` with probability ``task_part_share`` and another one otherwise."""
    if task_part_share is None:
        return labels[int(gen.integers(len(labels)))]
    others = [lb for lb in labels if lb != target]
    if target in labels and (not others or gen.random() < task_part_share):
        return target
    return others[int(gen.integers(len(others)))]


def off_part(g: torch.Tensor, hand_centres: torch.Tensor, centre: torch.Tensor,
             distance: float = OFF_DISTANCE) -> torch.Tensor:
    """Grasps [n, 61] with their translation τ (the last 3) moved ``distance`` m along the line
    from the object's ``centre`` [3] to each posed hand's centre ``hand_centres`` [n, 3] (+z
    where they coincide): the same hand, moved out away from the object (docs/DATASET.md,
    "Pairings")."""
    out = g.clone()
    d = hand_centres - centre
    norm = d.norm(dim=1, keepdim=True)
    up = torch.tensor([0.0, 0.0, 1.0], dtype=g.dtype).expand_as(d)
    u = torch.where(norm > 1e-6, d / norm.clamp_min(1e-6), up)
    out[:, 58:61] += distance * u
    return out


def add_hand_centres(objects, hand_path: Path) -> None:
    """Each object's ``hand_centres`` (task -> [n, 3], the mean of the posed stand-in hand's
    vertices for every ground-truth grasp) and ``centre`` (mean of its first object cloud), which
    ``off_part`` moves along."""
    from partdex_ref.hand import HandModel
    from partdex_ref.io import read_hand

    _, arrays = read_hand(str(hand_path))
    model = HandModel(arrays, dtype=torch.float64)
    with torch.no_grad():
        for o in objects:
            o.centre = o.object_clouds[0].xyz.mean(dim=0)
            o.hand_centres = {t: model.forward(g)[0].mean(dim=1).to(g.dtype) if len(g) else g[:, :3]
                              for t, g in o.grasps.items()}


def _draw(o, ref, label, obj, part, texts, gen, group, task_part_share=None, target=None) -> Draw:
    """One draw's descriptions and grasps (the random numbers in the order of the first runs)."""
    cat_text = texts.draw(f"cat/{o.category}/{ref.task}", gen)
    part_text = texts.draw(f"part/{o.category}/{label}", gen)
    g = o.grasps[ref.task]
    gi = torch.from_numpy(gen.integers(len(g), size=group))
    grasps = g[gi]
    if task_part_share is not None and label != target:
        grasps = off_part(grasps, o.hand_centres[ref.task][gi], o.centre)
    return Draw(grasps, obj, part, cat_text, part_text)


def dataset_text(objects) -> str:
    """The training split as ``trained_on`` names it (all of its grasps, before any filter)."""
    n_obj = sum(o.split == "train" for o in objects)
    n_g = sum(len(g) for o in objects if o.split == "train" for g in o.grasps.values())
    cats = sorted({o.category for o in objects if o.split == "train"})
    return (f"synthetic task-oriented grasps (tools/make_dataset.py): {n_g} grasps on {n_obj} objects of "
            f"{', '.join(cats)}; stand-in hand")
