"""Sample objects: regenerate identically, real sizes, multi-scale masks."""

from pathlib import Path

import numpy as np

from partdex_tools import make_objects

OBJ = Path(__file__).resolve().parents[2] / "weights" / "objects"


def test_generator_reproduces_committed_files(tmp_path):
    make_objects.main(["--out", str(tmp_path)])
    names = sorted(p.name for p in tmp_path.glob("*.ply"))
    assert names == sorted(p.name for p in OBJ.glob("*.ply")) and len(names) == 18
    for n in names:
        assert (tmp_path / n).read_bytes() == (OBJ / n).read_bytes(), n
    views = sorted(p.name for p in (tmp_path / "views").glob("*.ply"))
    assert views == sorted(p.name for p in (OBJ / "views").glob("*.ply")) and len(views) == 12
    for n in views:
        assert (tmp_path / "views" / n).read_bytes() == (OBJ / "views" / n).read_bytes(), n


def test_fine_parts_are_inside_coarse_parts():
    pts, mask, labels = make_objects.make_object("mug", 0, 6000)
    body, rim, base = (mask & 1) > 0, (mask & 4) > 0, (mask & 8) > 0
    assert rim.any() and base.any() and not (rim & ~body).any() and not (base & ~body).any()
    pts, mask, labels = make_objects.make_object("bottle", 1, 6000)
    assert labels[3] == "body surface" and not (((mask & 8) > 0) & ((mask & 1) == 0)).any()


def test_sizes_are_real():
    ext = {c: np.ptp(make_objects.make_object(c, 0, 4096)[0], axis=0) for c in make_objects.CATEGORIES}
    assert 0.07 < ext["mug"][2] < 0.12 and 0.18 < ext["bottle"][2] < 0.3 and 0.2 < ext["knife"][0] < 0.32
    assert 0.1 < ext["pen"][0] < 0.17 and ext["pen"][1] < 0.02
