//! The inference engine (docs/ENGINE.md): one request end to end in fixed memory.
//!
//! [`Engine::new`] takes the shared model, bank and hand and a set of [`Capacities`], and
//! allocates every buffer a request can need. [`Engine::infer`] then validates the request,
//! splits and resamples the parts, runs the encoders (object once, each usable part once), the
//! text cross-attention, context and attn2 keys/values per part, **one** batched denoising loop
//! over all candidates (parts × samples), the hand model and the consistency measure, and selects
//! — without touching the heap. Work is split over a fixed pool of threads by rules that do not
//! change any result: whole encoders / parts / candidates per thread, column panels inside the
//! denoiser's matrix products. See `docs/ENGINE.md`.

pub mod request;

use std::sync::Arc;
use std::time::{Duration, Instant};

use partdex_kernels::cpu::Isa;
use partdex_kernels::neighbors::RadiusGrid;

pub use request::{warning, Candidate, InferError, PartStatus, Request, Response, Timings};
use request::{MAX_COORD, MAX_LABEL, MAX_LAMBDA};

use crate::bank::{variant_for_seed, Bank, Embedding};
use crate::hand::lbs::{HandLbs, HandWorkspace};
use crate::model::denoiser::{DenoiserWorkspace, KvCache};
use crate::model::encoder::EncoderWorkspace;
use crate::model::text::TextWorkspace;
use crate::model::Model;
use crate::par::{share, Parallel, Pool, SyncPtr};
use crate::rng::{
    resample_indices, stream_seed, NormalStream, TAG_RESAMPLE_OBJECT, TAG_RESAMPLE_PART,
};

/// Most parts a request can list (the part mask has 16 bits).
pub const MAX_PARTS: usize = 16;

/// What the engine is sized for. Everything is allocated at creation from these.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Capacities {
    /// Points per request.
    pub max_points: usize,
    /// Parts per request (≤ 16).
    pub max_parts: usize,
    /// Samples per part.
    pub max_samples: usize,
    /// Candidates (usable parts × samples) per request.
    pub max_candidates: usize,
    /// Worker threads (including the caller's).
    pub threads: usize,
}

impl Default for Capacities {
    fn default() -> Self {
        Self { max_points: 8192, max_parts: 16, max_samples: 8, max_candidates: 64, threads: 2 }
    }
}

/// Largest worker thread count an engine may be built with (each thread gets its own scratch).
pub const MAX_THREADS: usize = 64;
/// Largest `max_points` capacity (the PLY reader's [`crate::ply::MAX_VERTICES`]).
pub const MAX_POINTS_CAP: usize = crate::ply::MAX_VERTICES;
/// Largest `max_samples` capacity.
pub const MAX_SAMPLES_CAP: usize = 1024;
/// Largest `max_candidates` capacity: each candidate keeps a grasp, a denoiser batch row and a
/// posed hand (V vertices) in memory.
pub const MAX_CANDIDATES_CAP: usize = 1024;

impl Capacities {
    /// Check every capacity against its bound, before anything is allocated: `threads`
    /// 1..=[`MAX_THREADS`], `max_points` 1..=[`MAX_POINTS_CAP`], `max_parts` 1..=16,
    /// `max_samples` 1..=[`MAX_SAMPLES_CAP`], `max_candidates` 1..=[`MAX_CANDIDATES_CAP`]
    /// (docs/DECISIONS.md, "capacity bounds"). The error names the field and the value.
    pub fn check(&self) -> Result<(), EngineError> {
        for (field, value, max, reason) in [
            ("threads", self.threads, MAX_THREADS, "must be in 1..=64"),
            ("max_points", self.max_points, MAX_POINTS_CAP, "must be in 1..=1048576"),
            ("max_parts", self.max_parts, MAX_PARTS, "must be in 1..=16"),
            ("max_samples", self.max_samples, MAX_SAMPLES_CAP, "must be in 1..=1024"),
            ("max_candidates", self.max_candidates, MAX_CANDIDATES_CAP, "must be in 1..=1024"),
        ] {
            if !(1..=max).contains(&value) {
                return Err(EngineError::Capacity { field, value, reason });
            }
        }
        Ok(())
    }
}

/// Why an engine could not be created.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// A capacity is zero or out of range.
    #[error("capacity {field} = {value} is invalid: {reason}")]
    Capacity {
        /// Field name.
        field: &'static str,
        /// Value given.
        value: usize,
        /// Constraint.
        reason: &'static str,
    },
    /// The bank's embeddings do not fit the model.
    #[error("the description bank has text_dim {bank}, the model expects {model}")]
    TextDim {
        /// Bank width.
        bank: usize,
        /// Model width.
        model: usize,
    },
    /// The worker threads could not be started.
    #[error("cannot start worker threads: {0}")]
    Threads(#[from] std::io::Error),
}

struct ThreadScratch {
    enc: EncoderWorkspace,
    text: TextWorkspace,
    kv: Vec<f32>,
    hand: HandWorkspace,
    grid: RadiusGrid,
    surface: Vec<[f32; 3]>,
}

struct Workspace {
    per_thread: Vec<ThreadScratch>,
    part_idx: Vec<Vec<u32>>,
    resample_scratch: Vec<u32>,
    sel: Vec<u32>,
    inputs: Vec<Vec<[f32; 3]>>, // [0] = object, [1 + slot] = part slots
    geo: Vec<Vec<f32>>,         // same indexing as inputs
    ctx: Vec<Vec<f32>>,         // per part slot
    kv: KvCache,
    den: DenoiserWorkspace,
    x: Vec<f32>,
    eps: Vec<f32>,
    z: Vec<f32>,
    streams: Vec<NormalStream>,
    slot_of: Vec<usize>,
    cand: Vec<(usize, usize)>,
    grasp: Vec<f32>,
    verts: Vec<[f32; 3]>,
    joints: Vec<[[f32; 3]; 21]>,
    e: Vec<f32>,
}

/// The engine: shared read-only model data plus this worker's workspace and thread pool.
pub struct Engine {
    model: Arc<Model>,
    bank: Arc<Bank>,
    hand: Arc<HandLbs>,
    caps: Capacities,
    ws: Workspace,
    pool: Pool,
}

impl std::fmt::Debug for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Engine")
            .field("caps", &self.caps)
            .field("model", &self.model.model_id)
            .finish()
    }
}

impl Engine {
    /// Create an engine and allocate everything it will ever use.
    pub fn new(
        model: Arc<Model>,
        bank: Arc<Bank>,
        hand: Arc<HandLbs>,
        caps: Capacities,
    ) -> Result<Self, EngineError> {
        caps.check()?;
        if bank.text_dim != model.config.text_dim {
            return Err(EngineError::TextDim { bank: bank.text_dim, model: model.config.text_dim });
        }
        let n_points = model.config.n_points;
        let mc = model.max_context();
        let cdim = model.config.context_dim;
        let (gt, gc) = model.obj_encoder.out_shape();
        let nb = caps.max_candidates;
        let nv = hand.hand.n_verts;
        let per_thread = (0..caps.threads)
            .map(|_| ThreadScratch {
                enc: model.obj_encoder.workspace(),
                text: model.text.workspace(),
                kv: vec![0.0; model.eps_model.kv_scratch_len(mc)],
                hand: hand.workspace(),
                grid: RadiusGrid::with_capacity(hand.surface_len()),
                surface: vec![[0.0; 3]; hand.surface_len()],
            })
            .collect();
        let ws = Workspace {
            per_thread,
            part_idx: (0..caps.max_parts).map(|_| Vec::with_capacity(caps.max_points)).collect(),
            resample_scratch: vec![0; caps.max_points.max(n_points)],
            sel: vec![0; n_points],
            inputs: (0..=caps.max_parts).map(|_| vec![[0.0; 3]; n_points]).collect(),
            geo: (0..=caps.max_parts).map(|_| vec![0.0; gt * gc]).collect(),
            ctx: (0..caps.max_parts).map(|_| vec![0.0; mc * cdim]).collect(),
            kv: model.eps_model.kv_cache(caps.max_parts, mc),
            den: model.eps_model.workspace(nb, mc, caps.threads),
            x: vec![0.0; nb * 61],
            eps: vec![0.0; nb * 61],
            z: vec![0.0; 61],
            streams: Vec::with_capacity(nb),
            slot_of: Vec::with_capacity(nb),
            cand: Vec::with_capacity(nb),
            grasp: vec![0.0; nb * 61],
            verts: vec![[0.0; 3]; nb * nv],
            joints: vec![[[0.0; 3]; 21]; nb],
            e: vec![0.0; nb],
        };
        let pool = Pool::new(caps.threads, Duration::from_micros(200))?;
        Ok(Self { model, bank, hand, caps, ws, pool })
    }

    /// The capacities this engine was created with.
    pub fn capacities(&self) -> Capacities {
        self.caps
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The hand.
    pub fn hand(&self) -> &HandLbs {
        &self.hand
    }

    /// The hand, shared (for callers that keep it while the engine serves requests).
    pub fn hand_shared(&self) -> Arc<HandLbs> {
        Arc::clone(&self.hand)
    }

    /// The kernel instruction set in use.
    pub fn isa(&self) -> Isa {
        self.model.isa
    }

    /// A response sized for this engine.
    pub fn response(&self) -> Response {
        Response::with_capacity(self.caps.max_candidates, self.hand.hand.n_verts)
    }

    /// Run one request (docs/ENGINE.md) into `resp`. On error `resp` is left unspecified (its
    /// candidate list is cleared).
    pub fn infer(&mut self, req: &Request<'_>, resp: &mut Response) -> Result<(), InferError> {
        resp.candidates.clear();
        resp.best_vertices.clear();
        resp.parts.clear();
        resp.warnings = 0;
        let t0 = Instant::now();
        // local handles (atomic increments, no allocation) so borrows of them outlive `self.ws`'s
        let (bank_arc, model_arc) = (Arc::clone(&self.bank), Arc::clone(&self.model));
        let (bank, model) = (&*bank_arc, &*model_arc);
        let (cat, variant) = validate(&self.caps, bank, req)?;
        resp.variant = variant;
        let v = model.isa;
        let n_parts = req.part_labels.len();
        let mut part_emb: [Option<Embedding<'_>>; MAX_PARTS] = [None; MAX_PARTS];
        for (n, l) in req.part_labels.iter().enumerate() {
            let nvar = bank.n_part_variants(req.category, l);
            part_emb[n] = bank.find_part(req.category, l, variant_for_seed(req.seed, nvar));
        }
        let t1 = Instant::now();

        // --- split into parts, statuses, resampling
        let span = tracing::debug_span!("resample").entered();
        let ws = &mut self.ws;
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
        let mut used: heapless::Vec<usize, MAX_PARTS> = heapless::Vec::new();
        for n in 0..n_parts {
            let count = ws.part_idx[n].len() as u32;
            let status = if part_emb[n].is_none() {
                PartStatus::UnknownLabel
            } else if (count as usize) < req.min_part_points {
                PartStatus::TooFewPoints { points: count }
            } else {
                let _ = used.push(n);
                PartStatus::Used { points: count }
            };
            let _ = resp.parts.push(status);
        }
        if used.is_empty() {
            return Err(InferError::NoUsablePart { min: req.min_part_points });
        }
        let k = req.samples_per_part;
        if used.len() * k > self.caps.max_candidates {
            return Err(InferError::TooManyCandidates {
                parts: used.len(),
                samples: k,
                max: self.caps.max_candidates,
            });
        }
        let all = req.points.len();
        resample_indices(
            stream_seed(req.seed, TAG_RESAMPLE_OBJECT, 0, 0),
            all,
            &mut ws.sel,
            &mut ws.resample_scratch,
        );
        for (o, &i) in ws.inputs[0].iter_mut().zip(&ws.sel) {
            *o = req.points[i as usize];
        }
        for (slot, &n) in used.iter().enumerate() {
            let idx = &ws.part_idx[n];
            resample_indices(
                stream_seed(req.seed, TAG_RESAMPLE_PART, n as u64, 0),
                idx.len(),
                &mut ws.sel,
                &mut ws.resample_scratch,
            );
            for (o, &i) in ws.inputs[1 + slot].iter_mut().zip(&ws.sel) {
                *o = req.points[idx[i as usize] as usize];
            }
        }
        let t2 = Instant::now();

        drop(span);
        // --- encoders: job 0 = object, job 1 + slot = part; whole jobs per thread
        let span = tracing::debug_span!("encode", jobs = 1 + used.len()).entered();
        let jobs = 1 + used.len();
        let threads = self.pool.threads();
        {
            let pt = SyncPtr(ws.per_thread.as_mut_ptr());
            let geo = SyncPtr(ws.geo.as_mut_ptr());
            let inputs = &ws.inputs;
            self.pool.run(&|t| {
                let (j0, j1) = share(jobs, t, threads);
                if j0 == j1 {
                    return;
                }
                // SAFETY: thread t alone uses per_thread[t] and geo[j0..j1] (disjoint shares).
                let scratch = unsafe { &mut *pt.get().add(t) };
                for j in j0..j1 {
                    let enc = if j == 0 { &model.obj_encoder } else { model.part_encoder() };
                    enc.encode(v, &inputs[j], &mut scratch.enc);
                    // SAFETY: as above.
                    let g = unsafe { &mut *geo.get().add(j) };
                    g.copy_from_slice(&scratch.enc.feats[scratch.enc.feats.len() - 1]);
                }
            });
        }
        let t3 = Instant::now();

        drop(span);
        // --- text cross-attention, context and attn2 keys/values per part (whole parts per thread)
        let span = tracing::debug_span!("context").entered();
        {
            let np = used.len();
            let pt = SyncPtr(ws.per_thread.as_mut_ptr());
            let ctxs = SyncPtr(ws.ctx.as_mut_ptr());
            let slot_len = ws.kv.slot_len();
            let ld = ws.kv.ld();
            let (kt, vv, mm) = ws.kv.raw_parts();
            let (kt, vv, mm) = (SyncPtr(kt), SyncPtr(vv), SyncPtr(mm));
            let geo = &ws.geo;
            let used = &used;
            let part_emb = &part_emb;
            self.pool.run(&|t| {
                let (s0, s1) = share(np, t, threads);
                if s0 == s1 {
                    return;
                }
                // SAFETY: thread t alone uses per_thread[t] and the context/KV slots s0..s1.
                let scratch = unsafe { &mut *pt.get().add(t) };
                for slot in s0..s1 {
                    let n = used[slot];
                    let Some(pe) = part_emb[n] else { continue };
                    // SAFETY: slot owned by this thread.
                    let ctx = unsafe { &mut *ctxs.get().add(slot) };
                    let m = model.context(
                        &geo[0],
                        &geo[1 + slot],
                        cat.data,
                        cat.tokens,
                        pe.data,
                        pe.tokens,
                        &mut scratch.text,
                        ctx,
                    );
                    // SAFETY: the slot's key/value ranges and count are owned by this thread.
                    unsafe {
                        *mm.get().add(slot) = m;
                        let kts =
                            std::slice::from_raw_parts_mut(kt.get().add(slot * slot_len), slot_len);
                        let vvs =
                            std::slice::from_raw_parts_mut(vv.get().add(slot * slot_len), slot_len);
                        model.eps_model.fill_kv_slot(v, ctx, m, ld, kts, vvs, &mut scratch.kv);
                    }
                }
            });
        }
        let t4 = Instant::now();

        drop(span);
        // --- one batched denoising loop over all candidates
        let span = tracing::debug_span!("denoise").entered();
        let d_x = model.eps_model.d_x();
        ws.cand.clear();
        ws.slot_of.clear();
        ws.streams.clear();
        for (slot, &n) in used.iter().enumerate() {
            for s in 0..k {
                ws.cand.push((n, s));
                ws.slot_of.push(slot);
                ws.streams.push(NormalStream::candidate(req.seed, n as u64, s as u64));
            }
        }
        let b = ws.cand.len();
        for (c, st) in ws.streams.iter_mut().enumerate() {
            st.fill(&mut ws.x[c * d_x..(c + 1) * d_x]);
        }
        let sched = &model.schedule;
        for t in (0..sched.t).rev() {
            model.eps_model.forward(
                v,
                &self.pool,
                &ws.x[..b * d_x],
                b,
                t,
                &ws.slot_of,
                &ws.kv,
                &mut ws.den,
                &mut ws.eps[..b * d_x],
            );
            for c in 0..b {
                if t > 0 {
                    ws.streams[c].fill(&mut ws.z[..d_x]);
                }
                sched.step(
                    t,
                    &mut ws.x[c * d_x..(c + 1) * d_x],
                    &ws.eps[c * d_x..(c + 1) * d_x],
                    &ws.z[..d_x],
                );
            }
        }
        for c in 0..b {
            let g = &mut ws.grasp[c * d_x..(c + 1) * d_x];
            for i in 0..d_x {
                g[i] = ws.x[c * d_x + i] * model.scale[i] + model.offset[i];
            }
            if g.iter().any(|x| !x.is_finite()) {
                return Err(InferError::NonFiniteOutput {
                    part: ws.cand[c].0,
                    sample: ws.cand[c].1,
                });
            }
        }
        let t5 = Instant::now();

        drop(span);
        // --- hand model and consistency per candidate (whole candidates per thread)
        let span = tracing::debug_span!("hand_and_select").entered();
        {
            let nv = self.hand.hand.n_verts;
            let hand = &*self.hand;
            let pt = SyncPtr(ws.per_thread.as_mut_ptr());
            let verts = SyncPtr(ws.verts.as_mut_ptr());
            let joints = SyncPtr(ws.joints.as_mut_ptr());
            let es = SyncPtr(ws.e.as_mut_ptr());
            let (grasp, cand, part_idx) = (&ws.grasp, &ws.cand, &ws.part_idx);
            let lambda = req.lambda;
            self.pool.run(&|t| {
                let (c0, c1) = share(b, t, threads);
                if c0 == c1 {
                    return;
                }
                // SAFETY: thread t alone uses per_thread[t] and candidate rows c0..c1 of
                // verts/joints/e.
                let scratch = unsafe { &mut *pt.get().add(t) };
                for c in c0..c1 {
                    let (vs, js, e) = unsafe {
                        (
                            std::slice::from_raw_parts_mut(verts.get().add(c * nv), nv),
                            &mut *joints.get().add(c),
                            &mut *es.get().add(c),
                        )
                    };
                    hand.forward(&grasp[c * d_x..(c + 1) * d_x], &mut scratch.hand, vs, js);
                    hand.surface(vs, &mut scratch.surface);
                    let idx = &part_idx[cand[c].0];
                    *e = crate::select::consistency(
                        &mut scratch.grid,
                        &scratch.surface,
                        idx.iter().map(|&i| req.points[i as usize]),
                        lambda,
                    );
                }
            });
        }
        // nothing non-finite reaches the controller: the hand of every candidate is checked too
        // (finite grasps can still overflow a vertex for absurd translations)
        let nv = self.hand.hand.n_verts;
        for c in 0..b {
            let finite_hand = ws.joints[c].iter().flatten().all(|v| v.is_finite())
                && ws.verts[c * nv..(c + 1) * nv].iter().flatten().all(|v| v.is_finite());
            if !finite_hand || !ws.e[c].is_finite() {
                return Err(InferError::NonFiniteOutput {
                    part: ws.cand[c].0,
                    sample: ws.cand[c].1,
                });
            }
        }
        let best = crate::select::select(&ws.e[..b]).unwrap_or(0);
        for c in 0..b {
            let mut grasp = [0f32; 61];
            grasp.copy_from_slice(&ws.grasp[c * d_x..c * d_x + 61]);
            resp.candidates.push(Candidate {
                part: ws.cand[c].0 as u16,
                sample: ws.cand[c].1 as u16,
                e: ws.e[c],
                grasp,
            });
        }
        resp.best = best;
        resp.best_joints = ws.joints[best];
        resp.best_vertices.extend_from_slice(&ws.verts[best * nv..(best + 1) * nv]);
        // plausibility flags (docs/ENGINE.md, "Plausibility warnings"): read-only over the
        // request and the selected hand, so no other output changes
        if let Some(bounds) = request::warning::Bounds::of(req.points) {
            resp.warnings = request::warning::object_bits(&bounds)
                | request::warning::grasp_bits(&bounds, ws.e[best], &resp.best_vertices);
        }
        drop(span);
        let t6 = Instant::now();
        let us =
            |a: Instant, b: Instant| b.duration_since(a).as_micros().min(u32::MAX as u128) as u32;
        resp.timings = Timings {
            validate_us: us(t0, t1),
            resample_us: us(t1, t2),
            encode_us: us(t2, t3),
            context_us: us(t3, t4),
            denoise_us: us(t4, t5),
            select_us: us(t5, t6),
            total_us: us(t0, t6),
        };
        Ok(())
    }
}

/// docs/INPUTS.md checks; returns the category embedding and the description variant.
fn validate<'b>(
    caps: &Capacities,
    bank: &'b Bank,
    req: &Request<'_>,
) -> Result<(Embedding<'b>, usize), InferError> {
    {
        if req.points.is_empty() {
            return Err(InferError::NoPoints);
        }
        if req.points.len() > caps.max_points {
            return Err(InferError::TooManyPoints {
                count: req.points.len(),
                max: caps.max_points,
            });
        }
        if req.part_mask.len() != req.points.len() {
            return Err(InferError::MaskLength {
                mask: req.part_mask.len(),
                points: req.points.len(),
            });
        }
        let np = req.part_labels.len();
        if np == 0 {
            return Err(InferError::NoParts);
        }
        if np > caps.max_parts {
            return Err(InferError::TooManyParts { count: np, max: caps.max_parts });
        }
        if req.samples_per_part == 0 || req.samples_per_part > caps.max_samples {
            return Err(InferError::BadSamples {
                count: req.samples_per_part,
                max: caps.max_samples,
            });
        }
        if !(req.lambda.is_finite() && req.lambda > 0.0 && req.lambda <= MAX_LAMBDA) {
            return Err(InferError::BadLambda { value: req.lambda });
        }
        if req.min_part_points == 0 {
            return Err(InferError::BadMinPartPoints);
        }
        let ok = |s: &str| !s.is_empty() && s.len() <= MAX_LABEL;
        if !ok(req.category) {
            return Err(InferError::BadLabel { field: "category" });
        }
        if !ok(req.task) {
            return Err(InferError::BadLabel { field: "task" });
        }
        const PART_FIELDS: [&str; MAX_PARTS] = [
            "part label 0",
            "part label 1",
            "part label 2",
            "part label 3",
            "part label 4",
            "part label 5",
            "part label 6",
            "part label 7",
            "part label 8",
            "part label 9",
            "part label 10",
            "part label 11",
            "part label 12",
            "part label 13",
            "part label 14",
            "part label 15",
        ];
        for (i, l) in req.part_labels.iter().enumerate() {
            if !ok(l) {
                return Err(InferError::BadLabel { field: PART_FIELDS[i] });
            }
        }
        let allowed: u32 = if np >= 16 { u32::MAX } else { (1u32 << np) - 1 };
        for (i, (p, &m)) in req.points.iter().zip(req.part_mask).enumerate() {
            for &c in p {
                if !c.is_finite() {
                    return Err(InferError::NonFinitePoint { index: i });
                }
                if c.abs() > MAX_COORD {
                    return Err(InferError::CoordinateOutOfRange { index: i, value: c });
                }
            }
            if (m as u32) & !allowed != 0 {
                return Err(InferError::MaskBeyondParts { index: i, mask: m, parts: np });
            }
        }
        let n_var = bank.n_category_variants(req.category, req.task);
        let variant = variant_for_seed(req.seed, n_var);
        let cat = bank.category(req.category, req.task, variant).map_err(|e| match e {
            crate::bank::BankError::UnknownTask { .. } => {
                InferError::unknown_task(req.category, req.task)
            }
            _ => InferError::unknown_category(req.category),
        })?;
        Ok((cat, variant))
    }
}
