//! The daemon's admin service `{prefix}/admin` (docs/IPC.md, "Running as a service"): a small
//! request–response for operators, beside the grasp service. Today it has one command,
//! [`command::RELOAD`]: load the model, bank and hand again from the daemon's config (or flags)
//! and swap them in between answers, as SIGHUP does, and say how it went.
//!
//! The daemon polls the service between answers and at least every 100 ms when idle, so an
//! admin request never interrupts a grasp request and never waits behind more than the one in
//! progress (plus the reload itself).

use std::time::{Duration, Instant};

use iceoryx2::prelude::*;

use super::names::ServiceNames;
use super::types::{read_str, write_str, ERROR_BYTES, MODEL_ID_BYTES, SCHEMA_VERSION};

/// Commands of an [`AdminRequest`].
pub mod command {
    /// Reload the model, bank and hand and swap them in.
    pub const RELOAD: u32 = 1;
}

/// Outcomes of an [`AdminResponse`].
pub mod outcome {
    /// Done.
    pub const OK: u32 = 0;
    /// The command is not one of [`super::command`].
    pub const UNKNOWN_COMMAND: u32 = 1;
    /// The daemon has nothing to reload from (it was started without a reload source).
    pub const NOT_CONFIGURED: u32 = 2;
    /// The reload failed; the old engine serves on. `error` says why.
    pub const FAILED: u32 = 3;
    /// The request's `schema_version` differs from the daemon's.
    pub const SCHEMA_MISMATCH: u32 = 4;
    /// A reload started less than the daemon's reload interval ago
    /// ([`super::DEFAULT_RELOAD_INTERVAL`] unless configured); nothing was loaded (each reload
    /// slows answers while it loads). `error` says when to ask again.
    pub const RATE_LIMITED: u32 = 5;
}

/// Default least time between the start of one reload and the start of the next one (admin
/// requests and SIGHUP alike; `serve --reload-interval-ms`): one asked sooner is answered
/// [`outcome::RATE_LIMITED`] (a SIGHUP is logged and ignored). A request that arrives while a
/// reload loads joins it.
pub const DEFAULT_RELOAD_INTERVAL: Duration = Duration::from_secs(2);

/// An admin request.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("partdex::AdminRequest.v6")]
#[repr(C)]
pub struct AdminRequest {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// One of [`command`].
    pub command: u32,
}

/// The daemon's answer to an [`AdminRequest`].
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("partdex::AdminResponse.v6")]
#[repr(C)]
pub struct AdminResponse {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// One of [`outcome`].
    pub outcome: u32,
    /// The model the daemon serves after the command, UTF-8, NUL-terminated.
    pub model_id: [u8; MODEL_ID_BYTES],
    /// Why the command failed (empty on success), UTF-8, NUL-terminated.
    pub error: [u8; ERROR_BYTES],
}

impl AdminResponse {
    /// An answer with `outcome`, the served `model_id` and `error` (cut to fit).
    pub fn new(outcome: u32, model_id: &str, error: &str) -> Self {
        let mut r = Self {
            schema_version: SCHEMA_VERSION,
            outcome,
            model_id: [0; MODEL_ID_BYTES],
            error: [0; ERROR_BYTES],
        };
        write_str(&mut r.model_id, model_id);
        // escaped on the way in (`crate::escape`): a reload's error quotes file names
        let _ =
            std::fmt::Write::write_str(&mut super::convert::FixedText::new(&mut r.error), error);
        r
    }
}

/// Why an admin command did not succeed.
#[derive(Debug, thiserror::Error)]
pub enum AdminError {
    /// No daemon's admin service under the prefix.
    #[error("no partdex daemon (admin service `{0}`) is running")]
    NoDaemon(String),
    /// No answer in time.
    #[error("no answer from the daemon's admin service within {0:?}")]
    Timeout(Duration),
    /// The daemon could not do it; its text says why.
    #[error("{0}")]
    Refused(String),
    /// An iceoryx2 call failed.
    #[error("iceoryx2 {what}: {detail}")]
    Ipc {
        /// What was being done.
        what: &'static str,
        /// The library's error.
        detail: String,
    },
}

fn ipc<E: std::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> AdminError {
    move |e| AdminError::Ipc { what, detail: format!("{e:?}") }
}

/// Ask the daemon under `prefix` to reload its model, bank and hand; waits up to `timeout` for
/// the answer (a reload loads whole files: allow seconds). Returns the model id it serves then.
/// `root` is the daemon's IPC root (`None`: `PARTDEX_IPC_ROOT`, else the default;
/// [`super::root`]).
pub fn request_reload(
    prefix: &str,
    root: Option<&std::path::Path>,
    timeout: Duration,
) -> Result<String, AdminError> {
    let config = super::root::IpcRoot::resolve(root)
        .and_then(|r| r.config())
        .map_err(|e| AdminError::Refused(e.to_string()))?;
    let node = NodeBuilder::new()
        .name(&"partdex-admin".try_into().map_err(ipc("node name"))?)
        .config(&config)
        .create::<ipc::Service>()
        .map_err(ipc("create node"))?;
    // a killed daemon's service stays registered until someone removes its dead node
    let _ = node.try_cleanup_dead_nodes();
    let names = ServiceNames::new(prefix);
    let service_name: ServiceName = names.admin.as_str().try_into().map_err(ipc("service name"))?;
    let service = node
        .service_builder(&service_name)
        .request_response::<AdminRequest, AdminResponse>()
        .open()
        .map_err(|_| AdminError::NoDaemon(names.admin.clone()))?;
    let client = service.client_builder().create().map_err(ipc("create admin client"))?;
    let request = AdminRequest { schema_version: SCHEMA_VERSION, command: command::RELOAD };
    let pending = client
        .loan_uninit()
        .map_err(ipc("loan admin request"))?
        .write_payload(request)
        .send()
        .map_err(ipc("send admin request"))?;
    let start = Instant::now();
    loop {
        if let Some(r) = pending.receive().map_err(ipc("receive admin response"))? {
            let model = read_str(&r.model_id).unwrap_or("?").to_string();
            return match r.outcome {
                outcome::OK => Ok(model),
                _ => Err(AdminError::Refused(read_str(&r.error).unwrap_or("?").to_string())),
            };
        }
        if start.elapsed() >= timeout {
            return Err(AdminError::Timeout(timeout));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}
