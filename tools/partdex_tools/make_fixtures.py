"""Regenerate tests/fixtures/ from the PyTorch reference (bit-identical on re-run).

For each config in (tiny, paper): a synthesised model (tiny: the file itself, in f32/f16/bf16;
paper: only a per-tensor sha256 manifest, since the Rust side re-synthesises the weights), a
description bank, a fixture request (procedural mug-like object with 4 overlapping parts, one
too small), every intermediate of the reference's answer, and the answers of a few few-step
samplers (SAMPLER_CASES). Also a MANO-shaped test hand.

  tools/.venv/bin/python tools/make_fixtures.py [--only tiny|paper]
"""

from __future__ import annotations

import argparse
import hashlib
import json

import numpy as np
import torch

from partdex_ref import rng
from partdex_ref.config import SCHEDULE, get_config, tensor_specs
from partdex_ref.diffusion import Schedule
from partdex_ref.hand import PARENTS, HandModel
from partdex_ref.io import read_bank, synth_source_sha256, write_bank, write_hand, write_model
from partdex_ref.model import PartDexTOG, load_weights
from partdex_ref.st import save as save_file
from partdex_ref.pipeline import STATUS_USED, run_request
from partdex_ref.synth import synthesize

from .paths import ROOT

FIX = ROOT / "tests" / "fixtures"
MODEL_SEEDS = {"tiny": 1, "paper": 2024}
REQUEST_SEED = 7
SAMPLES = 2
LAMBDA = 0.06  # generous λ (m) so that untrained grasps give E > 0 for some candidates
MIN_PART_POINTS = 64
PART_LABELS = ["body", "handle", "rim", "logo"]
VARIANTS = 2
# few-step sampler cases (docs/MODEL.md, "Samplers"): (name, kind, steps, eta); each adds
# `sampler.NAME.grasp_norm`, `.E` and `.best` to the request fixture
SAMPLER_CASES = [("ddim-10", "ddim", 10, 0.0), ("ddpm-10", "ddpm", 10, 0.0), ("ddim-5-eta0.5", "ddim", 5, 0.5)]


def fixture_object():
    """Mug-like cloud (metres): body 2400, handle 700; rim ⊂ body top; logo ⊂ body (30 pts)."""
    g = np.random.default_rng(12345)
    th = g.uniform(0, 2 * np.pi, 2400)
    z = g.uniform(0, 0.1, 2400)
    body = np.stack([0.04 * np.cos(th), 0.04 * np.sin(th), z], 1)
    a = g.uniform(-np.pi / 2, np.pi / 2, 700)
    b = g.uniform(0, 2 * np.pi, 700)
    R, r = 0.03, 0.007
    handle = np.stack([0.04 + (R + r * np.cos(b)) * np.cos(a), r * np.sin(b), 0.05 + (R + r * np.cos(b)) * np.sin(a)], 1)
    pts = np.concatenate([body, handle]).astype(np.float32)
    mask = np.zeros(len(pts), dtype=np.uint16)
    mask[:2400] |= 1
    mask[2400:] |= 2
    rim = np.flatnonzero(pts[:2400, 2] > 0.092)
    mask[rim] |= 4
    logo = np.flatnonzero((np.abs(np.arctan2(pts[:2400, 1], pts[:2400, 0]) - 3.0) < 0.2)
                          & (np.abs(pts[:2400, 2] - 0.05) < 0.008))[:30]
    mask[logo] |= 8
    return pts, mask


def test_hand():
    """A MANO-shaped (778 vertices, 1538 faces, 16 joints) test hand: arrays only, not a mesh.

    Vertices are clustered around plausible joint positions (fingers along −x, palm −y), each
    skinned to its joint (0.7) and its parent (0.3); small random shape and pose blend shapes.
    """
    g = np.random.default_rng(778)
    joints = np.zeros((16, 3))
    joints[0] = [0.0, 0.0, 0.0]
    base = {1: [-0.09, 0.0, 0.02], 4: [-0.095, 0.0, 0.0], 7: [-0.08, 0.0, -0.04], 10: [-0.09, 0.0, -0.02],
            13: [-0.03, -0.01, 0.03]}
    for j0, p in base.items():
        step = np.array([-0.03, 0.0, 0.0]) if j0 != 13 else np.array([-0.025, 0.0, 0.015])
        for i in range(3):
            joints[j0 + i] = np.array(p) + i * step
    owner = np.arange(778) % 16
    v = joints[owner] + g.normal(0, 0.008, (778, 3))
    weights = np.zeros((778, 16))
    for vi, j in enumerate(owner):
        p = PARENTS[j]
        if p < 0:
            weights[vi, j] = 1.0
        else:
            weights[vi, j], weights[vi, p] = 0.7, 0.3
    jreg = np.zeros((16, 778))
    for j in range(16):
        ids = np.flatnonzero(owner == j)
        jreg[j, ids] = 1.0 / len(ids)
    # shift the template so that J_regressor reproduces the designed joints exactly
    v += (joints - jreg @ v)[owner]
    shapedirs = g.normal(0, 0.002, (778, 3, 10))
    posedirs = np.where(g.uniform(size=(778, 3, 135)) < 0.05, g.normal(0, 0.001, (778, 3, 135)), 0.0)
    faces = np.stack([np.arange(1538) % 778, (np.arange(1538) * 7 + 1) % 778, (np.arange(1538) * 13 + 5) % 778], 1)
    tips = [int(np.flatnonzero(owner == j)[0]) for j in (15, 3, 6, 12, 9)]
    wrist = np.flatnonzero(owner == 0)[:16]
    return {"v_template": v, "shapedirs": shapedirs, "posedirs": posedirs, "J_regressor": jreg,
            "weights": weights, "parents": np.array(PARENTS), "faces": faces,
            "tip_vertex_ids": np.array(tips), "wrist_boundary": wrist}


def fixture_bank(cfg, path):
    g = np.random.default_rng(cfg["text_dim"] * 31 + cfg["text_len"])
    entries, texts = {}, {}
    lens = {"body": 5, "handle": 7, "rim": 4, "logo": 6}
    for v in range(VARIANTS):
        key = f"cat/mug/use/{v}"
        entries[key] = g.normal(0, 1, (20 + v, cfg["text_dim"]))
        texts[key] = f"fixture category text, variant {v}"
        for lab, n in lens.items():
            key = f"part/mug/{lab}/{v}"
            entries[key] = g.normal(0, 1, (n + v, cfg["text_dim"]))
            texts[key] = f"fixture part text for {lab}, variant {v}"
    write_bank(path, entries, texts, text_encoder="fixture-random", text_dim=cfg["text_dim"])
    return read_bank(path)[1]  # f16-rounded values, as the runtime will see them


def tensor_manifest(tensors: dict) -> dict:
    return {k: {"shape": list(v.shape), "sha256": hashlib.sha256(np.ascontiguousarray(v, dtype="<f4").tobytes()).hexdigest()}
            for k, v in tensors.items()}


def save(path, arrays: dict, meta: dict):
    save_file({k: np.ascontiguousarray(v) for k, v in arrays.items()}, str(path),
              metadata={k: v if isinstance(v, str) else json.dumps(v, separators=(",", ":")) for k, v in meta.items()})


def make(name: str, hand_arrays: dict):
    cfg = get_config(name)
    seed = MODEL_SEEDS[name]
    tensors = synthesize(cfg, seed)
    model_meta = dict(text_encoder="fixture-random", trained_on="untrained, seeded init",
                      source_sha256=synth_source_sha256(cfg, seed), model_id=f"{name}-synth-s{seed}",
                      extra={"synth_seed": str(seed), "config_name": name})
    if name == "tiny":
        for dt in ("f32", "f16", "bf16"):
            write_model(FIX / f"tiny-{dt}.safetensors", cfg, tensors, dtype=dt, **model_meta)
    (FIX / f"{name}-weights.json").write_text(json.dumps(
        {"config": name, "seed": seed, "tensors": tensor_manifest(tensors)}, indent=1) + "\n")

    model = PartDexTOG(cfg)
    load_weights(model, tensors)
    model.eval()
    schedule = Schedule.from_dict(SCHEDULE)
    hand = HandModel(hand_arrays)
    bank = fixture_bank(cfg, FIX / f"{name}-bank.safetensors")
    variant = REQUEST_SEED % VARIANTS
    pts, mask = fixture_object()
    req = dict(points=pts, part_mask=mask, part_labels=PART_LABELS, seed=REQUEST_SEED, samples=SAMPLES,
               lam=LAMBDA, min_part_points=MIN_PART_POINTS, f_cat=bank[f"cat/mug/use/{variant}"],
               f_part=[bank[f"part/mug/{lab}/{variant}"] for lab in PART_LABELS])
    out = run_request(model, schedule, hand, req)

    arr = {"input.points": pts, "input.part_mask": mask.astype(np.int32),
           "obj.index": out["obj_index"].astype(np.int32), "noise": out["noise"],
           "candidates": np.array(out["candidates"], dtype=np.int32),
           "status": np.array([0 if s == STATUS_USED else 1 for s in out["status"]], dtype=np.int32),
           "eps_first": out["eps_first"], "x_first": out["x_first"], "grasp_norm": out["grasp_norm"],
           "grasp": out["grasp"], "verts": out["verts"].astype(np.float32),
           "joints": out["joints"].astype(np.float32), "E": out["E"].astype(np.float64),
           "best": np.array([out["best"]], dtype=np.int32)}
    for k, (x, f) in enumerate(out["obj_sa"]):
        arr[f"obj.sa.{k}.xyz"], arr[f"obj.sa.{k}.feat"] = x, f
    first = out["parts_used"][0]
    for k, (x, f) in enumerate(out["part_sa"][first]):
        arr[f"part.{first}.sa.{k}.xyz"], arr[f"part.{first}.sa.{k}.feat"] = x, f
    for n in out["parts_used"]:
        arr[f"part.{n}.index"] = out["part_index"][n].astype(np.int32)
        arr[f"part.{n}.f_cat_part"] = out["f_cat_part"][n]
        arr[f"part.{n}.context"] = out["context"][n]
        arr[f"part.{n}.context_mask"] = out["context_mask"][n].astype(np.int32)
    for i, d in enumerate(out["min_dist"]):
        arr[f"min_dist.{i}"] = d
    for case, kind, steps, eta in SAMPLER_CASES:
        few = run_request(model, schedule, hand, dict(req, sampler=(kind, steps, eta)))
        arr[f"sampler.{case}.grasp_norm"] = few["grasp_norm"]
        arr[f"sampler.{case}.E"] = few["E"].astype(np.float64)
        arr[f"sampler.{case}.best"] = np.array([few["best"]], dtype=np.int32)
    meta = {"config": name, "model_seed": str(seed), "model": f"{name}-f32.safetensors" if name == "tiny" else "synth",
            "bank": f"{name}-bank.safetensors", "hand": "hand-test.safetensors",
            "request": {"seed": REQUEST_SEED, "samples": SAMPLES, "lambda": LAMBDA,
                        "min_part_points": MIN_PART_POINTS, "category": "mug", "task": "use",
                        "part_labels": PART_LABELS, "variant": variant},
            "samplers": [{"name": c, "kind": k, "steps": s, "eta": e} for c, k, s, e in SAMPLER_CASES],
            "generator": "tools/make_fixtures.py"}
    save(FIX / f"{name}-request.safetensors", arr, meta)
    print(f"{name}: candidates {out['candidates']}, E {np.round(out['E'], 4).tolist()}, best {out['best']}, "
          f"status {out['status']}, |grasp| max {np.abs(out['grasp']).max():.3f}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", choices=["tiny", "paper"])
    args = ap.parse_args(argv)
    torch.set_num_threads(1)  # fixed reduction order: re-runs give identical bytes
    FIX.mkdir(parents=True, exist_ok=True)
    hand_arrays = test_hand()
    write_hand(FIX / "hand-test.safetensors", hand_arrays, name="partdex fixture test hand",
               side="right", license="MIT OR Apache-2.0 (procedural test data, not MANO)",
               extra={"kind": "test-hand", "note": "arrays with MANO shapes; faces are not a surface"})
    from partdex_ref.config import REGISTRY, config_json

    (FIX / "configs.json").write_text(json.dumps({n: json.loads(config_json(get_config(n))) for n in REGISTRY},
                                                 indent=1) + "\n")
    for name in ([args.only] if args.only else ["tiny", "paper"]):
        make(name, hand_arrays)


if __name__ == "__main__":
    main()
