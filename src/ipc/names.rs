//! The services' names under a prefix (docs/IPC.md, "Services"): below the daemon, the client
//! and the admin service, which all open them.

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
    /// Operator commands (reload), request–response ([`super::admin`]).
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
