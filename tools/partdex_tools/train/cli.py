"""Train PartDexTOG (the PyTorch reference) on the synthetic dataset of ``tools/make_dataset.py``.

  tools/.venv/bin/python tools/train.py [--data tools/data] [--run tools/data/run] [--minutes 120]
                                        [--resume] [--config compact] [--batch 64] [--lr 1e-4]

Recipe (docs/MODEL.md, "Diffusion"): ε-prediction with the L1 loss and antithetic t, Adam at
1e-4, batch 64, dropout on as in the reference modules. Each ground-truth grasp — found on the
part its task calls for — is paired with the object, the category/task description and *one part
of the object drawn uniformly* (its geometry and its description), the task's part or any other:
the network learns where the task puts the hand from the object and the task text, whatever part
it is conditioned on, so at inference every part's candidates land on the task's part and the
geometric-consistency measure (docs/MODEL.md, "Consistency and selection"), not the supervision,
decides which candidate wins. Description variants are drawn at random per sample, as the paper
does.

Speed: the FPS and ball-query indices depend only on the points, so every object and part cloud is
resampled (``--resamples`` seeded draws, as the runtime resamples, docs/ENGINE.md) and indexed
once, cached in ``{data}/prep-{config}-r{resamples}.pt``; a step then only gathers and runs the
networks. A batch is ``batch / group`` draws of (object, task, conditioning part, clouds,
descriptions), each with ``--group`` ground-truth grasps of that (object, task): the encoders run
once per draw and attn2 projects each draw's context once (the denoiser's ``context_group``; both
checked against the reference functions at start-up). About 0.37 s per step of 64 on 2 cores. The
normaliser (``normalizer.offset``/``scale``) is the training grasps' per-dimension mean and
standard deviation (at least 1e-2). An exponential moving average of the weights (decay 0.999) is
kept and is what gets exported.

Later phases of a run (``--resume`` with other settings; each phase is recorded in the checkpoint
and in ``trained_on``): ``--text-lr`` gives the text path (``text_xattn``, ``cond_proj``) its own
rate; ``--freeze-encoders`` freezes the point encoders and caches their features (about 3× faster
steps); ``--consistent-only`` keeps only the ground-truth grasps that the consistency measure
assigns to their own part; ``--decay-minutes`` decays the rates linearly at the end;
``--partial-views V --partial-share p`` renders V single-view partial clouds of every training
object (``partial_view.py``; cached in ``{data}/views-{config}-v{V}.pt``) and lets the share p of
the draws see one of them (one that shows the task's part) instead of the complete cloud;
``--pairing task-or-off`` conditions a share ``--task-part-share`` of the draws on the task's part
and the others on another part with the grasps moved off the object (docs/DATASET.md, "Pairings").
The shipped model's phases are in docs/RESULTS.md.

The noise schedule is the paper's (linear β 1e-4 → 1e-2 over T = 100, ᾱ_T = 0.60) unless a new
run names another end (``--beta-end``); the checkpoint keeps it and the export writes it into the
model file's ``schedule`` (docs/FORMATS.md), which the engine and the reference read.

Checkpoints (``{run}/ckpt.pt``, every ``--ckpt-minutes`` and at the end; not committed) hold the
model, EMA, optimiser and RNG states: ``--resume`` continues a run where it stopped. A run longer
than one sitting goes in pieces: ``--export`` writes the f16 EMA with its step, training time and
phases (and copies the loss log to ``FILE.loss.csv``); that file is what gets committed, and
``--init-from FILE`` starts the next piece from it on any machine (weights into model and EMA,
Adam's moments afresh, random streams reseeded from the step). ``--minutes`` and ``--max-steps``
count the whole run, all pieces: the next piece of a run exported at 120 min needs
``--minutes`` above 120. ``--warm-start FILE`` instead starts a *new* run (step 0, its own
schedule and normaliser) from another model's weights. The loss is
logged to ``{run}/loss.csv`` (step, seconds, train loss, held-out loss), and ``--curve`` writes the
training curve PNG. ``--export`` writes the f16 model file through ``tools/export.py``'s writer.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import torch

from partdex_ref.config import get_config
from partdex_ref.diffusion import Schedule
from partdex_ref.io import write_model

from ..paths import ROOT, TOOLS
from . import data, run, step


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=TOOLS / "data")
    ap.add_argument("--run", type=Path, default=None, help="run folder (default {data}/run)")
    ap.add_argument("--bank", type=Path, default=ROOT / "weights" / "descriptions-minilm.safetensors")
    ap.add_argument("--config", default="compact")
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--group", type=int, default=8, help="grasps per (object, task, part) draw")
    ap.add_argument("--lr", type=float, default=1e-4)
    ap.add_argument("--text-lr", type=float, default=None,
                    help="learning rate of text_xattn and cond_proj (default: --lr)")
    ap.add_argument("--decay-minutes", type=float, default=0.0,
                    help="decay the learning rates linearly to 10%% over the last M minutes of --minutes")
    ap.add_argument("--ema", type=float, default=0.999)
    ap.add_argument("--beta-end", type=float, default=None,
                    help="a new run's linear schedule ends at this β (default 0.01, the paper's: ᾱ_T = 0.60; "
                         "0.2 gives ᾱ_T ≈ 2e-5); a resumed run keeps its own")
    ap.add_argument("--consistent-only", action="store_true",
                    help="train only on ground-truth grasps the consistency measure assigns to their own part")
    ap.add_argument("--hand", type=Path, default=ROOT / "weights" / "hand-standin-right.safetensors")
    ap.add_argument("--freeze-encoders", action="store_true",
                    help="a later phase: freeze the point encoders (the EMA's) and cache their features")
    ap.add_argument("--minutes", type=float, default=120.0, help="stop after this much training time")
    ap.add_argument("--max-steps", type=int, default=10 ** 9)
    ap.add_argument("--resamples", type=int, default=3)
    ap.add_argument("--partial-views", type=int, default=0,
                    help="single-view partial clouds rendered per training object (docs/DATASET.md, \"Partial views\")")
    ap.add_argument("--partial-share", type=float, default=0.0,
                    help="share of the draws that see a partial view (of those showing the task's part)")
    ap.add_argument("--pairing", choices=["any", "task-or-off"], default="any",
                    help="conditioning part of a draw: any part, its grasps the task's (the six-category model, "
                         "pieces 1-6 of the wide one); or the task's part (share --task-part-share) with its grasps, "
                         "else another part with the grasps moved off the object (docs/DATASET.md, \"Pairings\")")
    ap.add_argument("--task-part-share", type=float, default=0.5,
                    help="--pairing task-or-off: share of the draws conditioned on the task's part")
    ap.add_argument("--draws", choices=["per-grasp", "per-task"], default="per-grasp",
                    help="how a draw's (object, task) is picked: one training grasp uniformly (pieces 1-8), or "
                         "every (category, task) alike, then one of its grasps (docs/DATASET.md, \"Draws\")")
    ap.add_argument("--ckpt-minutes", type=float, default=5.0)
    ap.add_argument("--eval-every", type=int, default=250)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--init-from", type=Path, default=None,
                    help="continue from an exported model file (weights, step, phases, schedule; "
                         "fresh Adam moments); its loss log FILE.loss.csv, if any, starts the run's; "
                         "with --resume: the run folder's checkpoint if it has one, else FILE")
    ap.add_argument("--warm-start", type=Path, default=None,
                    help="a new run whose weights start as this model file's (all but the normaliser); "
                         "with --resume: the checkpoint if there is one")
    ap.add_argument("--curve", type=Path, default=None, help="write the training curve PNG and exit")
    ap.add_argument("--export", type=Path, default=None, help="write the f16 model file from the EMA and exit")
    ap.add_argument("--model-id", default="partdex-compact-synth",
                    help="model id of --export (the six-category model's by default; the default "
                         "model was exported with partdex-compact-wide)")
    args = ap.parse_args(argv)
    if args.init_from and args.warm_start:
        ap.error("--init-from (continue a run from its exported piece) and --warm-start (a new run "
                 "from another model's weights) exclude each other")
    for flag, path in (("--init-from", args.init_from), ("--warm-start", args.warm_start)):
        if path is not None and not path.is_file():
            ap.error(f"{flag} {path}: no such file")
    return args


@dataclass
class TrainingData:
    """The prepared objects, their description tokens and the grasp lists of both splits."""

    objects: list  # [data.TrainObject]
    texts: data.Texts
    train: list  # [data.GraspRef] of the training objects (after --consistent-only)
    held: list  # [data.GraspRef] of the held-out objects
    note: str  # the training split as ``trained_on`` names it


def load_data(args, cfg: dict, log) -> TrainingData:
    if args.partial_share and not args.partial_views:
        raise SystemExit("--partial-share needs --partial-views")
    if not 0.0 <= args.task_part_share <= 1.0:
        raise SystemExit(f"--task-part-share {args.task_part_share}: a share, in [0, 1]")
    # the consistency filter's workers fork before the prepared clouds are loaded, not after
    consistent = data.consistent_grasps(args.data, args.hand, log) if args.consistent_only else None
    objects = data.prepare(args.data, args.config, cfg, args.resamples, log, args.partial_views)
    texts = data.Texts(args.bank, cfg["text_len"])
    note = data.dataset_text(objects)
    if consistent is not None:
        data.keep_consistent(objects, consistent)
    if args.pairing == "task-or-off":
        data.add_hand_centres(objects, args.hand)
    train, held = data.grasp_refs(objects, True), data.grasp_refs(objects, False)
    log(f"{len(train)} training grasps on {sum(o.split == 'train' for o in objects)} objects, "
        f"{len(held)} held-out grasps")
    return TrainingData(objects, texts, train, held, note)


def phase_text(args, n_train: int) -> str:
    """One phase of a run (its settings), as recorded in the checkpoint and ``trained_on``."""
    return (f"batch {args.batch}, group {args.group}, Adam {args.lr:g}"
            + (f" (text path {args.text_lr:g})" if args.text_lr is not None else "")
            + (f", decay to 10% over the last {args.decay_minutes:g} min" if args.decay_minutes else "")
            + (", encoders frozen" if args.freeze_encoders else "")
            + (f", partial views in {args.partial_share:.0%} of draws ({args.partial_views} per object)"
               if args.partial_share else "")
            + (f", consistent ground truth only ({n_train} grasps)" if args.consistent_only else "")
            + (f", pairing task-or-off (task's part in {args.task_part_share:.0%} of draws, other parts' grasps "
               f"moved {data.OFF_DISTANCE:g} m off)" if args.pairing == "task-or-off" else "")
            + (", draws per (category, task)" if getattr(args, "draws", "per-grasp") == "per-task" else "")
            + f", EMA {args.ema}")


def loss_log_of(model_file: Path) -> Path:
    """The loss log committed beside an exported model file: ``FILE.loss.csv``."""
    return model_file.with_name(model_file.name + ".loss.csv")


def start_loss_log(path: Path, init_from: Path | None) -> None:
    """A new run's loss log: the header, or (``--init-from``) the exported file's log so far."""
    if init_from is not None and loss_log_of(init_from).exists():
        shutil.copyfile(loss_log_of(init_from), path)
    else:
        path.write_text("step,seconds,train_loss,heldout_loss\n")


def copy_loss_log(src: Path, dst: Path, last_step: int) -> None:
    """The run's loss log up to the exported step (a periodic checkpoint may be older than the
    log) beside the exported file; no log, no file (a stale one is removed)."""
    if not src.exists():
        dst.unlink(missing_ok=True)
        return
    lines = src.read_text().splitlines(keepends=True)
    dst.write_text("".join(lines[:1] + [ln for ln in lines[1:] if int(ln.split(",", 1)[0]) <= last_step]))


def train(args, run_dir: Path, log) -> int:
    """A run, or a later phase of one (``--resume``): until ``--minutes`` or ``--max-steps``."""
    ckpt_path = run_dir / "ckpt.pt"
    cfg = get_config(args.config)
    d = load_data(args, cfg, log)
    state = run.new_state(run.new_model(cfg, d.objects, d.train, args.seed), args)
    resumed = args.resume and ckpt_path.exists()
    if resumed:
        run.resume(state, torch.load(ckpt_path, weights_only=False), args, log)
    elif args.init_from:
        run.init_from(state, args.init_from, cfg, args.seed, log)
    else:  # a new run (also --resume with no checkpoint yet)
        if args.warm_start:
            run.warm_start(state, args.warm_start, cfg, log)
        if args.beta_end is not None:
            state.schedule["beta_end"] = args.beta_end
    if args.beta_end is not None and args.beta_end != state.schedule["beta_end"]:
        raise SystemExit(f"--beta-end {args.beta_end}: the run trains with {state.schedule}")
    if not resumed:
        start_loss_log(run_dir / "loss.csv", args.init_from)
    if args.freeze_encoders:
        step.freeze_encoders(state.model, state.ema, d.objects, log)
    schedule = Schedule(**state.schedule)
    log(f"schedule {state.schedule}: ᾱ_T = {schedule.alphas_cumprod_64[-1]:.3g}")
    phase = phase_text(args, len(d.train))
    if not state.phases or state.phases[-1][1] != phase:
        state.phases.append([state.step, phase])
    held_rows = run.held_out_batch(d.objects, d.texts, d.held, run.task_part_share(args))

    def checkpoint():
        run.save(state, ckpt_path, args.config, d.note)

    weights = data.per_task_weights(d.objects, d.train) if args.draws == "per-task" else None
    with open(run_dir / "loss.csv", "a") as logf:
        run.train_loop(state, schedule, d.objects, d.texts, d.train, held_rows, args, checkpoint, logf, log,
                       weights)
    checkpoint()
    log(f"done: {state.step} steps, {state.trained_s / 60:.1f} min; checkpoint {ckpt_path}")
    return 0


def export(ckpt_path: Path, args) -> int:
    """The f16 model file of the checkpoint's EMA (``--export``)."""
    ck = torch.load(ckpt_path, weights_only=False)
    cfg = get_config(ck["config"])
    tensors = {k: v.detach().float().numpy() for k, v in ck["ema"].items()
               if not k.endswith("num_batches_tracked")}
    src = hashlib.sha256(ckpt_path.read_bytes()).hexdigest()
    rows = write_model(args.export, cfg, tensors, dtype="f16", text_encoder="all-MiniLM-L6-v2",
                       schedule=ck.get("schedule"),
                       trained_on=ck["trained_on"], source_sha256=src, model_id=args.model_id,
                       extra={"config_name": ck["config"], "train_steps": str(ck["step"]),
                              "trained_s": f"{ck['trained_s']:.1f}",
                              "phases": json.dumps(ck.get("phases") or [[0, run.DEFAULT_PHASE]]),
                              "normalizer": "per-dimension mean / std (>= 1e-2) of the training grasps"})
    copy_loss_log(ckpt_path.parent / "loss.csv", loss_log_of(args.export), ck["step"])
    print(f"wrote {args.export}: model_id {args.model_id}, {len(rows)} tensors, step {ck['step']}")
    print(f"  trained_on {ck['trained_on']}")
    return 0


def keep_heap() -> None:
    """glibc: serve the encoders' ~30 MB activations from a heap kept across steps instead of fresh
    mmaps (whose page faults took half of every step's CPU time here)."""
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(-3, 32 * 1024 * 1024)  # M_MMAP_THRESHOLD
        libc.mallopt(-1, 1 << 34)  # M_TRIM_THRESHOLD
    except (OSError, AttributeError):
        pass


def main(argv=None) -> int:
    args = parse_args(argv)
    run_dir = args.run or args.data / "run"
    run_dir.mkdir(parents=True, exist_ok=True)
    ckpt_path = run_dir / "ckpt.pt"
    if args.threads:
        torch.set_num_threads(args.threads)
    keep_heap()
    t_start = time.time()

    def log(s):
        print(f"[{time.time() - t_start:8.1f}s] {s}", flush=True)

    if args.curve:
        from .curve import plot_curve

        phases = torch.load(ckpt_path, weights_only=False).get("phases", []) if ckpt_path.exists() else []
        plot_curve(run_dir / "loss.csv", args.curve, phases)
        print(f"wrote {args.curve}")
        return 0
    if args.export:
        return export(ckpt_path, args)
    return train(args, run_dir, log)


if __name__ == "__main__":
    raise SystemExit(main())
