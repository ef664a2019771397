"""Generate the sample objects ``weights/objects/*.ply`` (docs/FORMATS.md, "PLY objects").

Six categories — bottle, mug, knife, trigger_sprayer, pen, scissors — each as a base object and
two variants with other proportions (``{category}.ply``, ``{category}-v1.ply``, ``{category}-v2.ply``),
and a base object of each of the twelve categories the wider world added (``WIDE_CATEGORIES``:
cup, teapot, kettle, pan, spatula, screwdriver, toothbrush, hammer, jar, pliers, marker, flashlight).
Every object is a cloud of surface points (metres, z up, resting on z = 0 or lying on the table)
with a multi-scale part mask: bit n of ``part_mask`` marks membership of part n, and fine parts
(a mug's rim, a bottle's body surface, a knife's edge) overlap the coarse ones they belong to.
Base objects are ASCII PLY, variants binary little-endian, so both readers are exercised.

Sample single-view partial clouds of the base objects go to ``{out}/views/`` (``VIEWS``: two per
category, binary; ``partial_view.render`` on a dense surface sample; docs/DATASET.md, "Partial
views"): the mug's with its handle towards and away from the camera, the others from two fixed
cameras.

  tools/.venv/bin/python tools/make_objects.py [--out weights/objects] [--points 6000]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from partdex_ref.st import write_replacing

from .paths import ROOT

_cos, _sin = np.vectorize(math.cos, otypes=[float]), np.vectorize(math.sin, otypes=[float])
_sqrt = np.sqrt  # correctly rounded everywhere

CATEGORIES = ["bottle", "mug", "knife", "trigger_sprayer", "pen", "scissors"]
# The twelve categories the wider world added (docs/DATASET.md, "The wider world"): one base sample
# object each. Their seeds follow those of ``CATEGORIES`` (index 6 on), so the first six keep theirs.
WIDE_CATEGORIES = ["cup", "teapot", "kettle", "pan", "spatula", "screwdriver", "toothbrush", "hammer", "jar",
                   "pliers", "marker", "flashlight"]


class Sampler:
    """Area-weighted sampling of labelled primitive surfaces."""

    def __init__(self, rng: np.random.Generator | None):
        self.rng = rng
        self.parts = []  # (area, fn(n) -> points [n,3], label)
        # the object's solid as convex pieces, each a loft between two rings of vertices
        # (label, ring a [N, 3], ring b [N, 3]); recorded without drawing a random number
        self.solids = []

    def solid(self, label, ring_a, ring_b):
        """Record one convex piece of the object's solid: the hull of two vertex rings."""
        self.solids.append((label, np.asarray(ring_a, dtype=float), np.asarray(ring_b, dtype=float)))

    def add(self, area, fn, label):
        if not area >= 0:
            raise ValueError(f"negative or NaN area for a {label} primitive")
        self.parts.append((float(area), fn, label))

    def sample(self, n_total):
        areas = np.array([a for a, _, _ in self.parts])
        counts = np.floor(areas / areas.sum() * n_total).astype(int)
        counts[np.argmax(areas)] += n_total - counts.sum()
        pts, labels = [], []
        for (_, fn, label), c in zip(self.parts, counts):
            if c > 0:
                pts.append(fn(c))
                labels += [label] * c
        return np.concatenate(pts), labels

    # primitives ---------------------------------------------------------------
    def u(self, n, lo=0.0, hi=1.0):
        return self.rng.uniform(lo, hi, n)

    def cylinder(self, r, z0, z1, label, cx=0.0, cy=0.0, axis="z", solid=True):
        def fn(n):
            t, h = self.u(n, 0, 2 * np.pi), self.u(n, z0, z1)
            a, b = cx + r * _cos(t), cy + r * _sin(t)
            return _axis(a, b, h, axis)
        self.add(2 * np.pi * r * (z1 - z0), fn, label)
        if solid:
            self.solid(label, *_frustum_rings(r, r, z0, z1, cx, cy, axis))

    def disc(self, r0, r1, z, label, cx=0.0, cy=0.0, axis="z"):
        def fn(n):
            t = self.u(n, 0, 2 * np.pi)
            rr = _sqrt(self.u(n, r0 * r0, r1 * r1))
            return _axis(cx + rr * _cos(t), cy + rr * _sin(t), np.full(n, z), axis)
        self.add(np.pi * (r1 * r1 - r0 * r0), fn, label)

    def cone(self, r0, r1, z0, z1, label, axis="z", cx=0.0, cy=0.0):
        def fn(n):
            t, s = self.u(n, 0, 2 * np.pi), self.u(n)
            # area-uniform along the frustum
            s = (_sqrt(r0 * r0 + s * (r1 * r1 - r0 * r0)) - r0) / (r1 - r0) if r1 != r0 else s
            r = r0 + s * (r1 - r0)
            a, b = r * _cos(t), r * _sin(t)
            if cx or cy:  # (the shipped objects' cones are on the axis: their bits stay)
                a, b = cx + a, cy + b
            return _axis(a, b, z0 + s * (z1 - z0), axis)
        slant = math.hypot(r1 - r0, z1 - z0)
        self.add(np.pi * (r0 + r1) * slant, fn, label)
        self.solid(label, *_frustum_rings(r0, r1, z0, z1, cx, cy, axis))

    def torus_arc(self, R, r, a0, a1, centre, label, plane="xz"):
        def fn(n):
            a, b = self.u(n, a0, a1), self.u(n, 0, 2 * np.pi)
            ring = R + r * _cos(b)
            p, q, w = ring * _cos(a), ring * _sin(a), r * _sin(b)
            if plane == "xz":
                pts = np.stack([p, w, q], 1)
            else:  # xy
                pts = np.stack([p, q, w], 1)
            return pts + np.asarray(centre)
        self.add(4 * np.pi * np.pi * R * r * (a1 - a0) / (2 * np.pi), fn, label)
        # the tube as a chain of short convex segments, each the hull of two cross-section rings
        segs = max(4, math.ceil(abs(a1 - a0) / (math.pi / TUBE_SEGMENTS_PER_PI)))
        b = [2 * math.pi * j / TUBE_RING for j in range(TUBE_RING)]

        def ring(a):
            rr = [R + r * math.cos(bj) for bj in b]
            p = [x * math.cos(a) for x in rr]
            q = [x * math.sin(a) for x in rr]
            w = [r * math.sin(bj) for bj in b]
            pts = np.stack([p, w, q], 1) if plane == "xz" else np.stack([p, q, w], 1)
            return pts + np.asarray(centre, dtype=float)
        for i in range(segs):
            self.solid(label, ring(a0 + (a1 - a0) * i / segs), ring(a0 + (a1 - a0) * (i + 1) / segs))

    def box(self, lo, hi, label):
        lo, hi = np.minimum(lo, hi).astype(float), np.maximum(lo, hi).astype(float)
        d = hi - lo
        faces = [(0, 1, 2), (1, 2, 0), (0, 2, 1)]  # (axis u, axis v, fixed axis)
        for (ua, va, fa) in faces:
            for side in (0, 1):
                def fn(n, ua=ua, va=va, fa=fa, side=side):
                    p = np.empty((n, 3))
                    p[:, ua] = lo[ua] + d[ua] * self.u(n)
                    p[:, va] = lo[va] + d[va] * self.u(n)
                    p[:, fa] = lo[fa] + d[fa] * side
                    return p
                self.add(d[ua] * d[va], fn, label)
        quad = [(lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])]
        self.solid(label, [(x, y, lo[2]) for x, y in quad], [(x, y, hi[2]) for x, y in quad])

    def ring_wall(self, r0, r1, z0, z1, label):
        """Solid only: the wall between radii ``r0 < r1`` from ``z0`` to ``z1`` (axis z), as
        ``WALL_SECTORS`` convex sectors."""
        t = [2 * math.pi * i / WALL_SECTORS for i in range(WALL_SECTORS + 1)]
        for i in range(WALL_SECTORS):
            quad = [(r * math.cos(a), r * math.sin(a)) for r, a in
                    ((r0, t[i]), (r1, t[i]), (r1, t[i + 1]), (r0, t[i + 1]))]
            self.solid(label, [(x, y, z0) for x, y in quad], [(x, y, z1) for x, y in quad])


# Resolution of the solids (docs/DATASET.md, "Object solids"): vertices per round cross-section,
# segments per half turn of a tube, sectors of a vessel's wall.
RING = 24
TUBE_RING = 12
TUBE_SEGMENTS_PER_PI = 8
WALL_SECTORS = 24


def _frustum_rings(r0, r1, z0, z1, cx, cy, axis):
    """The end rings (``RING`` vertices each) of a solid frustum along ``axis``."""
    t = [2 * math.pi * i / RING for i in range(RING)]

    def ring(r, z):
        a = [cx + r * math.cos(x) for x in t]
        b = [cy + r * math.sin(x) for x in t]
        return _axis(np.array(a), np.array(b), np.full(RING, float(z)), axis)
    return ring(r0, z0), ring(r1, z1)


def _axis(a, b, h, axis):
    if axis == "z":
        return np.stack([a, b, h], 1)
    if axis == "x":
        return np.stack([h, a, b], 1)
    return np.stack([a, h, b], 1)


# ----------------------------------------------------------------------------------------------
# Categories. Each returns (points, coarse label per point, part labels in order, fine-part rules).


def _open_vessel(s, r, h, wall, floor):
    """An open-topped "body": outer wall, inner wall, bottom, inner floor and lip. Its solid: the
    wall's sectors and the floor."""
    s.cylinder(r, 0, h, "body", solid=False)
    s.cylinder(r - wall, floor, h, "body", solid=False)  # inner wall
    s.ring_wall(r - wall, r, floor, h, "body")
    s.solid("body", *_frustum_rings(r, r, 0, floor, 0.0, 0.0, "z"))
    s.disc(0, r, 0, "body")
    s.disc(0, r - wall, floor, "body")  # inner floor
    s.disc(r - wall, r, h, "body")  # lip


def mug(s, k):
    r, h = 0.040 * k[0], 0.095 * k[1]
    _open_vessel(s, r, h, 0.004, 0.006)
    R = 0.030 * k[2]
    s.torus_arc(R, 0.006, -np.pi / 2, np.pi / 2, (r - 0.004, 0, h * 0.52), "handle")
    labels = ["body", "handle", "rim", "base"]
    fine = {"rim": lambda p, c: (c == "body") & (p[:, 2] > h - 0.008),
            "base": lambda p, c: (c == "body") & (p[:, 2] < 0.007) & (np.hypot(p[:, 0], p[:, 1]) > r - 0.0045)}
    return labels, fine


def bottle(s, k):
    r, hb = 0.034 * k[0], 0.150 * k[1]
    rn, hs, hn = 0.013 * k[2], 0.030, 0.028
    s.cylinder(r, 0, hb, "body")
    s.disc(0, r, 0, "body")
    s.cone(r, rn, hb, hb + hs, "body")
    s.cylinder(rn, hb + hs, hb + hs + hn, "neck")
    z0 = hb + hs + hn - 0.004
    s.cylinder(rn + 0.002, z0, z0 + 0.022, "cap")
    s.disc(0, rn + 0.002, z0 + 0.022, "cap")
    labels = ["body", "neck", "cap", "body surface"]
    fine = {"body surface": lambda p, c: (c == "body") & (p[:, 2] > 0.2 * hb) & (p[:, 2] < 0.85 * hb)
            & (np.hypot(p[:, 0], p[:, 1]) > r - 1e-4)}
    return labels, fine


def knife(s, k):
    lh, lb, hb = 0.110 * k[0], 0.150 * k[1], 0.028 * k[2]
    s.box((-lh, -0.010, 0.0), (0.0, 0.010, 0.016), "handle")
    n_slices = 12
    for i in range(n_slices):  # blade tapers in height toward the tip
        x0, x1 = lb * i / n_slices, lb * (i + 1) / n_slices
        hh = hb * (1 - (i + 0.5) / n_slices * 0.85)
        s.box((x0, -0.001, 0.008 - hh / 2 + 0.0), (x1, 0.001, 0.008 + hh / 2), "blade")
    labels = ["blade", "handle", "edge", "tip"]
    fine = {"edge": lambda p, c: (c == "blade") & (p[:, 2] < 0.008 - 0.25 * _blade_h(p[:, 0], lb, hb)),
            "tip": lambda p, c: (c == "blade") & (p[:, 0] > 0.8 * lb)}
    return labels, fine


def _blade_h(x, lb, hb):
    i = np.clip(np.floor(x / lb * 12), 0, 11)
    return hb * (1 - (i + 0.5) / 12 * 0.85)


def trigger_sprayer(s, k):
    r, hb = 0.040 * k[0], 0.170 * k[1]
    s.cylinder(r, 0, hb, "body")
    s.disc(0, r, 0, "body")
    s.cone(r, 0.016, hb, hb + 0.02, "body")
    s.cylinder(0.016, hb + 0.02, hb + 0.04, "neck")
    z0 = hb + 0.04
    hl = 0.085 * k[2]
    s.box((-0.025, -0.018, z0), (hl - 0.025, 0.018, z0 + 0.05), "head")
    s.cylinder(0.006, hl - 0.025, hl - 0.005, "nozzle", cx=0.0, cy=z0 + 0.038, axis="x")
    s.box((hl - 0.045, -0.009, z0 - 0.055), (hl - 0.033, 0.009, z0 - 0.002), "trigger")
    labels = ["body", "neck", "head", "trigger", "nozzle"]
    return labels, {}


def pen(s, k):
    lb, r = 0.115 * k[0], 0.0055 * k[1]
    z = r  # lying on the table
    s.cylinder(r, 0, lb, "barrel", cx=0.0, cy=z, axis="x")
    s.cone(r, 0.0008, lb, lb + 0.016, "nib", axis="x")
    lc = 0.045 * k[2]
    s.cylinder(r + 0.0006, -0.004, lc - 0.004, "cap", cx=0.0, cy=z, axis="x")
    s.disc(0, r + 0.0006, -0.004, "cap", cx=0.0, cy=z, axis="x")
    s.box((0.004, -0.0015, 2 * r + 0.0006), (lc - 0.012, 0.0015, 2 * r + 0.0026), "clip")
    labels = ["barrel", "cap", "clip", "grip", "nib"]
    # nib cone is generated around the x axis at height 0; lift it to the barrel axis
    fine = {"grip": lambda p, c: (c == "barrel") & (p[:, 0] > 0.7 * lb)}
    return labels, fine, "pen"


def scissors(s, k):
    lb = 0.085 * k[0]
    for side in (1, -1):
        n = 10
        for i in range(n):
            x0, x1 = lb * i / n, lb * (i + 1) / n
            w = 0.011 * k[1] * (1 - (i + 0.5) / n * 0.8)
            yc = side * w / 2
            s.box((x0, yc - w / 2, 0.0 if side > 0 else 0.0025), (x1, yc + w / 2, 0.0015 if side > 0 else 0.004),
                  "blade")
        s.box((-0.03, side * 0.004, 0.0), (0.0, side * 0.004 + side * 0.006, 0.004), "handle")
        s.torus_arc(0.013 * k[2], 0.0035, 0, 2 * np.pi, (-0.045, side * 0.018, 0.0035), "handle", plane="xy")
    s.cylinder(0.004, 0.0, 0.006, "pivot", cx=0.002, cy=0.0)
    labels = ["blade", "handle", "finger loop", "pivot"]
    fine = {"finger loop": lambda p, c: (c == "handle") & (p[:, 0] < -0.028)}
    return labels, fine


# The wider world (docs/DATASET.md, "The wider world"): twelve more categories in shape families
# that share part words with the six above. Lying objects have their axis along x at the height
# of their radius; standing ones rest on z = 0 with the axis on z.


def cup(s, k):
    r, h = 0.038 * k[0], 0.075 * k[1]
    _open_vessel(s, r, h, 0.003, 0.005)
    s.torus_arc(0.020 * k[2], 0.004, -np.pi / 2, np.pi / 2, (r - 0.003, 0, h * 0.5), "handle")
    labels = ["body", "handle", "rim", "base"]
    fine = {"rim": lambda p, c: (c == "body") & (p[:, 2] > h - 0.007),
            "base": lambda p, c: (c == "body") & (p[:, 2] < 0.006) & (np.hypot(p[:, 0], p[:, 1]) > r - 0.0035)}
    return labels, fine


def teapot(s, k):
    r, h = 0.065 * k[0], 0.100 * k[1]
    rt, ht = 0.035, 0.020  # shoulder up to the lid opening
    s.cylinder(r, 0, h, "body")
    s.disc(0, r, 0, "body")
    s.cone(r, rt, h, h + ht, "body")
    s.disc(0, rt, h + ht, "lid")
    s.cylinder(0.008, h + ht, h + ht + 0.015, "lid")  # knob
    s.disc(0, 0.008, h + ht + 0.015, "lid")
    s.cone(0.012, 0.005, r - 0.002, r + 0.070 * k[2], "spout", axis="x", cx=0.0, cy=0.35 * h)
    s.torus_arc(0.040, 0.007, np.pi / 2, 3 * np.pi / 2, (-r + 0.004, 0, 0.55 * h), "handle")
    return ["body", "handle", "spout", "lid"], {}


def kettle(s, k):
    r, h = 0.075 * k[0], 0.160 * k[1]
    s.cylinder(r, 0, h, "body")
    s.disc(0, r, 0, "body")
    s.disc(0.040, r, h, "body")  # top ring around the lid
    s.disc(0, 0.040, h, "lid")
    s.cylinder(0.010, h, h + 0.015, "lid")  # knob
    s.disc(0, 0.010, h + 0.015, "lid")
    s.cone(0.016, 0.007, r - 0.002, r + 0.060, "spout", axis="x", cx=0.0, cy=0.30 * h)
    s.torus_arc(0.060 * k[2], 0.008, 0, np.pi, (0, 0, h), "handle")  # arching over the top, front to back
    return ["body", "handle", "spout", "lid"], {}


def pan(s, k):
    r, h = 0.100 * k[0], 0.045 * k[1]
    _open_vessel(s, r, h, 0.003, 0.004)
    s.box((-r - 0.180 * k[2], -0.015, h - 0.020), (-r + 0.002, 0.015, h), "handle")
    labels = ["body", "handle", "rim"]
    return labels, {"rim": lambda p, c: (c == "body") & (p[:, 2] > h - 0.006)}


def spatula(s, k):
    lh, rh = 0.160 * k[0], 0.011
    s.cylinder(rh, -lh, 0, "handle", cx=0.0, cy=rh, axis="x")
    s.disc(0, rh, -lh, "handle", cx=0.0, cy=rh, axis="x")
    lb, wb = 0.090 * k[1], 0.035 * k[2]
    s.box((0, -wb, 0), (lb, wb, 0.003), "blade")
    labels = ["handle", "blade", "edge"]
    return labels, {"edge": lambda p, c: (c == "blade") & (p[:, 0] > lb - 0.010)}


def screwdriver(s, k):
    lh, rh = 0.100 * k[0], 0.015 * k[2]
    s.cylinder(rh, -lh, 0, "handle", cx=0.0, cy=rh, axis="x")
    s.disc(0, rh, -lh, "handle", cx=0.0, cy=rh, axis="x")
    s.disc(0.003, rh, 0, "handle", cx=0.0, cy=rh, axis="x")
    ls = 0.100 * k[1]
    s.cylinder(0.003, 0, ls, "shaft", cx=0.0, cy=rh, axis="x")
    s.disc(0, 0.003, ls, "shaft", cx=0.0, cy=rh, axis="x")
    labels = ["handle", "shaft", "tip"]
    return labels, {"tip": lambda p, c: (c == "shaft") & (p[:, 0] > ls - 0.010)}


def toothbrush(s, k):
    lh, w = 0.150 * k[0], 0.007 * k[2]
    s.box((-lh, -w, 0), (0, w, 0.009), "handle")
    lhd = 0.030 * k[1]
    s.box((0, -0.0065, 0), (lhd, 0.0065, 0.006), "head")
    s.box((0.002, -0.005, 0.006), (lhd - 0.002, 0.005, 0.016), "bristles")
    return ["handle", "head", "bristles"], {}


def hammer(s, k):
    lh = 0.260 * k[0]
    s.box((0, -0.012, 0), (lh, 0.012, 0.028), "handle")
    hw, t = 0.055 * k[1], 0.030 * k[2]
    s.box((lh, -hw, 0), (lh + t, hw, 0.030), "head")
    labels = ["handle", "head", "face", "claw"]
    fine = {"face": lambda p, c: (c == "head") & (p[:, 1] > hw - 0.015),
            "claw": lambda p, c: (c == "head") & (p[:, 1] < -hw + 0.025)}
    return labels, fine


def jar(s, k):
    r, h = 0.045 * k[0], 0.100 * k[1]
    rn = 0.036 * k[0]
    s.cylinder(r, 0, h, "body")
    s.disc(0, r, 0, "body")
    s.disc(rn, r, h, "body")  # shoulder
    s.cylinder(rn, h, h + 0.006, "neck")
    rl, hl = rn + 0.003, 0.020 * k[2]
    s.cylinder(rl, h + 0.004, h + 0.004 + hl, "lid")
    s.disc(0, rl, h + 0.004 + hl, "lid")
    s.disc(rn, rl, h + 0.004, "lid")
    return ["body", "neck", "lid"], {}


def pliers(s, k):
    lh, lj = 0.120 * k[0], 0.050 * k[2]
    for side in (1, -1):
        n = 8
        for i in range(n):  # the handles spread apart from the pivot
            x0, x1 = -0.010 - lh * (i + 1) / n, -0.010 - lh * i / n
            yc = side * (0.006 + 0.014 * k[1] * (i + 0.5) / n)
            s.box((x0, yc - 0.006, 0), (x1, yc + 0.006, 0.010), "handle")
        nj = 6
        z0 = 0.0 if side > 0 else 0.005
        for i in range(nj):  # the jaws taper towards the tip
            x0, x1 = 0.008 + lj * i / nj, 0.008 + lj * (i + 1) / nj
            w = 0.012 * (1 - (i + 0.5) / nj * 0.65)
            s.box((x0, -w / 2, z0), (x1, w / 2, z0 + 0.005), "jaws")
    s.cylinder(0.008, 0, 0.012, "pivot")
    s.disc(0, 0.008, 0.012, "pivot")
    return ["handle", "jaws", "pivot"], {}


def marker(s, k):
    lb, r = 0.120 * k[0], 0.0085 * k[1]
    s.cylinder(r, 0, lb, "barrel", cx=0.0, cy=r, axis="x")
    s.cone(r, 0.002, lb, lb + 0.015, "tip", axis="x", cx=0.0, cy=r)
    lc = 0.044 * k[2]
    s.cylinder(r + 0.0005, -0.004, lc - 0.004, "cap", cx=0.0, cy=r, axis="x")  # posted on the back
    s.disc(0, r + 0.0005, -0.004, "cap", cx=0.0, cy=r, axis="x")
    return ["barrel", "cap", "tip"], {}


def flashlight(s, k):
    lb, r, rh = 0.150 * k[0], 0.013 * k[1], 0.021 * k[2]
    s.cylinder(r, 0, lb, "barrel", cx=0.0, cy=rh, axis="x")
    s.disc(0, r, 0, "barrel", cx=0.0, cy=rh, axis="x")
    s.cone(r, rh, lb, lb + 0.010, "head", axis="x", cx=0.0, cy=rh)
    s.cylinder(rh, lb + 0.010, lb + 0.040, "head", cx=0.0, cy=rh, axis="x")
    s.disc(0, rh, lb + 0.040, "head", cx=0.0, cy=rh, axis="x")  # lens
    s.box((0.030, -0.005, rh + r - 0.001), (0.045, 0.005, rh + r + 0.004), "button")
    return ["barrel", "head", "button"], {}


BUILDERS = {"bottle": bottle, "mug": mug, "knife": knife, "trigger_sprayer": trigger_sprayer, "pen": pen,
            "scissors": scissors, "cup": cup, "teapot": teapot, "kettle": kettle, "pan": pan, "spatula": spatula,
            "screwdriver": screwdriver, "toothbrush": toothbrush, "hammer": hammer, "jar": jar, "pliers": pliers,
            "marker": marker, "flashlight": flashlight}
# The categories of the wider world, training then held out (docs/DATASET.md, "The wider world").
WORLD_TRAIN = ["mug", "cup", "teapot", "pan", "knife", "spatula", "screwdriver", "toothbrush", "bottle",
               "trigger_sprayer", "jar", "scissors", "pen", "flashlight"]
WORLD_HELD_OUT = ["kettle", "hammer", "pliers", "marker"]
VARIANTS = [(1.0, 1.0, 1.0), (0.85, 1.15, 1.1), (1.15, 0.85, 0.9)]


def make_object(category: str, variant: int, n_points: int):
    """Sample object ``variant`` (0, 1, 2) of ``category`` (one of ``CATEGORIES`` or
    ``WIDE_CATEGORIES``): (points f32, mask u16, labels). All three are shipped for
    ``CATEGORIES``, only variant 0 for ``WIDE_CATEGORIES``."""
    seed = 1000 * ((CATEGORIES + WIDE_CATEGORIES).index(category) + 1) + variant
    return make_object_k(category, VARIANTS[variant], seed, n_points)


def make_object_k(category: str, k, seed: int, n_points: int):
    """An object of ``category`` with proportion factors ``k`` (3 floats, 1 = base size), its
    surface points drawn from ``np.random.default_rng(seed)``: (points f32, mask u16, labels)."""
    s = Sampler(np.random.default_rng(seed))
    out = BUILDERS[category](s, k)
    labels, fine = out[0], out[1]
    pts, coarse = s.sample(n_points)
    if category == "pen":  # the nib cone was built on the x axis: lift it onto the barrel axis
        nib = np.array([c == "nib" for c in coarse])
        r = 0.0055 * k[1]
        pts[nib, 2] += r
    coarse = np.array(coarse)
    mask = np.zeros(len(pts), dtype=np.uint16)
    for n, lab in enumerate(labels):
        if lab in fine:
            sel = fine[lab](pts, coarse)
        else:
            sel = coarse == lab
        mask[sel] |= np.uint16(1 << n)
    return pts.astype(np.float32), mask, labels


def make_solid_k(category: str, k):
    """The solid of the object of ``category`` with proportion factors ``k`` as convex pieces
    ``[(label, ring a [N, 3], ring b [N, 3])]`` (docs/DATASET.md, "Object solids"): the same
    primitives as its surface points, closed; no random numbers."""
    s = Sampler(None)
    BUILDERS[category](s, k)
    pieces = s.solids
    if category == "pen":  # the nib, like its points, is lifted onto the barrel axis
        r = 0.0055 * k[1]
        lift = np.array([0.0, 0.0, r])
        pieces = [(lab, a + lift, b + lift) if lab == "nib" else (lab, a, b) for lab, a, b in pieces]
    return pieces


def _loft_faces(n, flip):
    """Triangles of the closed loft between ring a (vertices 0..n-1) and ring b (n..2n-1)."""
    faces = []
    for i in range(n):
        j = (i + 1) % n
        faces += [(i, j, n + j), (i, n + j, n + i)]
    faces += [(0, i + 1, i) for i in range(1, n - 1)]
    faces += [(n, n + i, n + i + 1) for i in range(1, n - 1)]
    return [(a, c, b) for a, b, c in faces] if flip else faces


def _signed_volume(v, faces):
    return sum(float(np.dot(v[a], np.cross(v[b], v[c]))) for a, b, c in faces) / 6.0


def write_obj(path: Path, pieces, comments=()):
    """The solid as a Wavefront OBJ: one object (``o``) per convex piece, each a closed triangle
    mesh wound outward (docs/FORMATS.md, "Object solids"). Byte-reproducible."""
    out = ["# partdex object solid v1 (tools/make_objects.py)", *[f"# {c}" for c in comments],
           f"# {len(pieces)} convex pieces, metres"]
    base = 1
    for i, (label, a, b) in enumerate(pieces):
        v = np.concatenate([a, b])
        faces = _loft_faces(len(a), False)
        if _signed_volume(v, faces) < 0:
            faces = _loft_faces(len(a), True)
        out.append(f"o piece{i}_{label.replace(' ', '_')}")
        out += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v]
        out += [f"f {p + base} {q + base} {r + base}" for p, q, r in faces]
        base += len(v)
    write_replacing(path, [("\n".join(out) + "\n").encode()])


def write_ply(path: Path, pts, mask, category, labels, binary: bool, comments=()):
    head = ["ply", f"format {'binary_little_endian' if binary else 'ascii'} 1.0",
            "comment partdex object v1 (tools/make_objects.py)", *[f"comment {c}" for c in comments],
            f"comment category {category}"]
    head += [f"comment part {n} {lab}" for n, lab in enumerate(labels)]
    head += [f"element vertex {len(pts)}", "property float x", "property float y", "property float z",
             "property ushort part_mask", "end_header"]
    parts = [("\n".join(head) + "\n").encode()]
    if binary:
        rec = np.zeros(len(pts), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("m", "<u2")])
        rec["x"], rec["y"], rec["z"], rec["m"] = pts[:, 0], pts[:, 1], pts[:, 2], mask
        parts.append(rec.tobytes())
    else:
        parts += [f"{p[0]:.6f} {p[1]:.6f} {p[2]:.6f} {int(m)}\n".encode() for p, m in zip(pts, mask)]
    write_replacing(path, parts)


def read_ply(path):
    """The PLY files ``write_ply`` writes (ASCII or binary little-endian): (points f32, mask u16,
    category, part labels)."""
    data = Path(path).read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    head = data[:end].decode().splitlines()
    n = next(int(line.split()[2]) for line in head if line.startswith("element vertex"))
    cat = next(line.split()[2] for line in head if line.startswith("comment category"))
    labels = [" ".join(line.split()[3:]) for line in head if line.startswith("comment part ")]
    if any("binary_little_endian" in line for line in head):
        rec = np.frombuffer(data[end:end + n * 14], dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("m", "<u2")])
        pts = np.stack([rec["x"], rec["y"], rec["z"]], 1)
        mask = rec["m"].copy()
    else:
        arr = np.loadtxt(data[end:].decode().splitlines()[:n])
        pts, mask = arr[:, :3].astype(np.float32), arr[:, 3].astype(np.uint16)
    return pts.astype(np.float32), mask, cat, labels


# (category, view name, azimuth°, elevation°, distance m) of the shipped sample views
VIEWS = [
    ("mug", "handle-front", 0.0, 30.0, 0.5), ("mug", "handle-back", 180.0, 30.0, 0.5),
    ("bottle", "a", 40.0, 25.0, 0.5), ("bottle", "b", 200.0, 50.0, 0.6),
    ("knife", "a", 250.0, 40.0, 0.45), ("knife", "b", 100.0, 20.0, 0.6),
    ("trigger_sprayer", "trigger-front", 0.0, 25.0, 0.55), ("trigger_sprayer", "trigger-back", 180.0, 25.0, 0.55),
    ("pen", "a", 80.0, 40.0, 0.4), ("pen", "b", 300.0, 30.0, 0.55),
    ("scissors", "a", 20.0, 45.0, 0.45), ("scissors", "b", 200.0, 30.0, 0.5),
]
def write_views(out: Path):
    """The sample partial views (``VIEWS``) into ``out``."""
    from .partial_view import DENSE_POINTS, render

    out.mkdir(parents=True, exist_ok=True)
    dense = {}
    for i, (cat, view, az, el, dist) in enumerate(VIEWS):
        if cat not in dense:
            dense[cat] = make_object(cat, 0, DENSE_POINTS)
        pts, mask, labels = dense[cat]
        rng = np.random.default_rng(5000 + i)
        vp, vm, info = render(pts, mask, azimuth=math.radians(az), elevation=math.radians(el), distance=dist,
                              rng=rng)
        name = f"{cat}-{view}.ply"
        write_ply(out / name, vp, vm, cat, labels, binary=True,
                  comments=[f"view azimuth {az} deg elevation {el} deg distance {dist} m (tools/make_objects.py)"])
        counts = [int(((vm >> n) & 1).sum()) for n in range(len(labels))]
        print(f"views/{name:<30} {info['points']} pts  parts " + ", ".join(f"{lab}={c}" for lab, c in zip(labels, counts)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=ROOT / "weights" / "objects")
    ap.add_argument("--points", type=int, default=6000)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for cat in CATEGORIES + WIDE_CATEGORIES:
        for v in range(3 if cat in CATEGORIES else 1):
            pts, mask, labels = make_object(cat, v, args.points)
            name = f"{cat}.ply" if v == 0 else f"{cat}-v{v}.ply"
            write_ply(args.out / name, pts, mask, cat, labels, binary=v > 0)
            write_obj((args.out / name).with_suffix(".obj"), make_solid_k(cat, VARIANTS[v]),
                      comments=[f"category {cat}"])
            counts = [int(((mask >> n) & 1).sum()) for n in range(len(labels))]
            ext = pts.max(0) - pts.min(0)
            print(f"{name:<24} {len(pts)} pts  extent {np.round(ext * 100, 1).tolist()} cm  parts "
                  + ", ".join(f"{lab}={c}" for lab, c in zip(labels, counts)))
    write_views(args.out / "views")
    return 0


if __name__ == "__main__":
    sys.exit(main())
