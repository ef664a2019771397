"""Single-view partial clouds (tools/partdex_tools/partial_view.py): occlusion by what is in front,
one return per pixel (density falls with distance and with the viewing angle), depth noise
that grows with distance, masks carried, bits reproducible; the partial split rebuilds the
committed test objects."""

import math

import numpy as np
import pytest

from partdex_tools import make_objects, make_partial_split
from partdex_tools.partial_view import DENSE_POINTS as DENSE
from partdex_tools.partial_view import FOCAL_PX, MAX_POINTS, axial_sigma, render


@pytest.fixture(scope="module")
def mug():
    return make_objects.make_object("mug", 0, DENSE)


def view(obj, az, el, dist, seed=0, noise=True):
    pts, mask, _ = obj
    return render(pts, mask, azimuth=math.radians(az), elevation=math.radians(el), distance=dist,
                  rng=np.random.default_rng(seed), noise=noise)


def count(mask, bit):
    return int(((mask >> bit) & 1).sum())


def test_a_handle_behind_the_body_is_hidden_and_in_front_is_seen(mug):
    labels = mug[2]
    h = labels.index("handle")
    _, front, _ = view(mug, 0, 30, 0.5)  # the handle is on +x
    _, back, _ = view(mug, 180, 30, 0.5)
    _, side, _ = view(mug, 90, 30, 0.5)
    assert count(front, h) > 250
    assert count(back, h) == 0
    assert 0 < count(side, h) < count(front, h) * 1.5


def test_occlusion_follows_the_surfaces_not_a_plane(mug):
    pts, mask, _ = mug
    vp, _, _ = view(mug, 0, 70, 0.5, noise=False)
    z = vp[:, 2]
    r = np.hypot(vp[:, 0], vp[:, 1])
    # from above: the inner floor (z = 6 mm) shows through the opening, the outer bottom
    # (z = 0, facing the table) never does, and the far inner wall is seen while the far
    # outer wall (behind it) is not
    assert ((np.abs(z - 0.006) < 1e-6) & (r < 0.03)).sum() > 100
    assert (np.abs(z) < 1e-6).sum() == 0
    far = vp[:, 0] < -0.02
    assert (far & (r < 0.0365) & (z > 0.01)).sum() > 100  # inner wall, radius 36 mm
    assert (far & (r > 0.0395) & (z > 0.01) & (z < 0.093)).sum() == 0  # outer wall (40 mm), below the lip


def test_one_return_per_pixel_density_falls_with_distance_and_angle():
    rng = np.random.default_rng(1)
    square = np.stack([rng.uniform(-0.05, 0.05, DENSE), rng.uniform(-0.05, 0.05, DENSE), np.zeros(DENSE)], 1)
    obj = (square, np.ones(DENSE, dtype=np.uint16), ["plate"])
    near, _, _ = view(obj, 0, 80, 0.4, noise=False)
    far, _, _ = view(obj, 0, 80, 0.8, noise=False)
    oblique, _, _ = view(obj, 0, 30, 0.4, noise=False)
    # 100 cm² at 0.4 m is about (0.1 · 300 / 0.4)² ≈ 5600 pixels
    assert 0.85 < len(near) / (0.1 * FOCAL_PX / 0.4) ** 2 / math.sin(math.radians(80)) < 1.1
    assert 3.4 < len(near) / len(far) < 4.6
    assert 0.42 < len(oblique) / len(near) < 0.6  # ≈ sin 30° / sin 80° = 0.51


def test_noise_grows_with_distance_and_masks_are_carried(mug):
    pts, mask, _ = mug
    for dist in (0.4, 0.8):
        exact, m0, _ = view(mug, 45, 30, dist, noise=False)
        noisy, m1, info = view(mug, 45, 30, dist, noise=True)
        assert np.array_equal(m0, m1)
        cam = np.array(info["camera_m"])
        ray = exact - cam
        ray /= np.linalg.norm(ray, axis=1, keepdims=True)
        axial = ((noisy - exact) * ray).sum(1)
        want = axial_sigma(np.linalg.norm(exact - cam, axis=1)).mean()
        assert abs(axial.std() / want - 1) < 0.1, (dist, axial.std(), want)
        # every point of the exact view is a surface point with its own mask
        idx = {tuple(p): i for i, p in enumerate(pts[:, :].astype(np.float32))}
        assert all(mask[idx[tuple(p)]] == m for p, m in zip(exact[:200], m0[:200]))
    assert axial_sigma(0.8) > axial_sigma(0.4) > 0.001


def test_views_are_reproducible_and_capped(mug):
    a = view(mug, 30, 40, 0.6, seed=3)
    b = view(mug, 30, 40, 0.6, seed=3)
    assert a[0].tobytes() == b[0].tobytes() and a[1].tobytes() == b[1].tobytes()
    big = make_objects.make_object("trigger_sprayer", 0, DENSE)
    vp, _, info = view(big, 20, 25, 0.36)
    assert info["returns"] > MAX_POINTS and len(vp) == MAX_POINTS
    with pytest.raises(ValueError, match="elevation"):
        view(mug, 0, 90, 0.5)


def test_partial_split_reproduces_the_committed_views(tmp_path):
    out = tmp_path / "eval-partial"
    make_partial_split.main(["--out", str(out), "--only", "test-mug-01"])
    committed = make_partial_split.ROOT / "weights" / "eval-partial"
    for j in range(3):
        n = f"test-mug-01-view{j}.ply"
        assert (out / n).read_bytes() == (committed / n).read_bytes(), n


def test_the_wide_world_partial_split_reproduces_its_committed_views(tmp_path):
    """make_partial_split finds the world of the test split it is given (weights/eval-wide: the
    18 categories') and rebuilds its objects bit for bit; without --out it names the folder."""
    wide = make_partial_split.ROOT / "weights" / "eval-wide"
    out = tmp_path / "eval-partial-wide"
    make_partial_split.main(["--eval", str(wide), "--out", str(out), "--only", "novel-kettle-01"])
    committed = make_partial_split.ROOT / "weights" / "eval-partial-wide"
    for j in range(3):
        n = f"novel-kettle-01-view{j}.ply"
        assert (out / n).read_bytes() == (committed / n).read_bytes(), n
    with pytest.raises(SystemExit, match="--out"):
        make_partial_split.main(["--eval", str(wide)])
    assert make_partial_split._test_specs(7, {"test-mug-00"}) is None
