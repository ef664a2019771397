//! The checks every request passes before any work (docs/INPUTS.md), and the bank lookups
//! they end with. Each check returns the first offending field or value as an [`InferError`].

use super::capacities::Capacities;
use super::request::MAX_REFINE_ITERS;
use super::request::{InferError, LabelField, Request};
use crate::bank::{Bank, Embedding, MissingText};
use crate::limits::{MAX_COORD, MAX_LABEL, MAX_LAMBDA, MAX_PARTS};

/// A request's description embeddings: the category–task description (variant `variant`) and,
/// per listed part, its description (`None` if the bank does not know the label).
pub(super) struct TextInputs<'b> {
    pub category: Embedding<'b>,
    pub variant: usize,
    pub parts: [Option<Embedding<'b>>; MAX_PARTS],
    /// The part labels the task calls for (empty: the bank names none).
    pub targets: &'b [String],
}

/// Check `req` against `caps` and the bounds of [`crate::limits`], then look up its
/// descriptions in `bank`. Counts first, then labels, then every point, then the bank.
pub(super) fn request<'b>(
    caps: &Capacities,
    bank: &'b Bank,
    req: &Request<'_>,
) -> Result<TextInputs<'b>, InferError> {
    counts(caps, req)?;
    labels(req)?;
    points(req)?;
    descriptions(bank, req)
}

/// Point, part and sample counts against the capacities; λ and `min_part_points`.
fn counts(caps: &Capacities, req: &Request<'_>) -> Result<(), InferError> {
    if req.points.is_empty() {
        return Err(InferError::NoPoints);
    }
    if req.points.len() > caps.max_points {
        return Err(InferError::TooManyPoints { count: req.points.len(), max: caps.max_points });
    }
    if req.part_mask.len() != req.points.len() {
        return Err(InferError::MaskLength { mask: req.part_mask.len(), points: req.points.len() });
    }
    let np = req.part_labels.len();
    if np == 0 {
        return Err(InferError::NoParts);
    }
    if np > caps.max_parts {
        return Err(InferError::TooManyParts { count: np, max: caps.max_parts });
    }
    if req.samples_per_part == 0 || req.samples_per_part > caps.max_samples {
        return Err(InferError::BadSamples { count: req.samples_per_part, max: caps.max_samples });
    }
    if !(req.lambda.is_finite() && req.lambda > 0.0 && req.lambda <= MAX_LAMBDA) {
        return Err(InferError::BadLambda { value: req.lambda });
    }
    if req.min_part_points == 0 {
        return Err(InferError::BadMinPartPoints);
    }
    if req.refine.iters > MAX_REFINE_ITERS {
        return Err(InferError::BadRefine { iters: req.refine.iters });
    }
    Ok(())
}

/// Category, task and part labels: non-empty, at most [`MAX_LABEL`] bytes.
fn labels(req: &Request<'_>) -> Result<(), InferError> {
    let ok = |s: &str| !s.is_empty() && s.len() <= MAX_LABEL;
    if !ok(req.category) {
        return Err(InferError::BadLabel { field: LabelField::Category });
    }
    if !ok(req.task) {
        return Err(InferError::BadLabel { field: LabelField::Task });
    }
    match req.part_labels.iter().position(|l| !ok(l)) {
        Some(n) => Err(InferError::BadLabel { field: LabelField::Part(n) }),
        None => Ok(()),
    }
}

/// Every coordinate finite and within ±[`MAX_COORD`]; every mask bit names a listed part.
fn points(req: &Request<'_>) -> Result<(), InferError> {
    let np = req.part_labels.len();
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
    Ok(())
}

/// The category–task description (an unknown category or task is an error) and each part's
/// (an unknown part label is not: that part is reported and skipped). The description variant
/// of each is chosen by the seed (docs/DETERMINISM.md).
fn descriptions<'b>(bank: &'b Bank, req: &Request<'_>) -> Result<TextInputs<'b>, InferError> {
    let (category, variant) =
        bank.task_text(req.category, req.task, req.seed).map_err(|m| match m {
            MissingText::Task => InferError::unknown_task(req.category, req.task),
            MissingText::Category => InferError::unknown_category(req.category),
        })?;
    let mut parts = [None; MAX_PARTS];
    for (n, l) in req.part_labels.iter().enumerate() {
        parts[n] = bank.part_text(req.category, l, req.seed);
    }
    let targets = bank.task_targets(req.category, req.task);
    Ok(TextInputs { category, variant, parts, targets })
}
