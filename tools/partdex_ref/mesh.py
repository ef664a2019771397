"""Triangle-mesh checks used by the hand generator's tests and by evaluation tooling."""

from __future__ import annotations

from collections import Counter, defaultdict

import numpy as np


def edge_counts(faces: np.ndarray):
    """(undirected edge -> use count, directed edge -> use count)."""
    und, dire = Counter(), Counter()
    for a, b, c in faces:
        for u, v in ((a, b), (b, c), (c, a)):
            dire[(int(u), int(v))] += 1
            und[(min(u, v), max(u, v))] += 1
    return und, dire


def boundary_loops(faces: np.ndarray):
    """Boundary loops as ordered vertex lists (following the faces' orientation)."""
    und, dire = edge_counts(faces)
    nxt = {}
    for (u, v), n in dire.items():
        if und[(min(u, v), max(u, v))] == 1:
            nxt[u] = v
    loops, seen = [], set()
    for start in sorted(nxt):
        if start in seen:
            continue
        loop, u = [], start
        while u not in seen:
            seen.add(u)
            loop.append(u)
            u = nxt[u]
        loops.append(loop)
    return loops


def signed_volume(v: np.ndarray, faces: np.ndarray) -> float:
    a, b, c = v[faces[:, 0]], v[faces[:, 1]], v[faces[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def close_loop(loop):
    """Fan of triangles closing a boundary loop (orientation consistent with the surface)."""
    return np.array([(loop[0], loop[i + 1], loop[i]) for i in range(1, len(loop) - 1)], dtype=np.int64)


def self_intersections(v: np.ndarray, faces: np.ndarray, eps: float = 1e-12):
    """Pairs (edge, face) where a mesh edge crosses a triangle it shares no vertex with."""
    und, _ = edge_counts(faces)
    edges = np.array(sorted(und), dtype=np.int64)
    t0, t1, t2 = v[faces[:, 0]], v[faces[:, 1]], v[faces[:, 2]]
    e1, e2 = t1 - t0, t2 - t0
    hits = []
    for s in range(0, len(edges), 128):
        E = edges[s:s + 128]
        p, q = v[E[:, 0]][:, None], v[E[:, 1]][:, None]  # [e,1,3]
        d = q - p
        h = np.cross(d, e2[None])
        a = np.einsum("ijk,jk->ij", h, e1)
        ok = np.abs(a) > eps
        f = np.where(ok, 1.0 / np.where(ok, a, 1.0), 0.0)
        sv = p - t0[None]
        u = f * np.einsum("ijk,ijk->ij", sv, h)
        qv = np.cross(sv, e1[None])
        w = f * np.einsum("ijk,ijk->ij", d, qv)
        t = f * np.einsum("jk,ijk->ij", e2, qv)
        inside = ok & (u > eps) & (w > eps) & (u + w < 1 - eps) & (t > eps) & (t < 1 - eps)
        shares = (faces[None, :, :, None] == E[:, None, None, :]).any(axis=(2, 3))
        ii, jj = np.nonzero(inside & ~shares)
        hits += [(int(E[i][0]), int(E[i][1]), int(j)) for i, j in zip(ii, jj)]
    return hits


def vertex_adjacency(faces: np.ndarray, nv: int):
    adj = defaultdict(set)
    for a, b, c in faces:
        adj[a] |= {b, c}
        adj[b] |= {a, c}
        adj[c] |= {a, b}
    return [sorted(adj[i]) for i in range(nv)]
