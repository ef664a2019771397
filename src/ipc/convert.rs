//! Between the shared-memory layouts and the engine's types, without copying the point cloud
//! and without allocating: strings are checked in place, errors are formatted into fixed arrays.

use std::fmt::Write as _;

use super::types::*;
use crate::engine::request::{DEFAULT_LAMBDA, DEFAULT_MIN_PART_POINTS, MAX_REFINE_ITERS};
use crate::engine::{InferError, PartStatus, RefineOptions, Request, Response, SamplerOptions};

/// A `fmt::Write` into a fixed byte array (text cut at the end, always NUL-terminated).
pub struct FixedText<'a> {
    buf: &'a mut [u8],
    len: usize,
    /// A piece did not fit: nothing more is written (a later short piece would make a cut text
    /// look whole).
    full: bool,
}

impl<'a> FixedText<'a> {
    /// Start writing at the beginning of `buf` (cleared).
    pub fn new(buf: &'a mut [u8]) -> Self {
        buf.fill(0);
        Self { buf, len: 0, full: false }
    }
}

impl FixedText<'_> {
    /// Append `s` whole if it fits; false (nothing written) if not.
    fn push(&mut self, s: &str) -> bool {
        let room = self.buf.len().saturating_sub(1 + self.len);
        if self.full || s.len() > room {
            self.full = true;
            return false;
        }
        self.buf[self.len..self.len + s.len()].copy_from_slice(s.as_bytes());
        self.len += s.len();
        true
    }
}

/// Text is escaped on its way in (`crate::escape`): a control character, a newline or ESC in a
/// request's category (or anything else an error quotes) never reaches a status text, the
/// heartbeat or a log line as itself. Cut at the end, at a character's boundary.
impl std::fmt::Write for FixedText<'_> {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        for c in s.chars() {
            let mut tmp = [0u8; 4];
            let fits = if crate::escape::needs_escape(c) {
                let mut esc = heapless::String::<12>::new();
                let _ = write!(esc, "{}", crate::escape::escaped_max(c.encode_utf8(&mut tmp), 1));
                self.push(&esc)
            } else {
                self.push(c.encode_utf8(&mut tmp))
            };
            if !fits {
                break;
            }
        }
        Ok(())
    }
}

/// A request refused before the engine saw it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Refusal {
    /// Status code to answer with.
    pub status: Status,
    /// Which field (for the error text).
    pub field: RequestField,
    /// What is wrong with it.
    pub reason: &'static str,
    /// The bound the value broke, when the reason names one (written after the reason:
    /// "refine_iters exceeds 64").
    pub limit: Option<usize>,
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} {}", self.field, self.reason)?;
        match self.limit {
            Some(l) => write!(f, " {l}"),
            None => Ok(()),
        }
    }
}

/// A field of [`GraspRequest`], as named in refusals.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RequestField {
    /// A scalar or string field, by its layout name (`n_points`, `category`, …).
    Named(&'static str),
    /// `part_labels[n]`.
    PartLabel(usize),
}

impl std::fmt::Display for RequestField {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Named(name) => f.write_str(name),
            Self::PartLabel(n) => write!(f, "part_labels[{n}]"),
        }
    }
}

/// Check the layout-level fields of `r` and call `f` with an engine request borrowing it.
pub fn with_request<R>(r: &GraspRequest, f: impl FnOnce(&Request<'_>) -> R) -> Result<R, Refusal> {
    let refuse = |status, field, reason| {
        Err(Refusal { status, field: RequestField::Named(field), reason, limit: None })
    };
    if r.schema_version != SCHEMA_VERSION {
        return refuse(
            Status::SchemaMismatch,
            "schema_version",
            "differs from the daemon's schema version",
        );
    }
    let np = r.n_points as usize;
    if np > MAX_POINTS {
        return refuse(Status::BadPoints, "n_points", "exceeds the layout's capacity");
    }
    let nparts = r.n_parts as usize;
    if nparts > MAX_PARTS {
        return refuse(Status::BadCounts, "n_parts", "exceeds 16");
    }
    fn text(b: &[u8], field: RequestField) -> Result<&str, Refusal> {
        read_str(b).map_err(|e| Refusal {
            status: Status::BadField,
            field,
            reason: match e {
                StrError::Unterminated => "is not NUL-terminated",
                StrError::NotUtf8 => "is not UTF-8",
            },
            limit: None,
        })
    }
    let category = text(&r.category, RequestField::Named("category"))?;
    let task = text(&r.task, RequestField::Named("task"))?;
    let mut labels = [""; MAX_PARTS];
    for (i, l) in labels.iter_mut().enumerate().take(nparts) {
        *l = text(&r.part_labels[i], RequestField::PartLabel(i))?;
    }
    let refine = refine_options(r)?;
    let req = Request {
        seed: r.seed,
        samples_per_part: r.samples_per_part as usize,
        lambda: if r.lambda == 0.0 { DEFAULT_LAMBDA } else { r.lambda },
        min_part_points: if r.min_part_points == 0 {
            DEFAULT_MIN_PART_POINTS
        } else {
            r.min_part_points as usize
        },
        category,
        task,
        part_labels: &labels[..nparts],
        points: &r.points[..np],
        part_mask: &r.part_mask[..np],
        refine,
        sampler: sampler_options(r)?,
    };
    Ok(f(&req))
}

/// The sampler `r` asks for (docs/IPC.md, "Sampler options"): an unknown `sampler` code is
/// refused here with [`Status::BadParameter`]; the steps and η are checked by the engine
/// against the model's schedule ([`InferError::BadSampler`], the same status).
pub fn sampler_options(r: &GraspRequest) -> Result<SamplerOptions, Refusal> {
    let Some(kind) = sampler_of_code(r.sampler) else {
        return Err(Refusal {
            status: Status::BadParameter,
            field: RequestField::Named("sampler"),
            reason: "is not 0 (ddpm) or 1 (ddim)",
            limit: None,
        });
    };
    Ok(SamplerOptions { kind, steps: r.steps as usize, eta: r.eta })
}

/// The refinement options `r` asks for: its `refine` mode and the fields that mode governs
/// (docs/IPC.md, "Refinement options"). Refused with [`Status::BadParameter`], naming the
/// field: an unknown mode, an unknown score or part rule, more than [`MAX_REFINE_ITERS`]
/// iterations, or an option field set (non-zero) while the mode is "default" or "off", where it
/// would be ignored.
pub fn refine_options(r: &GraspRequest) -> Result<RefineOptions, Refusal> {
    let bad = |field, reason, limit| {
        Err(Refusal {
            status: Status::BadParameter,
            field: RequestField::Named(field),
            reason,
            limit,
        })
    };
    let fixed = match r.refine {
        refine_mode::DEFAULT => RefineOptions::DEFAULT,
        refine_mode::OFF => RefineOptions::OFF,
        refine_mode::EXPLICIT => {
            let Some(score) = score_of_code(r.score) else {
                return bad("score", "is not 0 (consistency) or 1 (penetration-aware)", None);
            };
            let Some(part) = part_rule_of_code(r.part_rule) else {
                return bad("part_rule", "is not 0 (max E) or 1 (votes)", None);
            };
            let iters = r.refine_iters as usize;
            if iters > MAX_REFINE_ITERS {
                return bad("refine_iters", "exceeds", Some(MAX_REFINE_ITERS));
            }
            let top = r.refine_top as usize;
            return Ok(RefineOptions { iters, top, score, part, close: false });
        }
        _ => return bad("refine", "is not 0 (default), 1 (off) or 2 (explicit options)", None),
    };
    let unused = "must be 0 unless refine is 2 (explicit options)";
    for (field, value) in [
        ("refine_iters", r.refine_iters),
        ("refine_top", r.refine_top),
        ("score", r.score.into()),
        ("part_rule", r.part_rule.into()),
    ] {
        if value != 0 {
            return bad(field, unused, None);
        }
    }
    Ok(fixed)
}

/// The status code of an engine error.
pub fn status_of(e: &InferError) -> Status {
    use InferError::*;
    match e {
        NoPoints
        | TooManyPoints { .. }
        | MaskLength { .. }
        | NonFinitePoint { .. }
        | CoordinateOutOfRange { .. }
        | MaskBeyondParts { .. } => Status::BadPoints,
        NoParts | TooManyParts { .. } | BadSamples { .. } | TooManyCandidates { .. } => {
            Status::BadCounts
        }
        BadLambda { .. } | BadMinPartPoints | BadRefine { .. } | BadSampler(_) => {
            Status::BadParameter
        }
        BadLabel { .. } => Status::BadField,
        UnknownCategory(_) | UnknownTask { .. } | NoUsablePart { .. } => Status::UnknownLabel,
        NonFiniteOutput { .. } => Status::NonFiniteOutput,
    }
}

/// Fill the header fields every response carries (the request's identity, echoed) and clear
/// the result fields.
pub fn begin(out: &mut GraspResponse, client_id: u64, request_id: u64, model_id: &str) {
    out.schema_version = SCHEMA_VERSION;
    out.client_id = client_id;
    out.request_id = request_id;
    out.daemon_seq = 0;
    out.queue_position = 0;
    out.queue_us = 0;
    out.warnings = 0;
    out.refine_iters = 0;
    out.refine_top = 0;
    out.score = 0;
    out.sampler = 0;
    out.steps = 0;
    out.task_part_status = task_part::UNCHECKED;
    out.task_part = task_part::NONE;
    out.part_rule = 0;
    out.reserved = [0; 1];
    out.task_part_points = 0;
    write_str(&mut out.model_id, model_id);
    out.error.fill(0);
    out.status = Status::Ok.code();
    out.n_candidates = 0;
    out.n_parts = 0;
    out.part_status = [part_status::UNLISTED; MAX_PARTS];
    out.part_points = [0; MAX_PARTS];
    out.timings_us = [0; timing::COUNT];
}

/// Record that the request was not taken in because the daemon's queue holds `capacity`
/// requests already.
pub fn busy(out: &mut GraspResponse, capacity: usize) {
    out.status = Status::Busy.code();
    let _ = write!(
        FixedText::new(&mut out.error),
        "the daemon's queue is full ({capacity} requests waiting); ask again later"
    );
}

/// Record that the request's deadline had passed when its turn came (nothing computed).
pub fn expired(out: &mut GraspResponse) {
    out.status = Status::Expired.code();
    let _ = write!(
        FixedText::new(&mut out.error),
        "the request's deadline passed before its turn; nothing was computed"
    );
}

/// Record that the work queued ahead (`ahead_us`, this request's included) cannot end within
/// the `left_us` its deadline leaves: refused at arrival, nothing computed.
pub fn busy_deadline(out: &mut GraspResponse, ahead_us: u64, left_us: u64) {
    out.status = Status::Busy.code();
    let _ = write!(
        FixedText::new(&mut out.error),
        "the deadline cannot be met: about {} ms of work queued, {} ms left",
        ahead_us / 1000,
        left_us / 1000
    );
}

/// Record a request whose work panicked: the daemon caught it and keeps serving.
pub fn internal(out: &mut GraspResponse) {
    out.status = Status::Internal.code();
    let _ = write!(
        FixedText::new(&mut out.error),
        "internal error while answering; see the daemon's log"
    );
}

/// Record a refusal.
pub fn refuse(out: &mut GraspResponse, r: &Refusal) {
    out.status = r.status.code();
    let _ = write!(FixedText::new(&mut out.error), "{r}");
}

/// Record an engine error; the parts already classified are reported too.
pub fn fail(out: &mut GraspResponse, e: &InferError, resp: &Response) {
    out.status = status_of(e).code();
    let _ = write!(FixedText::new(&mut out.error), "{e}");
    parts(out, resp);
}

fn parts(out: &mut GraspResponse, resp: &Response) {
    out.n_parts = resp.parts.len() as u32;
    for (i, p) in resp.parts.iter().enumerate() {
        let (code, n) = match p {
            PartStatus::Used { points } => (part_status::USED, *points),
            PartStatus::TooFewPoints { points } => (part_status::TOO_FEW_POINTS, *points),
            PartStatus::UnknownLabel => (part_status::UNKNOWN_LABEL, 0),
        };
        out.part_status[i] = code;
        out.part_points[i] = n;
    }
}

/// Record a successful engine response to a request that ran with the refinement options
/// `refine` (echoed in the response: what the daemon's defaults resolved to).
pub fn succeed(out: &mut GraspResponse, refine: &RefineOptions, resp: &Response) {
    out.status = Status::Ok.code();
    parts(out, resp);
    out.refine_iters = u16::try_from(refine.iters).unwrap_or(u16::MAX);
    out.refine_top = u16::try_from(refine.top).unwrap_or(u16::MAX);
    out.score = score_code(refine.score);
    out.part_rule = part_rule_code(refine.part);
    out.sampler = sampler_code(resp.sampler.kind);
    out.steps = u16::try_from(resp.sampler.steps).unwrap_or(u16::MAX);
    out.task_part_status = task_part_code(&resp.task_part);
    out.task_part = resp.task_part.part().map_or(task_part::NONE, |p| p as u8);
    out.task_part_points = resp.task_part.points();
    let n = resp.candidates.len().min(MAX_CANDIDATES);
    out.n_candidates = n as u32;
    for (o, c) in out.candidates.iter_mut().zip(&resp.candidates[..n]) {
        *o = CandidateEntry {
            part: c.part,
            sample: c.sample,
            e: c.e,
            grasp: c.grasp,
            refined: c.refined.into(),
            penetration: c.penetration,
            contact: c.contact,
        };
    }
    if let Some(b) = resp.best_candidate() {
        out.best_part = b.part as u32;
        out.best_sample = b.sample as u32;
        out.best_e = b.e;
        out.best_grasp = b.grasp;
    }
    out.variant = resp.variant as u32;
    out.warnings = resp.warnings;
    out.best_joints = resp.best_joints;
    let nv = resp.best_vertices.len().min(N_VERTS);
    out.best_vertices[..nv].copy_from_slice(&resp.best_vertices[..nv]);
    let t = &resp.timings;
    out.timings_us[timing::VALIDATE] = t.validate_us;
    out.timings_us[timing::RESAMPLE] = t.resample_us;
    out.timings_us[timing::ENCODE] = t.encode_us;
    out.timings_us[timing::CONTEXT] = t.context_us;
    out.timings_us[timing::DENOISE] = t.denoise_us;
    out.timings_us[timing::SELECT] = t.select_us;
    out.timings_us[timing::REFINE] = t.refine_us;
    out.timings_us[timing::ENGINE_TOTAL] = t.total_us;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::{Candidate, Score, Timings};

    /// A layout on the heap, all zero bytes.
    fn zeroed<T: iceoryx2::prelude::ZeroCopySend>() -> Box<T> {
        // SAFETY: the IPC layouts are integers, floats and arrays of them: all-zero bytes are
        // a valid value of each.
        unsafe { Box::<T>::new_zeroed().assume_init() }
    }

    /// A request that passes the layout checks (no points, no parts: the engine refuses it,
    /// the conversion does not).
    fn request() -> Box<GraspRequest> {
        let mut r = zeroed::<GraspRequest>();
        r.schema_version = SCHEMA_VERSION;
        r
    }

    /// The engine request's refinement options, or the refusal's status and text.
    fn received(r: &GraspRequest) -> Result<RefineOptions, (Status, String)> {
        with_request(r, |q| q.refine).map_err(|e| (e.status, e.to_string()))
    }

    #[test]
    fn a_cut_text_stays_cut() {
        let mut b = [0u8; 16];
        let mut t = FixedText::new(&mut b);
        let _ = write!(t, "{}", "a".repeat(20));
        let _ = write!(t, "`");
        assert_eq!(read_str(&b), Ok("aaaaaaaaaaaaaaa"), "nothing after the cut");
        let mut t = FixedText::new(&mut b);
        let _ = write!(t, "x\n`");
        assert_eq!(read_str(&b), Ok("x\\n`"), "escaped on the way in");
    }

    #[test]
    fn the_engine_receives_the_refinement_options_the_client_sent() {
        use crate::engine::PartRule::{MaxE, Votes};
        let mut r = request();
        assert_eq!(received(&r), Ok(RefineOptions::DEFAULT)); // all zeros: the defaults
        r.set_refine_off();
        assert_eq!(received(&r), Ok(RefineOptions::OFF));
        r.set_refine_default();
        assert_eq!(received(&r), Ok(RefineOptions::DEFAULT));
        for o in [
            RefineOptions::OFF,
            RefineOptions::DEFAULT,
            RefineOptions { iters: 0, top: 0, score: Score::PenetrationAware, part: MaxE, close: false },
            RefineOptions {
                iters: MAX_REFINE_ITERS,
                top: 1,
                score: Score::Consistency,
                part: Votes,
                close: false,
            },
            RefineOptions { iters: 3, top: 64, score: Score::PenetrationAware, part: MaxE, close: false },
            RefineOptions { iters: 0, top: 0, score: Score::Consistency, part: Votes, close: false },
        ] {
            r.set_refine(o);
            assert_eq!(r.refine, refine_mode::EXPLICIT);
            assert_eq!(received(&r), Ok(o));
        }
    }

    #[test]
    fn the_engine_receives_the_sampler_the_client_sent() {
        use crate::engine::SamplerKind;
        let mut r = request();
        let got = |r: &GraspRequest| with_request(r, |q| q.sampler).map_err(|e| e.to_string());
        assert_eq!(got(&r), Ok(SamplerOptions::PAPER)); // all zeros: the paper's sampler
        for o in [
            SamplerOptions { kind: SamplerKind::Ddim, steps: 10, eta: 0.0 },
            SamplerOptions { kind: SamplerKind::Ddim, steps: 5, eta: 0.5 },
            SamplerOptions { kind: SamplerKind::Ddpm, steps: 20, eta: 0.0 },
        ] {
            r.set_sampler(o);
            assert_eq!(got(&r), Ok(o));
        }
        r.sampler = 2;
        let e = got(&r).unwrap_err();
        assert!(e.starts_with("sampler is not 0 (ddpm) or 1 (ddim)"), "{e}");
    }

    #[test]
    fn invalid_refinement_options_are_refused_naming_the_field() {
        const OVER: u16 = MAX_REFINE_ITERS as u16 + 1;
        let over = format!("refine_iters exceeds {MAX_REFINE_ITERS}");
        type Edit = fn(&mut GraspRequest);
        let cases: [(Edit, &str); 9] = [
            (|r| r.refine = 3, "refine is not 0 (default), 1 (off) or 2"),
            (|r| (r.refine, r.score) = (2, 2), "score is not 0 (consistency) or 1"),
            (|r| (r.refine, r.refine_iters) = (2, OVER), &over),
            (|r| (r.refine, r.refine_iters) = (2, u16::MAX), &over),
            (|r| r.refine_iters = 8, "refine_iters must be 0 unless refine is 2"),
            (|r| (r.refine, r.refine_top) = (1, 4), "refine_top must be 0 unless refine is 2"),
            (|r| r.score = 1, "score must be 0 unless refine is 2"),
            (|r| (r.refine, r.part_rule) = (2, 2), "part_rule is not 0 (max E) or 1 (votes)"),
            (|r| r.part_rule = 1, "part_rule must be 0 unless refine is 2"),
        ];
        for (edit, text) in cases {
            let mut r = request();
            edit(&mut r);
            let (status, got) = received(&r).unwrap_err();
            assert_eq!(status, Status::BadParameter, "{got}");
            assert!(got.starts_with(text), "{got:?} does not start with {text:?}");
        }
    }

    #[test]
    fn a_success_carries_the_options_in_force_the_measures_and_every_timing() {
        use crate::engine::PartRule::Votes;
        let mut resp = Response::with_capacity(2, 0);
        let c = |refined, penetration, contact| Candidate {
            part: 1,
            sample: 0,
            e: 0.5,
            grasp: [0.25; 61],
            refined,
            penetration,
            contact,
        };
        resp.candidates.extend([c(8, 0.003, 0.0), c(0, -1.0, -1.0)]);
        // each stage a distinct value, so that a swapped index shows
        resp.timings = Timings {
            validate_us: 1,
            resample_us: 2,
            encode_us: 3,
            context_us: 4,
            denoise_us: 5,
            select_us: 6,
            refine_us: 7,
            total_us: 8,
        };
        let mut out = zeroed::<GraspResponse>();
        begin(&mut out, 1, 2, "m");
        let refine =
            RefineOptions { iters: 8, top: 1, score: Score::PenetrationAware, part: Votes, close: false };
        succeed(&mut out, &refine, &resp);
        assert_eq!((out.refine_iters, out.refine_top, out.score, out.part_rule), (8, 1, 1, 1));
        assert_eq!(out.refine_in_force(), Some(refine));
        let got: Vec<_> = out.candidates[..2]
            .iter()
            .map(|e| (e.refined, e.penetration, e.contact, e.e, e.grasp[60]))
            .collect();
        assert_eq!(got, [(8, 0.003, 0.0, 0.5, 0.25), (0, -1.0, -1.0, 0.5, 0.25)]);
        assert_eq!(out.timings_us[..timing::DAEMON_TOTAL], [1, 2, 3, 4, 5, 6, 7, 8]);
        assert_eq!(timing::NAMES[timing::REFINE], "refine");
        // a refusal leaves the echo at zero
        begin(&mut out, 1, 3, "m");
        assert_eq!((out.refine_iters, out.refine_top, out.score, out.part_rule), (0, 0, 0, 0));
    }
}
