"""convert_mano.py on a pickle with MANO's structure (chumpy Select over Ch, scipy CSC), built
here with look-alike classes because the real file cannot be shipped."""

import pickle
import sys
import types

import numpy as np
import pytest

from partdex_tools import convert_mano, make_hand
from partdex_ref.io import read_hand


def _fake_modules():
    """Temporary chumpy/scipy look-alikes so that pickle records their real global names."""
    mods = {}

    def mod(name):
        m = types.ModuleType(name)
        mods[name] = m
        return m

    ch, reord, csc = mod("chumpy.ch"), mod("chumpy.reordering"), mod("scipy.sparse.csc")
    mod("chumpy"), mod("scipy"), mod("scipy.sparse")

    class Ch:
        pass

    class Select:
        pass

    class csc_matrix:  # noqa: N801
        pass

    for cls, m in ((Ch, ch), (Select, reord), (csc_matrix, csc)):
        cls.__module__ = m.__name__
        cls.__qualname__ = cls.__name__
        setattr(m, cls.__name__, cls)
    return mods, Ch, Select, csc_matrix


def mano_like_pickle():
    arr, _ = make_hand.arrays()
    mods, Ch, Select, Csc = _fake_modules()
    saved = {k: sys.modules.get(k) for k in mods}
    sys.modules.update(mods)
    try:
        base = Ch()
        perm = np.arange(778 * 3 * 10)[::-1].copy()
        x = np.empty(778 * 30)
        x[perm] = arr["shapedirs"].ravel()  # so that x[perm] (Select's value) is the real array
        base.__dict__ = {"x": x, "_dirty": set()}
        sel = Select()
        sel.__dict__ = {"a": base, "idxs": perm, "preferred_shape": (778, 3, 10)}
        J = arr["J_regressor"]
        csc = Csc()
        data, ind, ptr = [], [], [0]
        for c in range(J.shape[1]):
            rows = np.flatnonzero(J[:, c])
            data += list(J[rows, c])
            ind += list(rows)
            ptr.append(len(data))
        csc.__dict__ = {"_shape": (16, 778), "data": np.array(data), "indices": np.array(ind, dtype=np.int32),
                        "indptr": np.array(ptr, dtype=np.int32), "maxprint": 50}
        kt = np.array([[4294967295] + make_hand.PARENTS[1:], list(range(16))], dtype=np.int64)
        d = {"v_template": arr["v_template"], "shapedirs": sel, "posedirs": arr["posedirs"], "J_regressor": csc,
             "weights": arr["weights"], "kintree_table": kt, "f": arr["faces"].astype(np.uint32),
             "hands_components": np.eye(45), "hands_mean": np.zeros(45), "hands_coeffs": np.zeros((3, 45)),
             "J": J @ arr["v_template"], "bs_style": "lbs", "bs_type": "lrotmin"}
        data = pickle.dumps(d, protocol=2)
    finally:
        for k, v in saved.items():
            if v is None:
                sys.modules.pop(k, None)
            else:
                sys.modules[k] = v
    return data, arr


def test_converts_without_chumpy_or_scipy(tmp_path):
    data, arr = mano_like_pickle()
    assert b"chumpy.reordering" in data and b"scipy.sparse.csc" in data
    assert "chumpy" not in sys.modules
    src = tmp_path / "MANO_RIGHT.pkl"
    src.write_bytes(data)
    out = tmp_path / "mano.safetensors"
    assert convert_mano.main([str(src), str(out)]) == 0
    meta, got = read_hand(out)
    assert "MANO" in meta["license"]
    assert np.allclose(got["shapedirs"], arr["shapedirs"]) and np.allclose(got["J_regressor"], arr["J_regressor"])
    assert list(got["tip_vertex_ids"]) == [745, 317, 444, 556, 673]
    assert list(got["parents"]) == make_hand.PARENTS
    assert sorted(got["wrist_boundary"].tolist()) == sorted(arr["wrist_boundary"].tolist())


def test_refuses_foreign_globals():
    evil = pickle.dumps({"v_template": types.SimpleNamespace()}, protocol=2)
    with pytest.raises(pickle.UnpicklingError, match="not allowed"):
        convert_mano.load_mano_pickle(evil)


def test_validation_names_the_key():
    data, _ = mano_like_pickle()
    raw = convert_mano.load_mano_pickle(data)
    raw["weights"] = raw["weights"] * 1.1
    with pytest.raises(ValueError, match="weights: rows must sum to 1"):
        convert_mano.convert(raw)
    raw = convert_mano.load_mano_pickle(data)
    raw["posedirs"] = raw["posedirs"][:, :, :100]
    with pytest.raises(ValueError, match="posedirs: shape"):
        convert_mano.convert(raw)
