"""Write the partial-view evaluation split ``weights/eval-partial/`` (docs/DATASET.md, "Partial
views"): single-view clouds of the objects of the complete test split ``weights/eval/``.

Each test object is rebuilt from its proportions and seed (``make_dataset.split_specs``; the
rebuilt 3000-point cloud must equal the committed PLY bit for bit, else the tool stops), sampled
densely (``DENSE_POINTS`` surface points) and seen by ``--views`` random cameras
(``partial_view.random_view``; ``partial_view.render``: z-buffer self-occlusion, one return per
pixel, depth noise growing with distance). The views keep every part label of the object, also
those they show no point of. The ground-truth grasps are the complete object's (a grasp of the
object does not depend on how it was seen); each view's metadata names its complete object, which
``partdex-lab eval`` measures the grasps against, and the camera.

  tools/.venv/bin/python tools/make_partial_split.py [--eval weights/eval] [--out weights/eval-partial]
                                                     [--views 3] [--seed 11] [--only NAME]
  tools/.venv/bin/python tools/make_partial_split.py --eval weights/eval-wide --out weights/eval-partial-wide

The test split may be either world's (``make_dataset.py --world six|wide``, default counts): the
tool finds which from the objects it lists.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np
import torch
from safetensors import safe_open

from partdex_ref.st import save as save_st

from .make_dataset import N_POINTS, split_specs
from .make_objects import make_object_k, read_ply, write_ply
from .partial_view import DENSE_POINTS, random_view, render
from .paths import ROOT

MIN_PART_POINTS = 64  # the engine's default: a task part with fewer points is "not visible"


def _test_specs(seed: int, names: set):
    """The test specs (make_dataset's default counts) of the world whose test split has exactly
    the objects ``names``: the six categories' (``weights/eval``) or the wide world's
    (``weights/eval-wide``); None for neither."""
    for world in ("six", "wide"):
        _, test = split_specs(seed, world=world)
        if {name for name, *_ in test} == names:
            return test
    return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--eval", type=Path, default=ROOT / "weights" / "eval")
    ap.add_argument("--out", type=Path, default=None, help="default weights/eval-partial")
    ap.add_argument("--views", type=int, default=3)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--only", default=None, help="only objects whose name contains this")
    args = ap.parse_args(argv)
    if args.out is None:
        if args.only or args.eval.resolve() != (ROOT / "weights" / "eval").resolve():
            raise SystemExit("--out: name the partial split's folder (the default is weights/eval's, "
                             "weights/eval-partial, and only for the whole of it)")
        args.out = ROOT / "weights" / "eval-partial"
    gt_path = args.eval / "ground-truth.safetensors"
    with safe_open(str(gt_path), framework="pt") as f:
        meta = f.metadata()
        gt = {k: f.get_tensor(k) for k in f.keys()}
    objs = {o["name"]: o for o in json.loads(meta["objects"])}
    test = _test_specs(int(meta["seed"]), set(objs))
    if test is None:
        raise SystemExit(f"{gt_path}: its objects are not the test split of either world at "
                         "make_dataset.py's default counts; this tool replays those only")
    args.out.mkdir(parents=True, exist_ok=True)
    out_gt, out_objs = {}, []
    rel = Path(os.path.relpath(args.eval.resolve(), args.out.resolve()))
    for name, cat, k, seed in test:
        if args.only and args.only not in name:
            continue
        o = objs[name]
        pts, mask, labels = make_object_k(cat, k, seed, N_POINTS)
        ref_pts, ref_mask, _, _ = read_ply(args.eval / o["file"])
        if not (np.array_equal(pts, ref_pts) and np.array_equal(mask, ref_mask)):
            raise SystemExit(f"{name}: the rebuilt object differs from {args.eval / o['file']}")
        dense, dmask, _ = make_object_k(cat, k, seed, DENSE_POINTS)
        rng = np.random.default_rng([args.seed, seed])
        for j in range(args.views):
            az, el, dist = random_view(rng)
            vp, vm, info = render(dense, dmask, azimuth=az, elevation=el, distance=dist, rng=rng)
            vname = f"{name}-view{j}"
            write_ply(args.out / f"{vname}.ply", vp, vm, cat, labels, binary=True)
            counts = {lab: int(((vm >> n) & 1).sum()) for n, lab in enumerate(labels)}
            seen = {t: counts[p] >= MIN_PART_POINTS for t, p in o["tasks"].items()}
            for task in o["tasks"]:
                key = f"{name}/{task}"
                if key in gt:
                    out_gt[f"{vname}/{task}"] = gt[key]
            out_objs.append({"name": vname, "file": f"{vname}.ply", "category": cat, "split": o["split"],
                             "tasks": o["tasks"], "complete": (rel / o["file"]).as_posix(),
                             "view": {**info, "part_points": counts}})
            print(f"{vname:<30} {info['points']:5d} pts  az {np.degrees(az):5.1f}° el {np.degrees(el):4.1f}° "
                  f"{dist:.2f} m  " + " ".join(f"{t}:{'seen' if s else 'HIDDEN'}" for t, s in seen.items()))
    save_st(out_gt, str(args.out / "ground-truth.safetensors"),
            metadata={"format": "partdex-eval/1", "objects": json.dumps(out_objs, separators=(",", ":")),
                      "generator": "tools/make_partial_split.py", "seed": str(args.seed),
                      "complete_set": rel.as_posix()})
    return 0


if __name__ == "__main__":
    sys.exit(main())
