//! The stages of one request, in the order [`super::Engine::infer`] runs them
//! (docs/ENGINE.md, "Stages and the split over threads"); each mirrors a step of the reference
//! pipeline `tools/partdex_ref/pipeline.py`. Work is split over the pool only by
//! [`for_each_share`] — whole encoder jobs, parts or candidates per thread — so no result
//! depends on the thread count.

use super::capacities::Capacities;
use super::request::{
    warning, Candidate, InferError, PartRule, PartStatus, Request, Response, SamplerOptions, Score,
    TaskPart,
};
use super::validate::TextInputs;
use super::workspace::{CandidateId, PosedHand, ThreadScratch, Workspace};
use crate::hand::lbs::HandLbs;
use crate::limits::MAX_PARTS;
use crate::model::Model;
use crate::par::{for_each_share, Pool};
use crate::refine::{Measures, Target, PENETRATION_SCALE_M};
use crate::rng::{
    resample_indices, stream_seed, NormalStream, TAG_RESAMPLE_OBJECT, TAG_RESAMPLE_PART,
};

/// The parts a request's candidates come from (indices into its labels), in KV-slot order.
pub(super) type UsedParts = heapless::Vec<usize, MAX_PARTS>;

/// A fault-injection hook for tests (feature `testing`, `Engine::inject_job_fault`): called
/// with the request's seed and the job index inside every encoder job, on whichever pool thread
/// runs it.
pub type JobFault = fn(seed: u64, job: usize);

/// Sort the points into their parts (a point may belong to several), give every listed part its
/// status in `resp.parts`, and return the usable ones: known label and at least
/// `min_part_points` points. Fails if none is usable or the candidates would not fit.
pub(super) fn split_parts(
    ws: &mut Workspace,
    caps: &Capacities,
    req: &Request<'_>,
    text: &TextInputs<'_>,
    resp: &mut Response,
) -> Result<UsedParts, InferError> {
    let n_parts = req.part_labels.len();
    for idx in ws.part_idx.iter_mut().take(n_parts) {
        idx.clear();
    }
    for (i, &m) in req.part_mask.iter().enumerate() {
        let mut bits = m;
        while bits != 0 {
            let n = bits.trailing_zeros() as usize;
            ws.part_idx[n].push(i as u32);
            bits &= bits - 1;
        }
    }
    let mut used = UsedParts::new();
    for n in 0..n_parts {
        let points = ws.part_idx[n].len() as u32;
        let status = if text.parts[n].is_none() {
            PartStatus::UnknownLabel
        } else if (points as usize) < req.min_part_points {
            PartStatus::TooFewPoints { points }
        } else {
            let _ = used.push(n);
            PartStatus::Used { points }
        };
        let _ = resp.parts.push(status);
    }
    resp.task_part = TaskPart::of(text.targets, req.part_labels, req.min_part_points, |n| {
        ws.part_idx[n].len() as u32
    });
    if used.is_empty() {
        return Err(InferError::NoUsablePart { min: req.min_part_points });
    }
    let k = req.samples_per_part;
    if used.len() * k > caps.max_candidates {
        let max = caps.max_candidates;
        return Err(InferError::TooManyCandidates { parts: used.len(), samples: k, max });
    }
    Ok(used)
}

/// Resample the object and every used part to the encoders' `n_points` with their seeded
/// index streams (docs/DETERMINISM.md) into the encoder jobs.
pub(super) fn resample(ws: &mut Workspace, req: &Request<'_>, used: &UsedParts) {
    let _span = tracing::debug_span!("resample").entered();
    let seed = stream_seed(req.seed, TAG_RESAMPLE_OBJECT, 0, 0);
    resample_indices(seed, req.points.len(), &mut ws.sel, &mut ws.resample_scratch);
    for (o, &i) in ws.jobs[0].points.iter_mut().zip(&ws.sel) {
        *o = req.points[i as usize];
    }
    for (slot, &n) in used.iter().enumerate() {
        let idx = &ws.part_idx[n];
        let seed = stream_seed(req.seed, TAG_RESAMPLE_PART, n as u64, 0);
        resample_indices(seed, idx.len(), &mut ws.sel, &mut ws.resample_scratch);
        for (o, &i) in ws.jobs[1 + slot].points.iter_mut().zip(&ws.sel) {
            *o = req.points[idx[i as usize] as usize];
        }
    }
}

/// Run the encoders: job 0 (the object) once, then every used part; whole jobs per thread.
/// `fault` (tests only) is called in every job with the request's seed.
pub(super) fn encode(
    model: &Model,
    pool: &Pool,
    ws: &mut Workspace,
    parts: usize,
    fault: Option<(JobFault, u64)>,
) {
    let _span = tracing::debug_span!("encode", jobs = 1 + parts).entered();
    let jobs = &mut ws.jobs[..1 + parts];
    for_each_share(pool, &mut ws.per_thread, jobs, 1, &|scratch, first, share| {
        for (j, job) in (first..).zip(share) {
            if let Some((hook, seed)) = fault {
                hook(seed, j);
            }
            let tokens = if j == 0 {
                model.encode_object(&job.points, &mut scratch.enc)
            } else {
                model.encode_part(&job.points, &mut scratch.enc)
            };
            job.tokens.copy_from_slice(tokens);
        }
    });
}

/// Every used part's condition: the text cross-attention of the category and part
/// descriptions, the context tokens and their `attn2` keys/values in KV slot `slot`; whole
/// parts per thread.
pub(super) fn build_context(
    model: &Model,
    pool: &Pool,
    ws: &mut Workspace,
    text: &TextInputs<'_>,
    used: &UsedParts,
) {
    let _span = tracing::debug_span!("context").entered();
    let Workspace { per_thread, jobs, kv, .. } = ws;
    let (jobs, cat) = (&*jobs, &text.category);
    let slots = &mut kv.slots_mut()[..used.len()];
    for_each_share(pool, per_thread, slots, 1, &|scratch, first, share| {
        for (slot, kv_slot) in (first..).zip(share) {
            let Some(part) = text.parts[used[slot]] else { continue };
            let (obj, geo) = (&jobs[0].tokens, &jobs[1 + slot].tokens);
            model.part_condition(obj, geo, cat, &part, &mut scratch.cond, kv_slot);
        }
    });
}

/// The candidates — every used part × `samples` samples, ordered by part then sample — each
/// with its own noise stream (docs/DETERMINISM.md), and their initial noise `x_T`.
pub(super) fn draw_candidates(
    model: &Model,
    ws: &mut Workspace,
    seed: u64,
    used: &UsedParts,
    samples: usize,
) {
    let d_x = model.d_x();
    ws.cand.clear();
    ws.slot_of.clear();
    ws.streams.clear();
    for (slot, &part) in used.iter().enumerate() {
        for sample in 0..samples {
            ws.cand.push(CandidateId { part, sample });
            ws.slot_of.push(slot);
            ws.streams.push(NormalStream::candidate(seed, part as u64, sample as u64));
        }
    }
    for (c, stream) in ws.streams.iter_mut().enumerate() {
        stream.fill(&mut ws.x[c * d_x..(c + 1) * d_x]);
    }
}

/// The request's sampler steps (docs/MODEL.md, "Samplers"): the timesteps and coefficients
/// of `req.sampler` over the model's schedule, into memory allocated once. Fails, before any
/// work, on steps beyond the schedule or an invalid η.
pub(super) fn plan_steps(
    model: &Model,
    ws: &mut Workspace,
    req: &Request<'_>,
    resp: &mut Response,
) -> Result<(), InferError> {
    ws.plan.build(&model.schedule, &req.sampler).map_err(InferError::BadSampler)?;
    resp.sampler = SamplerOptions { steps: ws.plan.steps().len(), ..req.sampler };
    Ok(())
}

/// The sampler: the plan's steps (T ancestral steps for the paper's sampler) over all
/// candidates as one batch, then the denormalised grasps. Fails on the first non-finite grasp.
pub(super) fn denoise(model: &Model, pool: &Pool, ws: &mut Workspace) -> Result<(), InferError> {
    let _span = tracing::debug_span!("denoise").entered();
    let (b, d_x) = (ws.cand.len(), model.d_x());
    let Workspace { x, eps, z, plan, streams, slot_of, kv, den, grasp, cand, .. } = ws;
    for step in plan.steps() {
        model.denoise_step(pool, step, b, x, slot_of, kv, den, eps, streams, z);
    }
    for c in 0..b {
        let g = &mut grasp[c * d_x..(c + 1) * d_x];
        model.normalizer.denormalise(&x[c * d_x..(c + 1) * d_x], g);
        if g.iter().any(|x| !x.is_finite()) {
            return Err(non_finite(cand[c]));
        }
    }
    Ok(())
}

/// Pose the hand of `grasp` (θ | β | τ) into `posed` and score its consistency E with the
/// request's points that `part` indexes (λ = `req.lambda`): the one place where a grasp
/// becomes a scored hand, for the sampled candidates and the refined ones alike.
fn pose(
    hand: &HandLbs,
    scratch: &mut ThreadScratch,
    grasp: &[f32],
    posed: &mut PosedHand,
    req: &Request<'_>,
    part: &[u32],
) {
    hand.forward(grasp, &mut scratch.hand, &mut posed.verts, &mut posed.joints);
    hand.surface(&posed.verts, &mut scratch.surface);
    let points = part.iter().map(|&i| req.points[i as usize]);
    posed.e = crate::select::consistency(&mut scratch.grid, &scratch.surface, points, req.lambda);
}

/// Pose every candidate's hand and score its consistency E with its part (λ = `req.lambda`);
/// whole candidates per thread. Fails if a hand or an E is not finite (finite grasps can still
/// overflow a vertex for absurd translations): nothing non-finite reaches the controller.
pub(super) fn pose_and_score(
    hand: &HandLbs,
    pool: &Pool,
    ws: &mut Workspace,
    req: &Request<'_>,
    d_x: usize,
) -> Result<(), InferError> {
    let _span = tracing::debug_span!("hand_and_select").entered();
    let b = ws.cand.len();
    let Workspace { per_thread, hands, grasp, cand, part_idx, e, .. } = ws;
    let (grasp, cand, part_idx) = (&*grasp, &*cand, &*part_idx);
    for_each_share(pool, per_thread, &mut hands[..b], 1, &|scratch, first, share| {
        for (c, posed) in (first..).zip(share) {
            let g = &grasp[c * d_x..(c + 1) * d_x];
            pose(hand, scratch, g, posed, req, &part_idx[cand[c].part]);
        }
    });
    for (c, posed) in hands[..b].iter().enumerate() {
        let finite = posed.joints.iter().flatten().all(|v| v.is_finite())
            && posed.verts.iter().flatten().all(|v| v.is_finite());
        if !finite || !posed.e.is_finite() {
            return Err(non_finite(cand[c]));
        }
        e[c] = posed.e;
    }
    Ok(())
}

/// Refine the best `req.refine.top` candidates by raw E (all when 0) of the part the request's
/// part rule chooses on the raw E, for `req.refine.iters` iterations; re-pose them, re-score
/// their E and measure them (docs/ENGINE.md, "Refinement"); whole candidates per thread. A
/// candidate keeps its refined grasp unless refinement took it off its part (raw E > 0,
/// refined E = 0); then its raw hand is measured and it stays raw, with `refined` 0 and the raw
/// measures ([`commit_or_keep_raw`]). Does nothing when the options are off. Fails if a refined
/// hand, a score or a kept measure is not finite.
pub(super) fn refine(
    hand: &HandLbs,
    pool: &Pool,
    ws: &mut Workspace,
    req: &Request<'_>,
    d_x: usize,
) -> Result<(), InferError> {
    let b = ws.cand.len();
    ws.refined[..b].fill(0);
    ws.measures[..b].fill(Measures::UNMEASURED);
    if !req.refine.active() {
        return Ok(());
    }
    let _span = tracing::debug_span!("refine").entered();
    let k = refine_order(ws, req);
    let Workspace { per_thread, refine_jobs, order, grasp, hands, e, cand, part_idx, .. } = ws;
    for (job, &c) in refine_jobs.iter_mut().zip(&order[..k]) {
        job.c = c;
        job.grasp.copy_from_slice(&grasp[c * d_x..c * d_x + 61]);
    }
    let (cand, part_idx, hands, e) = (&*cand, &*part_idx, &*hands, &*e);
    let iters = req.refine.iters;
    for_each_share(pool, per_thread, &mut refine_jobs[..k], 1, &|scratch, _, share| {
        for job in share {
            let target = Target { points: req.points, part: &part_idx[cand[job.c].part] };
            scratch.refine.set_closing(req.refine.close);
            job.taken = scratch.refine.refine(hand, &mut job.grasp, &target, iters);
            let posed = &mut job.hand;
            pose(hand, scratch, &job.grasp, posed, req, target.part);
            // refinement took a hand that touched its part off it: the raw hand stays, and
            // the hand kept is the one measured
            job.keep_raw = e[job.c] > 0.0 && posed.e == 0.0;
            let kept = if job.keep_raw { &hands[job.c].verts } else { &posed.verts };
            job.measures = scratch.refine.measure(hand, kept, &target);
        }
    });
    commit_or_keep_raw(ws, k, d_x)
}

/// For each of the first `k` refinement jobs, write the refined grasp, hand, E and measures
/// into the candidate, or, for a job that keeps its raw hand (refinement took it off its part:
/// the first preference of the penetration-aware selection, [`standing`]), write only the raw
/// hand's measures (`refined` stays 0). Fails on a non-finite result.
fn commit_or_keep_raw(ws: &mut Workspace, k: usize, d_x: usize) -> Result<(), InferError> {
    for job in &ws.refine_jobs[..k] {
        let (c, h) = (job.c, &job.hand);
        let finite = job.grasp.iter().all(|v| v.is_finite())
            && h.verts.iter().flatten().all(|v| v.is_finite())
            && h.joints.iter().flatten().all(|v| v.is_finite())
            && h.e.is_finite()
            && job.measures.penetration.is_finite()
            && job.measures.contact.is_finite();
        if !finite {
            return Err(non_finite(ws.cand[c]));
        }
        if job.keep_raw {
            ws.measures[c] = job.measures;
            continue;
        }
        ws.grasp[c * d_x..c * d_x + 61].copy_from_slice(&job.grasp);
        let posed = &mut ws.hands[c];
        posed.verts.copy_from_slice(&h.verts);
        (posed.joints, posed.e, ws.e[c]) = (h.joints, h.e, h.e);
        ws.refined[c] = job.taken.min(u8::MAX as usize) as u8;
        ws.measures[c] = job.measures;
    }
    Ok(())
}

/// How a measured hand with consistency `e` and measures `m` stands under `score`, compared
/// lexicographically, higher is better (docs/ENGINE.md, "Refinement"). Consistency: E alone.
/// Penetration-aware: first whether it touches its part at all (E > 0), then whether it
/// touches it by the contact measure (`contact` 0), then `E − penetration /
/// PENETRATION_SCALE_M`; the selection among the measured candidates follows it.
fn standing(score: Score, e: f32, m: Measures) -> (bool, bool, f32) {
    match score {
        Score::Consistency => (true, true, e),
        Score::PenetrationAware => {
            (e > 0.0, m.contact == 0.0, e - m.penetration / PENETRATION_SCALE_M)
        }
    }
}

/// The raw selection: the candidate that `rule` chooses on the raw E of every candidate (the
/// candidates of each usable part are `samples` consecutive entries, docs/MODEL.md,
/// "Consistency and selection"); 0 when none can be chosen (no candidates, or a NaN, which the
/// denoising stage refuses before this point).
fn raw_choice(ws: &Workspace, rule: PartRule, samples: usize) -> usize {
    let e = &ws.e[..ws.cand.len()];
    match rule {
        PartRule::MaxE => crate::select::select(e),
        PartRule::Votes => crate::select::select_part_votes(e, samples),
    }
    .unwrap_or(0)
}

/// Fill `ws.order` with the candidates of the part that the request's part rule chooses on the
/// raw E, by raw E, best first, ties to the lower index; returns how many of them the stage
/// takes (`top`, all of the part's when 0).
fn refine_order(ws: &mut Workspace, req: &Request<'_>) -> usize {
    let (b, top) = (ws.cand.len(), req.refine.top);
    let part = ws.cand[raw_choice(ws, req.refine.part, req.samples_per_part)].part;
    ws.order.clear();
    ws.order.extend((0..b).filter(|&c| ws.cand[c].part == part));
    let e = &ws.e;
    // a total order (E descending, then index), so the unstable (allocation-free) sort is exact
    ws.order.sort_unstable_by(|&x, &y| e[y].total_cmp(&e[x]).then(x.cmp(&y)));
    let n = ws.order.len();
    if top == 0 {
        n
    } else {
        top.min(n)
    }
}

/// The selected candidate (docs/MODEL.md, "Consistency and selection"). Refinement off: the
/// part rule's choice on the raw E ([`raw_choice`]). On: among the measured candidates (the
/// refined top), the highest [`standing`] under the request's score — for the
/// penetration-aware score, the highest `E − penetration / PENETRATION_SCALE_M` among those
/// with E > 0 when any has it, and of those among the ones that touch their part (contact 0)
/// when any does — ties to the lowest index.
pub(super) fn select(ws: &Workspace, req: &Request<'_>) -> usize {
    let b = ws.cand.len();
    if !req.refine.active() {
        return raw_choice(ws, req.refine.part, req.samples_per_part);
    }
    // the lexicographic order of `standing` is the preferences: a hand with E = 0 (near none
    // of its part's points) competes only when no measured hand has E > 0, and consistency is
    // never traded for depth. Each tier narrows the choice only where some candidate meets it.
    let rank = |c: usize| standing(req.refine.score, ws.e[c], ws.measures[c]);
    let mut best: Option<usize> = None;
    for c in (0..b).filter(|&c| ws.measures[c].penetration >= 0.0) {
        if best.is_none_or(|bc| rank(c) > rank(bc)) {
            best = Some(c);
        }
    }
    best.unwrap_or(0)
}

/// Every candidate, the selected hand and the plausibility flags (docs/ENGINE.md,
/// "Plausibility warnings", read-only over the request and the selected hand) into `resp`.
pub(super) fn fill_response(
    ws: &Workspace,
    best: usize,
    d_x: usize,
    req: &Request<'_>,
    resp: &mut Response,
) {
    for (c, id) in ws.cand.iter().enumerate() {
        let mut grasp = [0f32; 61];
        grasp.copy_from_slice(&ws.grasp[c * d_x..c * d_x + 61]);
        let (part, sample) = (id.part as u16, id.sample as u16);
        resp.candidates.push(Candidate {
            part,
            sample,
            e: ws.e[c],
            grasp,
            refined: ws.refined[c],
            penetration: ws.measures[c].penetration,
            contact: ws.measures[c].contact,
        });
    }
    let chosen = &ws.hands[best];
    resp.best = best;
    resp.best_joints = chosen.joints;
    resp.best_vertices.extend_from_slice(&chosen.verts);
    if let Some(bounds) = warning::Bounds::of(req.points) {
        resp.warnings = warning::object_bits(&bounds)
            | warning::grasp_bits(&bounds, ws.e[best], &resp.best_vertices);
    }
    if !resp.task_part.present() {
        resp.warnings |= warning::TASK_PART_MISSING;
    }
}

fn non_finite(c: CandidateId) -> InferError {
    InferError::NonFiniteOutput { part: c.part, sample: c.sample }
}
