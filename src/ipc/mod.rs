//! Zero-copy IPC with the hand controller over iceoryx2 (docs/IPC.md).
//!
//! Services, under a prefix (default `partdex`): `{prefix}/grasp` (request–response of
//! [`types::GraspRequest`] → [`types::GraspResponse`]), `{prefix}/results` (publish–subscribe
//! copy of every response), `{prefix}/health` (publish–subscribe [`types::Health`] heartbeat),
//! and two event services that carry wake-ups: `{prefix}/grasp/request-event` (client → daemon)
//! and `{prefix}/grasp/response-event` (daemon → clients).

pub mod admin;
pub mod client;
pub mod clock;
mod error;
pub mod root;
pub mod server;
pub mod types;

internal! {
    /// Between the layouts and the engine's types (`with_request`, the status texts).
    mod convert;
    /// The heartbeat thread and the counters the serving loop keeps in it.
    mod heartbeat;
}

pub use client::{Client, ClientError};
pub use root::IpcRoot;
pub use types::{GraspRequest, GraspResponse, Health, Status};

/// Default service prefix.
pub const DEFAULT_PREFIX: &str = "partdex";

/// The five service names under `prefix`.
#[derive(Debug, Clone)]
pub struct ServiceNames {
    /// Request–response.
    pub grasp: String,
    /// Results publish–subscribe.
    pub results: String,
    /// Health publish–subscribe.
    pub health: String,
    /// Client → daemon wake-up.
    pub request_event: String,
    /// Daemon → client wake-up.
    pub response_event: String,
    /// Operator commands (reload), request–response ([`admin`]).
    pub admin: String,
}

impl ServiceNames {
    /// Names under `prefix`.
    pub fn new(prefix: &str) -> Self {
        Self {
            grasp: format!("{prefix}/grasp"),
            results: format!("{prefix}/results"),
            health: format!("{prefix}/health"),
            request_event: format!("{prefix}/grasp/request-event"),
            response_event: format!("{prefix}/grasp/response-event"),
            admin: format!("{prefix}/admin"),
        }
    }
}
