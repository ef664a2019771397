"""Pictures of the grasp-success simulation (docs/SIMULATION.md, "Pictures"): one strip per grasp,
the hand and the object at the start, after the squeeze, and at the end of each gravity direction,
drawn with matplotlib (MuJoCo's offscreen renderer needs an OpenGL context this machine kind lacks)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _quat_mat(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def strip(path: Path, rec, obj_line, pieces, frames, verdict):
    """Write ``path``: panels for the start and the end of every direction; the hand's posed
    vertices as points, the object's points (its PLY) moved by the frame's pose."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    verts = np.asarray(rec["verts"], float)
    pick = [f for i, f in enumerate(frames) if i + 1 == len(frames) or frames[i + 1][0] != f[0]]
    fig = plt.figure(figsize=(2.6 * len(pick), 3.0))
    from .make_objects import read_ply
    pts = read_ply(obj_line["ply"])[0].astype(float)[::3] if obj_line.get("ply") else np.concatenate(pieces)
    allp = pts
    lo = np.minimum(allp.min(0), verts.min(0))
    hi = np.maximum(allp.max(0), verts.max(0))
    c, r = (lo + hi) / 2, (hi - lo).max() / 2
    for k, (name, t, pos, quat) in enumerate(pick):
        ax = fig.add_subplot(1, len(pick), k + 1, projection="3d")
        rot = _quat_mat(quat)
        q = pts @ rot.T + pos
        ax.scatter(q[:, 0], q[:, 1], q[:, 2], s=0.3, c="tab:blue", alpha=0.5)
        ax.scatter(verts[::2, 0], verts[::2, 1], verts[::2, 2], s=0.5, c="tab:orange")
        ax.set_xlim(c[0] - r, c[0] + r)
        ax.set_ylim(c[1] - r, c[1] + r)
        ax.set_zlim(c[2] - r, c[2] + r)
        ax.set_axis_off()
        ax.set_title("start" if k == 0 else f"gravity {name}, {t:.2f} s", fontsize=8)
    ok = "held" if verdict["success"] else "dropped"
    fig.suptitle(f"{rec['object']} {rec['task']} — {rec['selection']}: {ok} "
                 f"(worst move {verdict['worst_move_cm']:.1f} cm, turn {verdict['worst_turn_deg']:.0f}°)",
                 fontsize=9)
    fig.savefig(path, dpi=90)
    plt.close(fig)
