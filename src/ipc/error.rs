//! Why the daemon could not start or had to stop ([`ServeError`]) and what a serving session
//! counted ([`ServeStats`]): below the serving loop and its heartbeat, which both use them.

/// Why the daemon could not start (or had to stop).
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// An iceoryx2 call failed.
    #[error("iceoryx2 {what}: {detail}")]
    Ipc {
        /// What was being done.
        what: &'static str,
        /// The library's error.
        detail: String,
    },
    /// An engine capacity exceeds what the response layout carries (answers would be cut).
    #[error("capacity {capacity} = {value} does not fit the IPC layouts (at most {layout}; docs/IPC.md, \"Layouts\")")]
    Layout {
        /// The capacity (`max_candidates`, …).
        capacity: &'static str,
        /// The engine's value.
        value: usize,
        /// What the layout holds.
        layout: usize,
    },
    /// The hand's vertex count differs from the response layout's.
    #[error("the hand has {verts} vertices; the IPC response layout holds exactly {layout}")]
    HandVerts {
        /// The hand's vertices.
        verts: usize,
        /// What the layout holds.
        layout: usize,
    },
    /// The IPC root is missing, not private or not usable ([`super::root`]).
    #[error(transparent)]
    Root(#[from] super::root::RootError),
    /// Another live daemon serves the prefix already.
    #[error(
        "a daemon already serves prefix `{prefix}` (pid {pid}); stop it or choose another --prefix"
    )]
    AlreadyServing {
        /// The prefix.
        prefix: String,
        /// The serving daemon's process.
        pid: u32,
    },
    /// An option is out of range.
    #[error("option {option} = {value} is invalid: {reason}")]
    Option {
        /// The option.
        option: &'static str,
        /// Value given.
        value: usize,
        /// Constraint.
        reason: &'static str,
    },
}

/// Counters of a serving session.
#[derive(Debug, Clone, Copy, Default)]
pub struct ServeStats {
    /// Requests answered (any status, `Busy` included).
    pub served: u64,
    /// Of which with an error status.
    pub errors: u64,
    /// Of which [`Status::Busy`](super::Status::Busy).
    pub busy: u64,
    /// Of which [`Status::Expired`](super::Status::Expired).
    pub expired: u64,
    /// Requests dropped unanswered because their client had gone.
    pub abandoned: u64,
}
