"""A training run: its state (model, EMA, optimiser, random streams, phases), the checkpoint that
holds it, and the loop (see ``partdex_tools.train.cli`` for the recipe)."""

from __future__ import annotations

import copy
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from partdex_ref.config import SCHEDULE
from partdex_ref.model import PartDexTOG

from .data import make_batch
from .step import batch_loss, ema_update, load_optimizer, make_optimizer, self_check

HELD_GROUP = 8  # grasps per draw in the fixed held-out batch
HELD_BATCH = 128
DEFAULT_PHASE = "batch 64, group 8, Adam 0.0001, EMA 0.999"  # runs from before phases were recorded


@dataclass
class RunState:
    """Everything a checkpoint holds, and what the loop advances."""

    model: PartDexTOG
    ema: PartDexTOG
    opt: torch.optim.Optimizer
    gen: np.random.Generator  # draws of the batches
    gen_t: torch.Generator  # steps t and noise ε of the loss
    step: int = 0
    trained_s: float = 0.0
    phases: list = field(default_factory=list)  # [[first step, settings text]]
    schedule: dict = field(default_factory=lambda: dict(SCHEDULE))  # the run's noise schedule


def new_model(cfg: dict, objects, train_refs, seed: int) -> PartDexTOG:
    """A seeded model whose normaliser is the training grasps' per-dimension mean and standard
    deviation (at least 1e-2), checked against the reference (``step.self_check``)."""
    torch.manual_seed(seed)
    model = PartDexTOG(cfg)
    g_all = torch.cat([objects[r.obj].grasps[r.task][r.grasp:r.grasp + 1] for r in train_refs]).double()
    model.normalizer.offset.copy_(g_all.mean(0).float())
    model.normalizer.scale.copy_(g_all.std(0).clamp(min=1e-2).float())
    self_check(model, objects[0].object_clouds[0], cfg)
    return model


def new_state(model: PartDexTOG, args) -> RunState:
    ema = copy.deepcopy(model).eval()
    opt = make_optimizer(model, args.lr, args.text_lr)
    gen, gen_t = np.random.default_rng(args.seed), torch.Generator().manual_seed(args.seed)
    return RunState(model, ema, opt, gen, gen_t)


def resume(state: RunState, ck: dict, args, log) -> None:
    """Continue from checkpoint ``ck``: weights, EMA, Adam's moments (at the command line's
    rates), step, time and random streams."""
    state.model.load_state_dict(ck["state_dict"])
    state.ema.load_state_dict(ck["ema"])
    load_optimizer(state.opt, state.model, ck["opt"], args.lr)
    state.step, state.trained_s = ck["step"], ck["trained_s"]
    state.gen.bit_generator.state = ck["np_state"]
    state.gen_t.set_state(ck["torch_state"])
    log(f"resumed at step {state.step} ({state.trained_s / 60:.1f} min trained)")
    state.phases = ck.get("phases") or [[0, DEFAULT_PHASE]]
    state.schedule = ck.get("schedule") or dict(SCHEDULE)  # runs from before the field: the paper's


def _load_file(state: RunState, path: Path, config: dict, keep_normalizer: bool) -> tuple[dict, dict]:
    """Model and EMA take the weights of the model file at ``path`` (f16 rounded); with
    ``keep_normalizer`` the run's own normaliser stays. Returns (schedule, metadata); refuses
    (``SystemExit`` naming the file) an unreadable file, one of another configuration or one
    with missing or unknown tensors."""
    from partdex_ref.io import read_model

    try:
        cfg, schedule, meta, tensors = read_model(path)
    except (OSError, ValueError, KeyError) as e:
        raise SystemExit(f"{path}: not a readable model file ({e})") from e
    if cfg != config:
        raise SystemExit(f"{path}: config {cfg} is not the run's {config}")
    sd = {k: torch.from_numpy(v) for k, v in tensors.items()
          if not (keep_normalizer and k.startswith("normalizer."))}
    for m in (state.model, state.ema):
        missing, unexpected = m.load_state_dict(sd, strict=False)
        missing = [k for k in missing if not k.endswith("num_batches_tracked")
                   and not (keep_normalizer and k.startswith("normalizer."))]
        if missing or unexpected:
            raise SystemExit(f"{path}: tensors missing {missing[:3]}, unknown {unexpected[:3]}")
    return schedule, meta


def init_from(state: RunState, path: Path, config: dict, seed: int, log) -> None:
    """Continue a run from its exported model file (``--init-from``, the piece committed at the end
    of a sitting): model and EMA both take the file's weights (f16 rounded), and step, training
    time, phases and schedule come from its metadata. Adam's moments start at zero and the random
    streams are reseeded from (seed, step), so the continuation does not replay the first
    batches. Refuses a file of another configuration, and one exported without its run's history
    (``train_steps``, ``trained_s``, ``phases``: files from before the field, such as the first
    shipped model; ``--warm-start`` takes those)."""
    schedule, meta = _load_file(state, path, config, keep_normalizer=False)
    lacking = [k for k in ("train_steps", "trained_s", "phases") if k not in meta]
    if lacking:
        raise SystemExit(f"--init-from {path}: no {', '.join(lacking)} in its metadata, so the run "
                         "cannot continue where it stopped; start a new run from it with --warm-start")
    state.step, state.trained_s = int(meta["train_steps"]), float(meta["trained_s"])
    state.phases = json.loads(meta["phases"])
    state.schedule = schedule
    state.gen = np.random.default_rng([seed, state.step])
    state.gen_t = torch.Generator().manual_seed(seed * 1_000_003 + state.step)
    log(f"initialised from {path} at step {state.step} ({state.trained_s / 60:.1f} min trained); "
        "Adam's moments start afresh")


def warm_start(state: RunState, path: Path, config: dict, log) -> None:
    """A new run whose weights start as another model file's (``--warm-start``): every tensor but
    the normaliser, which stays this run's data's; step 0, the run's own schedule (the file's
    may differ: the first phase names it), and a first phase that names the file."""
    donor_schedule, meta = _load_file(state, path, config, keep_normalizer=True)
    state.phases = [[0, f"weights of {meta.get('model_id', path.stem)} ({path.name}, trained with β_end "
                        f"{donor_schedule.get('beta_end')}), this data's normaliser"]]
    log(f"warm start from {path} ({meta.get('model_id')}, {meta.get('train_steps', '?')} steps, "
        f"schedule {donor_schedule})")


def trained_on(data_note: str, step: int, phases) -> str:
    runs = "; ".join(f"from step {s}: {p}" for s, p in phases)
    return f"{data_note}; tools/train.py {step} steps ({runs})"


def save(state: RunState, path: Path, config_name: str, data_note: str) -> None:
    s = state
    torch.save({"state_dict": s.model.state_dict(), "ema": s.ema.state_dict(), "opt": s.opt.state_dict(),
                "step": s.step, "trained_s": s.trained_s, "np_state": s.gen.bit_generator.state,
                "torch_state": s.gen_t.get_state(), "config": config_name, "phases": s.phases,
                "schedule": s.schedule,
                "trained_on": trained_on(data_note, s.step, s.phases)}, path)


def task_part_share(args):
    """``make_batch``'s ``task_part_share`` of a run's arguments: None for ``--pairing any``."""
    return args.task_part_share if getattr(args, "pairing", "any") == "task-or-off" else None


def held_out_batch(objects, texts, held_refs, task_part_share=None) -> list:
    """The fixed held-out batch: fixed pairing, t and ε, so its loss is comparable across steps
    (always in draws of HELD_GROUP, whatever --group is, so that phases are comparable; a phase
    with ``--pairing task-or-off`` draws it with that pairing, so its loss compares within such
    phases only)."""
    hgen = np.random.default_rng(12345)
    if not held_refs:
        return []
    return make_batch(objects, texts, held_refs, hgen, HELD_BATCH, HELD_GROUP, task_part_share=task_part_share)


def held_out_loss(state: RunState, schedule, held_rows) -> str:
    with torch.no_grad():
        state.ema.eval()
        return f"{batch_loss(state.ema, schedule, held_rows, torch.Generator().manual_seed(7)).item():.5f}"


def train_step(state: RunState, schedule, objects, texts, train_refs, args, weights=None):
    """One optimiser step on a fresh batch, and the EMA after it; returns the loss. ``weights``:
    the draw probabilities of ``train_refs`` (``--draws per-task``), None for every grasp alike."""
    rows = make_batch(objects, texts, train_refs, state.gen, args.batch, args.group,
                      getattr(args, "partial_share", 0.0), task_part_share(args), weights)
    loss = batch_loss(state.model, schedule, rows, state.gen_t)
    state.opt.zero_grad(set_to_none=True)
    loss.backward()
    state.opt.step()
    ema_update(state.ema, state.model, args.ema)
    state.step += 1
    return loss


def decay_rates(opt, base_lrs, left: float) -> None:
    """Learning rates decayed linearly to 10 % as ``left`` goes from 1 to 0."""
    for g, lr in zip(opt.param_groups, base_lrs):
        g["lr"] = lr * (0.1 + 0.9 * left)


def train_loop(state: RunState, schedule, objects, texts, train_refs, held_rows, args, checkpoint, logf, log,
               weights=None):
    """Steps until ``--minutes`` of training time or ``--max-steps``; logs the loss to ``logf``
    (every 10 steps and at every held-out evaluation), calls ``checkpoint()`` every
    ``--ckpt-minutes`` of wall time (not at the end: the caller saves). ``weights``: as
    ``train_step``'s."""
    last_ckpt = time.time()
    budget = args.minutes * 60
    state.model.train()
    base_lrs = [g["lr"] for g in state.opt.param_groups]
    while state.trained_s < budget and state.step < args.max_steps:
        t0 = time.time()
        if args.decay_minutes > 0:
            left = (budget - state.trained_s) / (args.decay_minutes * 60)
            decay_rates(state.opt, base_lrs, min(1.0, max(0.0, left)))
        loss = train_step(state, schedule, objects, texts, train_refs, args, weights)
        state.trained_s += time.time() - t0
        step, held_loss = state.step, ""
        if held_rows and step % args.eval_every == 0:
            held_loss = held_out_loss(state, schedule, held_rows)
        if step % 10 == 0 or held_loss:
            logf.write(f"{step},{state.trained_s:.1f},{loss.item():.5f},{held_loss}\n")
            logf.flush()
        if step % 50 == 0:
            log(f"step {step}  loss {loss.item():.4f}  {held_loss and 'held-out ' + held_loss}  "
                f"{state.trained_s / step:.2f} s/step, {state.trained_s / 60:.1f}/{args.minutes:.0f} min")
        if time.time() - last_ckpt > args.ckpt_minutes * 60:
            checkpoint()
            last_ckpt = time.time()
