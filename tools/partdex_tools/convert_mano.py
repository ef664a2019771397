"""Convert a user's own MANO pickle (e.g. MANO_RIGHT.pkl, v1.2) to partdex's hand format
(docs/MODEL.md, "Hand model").

  tools/.venv/bin/python tools/convert_mano.py MANO_RIGHT.pkl out.safetensors

The pickle is read WITHOUT chumpy or scipy installed: a restricted unpickler allows only numpy's
array reconstruction, ``chumpy.ch.Ch``, ``chumpy.reordering.Select`` and
``scipy.sparse.csc_matrix`` (mapped to small local stand-ins) and refuses every other global.
The output holds MANO's data and is licensed by MANO's terms: keep it local, never commit it.
"""

from __future__ import annotations

import argparse
import io
import pickle
import sys
from pathlib import Path

import numpy as np

from partdex_ref.hand import PARENTS

MANO_TIPS = {"right": [745, 317, 444, 556, 673], "left": [745, 317, 445, 556, 673]}


class Ch:
    """Stand-in for chumpy.ch.Ch: the array lives under state['x']."""

    def __setstate__(self, state):
        self.__dict__.update(state if isinstance(state, dict) else {"x": state})

    def value(self):
        return as_array(self.__dict__.get("x"))


class Select:
    """Stand-in for chumpy.reordering.Select: a.x.ravel()[idxs].reshape(preferred_shape)."""

    def __setstate__(self, state):
        self.__dict__.update(state)

    def value(self):
        a = as_array(self.__dict__["a"]).ravel()
        out = a[np.asarray(self.__dict__["idxs"], dtype=np.int64)]
        shape = self.__dict__.get("preferred_shape")
        return out.reshape(tuple(shape)) if shape is not None else out


class CscMatrix:
    """Stand-in for scipy.sparse.csc_matrix (state: _shape, data, indices, indptr)."""

    def __setstate__(self, state):
        self.__dict__.update(state)

    def value(self):
        st = self.__dict__
        shape = tuple(st.get("_shape", st.get("shape")))
        data, ind, ptr = (np.asarray(st[k]) for k in ("data", "indices", "indptr"))
        dense = np.zeros(shape, dtype=np.float64)
        for c in range(shape[1]):
            for p in range(int(ptr[c]), int(ptr[c + 1])):
                dense[int(ind[p]), c] += data[p]  # duplicates sum, as toarray() does
        return dense


def as_array(x):
    return x.value() if hasattr(x, "value") else np.asarray(x)


ALLOWED = {
    ("chumpy.ch", "Ch"): Ch,
    ("chumpy.reordering", "Select"): Select,
    ("scipy.sparse.csc", "csc_matrix"): CscMatrix,
    ("scipy.sparse._csc", "csc_matrix"): CscMatrix,
    ("scipy.sparse", "csc_matrix"): CscMatrix,
    ("__builtin__", "set"): set,
    ("builtins", "set"): set,
    ("copy_reg", "_reconstructor"): None,  # None: the standard object, imported on demand
    ("copyreg", "_reconstructor"): None,
    ("_codecs", "encode"): None,  # how Python 3 protocol-2 pickles carry raw bytes
    ("__builtin__", "object"): object,
    ("builtins", "object"): object,
}
NUMPY_OK = {"_reconstruct", "ndarray", "dtype", "scalar"}


class ManoUnpickler(pickle.Unpickler):
    def find_class(self, module, name):
        if module in ("numpy.core.multiarray", "numpy._core.multiarray", "numpy") and name in NUMPY_OK:
            return super().find_class(module, name)
        if (module, name) in ALLOWED:
            obj = ALLOWED[(module, name)]
            return obj if obj is not None else super().find_class(module, name)
        raise pickle.UnpicklingError(f"global {module}.{name} is not allowed in a MANO pickle")


def load_mano_pickle(data: bytes) -> dict:
    return ManoUnpickler(io.BytesIO(data), encoding="latin1").load()


def convert(raw: dict, side: str = "right") -> dict:
    """Validate a MANO dict and produce the arrays of docs/MODEL.md, "Hand model". Raises ValueError
    naming the key."""

    def arr(key, shape):
        if key not in raw:
            raise ValueError(f"MANO pickle has no {key!r}")
        a = np.asarray(as_array(raw[key]), dtype=np.float64)
        if a.shape != shape:
            raise ValueError(f"{key}: shape {a.shape}, expected {shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"{key}: non-finite values")
        return a

    v = arr("v_template", (778, 3))
    out = {
        "v_template": v,
        "shapedirs": arr("shapedirs", (778, 3, 10)),
        "posedirs": arr("posedirs", (778, 3, 135)),
        "J_regressor": arr("J_regressor", (16, 778)),
        "weights": arr("weights", (778, 16)),
    }
    for key in ("weights", "J_regressor"):
        worst = np.abs(out[key].sum(1) - 1).max()
        if worst > 1e-5:
            raise ValueError(f"{key}: rows must sum to 1 (worst deviation {worst:.2e})")
    kt = np.asarray(as_array(raw["kintree_table"])).astype(np.int64)
    if kt.shape != (2, 16) or list(kt[0, 1:]) != PARENTS[1:]:
        raise ValueError(f"kintree_table is not MANO's 16-joint tree: {kt[0].tolist()}")
    faces = np.asarray(as_array(raw["f"])).astype(np.int64)
    if faces.shape != (1538, 3) or faces.min() < 0 or faces.max() >= 778:
        raise ValueError(f"f: shape {faces.shape} or indices out of range")
    for key, want in (("bs_style", "lbs"), ("bs_type", "lrotmin")):
        got = raw.get(key, want)
        got = got.decode() if isinstance(got, bytes) else got
        if got != want:
            raise ValueError(f"{key} is {got!r}, expected {want!r}")
    out["parents"] = np.array(PARENTS)  # root parent stored as garbage in MANO; use −1
    out["faces"] = faces
    out["tip_vertex_ids"] = np.array(MANO_TIPS[side])
    out["wrist_boundary"] = np.array(wrist_loop(faces))
    return out


def wrist_loop(faces: np.ndarray):
    from partdex_ref.mesh import boundary_loops

    loops = boundary_loops(faces)
    if len(loops) != 1 or len(loops[0]) != 16:
        raise ValueError(f"expected one 16-vertex wrist boundary, found loops of sizes {[len(x) for x in loops]}")
    return loops[0]


def main(argv=None):
    from partdex_ref.io import write_hand

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("pickle", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--side", choices=["right", "left"], default="right")
    args = ap.parse_args(argv)
    raw = load_mano_pickle(args.pickle.read_bytes())
    arrays = convert(raw, args.side)
    write_hand(args.out, arrays, name=f"MANO {args.side} (converted from {args.pickle.name})", side=args.side,
               license="MANO license (MPI): non-commercial research use; do not redistribute",
               extra={"kind": "mano", "source": args.pickle.name, "generator": "tools/convert_mano.py"})
    print(f"wrote {args.out}: 778 vertices, 1538 faces, tips {arrays['tip_vertex_ids'].tolist()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
