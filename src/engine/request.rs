//! The engine's request and response types and its typed errors (docs/ENGINE.md, docs/INPUTS.md).
//!
//! A [`Request`] borrows everything (the IPC layer builds one over shared memory without
//! copying). A [`Response`] is allocated once with the engine's capacities and refilled in place.

pub use crate::diffusion::{SamplerKind, SamplerOptions};
use crate::limits::MAX_PARTS;
pub use crate::limits::{MAX_COORD, MAX_LABEL, MAX_LAMBDA};

/// Default λ of the consistency measure (m).
pub const DEFAULT_LAMBDA: f32 = 0.005;
/// Default minimum number of points for a part to be used.
pub const DEFAULT_MIN_PART_POINTS: usize = 64;

/// A fixed-capacity label (category, task) inside errors: no heap; longer names are cut at 32 bytes.
pub type Label = heapless::String<32>;

fn label(s: &str) -> Label {
    let mut out = Label::new();
    for ch in s.chars() {
        if out.push(ch).is_err() {
            break;
        }
    }
    out
}

/// Which label of a request an error is about. Displays as `category`, `task` or
/// `part label N` (N = the part's index in `part_labels`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LabelField {
    /// The category.
    Category,
    /// The task.
    Task,
    /// `part_labels[n]`.
    Part(usize),
}

impl std::fmt::Display for LabelField {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Category => f.write_str("category"),
            Self::Task => f.write_str("task"),
            Self::Part(n) => write!(f, "part label {n}"),
        }
    }
}

/// Default refinement iterations per refined candidate (docs/ENGINE.md, "Refinement": chosen
/// from the measurements of docs/RESULTS.md).
pub const DEFAULT_REFINE_ITERS: usize = 8;
/// Default number of refined candidates: the top 4 by raw E of the selected part.
pub const DEFAULT_REFINE_TOP: usize = 4;
/// Largest refinement iteration count a request may ask for.
pub const MAX_REFINE_ITERS: usize = 64;

/// How the answer is chosen among the (refined) candidates (docs/MODEL.md, "Consistency and
/// selection"; docs/ENGINE.md, "Refinement").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Score {
    /// The highest geometric consistency E (the paper's rule), ties to the lowest index.
    Consistency,
    /// The highest `E − penetration / PENETRATION_SCALE` (see
    /// `crate::refine::PENETRATION_SCALE_M`) among the candidates with E > 0 and, of those,
    /// the ones that touch their part (each preference applies when some candidate meets it): a
    /// hand pushed into its part loses, and a hand with E = 0 never wins over one with E > 0.
    /// The default ([`RefineOptions::DEFAULT`]).
    #[default]
    PenetrationAware,
}

/// How the answer's part is chosen among the raw (unrefined) candidates (docs/MODEL.md,
/// "Consistency and selection"). The answer is then that part's best candidate (by E with
/// refinement off; among its refined candidates by [`Score`] with it on).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PartRule {
    /// The part of the candidate with the highest E over all candidates, ties to the lowest
    /// index: the paper's rule, and the unrefined pipeline's ([`RefineOptions::OFF`]).
    MaxE,
    /// The part with the most samples whose hand touches it at all (E > 0), ties to the higher
    /// mean E of its samples, then to the lower part (`crate::select::select_part_votes`).
    /// One sample covering much of a small part no longer outweighs a part that every sample
    /// holds (docs/results/record.md, "Part rules"). The default ([`RefineOptions::DEFAULT`]).
    #[default]
    Votes,
}

/// The refinement stage's options of one request and how its answer is selected (docs/ENGINE.md,
/// "Refinement").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RefineOptions {
    /// Levenberg–Marquardt iterations per refined candidate, 0..=[`MAX_REFINE_ITERS`]. 0 with
    /// [`Score::Consistency`] turns the stage off (with [`PartRule::MaxE`]: the unrefined
    /// pipeline, bit for bit; with [`PartRule::Votes`]: the unrefined candidates, the votes'
    /// part); 0 with [`Score::PenetrationAware`] measures the top candidates and selects by
    /// that score.
    pub iters: usize,
    /// How many candidates are refined: the `top` best by raw E (ties to the lower index) of
    /// the part that [`RefineOptions::part`] chooses on the raw E; 0 = all of that part's. The
    /// answer is chosen among the refined candidates, so the selected part is always that one.
    pub top: usize,
    /// The selection score.
    pub score: Score,
    /// How the answer's part is chosen, on the raw E of every candidate; it also says whose
    /// candidates are refined.
    pub part: PartRule,
    /// Add the closing term to the refinement (docs/ENGINE.md, "Refinement"): fingers near the
    /// object but off it are pulled onto it. Off by default and over IPC (measured in
    /// docs/RESULTS.md, "Simulated success").
    pub close: bool,
}

impl RefineOptions {
    /// No refinement, consistency selection, the paper's part rule: the pipeline of
    /// docs/MODEL.md exactly.
    pub const OFF: Self =
        Self { iters: 0, top: 0, score: Score::Consistency, part: PartRule::MaxE, close: false };
    /// The defaults ([`DEFAULT_REFINE_ITERS`], [`DEFAULT_REFINE_TOP`], the penetration-aware
    /// score and the part-vote rule; both measured in docs/RESULTS.md: the score brings
    /// penetration down within the chosen part, the rule chooses the task's part more often).
    pub const DEFAULT: Self = Self {
        iters: DEFAULT_REFINE_ITERS,
        top: DEFAULT_REFINE_TOP,
        score: Score::PenetrationAware,
        part: PartRule::Votes,
        close: false,
    };

    /// Whether the stage runs (or the candidates are measured for a penetration-aware score).
    pub fn active(&self) -> bool {
        self.iters > 0 || self.score == Score::PenetrationAware
    }
}

impl Default for RefineOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// One grasp request. Points in metres; bit n of `part_mask[i]` says point i belongs to part n
/// (`part_labels[n]`).
#[derive(Debug, Clone, Copy)]
pub struct Request<'a> {
    /// Seed of every random choice (resampling, noise, description variant).
    pub seed: u64,
    /// Samples per part (K).
    pub samples_per_part: usize,
    /// λ of the consistency measure (m).
    pub lambda: f32,
    /// Parts with fewer points are skipped and reported.
    pub min_part_points: usize,
    /// Object category (lower-case, as in the bank).
    pub category: &'a str,
    /// Task (lower-case).
    pub task: &'a str,
    /// Part labels in part-index order (≤ 16).
    pub part_labels: &'a [&'a str],
    /// Points.
    pub points: &'a [[f32; 3]],
    /// Part mask per point.
    pub part_mask: &'a [u16],
    /// Refinement and selection score ([`RefineOptions::OFF`] for the paper's pipeline).
    pub refine: RefineOptions,
    /// Sampler and its number of steps ([`SamplerOptions::PAPER`] for the paper's pipeline;
    /// docs/MODEL.md, "Samplers").
    pub sampler: SamplerOptions,
}

/// What happened to one part.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PartStatus {
    /// Encoded and sampled; `points` points.
    Used {
        /// Points of the part in the request.
        points: u32,
    },
    /// Skipped: fewer than `min_part_points`.
    TooFewPoints {
        /// Points of the part in the request.
        points: u32,
    },
    /// Skipped: the bank has no description of this part label for the category.
    UnknownLabel,
}

/// Whether the part the task calls for is in the request (docs/ENGINE.md, "Task part"). The
/// bank names each task's target part(s) (`crate::bank::Bank::task_targets`); the engine looks
/// for them among the request's part labels and counts their points. On a single-view cloud a
/// target part that faces away from the camera has few or no points: it cannot be encoded, the
/// grasp is then on another part, and the response says so here and in
/// [`warning::TASK_PART_MISSING`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TaskPart {
    /// The bank names no target part for this category and task (a bank without `targets`):
    /// nothing was checked.
    #[default]
    Unchecked,
    /// The target part is listed as `part_labels[part]` with at least `min_part_points`
    /// points: it was encoded and sampled, so the answer can be on it.
    Visible {
        /// Index in `part_labels`.
        part: u16,
        /// Points of the part in the request.
        points: u32,
    },
    /// The target part is listed as `part_labels[part]` but has fewer than `min_part_points`
    /// points (0 included): not seen well enough to be grasped; the answer is on another part.
    TooFewPoints {
        /// Index in `part_labels`.
        part: u16,
        /// Points of the part in the request.
        points: u32,
    },
    /// No listed part label is a target part of the task.
    NotListed,
}

impl TaskPart {
    /// Whether the answer can be on the task's part: `false` for [`TaskPart::TooFewPoints`]
    /// and [`TaskPart::NotListed`] (those set [`warning::TASK_PART_MISSING`]).
    pub fn present(&self) -> bool {
        matches!(self, Self::Visible { .. } | Self::Unchecked)
    }

    /// Short snake-case name (for JSON and logs): `unchecked`, `visible`, `too_few_points`,
    /// `not_listed`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Unchecked => "unchecked",
            Self::Visible { .. } => "visible",
            Self::TooFewPoints { .. } => "too_few_points",
            Self::NotListed => "not_listed",
        }
    }

    /// The part index in `part_labels`, when the target is listed.
    pub fn part(&self) -> Option<u16> {
        match self {
            Self::Visible { part, .. } | Self::TooFewPoints { part, .. } => Some(*part),
            Self::Unchecked | Self::NotListed => None,
        }
    }

    /// Points of the target part in the request (0 when not listed or unchecked).
    pub fn points(&self) -> u32 {
        match self {
            Self::Visible { points, .. } | Self::TooFewPoints { points, .. } => *points,
            Self::Unchecked | Self::NotListed => 0,
        }
    }

    /// The status of a request: among the listed parts whose label is one of `targets`, the
    /// best seen one (enough points first, then the most points, then the lowest index).
    /// `points(n)` gives part n's point count.
    pub fn of(
        targets: &[String],
        part_labels: &[&str],
        min_part_points: usize,
        points: impl Fn(usize) -> u32,
    ) -> Self {
        if targets.is_empty() {
            return Self::Unchecked;
        }
        let mut best = Self::NotListed;
        for (n, l) in part_labels.iter().enumerate() {
            if !targets.iter().any(|t| t == l) {
                continue;
            }
            let (part, pts) = (n as u16, points(n));
            let this = if pts as usize >= min_part_points {
                Self::Visible { part, points: pts }
            } else {
                Self::TooFewPoints { part, points: pts }
            };
            let rank = |t: &Self| match t {
                Self::Visible { points, .. } => (2, *points),
                Self::TooFewPoints { points, .. } => (1, *points),
                _ => (0, 0),
            };
            if rank(&this) > rank(&best) {
                best = this;
            }
        }
        best
    }
}

/// One candidate grasp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// Part index n.
    pub part: u16,
    /// Sample index k.
    pub sample: u16,
    /// Geometric consistency E in [0, 1].
    pub e: f32,
    /// Denormalised grasp (θ 48 | β 10 | τ 3); the refined grasp when `refined > 0`.
    pub grasp: [f32; 61],
    /// Refinement steps taken on this candidate (iterations whose step lowered the cost; 0: its
    /// grasp is the sampled one, also when refinement took the hand off its part and the sampled
    /// grasp was kept, docs/ENGINE.md, "Refinement").
    pub refined: u8,
    /// Deepest object point behind this hand's surface (m; the engine's estimate, docs/ENGINE.md,
    /// "Refinement"), or −1 when the candidate was not measured (refinement off, or not in the
    /// refined top).
    pub penetration: f32,
    /// Distance from the hand surface to the nearest point of the candidate's part (m; 0 when
    /// touching within 2 mm or holding a part point inside), or −1 when not measured.
    pub contact: f32,
}

/// Wall time of each stage of the last request, in microseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Timings {
    /// Validation and bank lookups.
    pub validate_us: u32,
    /// Part split and resampling.
    pub resample_us: u32,
    /// Point encoders.
    pub encode_us: u32,
    /// Text cross-attention, context and attn2 keys/values.
    pub context_us: u32,
    /// Denoising loop.
    pub denoise_us: u32,
    /// Hand model and consistency of every candidate.
    pub select_us: u32,
    /// Refinement of the top candidates, their measures and the selection.
    pub refine_us: u32,
    /// Whole request.
    pub total_us: u32,
}

impl Timings {
    /// The timings of a request from the instants its stages ended at: start, validation,
    /// resampling, encoders, context, denoising, hand and consistency, refinement and selection.
    pub fn between(t: [std::time::Instant; 8]) -> Self {
        let us =
            |a: usize, b: usize| t[b].duration_since(t[a]).as_micros().min(u32::MAX as u128) as u32;
        Self {
            validate_us: us(0, 1),
            resample_us: us(1, 2),
            encode_us: us(2, 3),
            context_us: us(3, 4),
            denoise_us: us(4, 5),
            select_us: us(5, 6),
            refine_us: us(6, 7),
            total_us: us(0, 7),
        }
    }
}

/// The answer, refilled in place by [`crate::engine::Engine::infer`].
#[derive(Debug, Clone)]
pub struct Response {
    /// Index of the selected candidate in `candidates`.
    pub best: usize,
    /// Every candidate, ordered by (part, sample).
    pub candidates: Vec<Candidate>,
    /// The selected grasp's 21 joints (m).
    pub best_joints: [[f32; 3]; 21],
    /// The selected grasp's hand vertices (m).
    pub best_vertices: Vec<[f32; 3]>,
    /// Status of every listed part.
    pub parts: heapless::Vec<PartStatus, MAX_PARTS>,
    /// Stage timings.
    pub timings: Timings,
    /// The description variant used.
    pub variant: usize,
    /// Plausibility flags of the last request: a bitset of [`warning`] constants, cleared at
    /// the start of every request and set only when it succeeds. Warnings never change the
    /// status or any other field: a grasp is still returned (`docs/ENGINE.md`, "Plausibility
    /// warnings").
    pub warnings: u32,
    /// The sampler that ran: the request's, with `steps` resolved (the model's T for a
    /// request's 0).
    pub sampler: SamplerOptions,
    /// Whether the task's part is in the request with enough points to be grasped
    /// (docs/ENGINE.md, "Task part"). Set with the part split, so like the other fields it is
    /// meaningful only when the request succeeds.
    pub task_part: TaskPart,
}

impl Response {
    /// Empty the per-request lists and flags (capacity is kept).
    pub(crate) fn clear(&mut self) {
        self.candidates.clear();
        self.best_vertices.clear();
        self.parts.clear();
        self.warnings = 0;
        self.sampler = SamplerOptions::PAPER;
        self.task_part = TaskPart::Unchecked;
    }

    /// An empty response with room for `max_candidates` candidates and `n_verts` vertices.
    pub fn with_capacity(max_candidates: usize, n_verts: usize) -> Self {
        Self {
            best: 0,
            candidates: Vec::with_capacity(max_candidates),
            best_joints: [[0.0; 3]; 21],
            best_vertices: Vec::with_capacity(n_verts),
            parts: heapless::Vec::new(),
            timings: Timings::default(),
            variant: 0,
            warnings: 0,
            sampler: SamplerOptions::PAPER,
            task_part: TaskPart::Unchecked,
        }
    }

    /// The selected candidate.
    pub fn best_candidate(&self) -> Option<&Candidate> {
        self.candidates.get(self.best)
    }
}

/// Why a request was refused (docs/INPUTS.md). Every variant names the offending field or value;
/// none allocates.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InferError {
    /// No points.
    #[error("the request has no points")]
    NoPoints,
    /// More points than the engine's capacity.
    #[error("point count {count} exceeds the capacity {max}")]
    TooManyPoints {
        /// Points sent.
        count: usize,
        /// Capacity.
        max: usize,
    },
    /// `part_mask` and `points` differ in length.
    #[error("part_mask has {mask} entries for {points} points")]
    MaskLength {
        /// Mask entries.
        mask: usize,
        /// Points.
        points: usize,
    },
    /// A NaN or infinite coordinate.
    #[error("point {index} has a non-finite coordinate")]
    NonFinitePoint {
        /// Point index.
        index: usize,
    },
    /// A coordinate beyond ±[`MAX_COORD`].
    #[error("point {index} has coordinate {value} m, beyond ±{MAX_COORD} m")]
    CoordinateOutOfRange {
        /// Point index.
        index: usize,
        /// The coordinate.
        value: f32,
    },
    /// Mask bits for parts that are not listed.
    #[error("point {index} has part_mask {mask:#06x} with bits beyond the {parts} listed parts")]
    MaskBeyondParts {
        /// Point index.
        index: usize,
        /// The mask.
        mask: u16,
        /// Parts listed.
        parts: usize,
    },
    /// No part labels.
    #[error("the request lists no parts")]
    NoParts,
    /// More parts than the capacity.
    #[error("{count} parts exceed the capacity {max}")]
    TooManyParts {
        /// Parts listed.
        count: usize,
        /// Capacity.
        max: usize,
    },
    /// Samples per part out of range.
    #[error("samples per part {count} is not in 1..={max}")]
    BadSamples {
        /// Samples requested.
        count: usize,
        /// Capacity.
        max: usize,
    },
    /// Too many candidates in total.
    #[error("{parts} usable parts × {samples} samples = {} candidates exceed the capacity {max}", parts * samples)]
    TooManyCandidates {
        /// Usable parts.
        parts: usize,
        /// Samples per part.
        samples: usize,
        /// Capacity.
        max: usize,
    },
    /// λ not finite, ≤ 0 or above [`MAX_LAMBDA`].
    #[error("lambda {value} must be finite, > 0 and <= {MAX_LAMBDA} m")]
    BadLambda {
        /// λ sent.
        value: f32,
    },
    /// `min_part_points` of 0.
    #[error("min_part_points must be at least 1")]
    BadMinPartPoints,
    /// An empty or over-long label.
    #[error("{field} is empty or longer than {MAX_LABEL} bytes")]
    BadLabel {
        /// Which field (`category`, `task` or `part label N`).
        field: LabelField,
    },
    /// The bank has no such category.
    #[error("unknown category `{}`", crate::escape::escaped(.0))]
    UnknownCategory(Label),
    /// The bank has no such task for the category.
    #[error(
        "unknown task `{}` for category `{}`",
        crate::escape::escaped(task),
        crate::escape::escaped(category)
    )]
    UnknownTask {
        /// Category.
        category: Label,
        /// Task.
        task: Label,
    },
    /// No part is usable (all too small or unknown).
    #[error("no part has a description and at least {min} points")]
    NoUsablePart {
        /// `min_part_points` in force.
        min: usize,
    },
    /// Refinement options out of range.
    #[error("refine iterations {iters} exceed {MAX_REFINE_ITERS}")]
    BadRefine {
        /// Iterations asked for.
        iters: usize,
    },
    /// Sampler options out of range: more steps than the model's schedule, or an η that is
    /// not in 0..=1 (DDIM) or not 0 (DDPM).
    #[error("{0}")]
    BadSampler(crate::diffusion::PlanError),
    /// The denoiser or the refinement produced NaN/inf (a grasp, a hand vertex or a score).
    #[error(
        "the engine produced a non-finite grasp or hand for candidate (part {part}, sample {sample})"
    )]
    NonFiniteOutput {
        /// Part index.
        part: usize,
        /// Sample index.
        sample: usize,
    },
}

impl InferError {
    pub(crate) fn unknown_category(c: &str) -> Self {
        Self::UnknownCategory(label(c))
    }

    pub(crate) fn unknown_task(c: &str, t: &str) -> Self {
        Self::UnknownTask { category: label(c), task: label(t) }
    }
}

/// Request-time plausibility flags (`docs/ENGINE.md`, "Plausibility warnings").
///
/// A request that parses and validates can still be nonsense for the model: an object in the
/// wrong units, or far from where the training objects sit. Such requests are answered as usual
/// (status OK, a grasp) and flagged in [`Response::warnings`], a bitset of the constants below.
/// Computing the flags reads the request's points, the selected hand and (for
/// [`warning::TASK_PART_MISSING`]) the task-part status of the part split; it changes no other output
/// and allocates nothing.
pub mod warning {
    /// The object's axis-aligned bounding-box diagonal is below [`MIN_EXTENT`]: probably a
    /// units error that shrank the cloud (e.g. metres divided by 1000 once more). Hint: check
    /// the units (millimetres/metres). Such a speck can even score E = 1 (the hand engulfs it).
    pub const EXTENT_TOO_SMALL: u32 = 1 << 0;
    /// The object's bounding-box diagonal is above [`MAX_EXTENT`]: probably centimetres (or
    /// millimetres) read as metres.
    pub const EXTENT_TOO_LARGE: u32 = 1 << 1;
    /// The object's axis-aligned bounding-box centre (not the point centroid, which depends on
    /// how densely each part is sampled) is farther than [`MAX_CENTRE_DISTANCE`] from the
    /// origin of the model's frame. The model is not translation invariant and the pipeline
    /// does not centre its input: it was trained only on objects in the frame of
    /// `tools/make_objects.py` (resting on z = 0, the origin on or inside the bounding box), and
    /// places the hand where such objects are. The engine flags rather than re-centres, because
    /// centring would change every numeric result.
    pub const OFF_CENTRE: u32 = 1 << 2;
    /// The selected candidate has E = 0: no candidate's hand touches (within λ) its part.
    pub const NO_CONTACT: u32 = 1 << 3;
    /// The selected hand's vertex centroid is farther than [`MAX_HAND_DISTANCE`] from the
    /// object's bounding box: the hand is not at the object.
    pub const GRASP_FAR: u32 = 1 << 4;
    /// The part the task calls for (the bank's `targets`) is not in the request with at least
    /// `min_part_points` points: listed with too few (e.g. it faces away from the camera) or
    /// not listed at all. The grasp returned is on another part; [`super::Response::task_part`]
    /// says which case. Hint: view the object from another side (docs/ENGINE.md, "Task part").
    pub const TASK_PART_MISSING: u32 = 1 << 5;
    /// Every defined bit.
    pub const ALL: u32 = EXTENT_TOO_SMALL
        | EXTENT_TOO_LARGE
        | OFF_CENTRE
        | NO_CONTACT
        | GRASP_FAR
        | TASK_PART_MISSING;

    /// Smallest plausible bounding-box diagonal (m): 2 cm, below anything a hand grasps
    /// (shipped objects and the test split: 0.115–0.318 m; `docs/ENGINE.md`).
    pub const MIN_EXTENT: f32 = 0.02;
    /// Largest plausible bounding-box diagonal (m): 1 m, beyond any single-hand object
    /// (the training generator's objects: at most ≈ 0.35 m by construction).
    pub const MAX_EXTENT: f32 = 1.0;
    /// Largest plausible distance of the bounding-box centre from the origin (m): 0.2. The
    /// training generator's objects reach at most ≈ 0.155 (the tallest trigger sprayer); the
    /// margin admits somewhat taller objects standing on z = 0.
    pub const MAX_CENTRE_DISTANCE: f32 = 0.2;
    /// Largest plausible distance of the selected hand's vertex centroid from the object's
    /// bounding box (m; 0 inside the box): 0.1, about the open hand's reach from its vertex
    /// centroid (0.107 for the shipped hand's template); the six-category model's grasps of its
    /// shipped and test-split objects stay within 0.035 (docs/ENGINE.md, "Plausibility warnings").
    pub const MAX_HAND_DISTANCE: f32 = 0.1;

    /// (bit, name, description), in bit order.
    const TABLE: [(u32, &str, &str); 6] = [
        (
            EXTENT_TOO_SMALL,
            "extent_too_small",
            "object bounding-box diagonal below 2 cm: units? (millimetres/metres)",
        ),
        (
            EXTENT_TOO_LARGE,
            "extent_too_large",
            "object bounding-box diagonal above 1 m: centimetres read as metres?",
        ),
        (
            OFF_CENTRE,
            "off_centre",
            "object bounding-box centre more than 0.2 m from the model frame's origin: \
             send the object in the training frame (resting on z = 0 around the origin); \
             the model does not follow a shifted object",
        ),
        (NO_CONTACT, "no_contact", "best E = 0: no candidate hand touches its part"),
        (
            GRASP_FAR,
            "grasp_far",
            "selected hand's vertex centroid more than 0.1 m from the object's bounding box",
        ),
        (
            TASK_PART_MISSING,
            "task_part_missing",
            "the part the task calls for is not in the request with min_part_points points \
             (not seen or not listed): the grasp is on another part; view the object from \
             another side",
        ),
    ];

    /// Short snake-case names of the set bits, in bit order (for JSON); unknown bits are
    /// skipped. Allocation-free.
    pub fn names(bits: u32) -> impl Iterator<Item = &'static str> {
        TABLE.iter().filter(move |t| bits & t.0 != 0).map(|t| t.1)
    }

    /// Human-readable text of the set bits, in bit order (for logs); unknown bits are skipped.
    /// Allocation-free.
    pub fn describe(bits: u32) -> impl Iterator<Item = &'static str> {
        TABLE.iter().filter(move |t| bits & t.0 != 0).map(|t| t.2)
    }

    /// An axis-aligned bounding box (m).
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct Bounds {
        /// Per-axis minimum.
        pub lo: [f32; 3],
        /// Per-axis maximum.
        pub hi: [f32; 3],
    }

    impl Bounds {
        /// The bounding box of `points`; `None` when there are none.
        pub fn of(points: &[[f32; 3]]) -> Option<Self> {
            let first = *points.first()?;
            let mut b = Self { lo: first, hi: first };
            for p in points {
                for a in 0..3 {
                    b.lo[a] = b.lo[a].min(p[a]);
                    b.hi[a] = b.hi[a].max(p[a]);
                }
            }
            Some(b)
        }

        /// Length of the diagonal (m).
        pub fn diagonal(&self) -> f32 {
            let d = |a: usize| (self.hi[a] - self.lo[a]) as f64;
            (d(0) * d(0) + d(1) * d(1) + d(2) * d(2)).sqrt() as f32
        }

        /// The box centre (m).
        pub fn centre(&self) -> [f32; 3] {
            [0, 1, 2].map(|a| ((self.lo[a] as f64 + self.hi[a] as f64) * 0.5) as f32)
        }

        /// Euclidean distance of `p` from the box (m; 0 inside or on it).
        pub fn distance_to(&self, p: [f32; 3]) -> f32 {
            let mut s = 0f64;
            for a in 0..3 {
                let d = (self.lo[a] - p[a]).max(p[a] - self.hi[a]).max(0.0) as f64;
                s += d * d;
            }
            s.sqrt() as f32
        }
    }

    /// Euclidean norm of `p` (m).
    pub fn norm(p: [f32; 3]) -> f32 {
        let [x, y, z] = p.map(f64::from);
        (x * x + y * y + z * z).sqrt() as f32
    }

    /// The centroid of `points` (m; the origin when there are none).
    pub fn centroid(points: &[[f32; 3]]) -> [f32; 3] {
        let mut s = [0f64; 3];
        for p in points {
            for a in 0..3 {
                s[a] += p[a] as f64;
            }
        }
        let n = points.len().max(1) as f64;
        s.map(|v| (v / n) as f32)
    }

    /// The object bits ([`EXTENT_TOO_SMALL`], [`EXTENT_TOO_LARGE`], [`OFF_CENTRE`]) of a
    /// bounding box.
    pub fn object_bits(b: &Bounds) -> u32 {
        let diag = b.diagonal();
        let mut bits = 0;
        if diag < MIN_EXTENT {
            bits |= EXTENT_TOO_SMALL;
        }
        if diag > MAX_EXTENT {
            bits |= EXTENT_TOO_LARGE;
        }
        if norm(b.centre()) > MAX_CENTRE_DISTANCE {
            bits |= OFF_CENTRE;
        }
        bits
    }

    /// The grasp bits ([`NO_CONTACT`], [`GRASP_FAR`]) of the selected candidate's E and hand
    /// vertices, against the object's bounding box.
    pub fn grasp_bits(b: &Bounds, best_e: f32, hand_vertices: &[[f32; 3]]) -> u32 {
        let mut bits = 0;
        if best_e <= 0.0 {
            bits |= NO_CONTACT;
        }
        if b.distance_to(centroid(hand_vertices)) > MAX_HAND_DISTANCE {
            bits |= GRASP_FAR;
        }
        bits
    }
}
