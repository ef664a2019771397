//! The shared-memory message layouts (docs/IPC.md). Fixed-size `#[repr(C)]` types with explicit
//! iceoryx2 type names (which carry the schema version), built in place (`PlacementDefault`),
//! never copied through the stack.

use iceoryx2::prelude::*;

use crate::engine::{PartRule, RefineOptions, SamplerKind, SamplerOptions, Score};
use crate::limits;

/// Version of these layouts; a request with another version is answered with
/// [`Status::SchemaMismatch`]. Version 3 added the refinement options and measures
/// (docs/IPC.md, "Refinement options"); version 4 the sampler options (docs/IPC.md, "Sampler
/// options"); version 5 the task part's presence (docs/IPC.md, "Task part") and, in bytes it
/// had reserved as zero, the part rule (0 = the paper's, so older writers keep their meaning);
/// version 6 the request's deadline, the `Expired` status and the heartbeat's clock and
/// `expired` counter (docs/IPC.md, "Deadlines").
pub const SCHEMA_VERSION: u32 = 6;
/// Points per request ([`limits::LAYOUT_POINTS`]).
pub const MAX_POINTS: usize = limits::LAYOUT_POINTS;
/// Parts per request ([`limits::MAX_PARTS`]).
pub const MAX_PARTS: usize = limits::MAX_PARTS;
/// Samples per part ([`limits::LAYOUT_SAMPLES`]).
pub const MAX_SAMPLES: usize = limits::LAYOUT_SAMPLES;
/// Candidates per response ([`limits::LAYOUT_CANDIDATES`]).
pub const MAX_CANDIDATES: usize = limits::LAYOUT_CANDIDATES;
/// Hand vertices in a response ([`limits::LAYOUT_VERTS`]).
pub const N_VERTS: usize = limits::LAYOUT_VERTS;
/// Bytes of a category/task/part label ([`limits::LAYOUT_LABEL_BYTES`]).
pub const LABEL_BYTES: usize = limits::LAYOUT_LABEL_BYTES;
/// Bytes of the error text (UTF-8, NUL-terminated).
pub const ERROR_BYTES: usize = 128;
/// Bytes of the model id.
pub const MODEL_ID_BYTES: usize = 64;

/// Values of [`GraspRequest::refine`]: how the request chooses its refinement options
/// (docs/IPC.md, "Refinement options"). 0 is the default, as for `lambda` and
/// `min_part_points`; turning refinement off takes a value of its own because 0 iterations
/// cannot both mean "default" and "off".
pub mod refine_mode {
    /// The daemon's defaults ([`crate::engine::RefineOptions::DEFAULT`]); `refine_iters`,
    /// `refine_top`, `score` and `part_rule` must be 0.
    pub const DEFAULT: u8 = 0;
    /// No refinement, consistency selection, the paper's max-E part rule
    /// ([`crate::engine::RefineOptions::OFF`], the unrefined pipeline); `refine_iters`,
    /// `refine_top`, `score` and `part_rule` must be 0.
    pub const OFF: u8 = 1;
    /// The options in `refine_iters`, `refine_top`, `score` and `part_rule`, as given.
    pub const EXPLICIT: u8 = 2;
}

/// Values of [`GraspRequest::score`] and [`GraspResponse::score`] (the engine's
/// [`crate::engine::Score`]).
pub mod score {
    /// [`crate::engine::Score::Consistency`]: the highest E.
    pub const CONSISTENCY: u8 = 0;
    /// [`crate::engine::Score::PenetrationAware`]: E less a penetration penalty.
    pub const PENETRATION_AWARE: u8 = 1;
}

/// Values of [`GraspRequest::part_rule`] and [`GraspResponse::part_rule`] (the engine's
/// [`crate::engine::PartRule`]). They sit in bytes that schema 5 first reserved as zero, so a
/// request written without them asks, with explicit options, for the paper's rule it always had.
pub mod part_rule {
    /// [`crate::engine::PartRule::MaxE`]: the part of the highest E (the paper's rule).
    pub const MAX_E: u8 = 0;
    /// [`crate::engine::PartRule::Votes`]: the part with the most samples touching it.
    pub const VOTES: u8 = 1;
}

/// The code of an engine part rule.
pub fn part_rule_code(p: PartRule) -> u8 {
    match p {
        PartRule::MaxE => part_rule::MAX_E,
        PartRule::Votes => part_rule::VOTES,
    }
}

/// The engine part rule of a code, or `None` for a code that is not one of [`part_rule`].
pub(crate) fn part_rule_of_code(c: u8) -> Option<PartRule> {
    match c {
        part_rule::MAX_E => Some(PartRule::MaxE),
        part_rule::VOTES => Some(PartRule::Votes),
        _ => None,
    }
}

/// The code of an engine score.
pub fn score_code(s: Score) -> u8 {
    match s {
        Score::Consistency => score::CONSISTENCY,
        Score::PenetrationAware => score::PENETRATION_AWARE,
    }
}

/// The engine score of a code, or `None` for a code that is not one of [`score`].
pub(crate) fn score_of_code(c: u8) -> Option<Score> {
    match c {
        score::CONSISTENCY => Some(Score::Consistency),
        score::PENETRATION_AWARE => Some(Score::PenetrationAware),
        _ => None,
    }
}

/// Values of [`GraspRequest::sampler`] and [`GraspResponse::sampler`] (the engine's
/// [`crate::engine::SamplerKind`]; docs/MODEL.md, "Samplers").
pub mod sampler {
    /// [`crate::engine::SamplerKind::Ddpm`]: ancestral DDPM (the paper's at all T steps).
    pub const DDPM: u8 = 0;
    /// [`crate::engine::SamplerKind::Ddim`]: DDIM with the request's η.
    pub const DDIM: u8 = 1;
}

/// The code of a sampler kind.
pub(crate) fn sampler_code(k: SamplerKind) -> u8 {
    match k {
        SamplerKind::Ddpm => sampler::DDPM,
        SamplerKind::Ddim => sampler::DDIM,
    }
}

/// The sampler kind of a code, or `None` for a code that is not one of [`sampler`].
pub(crate) fn sampler_of_code(c: u8) -> Option<SamplerKind> {
    match c {
        sampler::DDPM => Some(SamplerKind::Ddpm),
        sampler::DDIM => Some(SamplerKind::Ddim),
        _ => None,
    }
}

/// Indices of [`GraspResponse::timings_us`]; every entry is a wall time in µs, the first
/// eight are the engine's [`crate::engine::Timings`] in its field order.
pub mod timing {
    /// `Timings::validate_us`: validation and bank lookups.
    pub const VALIDATE: usize = 0;
    /// `Timings::resample_us`: part split and resampling.
    pub const RESAMPLE: usize = 1;
    /// `Timings::encode_us`: point encoders.
    pub const ENCODE: usize = 2;
    /// `Timings::context_us`: text attention and context.
    pub const CONTEXT: usize = 3;
    /// `Timings::denoise_us`: the denoising loop.
    pub const DENOISE: usize = 4;
    /// `Timings::select_us`: hand model and consistency of every candidate.
    pub const SELECT: usize = 5;
    /// `Timings::refine_us`: refinement of the top candidates, their measures and the
    /// selection (docs/ENGINE.md, "Refinement").
    pub const REFINE: usize = 6;
    /// `Timings::total_us`: the whole engine request.
    pub const ENGINE_TOTAL: usize = 7;
    /// The daemon's time from taking the request in to sending the answer (queue included).
    pub const DAEMON_TOTAL: usize = 8;
    /// Entries of the array.
    pub const COUNT: usize = 9;
    /// The entries' names, by index (the Python module's `TIMINGS` and `TIMING_…` constants).
    pub const NAMES: [&str; COUNT] = [
        "validate",
        "resample",
        "encode",
        "context",
        "denoise",
        "select",
        "refine",
        "engine_total",
        "daemon_total",
    ];
}

/// A grasp request, written by the controller directly into shared memory.
#[derive(Debug, ZeroCopySend, PlacementDefault)]
#[type_name("partdex::GraspRequest.v6")]
#[repr(C)]
pub struct GraspRequest {
    /// Must equal [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Valid entries of `points`/`part_mask`.
    pub n_points: u32,
    /// Identity of the sending client, echoed in the response: random and non-zero, drawn
    /// afresh by every [`crate::ipc::Client`] connection, so that it differs across clients,
    /// processes and daemon restarts (docs/IPC.md, "Request identity").
    pub client_id: u64,
    /// Number of this request within its client (1, 2, …), echoed in the response. Together
    /// with `client_id` it names the request uniquely; a client accepts only the reply that
    /// carries both of its outstanding request.
    pub request_id: u64,
    /// Seed of every random choice.
    pub seed: u64,
    /// Samples per part (K).
    pub samples_per_part: u32,
    /// Valid entries of `part_labels`.
    pub n_parts: u32,
    /// λ of the consistency measure (m); 0 means the default 0.005.
    pub lambda: f32,
    /// Minimum points of a usable part; 0 means the default 64.
    pub min_part_points: u32,
    /// Where the refinement options come from ([`refine_mode`]): 0 = the daemon's defaults,
    /// 1 = off, 2 = `refine_iters`, `refine_top`, `score` and `part_rule` as given. Other values are
    /// refused ([`Status::BadParameter`]).
    pub refine: u8,
    /// Selection score ([`score`]) with `refine` = 2; must be 0 otherwise.
    pub score: u8,
    /// Refinement iterations per refined candidate, 0..=[`crate::engine::request::MAX_REFINE_ITERS`],
    /// with `refine` = 2 (0: none); must be 0 otherwise.
    pub refine_iters: u16,
    /// How many candidates are refined (the best by raw E of the selected part; 0 = all of its)
    /// with `refine` = 2; must be 0 otherwise.
    pub refine_top: u16,
    /// Denoiser evaluations of the sampler, 1..=T; 0 means the model's T (the paper's 100-step
    /// sampler with `sampler` = 0). More than T is refused ([`Status::BadParameter`]).
    pub steps: u16,
    /// Sampler ([`sampler`]): 0 = DDPM (ancestral; strided below T steps), 1 = DDIM. Other
    /// values are refused.
    pub sampler: u8,
    /// Part rule ([`part_rule`]) with `refine` = 2: 0 = the part of the highest E (the paper's),
    /// 1 = the part with the most samples touching it; must be 0 otherwise.
    pub part_rule: u8,
    /// Reserved: written 0, not read.
    pub reserved: [u8; 2],
    /// DDIM stochasticity η in [0, 1] (0: deterministic given the seed's x_T); must be 0 for
    /// DDPM.
    pub eta: f32,
    /// When the answer stops being useful: µs on the machine's monotonic clock
    /// (`CLOCK_MONOTONIC`, [`crate::ipc::clock::now_us`], the heartbeat's `clock_us`); 0 = no
    /// deadline. A request whose deadline has passed when its turn comes is answered
    /// [`Status::Expired`] without being computed, one that the queue ahead of it cannot meet
    /// is answered [`Status::Busy`] when it arrives (docs/IPC.md, "Deadlines").
    pub deadline_us: u64,
    /// Category, UTF-8, NUL-terminated.
    pub category: [u8; LABEL_BYTES],
    /// Task, UTF-8, NUL-terminated.
    pub task: [u8; LABEL_BYTES],
    /// Part labels in part-index order, UTF-8, NUL-terminated.
    pub part_labels: [[u8; LABEL_BYTES]; MAX_PARTS],
    /// Points (m).
    pub points: [[f32; 3]; MAX_POINTS],
    /// Part mask per point (bit n = part n).
    pub part_mask: [u16; MAX_POINTS],
}

impl GraspRequest {
    /// Ask for the refinement options `o` as given (`refine` = [`refine_mode::EXPLICIT`]).
    /// Counts beyond the layout's u16 are stored as `u16::MAX`, which the daemon refuses for
    /// the iterations and reads as "all" for the top.
    pub fn set_refine(&mut self, o: RefineOptions) {
        self.refine = refine_mode::EXPLICIT;
        self.score = score_code(o.score);
        self.part_rule = part_rule_code(o.part);
        self.refine_iters = u16::try_from(o.iters).unwrap_or(u16::MAX);
        self.refine_top = u16::try_from(o.top).unwrap_or(u16::MAX);
    }

    /// Ask for the sampler `o` (`sampler`, `steps`, `eta`). Steps beyond the layout's u16
    /// are stored as `u16::MAX`, which the daemon refuses (above any model's T).
    pub fn set_sampler(&mut self, o: SamplerOptions) {
        self.sampler = sampler_code(o.kind);
        self.steps = u16::try_from(o.steps).unwrap_or(u16::MAX);
        self.eta = o.eta;
    }

    /// Give the request a deadline `budget` from now on the monotonic clock
    /// ([`GraspRequest::deadline_us`]); a zero budget means no deadline.
    pub fn set_deadline_after(&mut self, budget: std::time::Duration) {
        self.deadline_us = if budget.is_zero() {
            0
        } else {
            let us = budget.as_micros().min(u64::MAX as u128) as u64;
            crate::ipc::clock::now_us().saturating_add(us)
        };
    }

    /// Ask for no refinement (`refine` = [`refine_mode::OFF`], the option fields 0).
    pub fn set_refine_off(&mut self) {
        self.set_refine_mode(refine_mode::OFF);
    }

    /// Ask for the daemon's default refinement (`refine` = [`refine_mode::DEFAULT`], the
    /// option fields 0): what a request filled from all zeros asks for.
    pub fn set_refine_default(&mut self) {
        self.set_refine_mode(refine_mode::DEFAULT);
    }

    fn set_refine_mode(&mut self, mode: u8) {
        self.refine = mode;
        self.score = 0;
        self.part_rule = 0;
        self.refine_iters = 0;
        self.refine_top = 0;
    }
}

/// Result codes of a response.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Status {
    /// A grasp was produced.
    Ok = 0,
    /// Schema version mismatch.
    SchemaMismatch = 1,
    /// A string field is not NUL-terminated UTF-8, or a count field is out of range.
    BadField = 2,
    /// Points: none, too many, non-finite or out of range; mask bits beyond the parts.
    BadPoints = 3,
    /// Parts, samples or candidates out of range.
    BadCounts = 4,
    /// λ, min_part_points or a refinement option invalid.
    BadParameter = 5,
    /// Category, task or every part label unknown to the bank / no usable part.
    UnknownLabel = 6,
    /// The model produced a non-finite grasp.
    NonFiniteOutput = 7,
    /// Anything else (a bug): the daemon keeps serving.
    Internal = 8,
    /// The daemon's request queue is full, or the work queued ahead of a request with a
    /// deadline cannot end before it: nothing was computed, ask again later (docs/IPC.md,
    /// "Ordering and `Busy`", "Deadlines").
    Busy = 9,
    /// The request's deadline had passed when its turn came: nothing was computed
    /// (docs/IPC.md, "Deadlines").
    Expired = 10,
}

impl Status {
    /// The code as stored in [`GraspResponse::status`].
    pub fn code(self) -> u32 {
        self as u32
    }

    /// The status of a stored code (unknown codes read as `Internal`).
    pub fn from_code(c: u32) -> Self {
        match c {
            0 => Self::Ok,
            1 => Self::SchemaMismatch,
            2 => Self::BadField,
            3 => Self::BadPoints,
            4 => Self::BadCounts,
            5 => Self::BadParameter,
            6 => Self::UnknownLabel,
            7 => Self::NonFiniteOutput,
            9 => Self::Busy,
            10 => Self::Expired,
            _ => Self::Internal,
        }
    }
}

/// Per-part status codes in [`GraspResponse::part_status`].
pub mod part_status {
    /// Not listed in the request.
    pub const UNLISTED: u8 = 0;
    /// Used.
    pub const USED: u8 = 1;
    /// Fewer than `min_part_points` points.
    pub const TOO_FEW_POINTS: u8 = 2;
    /// No description of this label in the bank.
    pub const UNKNOWN_LABEL: u8 = 3;
}

/// Codes of [`GraspResponse::task_part_status`] (the engine's [`crate::engine::TaskPart`]).
pub mod task_part {
    /// The bank names no target part for the task: nothing checked (also every non-`Ok`
    /// answer).
    pub const UNCHECKED: u8 = 0;
    /// Listed with at least `min_part_points` points.
    pub const VISIBLE: u8 = 1;
    /// Listed with fewer than `min_part_points` points (0 included): warning
    /// `TASK_PART_MISSING`.
    pub const TOO_FEW_POINTS: u8 = 2;
    /// No listed part is a target of the task: warning `TASK_PART_MISSING`.
    pub const NOT_LISTED: u8 = 3;
    /// [`super::GraspResponse::task_part`] when no target part is listed.
    pub const NONE: u8 = u8::MAX;
}

/// The code of an engine task-part status.
pub(crate) fn task_part_code(t: &crate::engine::TaskPart) -> u8 {
    use crate::engine::TaskPart;
    match t {
        TaskPart::Unchecked => task_part::UNCHECKED,
        TaskPart::Visible { .. } => task_part::VISIBLE,
        TaskPart::TooFewPoints { .. } => task_part::TOO_FEW_POINTS,
        TaskPart::NotListed => task_part::NOT_LISTED,
    }
}

/// One candidate of a response.
#[derive(Debug, Clone, Copy, ZeroCopySend, PlacementDefault)]
#[type_name("partdex::CandidateEntry.v6")]
#[repr(C)]
pub struct CandidateEntry {
    /// Part index n.
    pub part: u16,
    /// Sample index k.
    pub sample: u16,
    /// Geometric consistency E (of the grasp below).
    pub e: f32,
    /// Denormalised grasp (θ 48 | β 10 | τ 3); the refined grasp when `refined` > 0.
    pub grasp: [f32; 61],
    /// Refinement steps taken on this candidate (iterations whose step lowered the cost; 0: its
    /// grasp is the sampled one, also when refinement took the hand off its part and the sampled
    /// grasp was kept; docs/ENGINE.md, "Refinement").
    pub refined: u32,
    /// Deepest object point behind the hand's surface (m), or −1 when not measured
    /// (refinement off, or the candidate not among the refined top; docs/ENGINE.md,
    /// "Refinement").
    pub penetration: f32,
    /// Distance from the hand's surface to the candidate's part (m; 0 when touching), or −1
    /// when not measured.
    pub contact: f32,
}

/// A grasp response (also published on the results service).
#[derive(Debug, ZeroCopySend, PlacementDefault)]
#[type_name("partdex::GraspResponse.v6")]
#[repr(C)]
pub struct GraspResponse {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// [`Status`] code.
    pub status: u32,
    /// The request's `client_id`.
    pub client_id: u64,
    /// The request's `request_id`.
    pub request_id: u64,
    /// Position of this answer among every answer the daemon sent since it started (1, 2, …).
    pub daemon_seq: u64,
    /// Requests that were ahead of this one in the daemon's queue when it was taken in
    /// (0: it was next). With one request in flight per client this is below the number of
    /// connected clients (docs/IPC.md, "Ordering and `Busy`").
    pub queue_position: u32,
    /// Time from taking the request in to starting its work (µs): what the queue cost it.
    pub queue_us: u32,
    /// Plausibility warnings of the request (bit set; meaning of each bit in docs/ENGINE.md,
    /// "Plausibility warnings"). They never change the status.
    pub warnings: u32,
    /// With status `Ok`: the refinement iterations the engine ran with (the request's, or the
    /// daemon's default for `refine` = 0); 0 otherwise.
    pub refine_iters: u16,
    /// With status `Ok`: the number of refined candidates in force (0 = all); 0 otherwise.
    pub refine_top: u16,
    /// With status `Ok`: the selection score in force ([`score`]); 0 otherwise.
    pub score: u8,
    /// With status `Ok`: the sampler that ran ([`sampler`]); 0 otherwise.
    pub sampler: u8,
    /// With status `Ok`: the sampler steps that ran (the model's T for a request's 0); 0
    /// otherwise.
    pub steps: u16,
    /// With status `Ok`: whether the part the task calls for is in the request
    /// ([`task_part`] codes; docs/IPC.md, "Task part"); 0 otherwise.
    pub task_part_status: u8,
    /// With status `Ok` and a listed target: its index in `part_labels`; [`task_part::NONE`]
    /// otherwise.
    pub task_part: u8,
    /// With status `Ok`: the part rule in force ([`part_rule`]); 0 otherwise.
    pub part_rule: u8,
    /// Zero.
    pub reserved: [u8; 1],
    /// With status `Ok`: the target part's points in the request (0 when not listed).
    pub task_part_points: u32,
    /// Error text (empty on success), UTF-8, NUL-terminated.
    pub error: [u8; ERROR_BYTES],
    /// Model identifier, UTF-8, NUL-terminated.
    pub model_id: [u8; MODEL_ID_BYTES],
    /// Selected candidate's part.
    pub best_part: u32,
    /// Selected candidate's sample.
    pub best_sample: u32,
    /// Selected candidate's E.
    pub best_e: f32,
    /// Valid entries of `candidates`.
    pub n_candidates: u32,
    /// Selected grasp (θ 48 | β 10 | τ 3).
    pub best_grasp: [f32; 61],
    /// Description variant used.
    pub variant: u32,
    /// Selected hand's 21 joints (m).
    pub best_joints: [[f32; 3]; 21],
    /// Selected hand's vertices (m).
    pub best_vertices: [[f32; 3]; N_VERTS],
    /// Every candidate.
    pub candidates: [CandidateEntry; MAX_CANDIDATES],
    /// Listed parts.
    pub n_parts: u32,
    /// [`part_status`] code per part.
    pub part_status: [u8; MAX_PARTS],
    /// Points per part.
    pub part_points: [u32; MAX_PARTS],
    /// Stage timings (µs), indexed by [`timing`]: validate, resample, encode, context,
    /// denoise, select, refine, engine total, daemon total (receive to send).
    pub timings_us: [u32; timing::COUNT],
}

impl GraspResponse {
    /// The refinement options the engine answered with (`refine_iters`, `refine_top`,
    /// `score`, `part_rule`); meaningful with status `Ok` only. `None` for a score or part-rule
    /// code that is not one of [`score`], [`part_rule`].
    pub fn refine_in_force(&self) -> Option<RefineOptions> {
        Some(RefineOptions {
            iters: self.refine_iters as usize,
            top: self.refine_top as usize,
            score: score_of_code(self.score)?,
            part: part_rule_of_code(self.part_rule)?,
            // the closing term is not on the wire (schema 6): never on over IPC
            close: false,
        })
    }
}

/// Heartbeat of the daemon.
#[derive(Debug, Clone, Copy, ZeroCopySend, PlacementDefault)]
#[type_name("partdex::Health.v6")]
#[repr(C)]
pub struct Health {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Process id of the daemon.
    pub pid: u32,
    /// When this heartbeat was sent: µs since the Unix epoch (the machine's wall clock, which
    /// daemon and clients share), so a reader can tell a fresh heartbeat from a dead daemon's
    /// last one.
    pub sent_unix_us: u64,
    /// The daemon's heartbeat period (ms).
    pub period_ms: u32,
    /// Most clients the daemon accepts at once.
    pub max_clients: u32,
    /// Capacity of the daemon's request queue (beyond it: [`Status::Busy`]).
    pub queue_capacity: u32,
    /// Requests in the queue when this heartbeat was sent.
    pub queued: u32,
    /// Requests answered [`Status::Busy`] so far.
    pub busy: u64,
    /// Requests dropped unanswered because their client had gone (exited, or killed and
    /// cleaned up) by the time their turn came. A request whose client timed out but lives on
    /// is answered (and discarded by that client), so it is not counted here.
    pub abandoned: u64,
    /// How long the request being worked on has been running (ms); 0 when the daemon is idle.
    /// The heartbeat has its own thread, so a fresh heartbeat with a growing `working_ms` is a
    /// long (or stuck) request, not a dead daemon.
    pub working_ms: u64,
    /// Milliseconds since the daemon started serving.
    pub uptime_ms: u64,
    /// Requests answered.
    pub served: u64,
    /// Requests answered with an error status, plus failed reloads.
    pub errors: u64,
    /// Last error text, UTF-8, NUL-terminated.
    pub last_error: [u8; ERROR_BYTES],
    /// Model identifier.
    pub model_id: [u8; MODEL_ID_BYTES],
    /// When this heartbeat was sent on the machine's monotonic clock (µs,
    /// [`crate::ipc::clock::now_us`]): the clock base of [`GraspRequest::deadline_us`], and an
    /// age that wall-clock steps cannot fake.
    pub clock_us: u64,
    /// Requests answered [`Status::Expired`] so far (their deadline passed in the queue).
    pub expired: u64,
}

/// Why a fixed byte string could not be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum StrError {
    /// No NUL terminator inside the array.
    #[error("is not NUL-terminated")]
    Unterminated,
    /// The bytes before the NUL are not UTF-8.
    #[error("is not UTF-8")]
    NotUtf8,
}

/// The text of a NUL-terminated UTF-8 byte array.
pub fn read_str(b: &[u8]) -> Result<&str, StrError> {
    let end = b.iter().position(|&c| c == 0).ok_or(StrError::Unterminated)?;
    std::str::from_utf8(&b[..end]).map_err(|_| StrError::NotUtf8)
}

/// Write `s` into `b`, NUL-terminated, cut at a character boundary if it does not fit.
/// Returns false if it was cut.
pub fn write_str(b: &mut [u8], s: &str) -> bool {
    let room = b.len().saturating_sub(1);
    let mut n = s.len().min(room);
    while !s.is_char_boundary(n) {
        n -= 1;
    }
    b[..n].copy_from_slice(&s.as_bytes()[..n]);
    b[n..].fill(0);
    n == s.len()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strings() {
        let mut b = [0u8; 8];
        assert!(write_str(&mut b, "mug"));
        assert_eq!(read_str(&b), Ok("mug"));
        assert!(!write_str(&mut b, "trigger_sprayer"));
        assert_eq!(read_str(&b), Ok("trigger"));
        assert!(!write_str(&mut b, "ééééé"));
        assert_eq!(read_str(&b), Ok("ééé"));
        assert_eq!(read_str(&[b'a'; 4]), Err(StrError::Unterminated));
        assert_eq!(read_str(&[0xff, 0xfe, 0]), Err(StrError::NotUtf8));
    }
}
