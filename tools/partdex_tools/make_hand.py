"""Generate the stand-in right hand ``weights/hand-standin-right.safetensors`` (docs/MODEL.md, "Hand model").

A procedural right hand with MANO's array shapes and kinematic tree — it is NOT MANO and carries
no MANO data. The surface is built from vertex rings (closed loops): a palm tube from the wrist
opening, a "pants" split for the thumb, a split of the knuckle ring into four fingers, finger
tubes around bone axes, and fan caps whose apex is the fingertip vertex. Consecutive rings are
joined by zipper bands (n + m triangles). The result is one disk whose only boundary is the
16-vertex wrist loop (vertices 0..15): 778 vertices, 1538 faces, consistently oriented outward.

Joint positions are designed from generic adult-hand bone lengths (metres; fingers along −x,
palm facing −y, thumb toward +z, as in MANO's frame, so positive rotation about +z curls a finger
toward the palm). Deterministic: no random numbers.

  tools/.venv/bin/python tools/make_hand.py [--out weights/hand-standin-right.safetensors]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from partdex_ref.hand import PARENTS

from .paths import ROOT

DEFAULT_OUT = ROOT / "weights" / "hand-standin-right.safetensors"

# ----------------------------------------------------------------------------------------------
# Designed skeleton (metres). Bone lengths: wrist→MCP 84–95 mm, proximal/middle/distal phalanges
# from generic adult-hand proportions (not MANO data).


# Transcendentals go through the platform libm (math.*), not numpy's SIMD paths, so the output
# bytes do not depend on which vector unit numpy picks.
_cos, _sin = np.vectorize(math.cos), np.vectorize(math.sin)
_pow = np.vectorize(math.pow)


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / math.sqrt(float(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]))


WRIST = np.array([0.090, 0.0, 0.0])
# name: (first joint id, MCP position, direction, segment lengths (prox, mid, distal-to-tip), radius, ring size, stations)
FINGERS = {
    "index": (1, np.array([0.000, 0.0, 0.024]), _unit([-1, 0, 0.06]), (0.037, 0.022, 0.020), 0.0085, 12,
              [(0, 0.0), (0, 0.33), (0, 0.67), (1, 0.0), (1, 0.5), (2, 0.0), (2, 0.4), (2, 0.7), (2, 0.88)]),
    "middle": (4, np.array([-0.004, 0.0, 0.004]), _unit([-1, 0, 0.0]), (0.041, 0.025, 0.021), 0.0090, 12,
               [(0, 0.0), (0, 0.25), (0, 0.5), (0, 0.75), (1, 0.0), (1, 0.5), (2, 0.0), (2, 0.4), (2, 0.7), (2, 0.88)]),
    "pinky": (7, np.array([0.012, 0.0, -0.032]), _unit([-1, 0, -0.15]), (0.030, 0.018, 0.019), 0.0075, 10,
              [(0, 0.0), (0, 0.33), (0, 0.67), (1, 0.0), (1, 0.5), (2, 0.0), (2, 0.4), (2, 0.7), (2, 0.88)]),
    "ring": (10, np.array([0.002, 0.0, -0.015]), _unit([-1, 0, -0.07]), (0.038, 0.024, 0.021), 0.0085, 12,
             [(0, 0.0), (0, 0.33), (0, 0.67), (1, 0.0), (1, 0.5), (2, 0.0), (2, 0.4), (2, 0.7), (2, 0.88)]),
}
THUMB_CMC = np.array([0.050, -0.004, 0.043])
THUMB_DIRS = (_unit([-0.556, -0.202, 0.808]), _unit([-0.763, -0.203, 0.610]))
THUMB_LEN = (0.040, 0.031, 0.026)
THUMB_R = 0.0100
THUMB_STATIONS = [(0, 0.0), (0, 0.35), (0, 0.7), (1, 0.0), (1, 0.5), (2, 0.0), (2, 0.5), (2, 0.85)]
TIP_ORDER = ("thumb", "index", "middle", "ring", "pinky")

# Palm rings proximal of the thumb split: (x, n vertices, half-width a, half-thickness b, z centre)
PALM_RINGS = [(0.090, 16, 0.0270, 0.0135, 0.0), (0.083, 20, 0.0295, 0.0145, -0.0005),
              (0.076, 24, 0.0320, 0.0155, -0.0010), (0.069, 29, 0.0340, 0.0160, -0.0020),
              (0.062, 32, 0.0355, 0.0160, -0.0030)]
THUMB_CAP = 4  # vertices on each side of the radial edge going to the thumb (8-vertex loop)
N_PALM_MID = 4  # rings of 26 between the thumb split and the knuckle ring T
SUPER_P = 4.0


def superellipse(x, n, a, b, zc, psi0=None):
    """Ring of n points in the plane x = const, starting on the dorsal side of the radial edge and
    running over the dorsum (+y) to the ulnar side, then back over the palm (winding about −x)."""
    psi0 = np.pi / n if psi0 is None else psi0
    psi = psi0 + 2 * np.pi * np.arange(n) / n
    c, s = _cos(psi), _sin(psi)
    z = zc + a * np.sign(c) * _pow(np.abs(c), 2 / SUPER_P)
    y = b * np.sign(s) * _pow(np.abs(s), 2 / SUPER_P)
    return np.stack([np.full(n, x), y, z], 1)


def finger_joints(mcp, d, lengths):
    j1 = mcp
    j2 = j1 + lengths[0] * d
    j3 = j2 + lengths[1] * d
    tip = j3 + lengths[2] * d
    return [j1, j2, j3, tip]


def thumb_joints():
    j1 = THUMB_CMC
    j2 = j1 + THUMB_LEN[0] * THUMB_DIRS[0]
    j3 = j2 + THUMB_LEN[1] * THUMB_DIRS[1]
    tip = j3 + THUMB_LEN[2] * THUMB_DIRS[1]
    return [j1, j2, j3, tip]


def designed_joints() -> np.ndarray:
    J = np.zeros((16, 3))
    J[0] = WRIST
    for first, mcp, d, lengths, *_ in FINGERS.values():
        J[first:first + 3] = finger_joints(mcp, d, lengths)[:3]
    J[13:16] = thumb_joints()[:3]
    return J


# ----------------------------------------------------------------------------------------------
# Mesh assembly


class Builder:
    def __init__(self):
        self.v, self.faces = [], []
        self.owner = []  # per vertex: list of (joint, weight)
        self.info = []  # per vertex: dict(part, station distance, ring centre)

    def add_ring(self, pts, owner, part, axial=0.0, centre=None):
        start = len(self.v)
        centre = pts.mean(0) if centre is None else centre
        for p in pts:
            self.v.append(p)
            self.owner.append(owner)
            self.info.append({"part": part, "axial": axial, "centre": centre})
        return list(range(start, start + len(pts)))

    def zipper(self, A, B):
        n, m = len(A), len(B)
        i = j = 0
        while i < n or j < m:
            if j >= m or (i < n and (i + 1) / n <= (j + 1) / m):
                self.faces.append((A[i % n], A[(i + 1) % n], B[j % m]))
                i += 1
            else:
                self.faces.append((A[i % n], B[(j + 1) % m], B[j % m]))
                j += 1

    def fan(self, A, apex):
        for i in range(len(A)):
            self.faces.append((A[i], A[(i + 1) % len(A)], apex))


def _winding(pts):
    c = pts.mean(0)
    return np.sum(np.cross(pts - c, np.roll(pts, -1, 0) - c), 0)


def orient_like(ring, prev_pts, axis):
    """Reverse ``ring`` if it winds against ``axis``; rotate it to start nearest prev_pts[0]."""
    if np.dot(_winding(ring), axis) < 0:
        ring = ring[::-1]
    k = int(np.argmin(np.linalg.norm(ring - prev_pts[0], axis=1)))
    return np.roll(ring, -k, 0)


def tube_ring(centre, d, r, n, squash=1.0, up=np.array([0.0, 1.0, 0.0])):
    u = up - np.dot(up, d) * d
    u /= np.linalg.norm(u)
    w = np.cross(d, u)
    t = 2 * np.pi * (np.arange(n) + 0.5) / n
    return centre + r * (_cos(t)[:, None] * u + squash * _sin(t)[:, None] * w)


def knuckle_ring():
    """T: dorsal d0..d12 (radial→ulnar) then palmar p12..p0; webs at d3/p3, d6/p6, d9/p9."""
    order = ["index", "middle", "ring", "pinky"]
    zs, xs = [], []
    for f in order:
        _, mcp, _, _, r, *_ = FINGERS[f]
        zs.append(mcp[2])
        xs.append(mcp[0] + 0.009)
    edges = [zs[0] + 0.0095] + [(zs[i] + zs[i + 1]) / 2 for i in range(3)] + [zs[3] - 0.0085]
    z, x = [], []
    for fi in range(4):
        for t in range(3):
            z.append(edges[fi] + (edges[fi + 1] - edges[fi]) * t / 3)
            x.append(xs[fi] if t else (xs[fi] if fi == 0 else (xs[fi - 1] + xs[fi]) / 2))
    z.append(edges[4])
    x.append(xs[3])
    z, x = np.array(z), np.array(x)
    b = 0.0125
    yfac = np.ones(13)
    yfac[0] = yfac[12] = 0.55
    dors = np.stack([x, b * yfac, z], 1)
    palm = np.stack([x, -b * yfac, z], 1)[::-1]
    return np.concatenate([dors, palm])


def build():
    bld = Builder()
    J = designed_joints()
    palm_owner = [(0, 1.0)]
    rings = []
    for x, n, a, b, zc in PALM_RINGS:
        pts = superellipse(x, n, a, b, zc)
        rings.append(bld.add_ring(pts, palm_owner, "palm", centre=np.array([x, 0.0, zc])))
    wrist = rings[0]
    for A, B in zip(rings[:-1], rings[1:]):
        bld.zipper(A, B)
    P4 = rings[-1]
    n4 = len(P4)
    thumb_loop = [P4[(n4 - THUMB_CAP + i) % n4] for i in range(2 * THUMB_CAP)]
    palm_loop = P4[THUMB_CAP - 1:n4 - THUMB_CAP + 1]

    # palm from the split to the knuckles: rings interpolated index-wise, slight dorsal bulge
    V = lambda ids: np.array([bld.v[i] for i in ids])  # noqa: E731
    L0, T = V(palm_loop), knuckle_ring()
    prev = palm_loop
    for k in range(1, N_PALM_MID + 1):
        s = k / (N_PALM_MID + 1)
        pts = (1 - s) * L0 + s * T
        pts[:, 1] *= 1 + 0.12 * math.sin(math.pi * s)
        ring = bld.add_ring(pts, palm_owner, "palm")
        bld.zipper(prev, ring)
        prev = ring
    t_ids = bld.add_ring(T, palm_owner, "palm")
    bld.zipper(prev, t_ids)

    tips = {}
    d = t_ids[:13]
    p = t_ids[13:][::-1]  # p[i] is palmar vertex at dorsal position i
    f_loops = {
        "index": [d[0], d[1], d[2], d[3], p[3], p[2], p[1], p[0]],
        "middle": [d[3], d[4], d[5], d[6], p[6], p[5], p[4], p[3]],
        "ring": [d[6], d[7], d[8], d[9], p[9], p[8], p[7], p[6]],
        "pinky": [d[9], d[10], d[11], d[12], p[12], p[11], p[10], p[9]],
    }
    for name, (first, mcp, dirn, lengths, r, n, stations) in FINGERS.items():
        joints = finger_joints(mcp, dirn, lengths)
        tips[name] = _tube(bld, f_loops[name], joints, [dirn] * 3, first, r, n, stations, name, J)
    tdirs = [THUMB_DIRS[0], THUMB_DIRS[1], THUMB_DIRS[1]]
    tips["thumb"] = _tube(bld, thumb_loop, thumb_joints(), tdirs, 13, THUMB_R, 12, THUMB_STATIONS, "thumb", J,
                          first_normal=_unit(np.array([-1.0, 0, 0]) + THUMB_DIRS[0]))
    return bld, wrist, tips, J


def _tube(bld, base_loop, joints, dirs, first, r, n, stations, name, J, first_normal=None):
    prev = base_loop
    V = lambda ids: np.array([bld.v[i] for i in ids])  # noqa: E731
    total = 0.0
    for seg, frac in stations:
        j = first + seg
        d = dirs[seg]
        centre = joints[seg] + frac * (joints[seg + 1] - joints[seg])
        # radius: slight taper along the finger, rounded cap over the distal segment
        rr = r * (1.0 - 0.06 * seg)
        if seg == 2 and frac > 0:
            rr *= math.sqrt(max(1.0 - frac * frac, 0.0)) * 0.35 + 0.65 * (1 - frac ** 3)
        squash = 0.8 if (seg == 0 and frac == 0.0 and name != "thumb") else 1.0
        normal = first_normal if (first_normal is not None and seg == 0 and frac == 0.0) else d
        pts = tube_ring(centre, normal, rr, n, squash)
        pts = orient_like(pts, V(prev), normal)
        parent = PARENTS[j]
        owner = [(j, 0.5), (parent, 0.5)] if frac == 0.0 else [(j, 1.0)]
        axial = sum(np.linalg.norm(joints[k + 1] - joints[k]) for k in range(seg)) + frac * np.linalg.norm(
            joints[seg + 1] - joints[seg])
        total = axial
        ring = bld.add_ring(pts, owner, name, axial=axial, centre=centre)
        if frac == 0.0:
            for vi in ring:
                bld.info[vi]["joint_ring"] = j
        bld.zipper(prev, ring)
        prev = ring
    tip_pos = joints[3]
    apex = bld.add_ring(tip_pos[None], [(first + 2, 1.0)], name,
                        axial=total + np.linalg.norm(tip_pos - joints[2]) * 0.12, centre=tip_pos)[0]
    bld.fan(prev, apex)
    return apex


# Joint limits (rad), docs/FORMATS.md, "Hand": per finger joint 1..15 and axis-angle component
# (x, y, z), [lo, hi]. Fingers: flexion about +z from -0.25 to the full curl of the dataset's curl
# paths (tools/make_dataset.py: 1.45, 1.75, 1.2 rad at MCP, PIP, DIP) + 0.25; spread about y at
# the knuckles +-0.4 (the dataset draws +-0.12); the other components +-0.25. Thumb: +-1.2 per
# component (its curl axes have magnitudes 0.7-0.9).
FLEX_MAX = (1.45, 1.75, 1.2)


def pose_limits():
    lim = np.zeros((15, 3, 2))
    for j in range(1, 16):
        if j >= 13:
            lim[j - 1] = [[-1.2, 1.2]] * 3
        else:
            level = (j - 1) % 3
            lim[j - 1, 0] = [-0.25, 0.25]
            lim[j - 1, 1] = [-0.4, 0.4] if level == 0 else [-0.25, 0.25]
            lim[j - 1, 2] = [-0.25, FLEX_MAX[level] + 0.25]
    return lim


def arrays():
    """All arrays of the hand file (float64 / int64) and extra info for tests."""
    bld, wrist, tips, J = build()
    v = np.array(bld.v)
    faces = np.array(bld.faces, dtype=np.int64)
    nv = len(v)
    weights = np.zeros((nv, 16))
    for i, own in enumerate(bld.owner):
        for j, w in own:
            weights[i, j] += w
    jreg = np.zeros((16, nv))
    jreg[0, wrist] = 1.0 / len(wrist)
    for j in range(1, 16):
        ids = [i for i, inf in enumerate(bld.info) if inf.get("joint_ring") == j]
        jreg[j, ids] = 1.0 / len(ids)
    shapedirs = _shapedirs(v, bld, J)
    posedirs = _posedirs(v, bld)
    return {
        "v_template": v, "shapedirs": shapedirs, "posedirs": posedirs, "J_regressor": jreg,
        "weights": weights, "parents": np.array(PARENTS), "faces": faces,
        "tip_vertex_ids": np.array([tips[k] for k in TIP_ORDER]), "wrist_boundary": np.array(wrist),
        "pose_limits": pose_limits(),
    }, J


FINGER_DIR = {name: spec[2] for name, spec in FINGERS.items()}
FINGER_DIR["thumb"] = THUMB_DIRS[0]
FINGER_BASE_Z = {name: spec[1][2] for name, spec in FINGERS.items()}
FINGER_BASE_Z["thumb"] = THUMB_CMC[2]
PALM_ZC = -0.003


def _shapedirs(v, bld, J):
    """β0 scale about the wrist (3 %/unit), β1 finger length, β2 palm width, β3 thickness (10 %/unit),
    β4 thumb length, β5..β9 smooth low-amplitude bumps (1 mm)."""
    nv = len(v)
    sd = np.zeros((nv, 3, 10))
    sd[:, :, 0] = 0.03 * (v - J[0])
    for i, inf in enumerate(bld.info):
        part = inf["part"]
        if part != "palm":
            dirn = FINGER_DIR[part]
            k = 4 if part == "thumb" else 1
            sd[i, :, k] = 0.15 * inf["axial"] * dirn
            sd[i, 2, 2] = 0.03 * (FINGER_BASE_Z[part] - PALM_ZC)
        else:
            sd[i, 2, 2] = 0.03 * (v[i, 2] - PALM_ZC)
        sd[i, 1, 3] = 0.1 * (v[i, 1] - inf["centre"][1])
    for k in range(5):
        sd[:, 1, 5 + k] = 0.001 * _sin(2 * np.pi * (k + 1) * (v[:, 0] - 0.09) / 0.2 + k)
    return sd


def _posedirs(v, bld):
    """Sparse known pattern: for joint j = 1..15, the first vertex skinned only to j gets
    posedirs[v, 1, 9(j−1)+1] = +1e-3 (y from R[0][1]) and posedirs[v, 2, 9(j−1)+3] = −1e-3
    (z from R[1][0]). A rotation θ about z at joint j then moves that vertex by
    (0, −1e-3·sin θ, −1e-3·sin θ) before skinning."""
    pd = np.zeros((len(v), 3, 135))
    for j in range(1, 16):
        vi = posedir_vertex(bld, j)
        pd[vi, 1, 9 * (j - 1) + 1] = 1e-3
        pd[vi, 2, 9 * (j - 1) + 3] = -1e-3
    return pd


def posedir_vertex(bld, j):
    for i, own in enumerate(bld.owner):
        if own == [(j, 1.0)] and "joint_ring" not in bld.info[i]:
            return i
    raise RuntimeError(f"no vertex skinned only to joint {j}")


def main(argv=None):
    from partdex_ref.io import write_hand

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = ap.parse_args(argv)
    arr, J = arrays()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_hand(args.out, arr, name="partdex stand-in right hand v1", side="right",
               license="MIT OR Apache-2.0 (procedurally generated by tools/make_hand.py; contains no MANO data)",
               extra={"kind": "standin", "not_mano": "true",
                      "note": "procedural stand-in with MANO's array shapes and joint tree; not the MANO model",
                      "generator": "tools/make_hand.py"})
    print(f"wrote {args.out}: {len(arr['v_template'])} vertices, {len(arr['faces'])} faces, "
          f"tips {arr['tip_vertex_ids'].tolist()}")


if __name__ == "__main__":
    main()
