"""Pictures of the grasp-success simulation (docs/SIMULATION.md, "Pictures"): one strip per grasp,
the frames MuJoCo's offscreen renderer took (``simulate.Camera``) side by side, titled."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def strip(path: Path, rec, shots, verdict):
    """Write ``path`` (PNG): the ``shots`` (title, RGB image) in a row under one caption line."""
    from PIL import Image, ImageDraw

    h, w = shots[0][1].shape[:2]
    img = Image.new("RGB", (w * len(shots), h + 34), "white")
    draw = ImageDraw.Draw(img)
    for k, (title, rgb) in enumerate(shots):
        img.paste(Image.fromarray(np.ascontiguousarray(rgb)), (w * k, 34))
        draw.text((w * k + 6, 20), title, fill="black")
    ok = "held" if verdict["success"] else ("held, but too deep" if verdict["held"] else "dropped")
    draw.text((6, 4), f"{rec['object']} {rec['task']}: {rec['selection']}: {ok} (worst move "
                      f"{verdict['worst_move_cm']:.1f} cm, turn {verdict['worst_turn_deg']:.0f} deg, "
                      f"penetration {verdict['penetration_mm']:.1f} mm)", fill="black")
    img.save(path)
