"""Geometric consistency E and candidate selection (docs/MODEL.md, "Consistency and selection")."""

from __future__ import annotations

import numpy as np
import torch


def min_distances(part_points: np.ndarray, surface: torch.Tensor) -> np.ndarray:
    """For each part point [P, 3], the distance to the nearest hand surface point [H, 3] (f64)."""
    p = torch.as_tensor(part_points, dtype=torch.float64)
    d2 = ((p[:, None, :] - surface.to(torch.float64)[None]) ** 2).sum(-1)
    return d2.min(dim=1).values.sqrt().numpy()


def consistency(min_dist: np.ndarray, lam: float) -> float:
    """E = share of part points whose nearest hand point is closer than λ (strict)."""
    return float((min_dist < lam).sum()) / float(len(min_dist))


def select(e_values) -> int:
    """Index of the highest E; ties go to the lowest candidate index (candidates in (n, k) order)."""
    best = 0
    for i, e in enumerate(e_values):
        if e > e_values[best]:
            best = i
    return best
