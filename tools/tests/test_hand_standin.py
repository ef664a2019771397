"""Every property the stand-in hand promises (issue: shipped assets; docs/MODEL.md, "Hand model")."""

from pathlib import Path

import numpy as np
import pytest
import torch

from partdex_tools import make_hand
from partdex_ref import mesh
from partdex_ref.hand import PARENTS, HandModel
from partdex_ref.io import read_hand

SHIPPED = Path(__file__).resolve().parents[2] / "weights" / "hand-standin-right.safetensors"


@pytest.fixture(scope="module")
def hand():
    meta, arr = read_hand(SHIPPED)
    return meta, {k: v.astype(np.float64) if v.dtype.kind == "f" else v.astype(np.int64) for k, v in arr.items()}


def test_shapes_and_metadata(hand):
    meta, a = hand
    assert a["v_template"].shape == (778, 3) and a["faces"].shape == (1538, 3)
    assert a["shapedirs"].shape == (778, 3, 10) and a["posedirs"].shape == (778, 3, 135)
    assert a["J_regressor"].shape == (16, 778) and a["weights"].shape == (778, 16)
    assert list(a["parents"]) == PARENTS and a["tip_vertex_ids"].shape == (5,) and a["wrist_boundary"].shape == (16,)
    assert meta["side"] == "right" and "stand-in" in meta["name"] and "no MANO data" in meta["license"]
    assert meta["not_mano"] == "true"


def test_surface_is_one_oriented_disk_with_wrist_boundary(hand):
    _, a = hand
    f = a["faces"]
    und, dire = mesh.edge_counts(f)
    assert len(und) == 2315 and 778 - len(und) + 1538 == 1  # χ = 1: a disk
    assert max(und.values()) == 2  # manifold
    assert max(dire.values()) == 1  # consistently oriented
    loops = mesh.boundary_loops(f)
    assert len(loops) == 1 and loops[0] == list(a["wrist_boundary"])
    assert len(np.unique(f)) == 778
    v = a["v_template"]
    area = np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1) / 2
    assert area.min() > 1e-8
    closed = np.concatenate([f, mesh.close_loop(loops[0])])
    assert mesh.signed_volume(v, closed) > 100e-6  # outward normals, ≈ 240 cm³


def test_no_self_intersections(hand):
    _, a = hand
    assert mesh.self_intersections(a["v_template"], a["faces"]) == []


def test_joints_regress_to_design_and_bone_lengths_are_plausible(hand):
    _, a = hand
    J = a["J_regressor"] @ a["v_template"]
    assert np.allclose(J, make_hand.designed_joints(), atol=1e-12)
    assert np.allclose(a["J_regressor"].sum(1), 1) and a["J_regressor"].min() >= 0
    assert np.allclose(a["weights"].sum(1), 1) and a["weights"].min() >= 0
    for mcp in (1, 4, 7, 10):
        assert 0.075 < np.linalg.norm(J[mcp] - J[0]) < 0.1
    for j in range(1, 16):
        if PARENTS[j] != 0:
            assert 0.015 < np.linalg.norm(J[j] - J[PARENTS[j]]) < 0.05
    assert 0.03 < np.linalg.norm(J[13] - J[0]) < 0.07  # thumb CMC near the wrist


def test_tips_are_the_fingertips(hand):
    _, a = hand
    v, J = a["v_template"], a["J_regressor"] @ a["v_template"]
    for tip, dip in zip(a["tip_vertex_ids"], (15, 3, 6, 12, 9)):
        assert 0.015 < np.linalg.norm(v[tip] - J[dip]) < 0.03
        assert a["weights"][tip, dip] == 1.0


def test_flexion_about_z_curls_toward_palm(hand):
    _, a = hand
    h = HandModel(a)
    g = torch.zeros(2, 61, dtype=torch.float64)
    for j in (1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12):
        g[1, 3 * j + 2] = 0.5
    v, _ = h.forward(g)
    tips = a["tip_vertex_ids"][1:]
    assert (v[1, tips, 1] < v[0, tips, 1] - 0.02).all()  # palm faces −y


def test_shapedirs_are_nontrivial(hand):
    _, a = hand
    sd = a["shapedirs"]
    for k in range(10):
        assert np.abs(sd[:, :, k]).max() > 5e-4, k
    h = HandModel(a)
    g = torch.zeros(1, 61, dtype=torch.float64)
    g[0, 48] = 1.0  # β0: 3 % scale about the wrist
    _, j1 = h.forward(g)
    _, j0 = h.forward(torch.zeros(1, 61, dtype=torch.float64))
    assert torch.allclose(j1[0] - j1[0, 0], 1.03 * (j0[0] - j0[0, 0]), atol=1e-5)


def test_posedirs_known_pattern(hand):
    _, a = hand
    pd = a["posedirs"]
    assert np.count_nonzero(pd) == 30
    theta = 0.4
    for j in (2, 14):
        vi = int(np.flatnonzero(pd[:, 1, 9 * (j - 1) + 1])[0])
        assert pd[vi, 2, 9 * (j - 1) + 3] == np.float32(-1e-3)
        # single-joint rotation about z: v_p offset = (0, 1e-3·R01, −1e-3·R10) = (0, −1e-3 sinθ, −1e-3 sinθ)
        no_pd = dict(a, posedirs=np.zeros_like(pd))
        g = torch.zeros(1, 61, dtype=torch.float64)
        g[0, 3 * j + 2] = theta
        v_with, _ = HandModel(a).forward(g)
        v_without, _ = HandModel(no_pd).forward(g)
        # the offset is applied before skinning: rotate it with the vertex's joint transform
        diff = (v_with - v_without)[0, vi].numpy()
        assert np.isclose(np.linalg.norm(diff), 1e-3 * np.sin(theta) * np.sqrt(2), rtol=1e-5)


def test_generator_reproduces_shipped_file(tmp_path):
    out = tmp_path / "hand.safetensors"
    make_hand.main(["--out", str(out)])
    assert out.read_bytes() == SHIPPED.read_bytes()
