"""FLOPs and weight bytes per stage, computed from a config (docs/PERFORMANCE.md), and the latency-scaling
plot from `partdex-infer bench --json` output.

  tools/.venv/bin/python tools/perf_report.py --config paper-minilm --cat-tokens 40 --parts 5
  target/release/partdex-infer bench --json --sweep 1x1,1x2,1x4,1x8,2x8,4x8 > /tmp/b.json
  tools/.venv/bin/python tools/perf_report.py --plot /tmp/b.json --out docs/scaling.png

and the quality-against-steps plot from `partdex-lab eval --steps … --json` (docs/RESULTS.md):

  target/release/partdex-lab eval --steps 100,50,20,10,5 --sampler ddim --json /tmp/steps.json
  tools/.venv/bin/python tools/perf_report.py --steps-plot /tmp/steps.json --out docs/steps.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from partdex_ref.config import get_config


def stage_costs(cfg, cat_tokens=40, part_tokens=20, parts=5, samples=1, steps=100):
    """(name, GFLOP, weight MB f32) per stage of one request."""
    enc = 0
    c_prev = 0
    for npnt, ns, widths in zip(cfg["sa_npoint"], cfg["sa_nsample"], cfg["sa_mlps"]):
        c_in = 3 + c_prev
        macs = 0
        for w in widths:
            macs += c_in * w
            c_in = w
        enc += npnt * ns * macs
        c_prev = widths[-1]
    enc_w = sum((3 + ([0] + [m[-1] for m in cfg["sa_mlps"]])[i]) * cfg["sa_mlps"][i][0] + sum(a * b for a, b in zip(cfg["sa_mlps"][i], cfg["sa_mlps"][i][1:])) for i in range(len(cfg["sa_mlps"])))
    d, inner, td, xd, ctx = cfg["d_model"], cfg["heads"] * cfg["dim_head"], cfg["text_dim"], cfg["xattn_dim"], cfg["context_dim"]
    te, ff = d * cfg["time_embed_mult"], inner * cfg["ff_mult"]
    tc = min(cat_tokens, cfg["text_len"]) if cfg["text_mask"] else cfg["text_len"]
    tp = min(part_tokens, cfg["text_len"]) if cfg["text_mask"] else cfg["text_len"]
    text = tc * (td * xd + xd * xd) + 2 * tp * (td * xd + xd * xd) + 2 * tc * tp * xd + tc * xd * ctx
    m = 2 * cfg["sa_npoint"][-1] + tc
    kv = cfg["n_blocks"] * 2 * m * ctx * inner
    step_w = cfg["d_x"] * d + d * cfg["d_x"] + cfg["n_blocks"] * (2 * d * d + 2 * d * inner + 3 * inner * inner + inner * 2 * ff + ff * inner)
    attn = cfg["n_blocks"] * 2 * inner * m
    b = parts * samples
    rows = [
        ("encoders (object + parts)", 2 * enc * (1 + parts) / 1e9, 4 * enc_w * 2 / 1e6),
        ("text cross-attention (per request)", 2 * text * parts / 1e9, 4 * (3 * (td * xd + xd * xd) + xd * ctx) / 1e6),
        ("context k/v (per request)", 2 * kv * parts / 1e9, 4 * cfg["n_blocks"] * 2 * ctx * inner / 1e6),
        (f"denoiser step, B = {b}", 2 * (step_w + attn) * b / 1e9, 4 * step_w / 1e6),
        (f"denoising loop, {steps} steps", 2 * (step_w + attn) * b * steps / 1e9, 4 * step_w * steps / 1e6),
    ]
    return rows, step_w


def plot_steps(path: Path, baseline, out: Path):
    """Part accuracy and request time of the held-out objects against the sampler's steps."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    data = json.loads(path.read_text())
    # eval --json writes one report for one --steps entry, an array for several
    reports = sorted(data if isinstance(data, list) else [data], key=lambda r: r["steps"])
    def rows(rep, sel):
        return next(r for r in rep["rows"] if r["split"] == "held-out object" and r["selection"] == sel)
    steps = [r["steps"] for r in reports]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(9, 3.6))
    for sel, style in (("consistency", "o--"), ("refined, E − pen.", "o-")):
        ax.plot(steps, [100 * rows(r, sel)["part_accuracy"] for r in reports], style, label=f"{reports[0]['sampler'].split()[0]}, {sel}")
        timed = [(r["steps"], rows(r, sel)["request_ms"]) for r in reports if "request_ms" in rows(r, sel)]
        bx.plot([t[0] for t in timed], [t[1] for t in timed], style, label=sel)
    if baseline:
        base = json.loads(baseline.read_text())
        for sel in ("consistency", "refined, E − pen."):
            row = next(r for r in base["rows"] if r["split"] == "held-out object" and r["selection"] == sel)
            ax.axhline(100 * row["part_accuracy"], color="grey", lw=0.8, ls=":" if sel == "consistency" else "-")
        ax.text(steps[0], 100 * row["part_accuracy"] + 0.5, f"DDPM, {base['steps']} steps", fontsize=7, color="grey")
    ax.set_xscale("log")
    bx.set_xscale("log")
    ax.set_xlabel("sampler steps")
    bx.set_xlabel("sampler steps")
    ax.set_ylabel("part accuracy, held-out objects (%)")
    bx.set_ylabel("mean request time in eval (ms)")
    for a in (ax, bx):
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7)
    fig.suptitle(f"few-step sampling — {reports[0]['model_id']}", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", default="paper-minilm")
    ap.add_argument("--cat-tokens", type=int, default=40)
    ap.add_argument("--parts", type=int, default=5)
    ap.add_argument("--samples", type=int, default=1)
    ap.add_argument("--plot", type=Path, help="bench JSON to plot latency vs candidates")
    ap.add_argument("--steps-plot", type=Path, help="eval JSON (several steps) to plot quality and latency vs steps")
    ap.add_argument("--baseline", type=Path, help="with --steps-plot: an eval JSON of the paper's sampler, drawn as a reference")
    ap.add_argument("--out", type=Path, default=Path("docs/scaling.png"))
    args = ap.parse_args(argv)
    if args.steps_plot:
        plot_steps(args.steps_plot, args.baseline, args.out)
        return
    if args.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        data = json.loads(args.plot.read_text())
        fig, ax = plt.subplots(figsize=(6, 4))
        for t in sorted({r["threads"] for r in data["rows"]}):
            rows = sorted((r for r in data["rows"] if r["threads"] == t), key=lambda r: r["parts"] * r["samples"])
            ax.plot([r["parts"] * r["samples"] for r in rows], [r["total_ms"]["p50"] for r in rows], "o-", label=f"{t} threads, whole request")
            ax.plot([r["parts"] * r["samples"] for r in rows], [r["denoise_ms"]["p50"] for r in rows], "s--", label=f"{t} threads, denoising loop")
        ax.set_xlabel("candidates (parts × samples)")
        ax.set_ylabel("p50 latency (ms)")
        ax.set_title(f"partdex latency scaling — {data['machine']['cpu']}", fontsize=8)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(args.out, dpi=110)
        print(f"wrote {args.out}")
        return
    cfg = get_config(args.config)
    rows, step_w = stage_costs(cfg, args.cat_tokens, 20, args.parts, args.samples)
    print(f"config {args.config}: {args.parts} parts x {args.samples} samples, {args.cat_tokens} category tokens\n")
    print("| stage | GFLOP | weights touched (MB, f32) |")
    print("|---|---:|---:|")
    for name, gf, mb in rows:
        print(f"| {name} | {gf:.3f} | {mb:.1f} |")
    total = rows[0][1] + rows[1][1] + rows[2][1] + rows[4][1]
    print(f"| **whole request** | **{total:.2f}** | |")
    print(f"\ndenoiser live weights per step: {step_w / 1e6:.2f} M parameters = {4 * step_w / 1e6:.1f} MB f32, {2 * step_w / 1e6:.1f} MB bf16")


if __name__ == "__main__":
    main()
