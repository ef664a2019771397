//! The inference engine (docs/ENGINE.md): one request end to end in fixed memory.
//!
//! [`Engine::new`] takes the shared model, bank and hand and a set of [`Capacities`], and
//! allocates every buffer a request can need (`workspace`). [`Engine::infer`] then runs the
//! request as named stages (`stages`): validate, split the parts, resample, encode, build
//! each part's condition, denoise all candidates as one batch, pose and score every hand,
//! select, fill the response — without touching the heap. Work is split over a fixed pool of
//! threads by rules that do not change any result: whole encoders / parts / candidates per
//! thread, column panels inside the denoiser's matrix products.

mod capacities;
pub mod request;
mod stages;
mod validate;
mod workspace;

use std::sync::Arc;
use std::time::{Duration, Instant};

use partdex_kernels::cpu::Isa;

pub use crate::limits::{
    MAX_CANDIDATES_CAP, MAX_PARTS, MAX_POINTS_CAP, MAX_SAMPLES_CAP, MAX_THREADS,
};
pub use capacities::{Capacities, EngineError};
pub use request::{
    warning, Candidate, InferError, LabelField, PartRule, PartStatus, RefineOptions, Request,
    Response, SamplerKind, SamplerOptions, Score, TaskPart, Timings,
};

use crate::bank::Bank;
use crate::hand::lbs::HandLbs;
use crate::model::Model;
use crate::par::{Parallel, Pool};
use workspace::Workspace;

/// The engine: shared read-only model data plus this worker's workspace and thread pool.
pub struct Engine {
    model: Arc<Model>,
    bank: Arc<Bank>,
    hand: Arc<HandLbs>,
    caps: Capacities,
    ws: Workspace,
    pool: Pool,
    job_fault: Option<JobFault>,
}

#[cfg(feature = "testing")]
pub use stages::JobFault;
#[cfg(not(feature = "testing"))]
use stages::JobFault;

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
        let ws = Workspace::new(&model, &hand, &caps);
        let pool = Pool::new(caps.threads, Duration::from_micros(200))?;
        Ok(Self { model, bank, hand, caps, ws, pool, job_fault: None })
    }

    /// The capacities this engine was created with.
    pub fn capacities(&self) -> Capacities {
        self.caps
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The description bank.
    pub fn bank(&self) -> &Bank {
        &self.bank
    }

    /// The hand.
    pub fn hand(&self) -> &HandLbs {
        &self.hand
    }

    /// The hand, shared (for callers that keep it while the engine serves requests).
    pub fn hand_shared(&self) -> Arc<HandLbs> {
        Arc::clone(&self.hand)
    }

    /// Test hook (feature `testing`): run `hook` inside every encoder job of later requests
    /// (on the pool's worker threads too), so that tests can make a job panic on purpose and
    /// check that the panic reaches the caller of [`Engine::infer`] and that the engine (and
    /// the daemon) serve on.
    #[cfg(feature = "testing")]
    pub fn inject_job_fault(&mut self, hook: Option<JobFault>) {
        self.job_fault = hook;
    }

    /// Worker threads of the pool (including the caller's).
    pub fn threads(&self) -> usize {
        self.pool.threads()
    }

    /// The kernel instruction set in use.
    pub fn isa(&self) -> Isa {
        self.model.isa
    }

    /// A response sized for this engine.
    pub fn response(&self) -> Response {
        Response::with_capacity(self.caps.max_candidates, self.hand.hand.n_verts)
    }

    /// Run one request (docs/ENGINE.md, "Where the code is": the stages and their timing
    /// fields) into `resp`. On error `resp` is left unspecified (its candidate list is cleared).
    pub fn infer(&mut self, req: &Request<'_>, resp: &mut Response) -> Result<(), InferError> {
        resp.clear();
        let t0 = Instant::now();
        // local handles (atomic increments, no allocation) so borrows of them outlive `self.ws`'s
        let (bank, model, hand) =
            (Arc::clone(&self.bank), Arc::clone(&self.model), Arc::clone(&self.hand));
        let (ws, pool) = (&mut self.ws, &self.pool);
        let text = validate::request(&self.caps, &bank, req)?;
        stages::plan_steps(&model, ws, req, resp)?;
        resp.variant = text.variant;
        let t1 = Instant::now();
        let used = stages::split_parts(ws, &self.caps, req, &text, resp)?;
        stages::resample(ws, req, &used);
        let t2 = Instant::now();
        stages::encode(&model, pool, ws, used.len(), self.job_fault.map(|f| (f, req.seed)));
        let t3 = Instant::now();
        stages::build_context(&model, pool, ws, &text, &used);
        let t4 = Instant::now();
        stages::draw_candidates(&model, ws, req.seed, &used, req.samples_per_part);
        stages::denoise(&model, pool, ws)?;
        let t5 = Instant::now();
        stages::pose_and_score(&hand, pool, ws, req, model.d_x())?;
        let t6 = Instant::now();
        stages::refine(&hand, pool, ws, req, model.d_x())?;
        let best = stages::select(ws, req);
        stages::fill_response(ws, best, model.d_x(), req, resp);
        let t7 = Instant::now();
        resp.timings = Timings::between([t0, t1, t2, t3, t4, t5, t6, t7]);
        Ok(())
    }
}
