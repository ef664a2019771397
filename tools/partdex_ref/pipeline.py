"""One request end to end in the reference (docs/ENGINE.md), returning every intermediate.

A request is a dict:
  points [N, 3] f32 (metres), part_mask [N] uint16 (bit n = part n), part_labels [P],
  f_cat [T_c, T_d] (category/task description tokens), f_part [P] of [T_p, T_d],
  seed (u64), samples (K per part), lam (λ, metres), min_part_points, and optionally
  sampler (kind "ddpm"|"ddim", steps (0 = T), eta) — the paper's ("ddpm", 0, 0.0) by default.
Candidates are (part n, sample k) for every part with enough points, n ascending, then k.
"""

from __future__ import annotations

import numpy as np
import torch

from . import rng
from .diffusion import Schedule, sample
from .hand import HandModel
from .model import PartDexTOG, pad_tokens
from .select import consistency, min_distances, select

STATUS_USED, STATUS_TOO_FEW = "used", "too_few_points"


def part_points(points: np.ndarray, mask: np.ndarray, n: int) -> np.ndarray:
    """Indices (ascending) of the points whose mask has bit n."""
    return np.flatnonzero((mask.astype(np.uint32) >> n) & 1)


def resample(points: np.ndarray, idx_avail: np.ndarray, stream: int, n_points: int):
    sel = rng.resample_indices(stream, len(idx_avail), n_points)
    return idx_avail[sel], points[idx_avail[sel]]


@torch.no_grad()
def run_request(model: PartDexTOG, schedule: Schedule, hand: HandModel, req: dict) -> dict:
    cfg = model.cfg
    pts = np.asarray(req["points"], dtype=np.float32)
    mask = np.asarray(req["part_mask"], dtype=np.uint16)
    seed, K, lam = int(req["seed"]), int(req["samples"]), float(req["lam"])
    n_parts = len(req["part_labels"])
    if int(mask.max(initial=0)) >> n_parts:
        raise ValueError("part_mask has bits for parts that are not listed")
    out = {}
    obj_sel, obj_xyz = resample(pts, np.arange(len(pts)), rng.stream_seed(seed, rng.TAG_RESAMPLE_OBJECT),
                                cfg["n_points"])
    out["obj_index"] = obj_sel
    obj_all = model.encode_object(torch.from_numpy(obj_xyz)[None], return_all=True)
    out["obj_sa"] = [(x[0].numpy(), f[0].numpy()) for x, f in obj_all]
    obj_geo = obj_all[-1][1]
    f_cat, cat_valid = pad_tokens(req["f_cat"], cfg["text_len"])
    status, parts_used, part_sa, ctxs, masks, fcps, part_idx, part_sets = [], [], {}, [], [], {}, {}, {}
    for n in range(n_parts):
        avail = part_points(pts, mask, n)
        part_sets[n] = avail
        if len(avail) < int(req["min_part_points"]):
            status.append(STATUS_TOO_FEW)
            continue
        status.append(STATUS_USED)
        parts_used.append(n)
        sel, xyz = resample(pts, avail, rng.stream_seed(seed, rng.TAG_RESAMPLE_PART, n), cfg["n_points"])
        part_idx[n] = sel
        p_all = model.encode_part(torch.from_numpy(xyz)[None], return_all=True)
        part_sa[n] = [(x[0].numpy(), f[0].numpy()) for x, f in p_all]
        f_part, part_valid = pad_tokens(req["f_part"][n], cfg["text_len"])
        ctx, cmask, fcp = model.condition(obj_geo, p_all[-1][1], torch.from_numpy(f_cat)[None],
                                          torch.from_numpy(f_part)[None],
                                          torch.from_numpy(cat_valid)[None],
                                          torch.from_numpy(part_valid)[None])
        ctxs.append(ctx[0])
        masks.append(cmask[0])
        fcps[n] = fcp[0].numpy()
    out.update(status=status, parts_used=parts_used, part_sa=part_sa, part_index=part_idx,
               f_cat_part=fcps, context={n: c.numpy() for n, c in zip(parts_used, ctxs)},
               context_mask={n: m.numpy() for n, m in zip(parts_used, masks)})
    if not parts_used:
        raise ValueError("no part has enough points")
    cands = [(n, k) for n in parts_used for k in range(K)]
    noise = np.stack([rng.candidate_noise(seed, n, k, schedule.T, cfg["d_x"]) for n, k in cands])
    ctx_b = torch.stack([ctxs[parts_used.index(n)] for n, _ in cands])
    mask_b = torch.stack([masks[parts_used.index(n)] for n, _ in cands])
    trace = {}
    kind, steps, eta = req.get("sampler", ("ddpm", 0, 0.0))
    x0 = sample(model.eps_model, schedule, ctx_b, mask_b, torch.from_numpy(noise), trace,
                steps=steps, sampler=kind, eta=eta)
    g = model.normalizer.denormalize(x0)
    verts, joints = hand.forward(g)
    surface = hand.surface_points(verts)
    e_vals, dists = [], []
    for i, (n, _) in enumerate(cands):
        d = min_distances(pts[part_sets[n]], surface[i])
        dists.append(d)
        e_vals.append(consistency(d, lam))
    best = select(e_vals)
    out.update(candidates=cands, noise=noise, eps_first=trace["eps_first"].numpy(),
               x_first=trace["x_first"].numpy(), grasp_norm=x0.numpy(), grasp=g.numpy(),
               verts=verts.numpy(), joints=joints.numpy(), E=np.array(e_vals), min_dist=dists,
               best=best)
    return out
