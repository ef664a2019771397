"""Compare two safetensors files made by the same generator on two machines.

The generators that run PyTorch models (``build_bank.py``: the MiniLM text encoder;
``make_fixtures.py``: the reference pipeline) give the same bytes on one machine, but a CPU with
other vector units takes other kernel paths, which move the last bits: on 2026-12-20's VM (AMD
EPYC with AVX-512 BF16/VP2INTERSECT) every f16 bank tensor moved by up to 4 units in the last
place and the f32 fixtures by up to 2e-6. So CI accepts either the same bytes or the same keys,
metadata, dtypes and shapes with every value within ``REL[dtype]`` of its tensor's largest
magnitude (errors of a matrix product scale with its inputs, not with the one output), and says
which it was. f64 tensors of the fixtures are computed from f32 inputs, so they get f32's bound.

  tools/.venv/bin/python -m partdex_tools.same_floats COMMITTED NEW   # exit 0 if the same, 1 otherwise
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

REL = {np.dtype("float16"): 4 * 2.0 ** -10, np.dtype("float32"): 1e-5, np.dtype("float64"): 1e-5}


def compare(a_path: str, b_path: str) -> tuple[bool, str]:
    """(same, what): the same bytes, or within the tolerance, or the first difference."""
    from safetensors import safe_open

    with open(a_path, "rb") as fa, open(b_path, "rb") as fb:
        if fa.read() == fb.read():
            return True, "the same bytes"
    tensors = []
    for path in (a_path, b_path):
        with safe_open(path, framework="np") as f:
            tensors.append((f.metadata() or {}, {k: f.get_tensor(k) for k in f.keys()}))
    (ma, ta), (mb, tb) = tensors
    if ma != mb:
        keys = sorted(k for k in set(ma) | set(mb) if ma.get(k) != mb.get(k))
        return False, f"metadata {keys[0]} differs"
    if set(ta) != set(tb):
        return False, f"tensor {sorted(set(ta) ^ set(tb))[0]} is in one file only"
    worst, worst_key, moved = 0.0, None, 0
    for k in sorted(ta):
        a, b = ta[k], tb[k]
        if a.dtype != b.dtype or a.shape != b.shape:
            return False, f"tensor {k}: {a.dtype} {list(a.shape)} vs {b.dtype} {list(b.shape)}"
        if a.tobytes() == b.tobytes():
            continue
        moved += 1
        if a.dtype.kind != "f":
            return False, f"tensor {k} ({a.dtype}) differs"
        a64, b64 = a.astype(np.float64), b.astype(np.float64)
        if not (np.isfinite(a64).all() and np.isfinite(b64).all()):
            return False, f"tensor {k} has a non-finite value that differs"
        diff = float(np.abs(a64 - b64).max())
        tol = REL[a.dtype] * max(float(np.abs(a64).max()), float(np.abs(b64).max()))
        ratio = diff / tol if tol > 0 else float("inf")
        if ratio > worst:
            worst, worst_key = ratio, k
        if ratio > 1.0:
            return False, f"tensor {k} moved by {diff:.3g} (beyond {REL[a.dtype]:.3g} of its largest magnitude)"
    return True, (f"{moved} of {len(ta)} tensors moved in the last bits, at most {worst:.2f} of the "
                  f"tolerance ({worst_key})")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("committed")
    ap.add_argument("new")
    args = ap.parse_args(argv)
    same, what = compare(args.committed, args.new)
    print(f"{args.new}: {what}" + ("" if same else f" (against {args.committed})"))
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
