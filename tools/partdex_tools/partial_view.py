"""Single-view partial point clouds: what one depth camera sees of an object (docs/DATASET.md,
"Partial views").

A view is rendered from a dense surface sample of the object (with its multi-scale part mask):

1. **Camera.** A pinhole at ``distance`` from the object's bounding-box centre, looking at it,
   from ``azimuth`` around z and ``elevation`` above the table plane (z up). Focal length
   ``FOCAL_PX`` = 300 pixels: a 640 × 480 depth camera (f ≈ 570 px) binned 2 × 2, as robots
   often run it; one pixel covers 1.2 mm at 0.35 m and 2.7 mm at 0.8 m.
2. **Self-occlusion by a z-buffer.** Every surface point is projected; each writes its depth
   into its own pixel and the 8 around it (a splat that closes the gaps between samples, so
   nothing shows through a surface). A point is seen when its depth is within ``DEPTH_TOL`` of
   the nearest depth at its pixel. A surface hidden behind another one (a handle behind the
   body, the far wall of a mug) is therefore removed by what is in front of it, not by a plane.
3. **One return per pixel.** A seen pixel reports its nearest point, so the cloud's density is
   the camera's: it falls with distance squared and with the cosine of the viewing angle (a
   surface seen at a grazing angle covers few pixels).
4. **At most ``MAX_POINTS`` = 8192 points** (the daemon's capacity): a larger view (a big object
   close to the camera) is thinned to a uniform random subset, as a robot would before sending.
5. **Depth noise that grows with distance**, along the viewing ray, σ(z) = 1.2 mm +
   1.9 mm·(z/m − 0.4)² (the axial noise model measured for structured-light depth cameras,
   about 1.2 mm at 0.4 m, 1.5 mm at 0.8 m and 1.9 mm at 1 m), plus lateral noise of half a pixel's footprint.

Points stay in the object's frame (the model's frame, docs/ENGINE.md, "Plausibility
warnings"): a robot transforms its camera's cloud into that frame with the object's pose on the
table. Everything is drawn from the generator passed in, so a view is reproducible bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

FOCAL_PX = 300.0
DEPTH_TOL = 0.002  # m: points this far behind the nearest surface at their pixel are hidden
SPLAT = 1  # pixels around a point's own pixel whose nearest surface can hide it
SLOPE = 2.5  # depth step (in pixel footprints) a surface may take per pixel: up to ≈ 68° to the ray
NOISE_AXIAL = (0.0012, 0.0019, 0.4)  # σ(z) = a + b (z − c)², metres
NOISE_LATERAL_PX = 0.5
DENSE_POINTS = 300_000  # the surface sample of an object that its views are rendered from
MAX_POINTS = 8192  # the daemon's request capacity (docs/IPC.md): larger views are thinned to it


def axial_sigma(z):
    """Axial depth noise σ (m) at depth ``z`` (m)."""
    a, b, c = NOISE_AXIAL
    return a + b * (np.asarray(z, dtype=np.float64) - c) ** 2


def camera(centre, azimuth, elevation, distance):
    """Camera position and its rotation rows (right, up, forward) looking at ``centre``."""
    if not abs(elevation) < math.radians(89.0):
        raise ValueError(f"elevation {math.degrees(elevation):.1f}° is not within ±89° (the camera's up is z)")
    centre = np.asarray(centre, dtype=np.float64)
    d = np.array([math.cos(elevation) * math.cos(azimuth), math.cos(elevation) * math.sin(azimuth),
                  math.sin(elevation)])
    pos = centre + distance * d
    fwd = -d
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= math.sqrt(float(right[0] * right[0] + right[1] * right[1] + right[2] * right[2]))
    up = np.cross(right, fwd)
    return pos, np.stack([right, up, fwd])


def _rotate(d, rot):
    """``d @ rot.T`` with elementwise operations in a fixed order (no BLAS: the same bits on
    every machine)."""
    return np.stack([d[:, 0] * r[0] + d[:, 1] * r[1] + d[:, 2] * r[2] for r in rot], 1)


def render(points, mask, *, azimuth, elevation, distance, rng, noise=True):
    """The view of ``points`` [N, 3] (m, a dense surface sample) with part ``mask`` [N] from a
    camera at (``azimuth``, ``elevation``) rad and ``distance`` m from the bounding-box centre.

    Returns (points f32 [M, 3] in the object frame, mask u16 [M], info dict). ``rng`` draws the
    noise only (``noise=False``: exact surface points, for tests)."""
    p = np.asarray(points, dtype=np.float64)
    centre = (p.min(0) + p.max(0)) / 2
    pos, rot = camera(centre, azimuth, elevation, distance)
    c = _rotate(p - pos, rot)  # camera frame: x right, y up, z forward (depth)
    z = c[:, 2]
    if not (z > 0.05).all():
        raise ValueError("the camera is inside or too close to the object")
    u = np.floor(FOCAL_PX * c[:, 0] / z).astype(np.int64)
    v = np.floor(FOCAL_PX * c[:, 1] / z).astype(np.int64)
    u0, v0 = u.min() - SPLAT, v.min() - SPLAT
    w = int(u.max() - u0 + SPLAT + 1)
    h = int(v.max() - v0 + SPLAT + 1)
    pix = (u - u0) + (v - v0) * w
    own = np.full(w * h, np.inf)  # nearest depth at each pixel
    np.minimum.at(own, pix, z)
    near = own.copy()  # … and over the pixels around it
    img = own.reshape(h, w)
    for du in range(-SPLAT, SPLAT + 1):
        for dv in range(-SPLAT, SPLAT + 1):
            shifted = np.full((h, w), np.inf)
            shifted[max(dv, 0):h + min(dv, 0), max(du, 0):w + min(du, 0)] = \
                img[max(-dv, 0):h - max(dv, 0), max(-du, 0):w - max(du, 0)]
            near = np.minimum(near, shifted.reshape(-1))
    footprint = z / FOCAL_PX
    seen = np.flatnonzero((z <= own[pix] + DEPTH_TOL) & (z <= near[pix] + DEPTH_TOL + SLOPE * footprint))
    # one return per pixel: the nearest seen point (ties: the lowest index)
    order = seen[np.lexsort((seen, z[seen], pix[seen]))]
    first = np.ones(len(order), dtype=bool)
    first[1:] = pix[order][1:] != pix[order][:-1]
    keep = np.sort(order[first])
    returns = len(keep)
    if returns > MAX_POINTS:  # thinned as a robot would before sending: a uniform random subset
        keep = np.sort(rng.choice(keep, MAX_POINTS, replace=False))
    out = p[keep]
    if noise:
        ray = out - pos
        dist = np.sqrt(ray[:, 0] * ray[:, 0] + ray[:, 1] * ray[:, 1] + ray[:, 2] * ray[:, 2])
        ray /= dist[:, None]
        depth = z[keep]
        out = out + ray * (rng.standard_normal(len(keep)) * axial_sigma(depth))[:, None]
        lateral = NOISE_LATERAL_PX * depth / FOCAL_PX
        n = rng.standard_normal((len(keep), 2)) * lateral[:, None]
        out = out + n[:, :1] * rot[0] + n[:, 1:] * rot[1]
    info = {"camera_m": pos.tolist(), "azimuth_rad": float(azimuth), "elevation_rad": float(elevation),
            "distance_m": float(distance), "points": int(len(keep)), "returns": int(returns),
            "source_points": int(len(p))}
    return out.astype(np.float32), np.asarray(mask)[keep].astype(np.uint16), info


def random_view(rng):
    """A random camera (azimuth, elevation, distance): all around, 10–60° above the table,
    0.35–0.8 m away."""
    az = rng.uniform(0.0, 2 * math.pi)
    el = math.radians(rng.uniform(10.0, 60.0))
    dist = rng.uniform(0.35, 0.8)
    return float(az), float(el), float(dist)
