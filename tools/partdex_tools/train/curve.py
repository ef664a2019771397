"""The training curve PNG of ``--curve``."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np


def plot_curve(csv_path: Path, png: Path, phases=()):
    """The loss curve; a dashed line marks where each later phase of the run began."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps, tr, te = [], [], []
    with open(csv_path) as f:
        for row in csv.DictReader(f):
            steps.append(int(row["step"]))
            tr.append(float(row["train_loss"]))
            te.append(float(row["heldout_loss"]) if row["heldout_loss"] else float("nan"))
    w = 20
    smooth = np.convolve(tr, np.ones(w) / w, mode="valid") if len(tr) > w else np.array(tr)
    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    ax.plot(steps, tr, color="#bbbbbb", lw=0.6, label="train (per logged step)")
    ax.plot(steps[len(steps) - len(smooth):], smooth, color="#1f77b4", lw=1.5, label=f"train ({w}-point mean)")
    pts = [(s, v) for s, v in zip(steps, te) if not math.isnan(v)]
    if pts:
        ax.plot(*zip(*pts), "o-", color="#d62728", ms=3, lw=1.2, label="held-out objects (fixed t, ε)")
    lo, hi = ax.get_ylim()
    for k, (s0, _) in enumerate(phases[1:], start=2):  # labels staggered: phases can be close
        ax.axvline(s0, color="#555555", ls="--", lw=0.8)
        ax.text(s0, hi - (k - 2) * 0.05 * (hi - lo), f" phase {k}", va="top", fontsize=7, color="#555555")
    ax.set_xlabel("step (batch 64)")
    ax.set_ylabel("L1(ε̂, ε)")
    ax.set_title("PartDexTOG compact on the synthetic set")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(png)
