//! What an engine is sized for ([`Capacities`], checked before anything is allocated) and why
//! one could not be created ([`EngineError`]). Below the engine's own files, which all read it.

use crate::limits::{MAX_CANDIDATES_CAP, MAX_PARTS, MAX_POINTS_CAP, MAX_SAMPLES_CAP, MAX_THREADS};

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
