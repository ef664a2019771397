//! Between the shared-memory layouts and the engine's types, without copying the point cloud
//! and without allocating: strings are checked in place, errors are formatted into fixed arrays.

use std::fmt::Write as _;

use super::types::*;
use crate::engine::request::{DEFAULT_LAMBDA, DEFAULT_MIN_PART_POINTS};
use crate::engine::{InferError, PartStatus, Request, Response};

/// A `fmt::Write` into a fixed byte array (text cut at the end, always NUL-terminated).
pub struct FixedText<'a> {
    buf: &'a mut [u8],
    len: usize,
}

impl<'a> FixedText<'a> {
    /// Start writing at the beginning of `buf` (cleared).
    pub fn new(buf: &'a mut [u8]) -> Self {
        buf.fill(0);
        Self { buf, len: 0 }
    }
}

impl std::fmt::Write for FixedText<'_> {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        let room = self.buf.len().saturating_sub(1 + self.len);
        let mut n = s.len().min(room);
        while !s.is_char_boundary(n) {
            n -= 1;
        }
        self.buf[self.len..self.len + n].copy_from_slice(&s.as_bytes()[..n]);
        self.len += n;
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
    let refuse =
        |status, field, reason| Err(Refusal { status, field: RequestField::Named(field), reason });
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
        })
    }
    let category = text(&r.category, RequestField::Named("category"))?;
    let task = text(&r.task, RequestField::Named("task"))?;
    let mut labels = [""; MAX_PARTS];
    for (i, l) in labels.iter_mut().enumerate().take(nparts) {
        *l = text(&r.part_labels[i], RequestField::PartLabel(i))?;
    }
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
        refine: crate::engine::RefineOptions::OFF,
    };
    Ok(f(&req))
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
        BadLambda { .. } | BadMinPartPoints | BadRefine { .. } => Status::BadParameter,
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
    out.reserved = 0;
    write_str(&mut out.model_id, model_id);
    out.error.fill(0);
    out.status = Status::Ok.code();
    out.n_candidates = 0;
    out.n_parts = 0;
    out.part_status = [part_status::UNLISTED; MAX_PARTS];
    out.part_points = [0; MAX_PARTS];
    out.timings_us = [0; 8];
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
    let _ = write!(FixedText::new(&mut out.error), "{} {}", r.field, r.reason);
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

/// Record a successful engine response.
pub fn succeed(out: &mut GraspResponse, resp: &Response) {
    out.status = Status::Ok.code();
    parts(out, resp);
    let n = resp.candidates.len().min(MAX_CANDIDATES);
    out.n_candidates = n as u32;
    for (o, c) in out.candidates.iter_mut().zip(&resp.candidates[..n]) {
        *o = CandidateEntry { part: c.part, sample: c.sample, e: c.e, grasp: c.grasp };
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
    out.timings_us[..7].copy_from_slice(&[
        t.validate_us,
        t.resample_us,
        t.encode_us,
        t.context_us,
        t.denoise_us,
        t.select_us,
        t.total_us,
    ]);
}
