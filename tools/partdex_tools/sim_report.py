"""Tables from one grasp-success run (docs/SIMULATION.md): the dump of ``partdex-lab eval --dump FILE
--sim mano`` and the verdicts beside it.

Prints Markdown:
- why grasps fail;
- the refinement's effect per category: the pairs where the raw (unrefined) answer holds and the
  refined one does not, and the reverse;
- simulated success against the closure residual (docs/MODEL.md, "Closure"), when the dump has it.

  tools/.venv/bin/python -m partdex_tools.sim_report --dump FILE [--verdicts FILE.verdicts.jsonl]
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
from pathlib import Path

RAW, DEFAULT = "consistency", "refined, E − pen."
BANDS = [(0.0, 0.25), (0.25, 0.5), (0.5, 0.75), (0.75, 10.0)]


def load(dump: Path, verdicts: Path, partial=False):
    grasps = [g for g in map(json.loads, dump.open()) if g.get("kind") == "grasp"]
    by_id = {v["id"]: v for v in map(json.loads, verdicts.open())}
    missing = [g["id"] for g in grasps if g["id"] not in by_id]
    if partial:
        grasps = [g for g in grasps if g["id"] in by_id]
    elif missing:
        raise SystemExit(f"{verdicts}: no verdict for {len(missing)} grasps (e.g. {missing[0]})")
    return [(g, by_id[g["id"]]) for g in grasps]


def failures(rows):
    out = ["| selection | grasps | success | held, too deep | fails all 6 directions | fails some | "
           "mean start depth (mm) | success by the move alone (any turn) |", "|---|---|---|---|---|---|---|---|"]
    c = collections.defaultdict(lambda: [0, 0, 0, 0, 0, 0.0, 0])
    for g, v in rows:
        k = c[g["selection"]]
        k[0] += 1
        k[1] += v["success"]
        k[2] += v["held"] and not v["shallow"]
        k[3] += len(v["failed_directions"]) == 6
        k[4] += 0 < len(v["failed_directions"]) < 6
        k[5] += v.get("start_depth_mm", 0.0)
        k[6] += v.get("kept_within_move", False) and v["shallow"]
    for sel, (n, ok, deep, all6, some, depth, moved) in sorted(c.items()):
        out.append(f"| {sel} | {n} | {100 * ok / n:.1f} % | {100 * deep / n:.1f} % | {100 * all6 / n:.1f} % | "
                   f"{100 * some / n:.1f} % | {depth / n:.1f} | {100 * moved / n:.1f} % |")
    return out


def flips(rows):
    pair = collections.defaultdict(dict)
    for g, v in rows:
        if g["selection"] in (RAW, DEFAULT):
            pair[(g["object"], g["task"], g["seed"])][g["selection"]] = (g, v)
    c = collections.defaultdict(lambda: [0, 0, 0, 0])
    for both in pair.values():
        if len(both) != 2:
            continue
        (g, raw), (_, ref) = both[RAW], both[DEFAULT]
        k = c[(g["split"], g["category"])]
        k[0] += 1
        k[1] += raw["success"] and ref["success"]
        k[2] += raw["success"] and not ref["success"]
        k[3] += ref["success"] and not raw["success"]
    out = ["| split | category | requests | both hold | raw holds, refined not | refined holds, raw not |",
           "|---|---|---|---|---|---|"]
    tot = [0, 0, 0, 0]
    for (split, cat), k in sorted(c.items()):
        out.append(f"| {split} | {cat} | {k[0]} | {k[1]} | {k[2]} | {k[3]} |")
        tot = [a + b for a, b in zip(tot, k)]
    out.append(f"| all | all | {tot[0]} | {tot[1]} | {tot[2]} | {tot[3]} |")
    return out


def closure(rows):
    if not any("closure_residual" in g for g, _ in rows):
        return []
    c = collections.defaultdict(lambda: [0, 0])
    for g, v in rows:
        r = g.get("closure_residual")
        ok = r is not None and r == r and r >= 0  # not NaN
        band = "no contact" if not ok else next((f"{lo:.2f}–{hi:.2f}" if hi < 10 else f"≥ {lo:.2f}"
                                                 for lo, hi in BANDS if lo <= r < hi), f"≥ {BANDS[-1][0]:.2f}")
        c[band][0] += 1
        c[band][1] += v["success"]
    out = ["| closure residual | grasps | sim success |", "|---|---|---|"]
    for band in [f"{lo:.2f}–{hi:.2f}" if hi < 10 else f"≥ {lo:.2f}" for lo, hi in BANDS] + ["no contact"]:
        if band in c:
            n, ok = c[band]
            out.append(f"| {band} | {n} | {100 * ok / n:.1f} % |")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dump", type=Path, required=True)
    ap.add_argument("--verdicts", type=Path, default=None, help="default: the dump's FILE.verdicts.jsonl")
    ap.add_argument("--partial", action="store_true",
                    help="the verdicts cover only some grasps (simulate.py --every or --only)")
    args = ap.parse_args(argv)
    rows = load(args.dump, args.verdicts or args.dump.with_suffix(".verdicts.jsonl"), args.partial)
    parts = [("Why grasps fail", failures(rows)),
             ("The refinement's effect (the same request, raw and refined)", flips(rows)),
             ("Success against the closure residual", closure(rows))]
    for title, table in parts:
        if table:
            print(f"\n{title}:\n")
            print("\n".join(table))
    return 0


if __name__ == "__main__":
    sys.exit(main())
