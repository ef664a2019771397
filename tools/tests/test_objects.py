"""Sample objects: regenerate identically, real sizes, multi-scale masks."""

from pathlib import Path

import numpy as np

from partdex_tools import make_objects

OBJ = Path(__file__).resolve().parents[2] / "weights" / "objects"


def test_generator_reproduces_committed_files(tmp_path):
    make_objects.main(["--out", str(tmp_path)])
    names = sorted(p.name for p in tmp_path.glob("*.ply"))
    assert names == sorted(p.name for p in OBJ.glob("*.ply")) and len(names) == 30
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


def test_every_world_category_builds_with_every_part_and_a_plausible_size():
    import json

    desc = Path(__file__).resolve().parents[1] / "descriptions"
    world = make_objects.WORLD_TRAIN + make_objects.WORLD_HELD_OUT
    assert len(world) == len(set(world)) == 18 and set(make_objects.CATEGORIES) <= set(world)
    assert set(make_objects.BUILDERS) == set(world)
    # every category has a shipped sample object, and the first six keep their seeds
    assert sorted(make_objects.CATEGORIES + make_objects.WIDE_CATEGORIES) == sorted(world)
    assert make_objects.CATEGORIES == ["bottle", "mug", "knife", "trigger_sprayer", "pen", "scissors"]
    for cat in world:
        d = json.loads((desc / f"{cat}.json").read_text())
        for k in [(1.0, 1.0, 1.0), (0.78, 0.78, 0.78), (1.25, 1.25, 1.25)]:
            pts, mask, labels = make_objects.make_object_k(cat, k, 3, 3000)
            assert labels == d["part_labels"], cat
            counts = [int(((mask >> n) & 1).sum()) for n in range(len(labels))]
            assert min(counts) >= 15, (cat, k, dict(zip(labels, counts)))
            lo, hi = pts.min(0), pts.max(0)
            # the engine's plausibility bounds (docs/ENGINE.md): 2 cm < diagonal < 1 m, box
            # centre within 0.2 m of the origin; resting on the table
            assert 0.1 < np.linalg.norm(hi - lo) < 0.6 and np.linalg.norm((lo + hi) / 2) < 0.2, (cat, k)
            assert -0.01 < lo[2] < 0.001, (cat, k, lo[2])  # (the knife's blade dips 9 mm at k = 1.25)


def test_the_wide_world_shares_part_words_and_names_one_unseen():
    import json

    desc = Path(__file__).resolve().parents[1] / "descriptions"
    words = lambda cats: {w for c in cats for w in json.loads((desc / f"{c}.json").read_text())["part_labels"]}  # noqa: E731
    seen = words(make_objects.WORLD_TRAIN)
    shared = total = 0
    for cat in make_objects.WORLD_HELD_OUT:
        own = words([cat])
        assert len(own & seen) * 2 >= len(own), (cat, own - seen)  # at least half named by training words
        shared, total = shared + len(own & seen), total + len(own)
    assert shared * 3 >= total * 2  # most of them overall (11 of 14)
    assert words(make_objects.WORLD_HELD_OUT) - seen == {"face", "claw", "jaws"}  # words no training category uses
