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
mod names;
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
pub use names::{ServiceNames, DEFAULT_PREFIX};
pub use root::IpcRoot;
pub use types::{GraspRequest, GraspResponse, Health, Status};
