//! `partdex::ipc::Client`: the controller's side of the grasp service.
//!
//! ```no_run
//! use std::time::Duration;
//! let client = partdex::ipc::Client::connect("partdex", Duration::from_secs(5))?;
//! let reply = client.call(Duration::from_secs(10), |r| {
//!     r.seed = 1;
//!     r.samples_per_part = 2;
//!     // … category, task, part labels, points, part_mask written in place …
//! })?;
//! println!("best part {} with E = {}", reply.best_part, reply.best_e);
//! # Ok::<(), partdex::ipc::ClientError>(())
//! ```

use std::time::{Duration, Instant};

use iceoryx2::port::client::Client as IoxClient;
use iceoryx2::prelude::*;

use super::types::*;
use super::ServiceNames;

/// Why a call failed.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// The daemon's services did not appear within the connect timeout.
    #[error("no partdex daemon under prefix `{prefix}` within {waited:?}")]
    NoDaemon {
        /// Prefix tried.
        prefix: String,
        /// Time waited.
        waited: Duration,
    },
    /// No response within the call timeout (the daemon is alive but busy or stuck).
    #[error("no response within {0:?}")]
    Timeout(Duration),
    /// The daemon went away while the request was pending.
    #[error("the daemon is gone (request lost)")]
    DaemonGone,
    /// The daemon answered with an error status.
    #[error("daemon answered {status:?}: {message}")]
    Status {
        /// Status code.
        status: Status,
        /// The daemon's error text.
        message: String,
    },
    /// An iceoryx2 call failed.
    #[error("iceoryx2 {what}: {detail}")]
    Ipc {
        /// What was being done.
        what: &'static str,
        /// The library's error.
        detail: String,
    },
}

fn ipc<E: std::fmt::Debug>(what: &'static str) -> impl Fn(E) -> ClientError {
    move |e| ClientError::Ipc { what, detail: format!("{e:?}") }
}

/// A received response (borrowed from shared memory; derefs to [`GraspResponse`]).
pub type Reply = iceoryx2::response::Response<ipc::Service, GraspResponse, ()>;

/// Default poll window of a call before it blocks.
pub const DEFAULT_SPIN: Duration = Duration::from_micros(500);

/// A connection to the daemon.
pub struct Client {
    node: Node<ipc::Service>,
    client: IoxClient<ipc::Service, GraspRequest, (), GraspResponse, ()>,
    wake_daemon: iceoryx2::port::notifier::Notifier<ipc::Service>,
    wake_me: iceoryx2::port::listener::Listener<ipc::Service>,
    health: iceoryx2::port::subscriber::Subscriber<ipc::Service, Health, ()>,
    next_id: std::cell::Cell<u64>,
    spin: std::cell::Cell<Duration>,
}

impl std::fmt::Debug for Client {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Client").field("next_id", &self.next_id.get()).finish()
    }
}

impl Client {
    /// Connect to the daemon under `prefix`, waiting up to `timeout` for it to appear.
    pub fn connect(prefix: &str, timeout: Duration) -> Result<Self, ClientError> {
        let names = ServiceNames::new(prefix);
        let node = NodeBuilder::new().create::<ipc::Service>().map_err(ipc("create node"))?;
        let start = Instant::now();
        let name = |n: &str| -> Result<ServiceName, ClientError> {
            n.try_into().map_err(ipc("service name"))
        };
        let grasp = loop {
            match node
                .service_builder(&name(&names.grasp)?)
                .request_response::<GraspRequest, GraspResponse>()
                .open()
            {
                Ok(s) => break s,
                Err(_) if start.elapsed() < timeout => {
                    std::thread::sleep(Duration::from_millis(20))
                }
                Err(_) => {
                    return Err(ClientError::NoDaemon {
                        prefix: prefix.into(),
                        waited: start.elapsed(),
                    })
                }
            }
        };
        let client = grasp.client_builder().create().map_err(ipc("create client"))?;
        let req_ev = node
            .service_builder(&name(&names.request_event)?)
            .event()
            .open_or_create()
            .map_err(ipc("open request event"))?;
        let resp_ev = node
            .service_builder(&name(&names.response_event)?)
            .event()
            .open_or_create()
            .map_err(ipc("open response event"))?;
        let health = node
            .service_builder(&name(&names.health)?)
            .publish_subscribe::<Health>()
            .open()
            .map_err(ipc("open health service"))?
            .subscriber_builder()
            .create()
            .map_err(ipc("create health subscriber"))?;
        Ok(Self {
            health,
            wake_daemon: req_ev.notifier_builder().create().map_err(ipc("create notifier"))?,
            wake_me: resp_ev.listener_builder().create().map_err(ipc("create listener"))?,
            node,
            client,
            next_id: std::cell::Cell::new(1),
            spin: std::cell::Cell::new(DEFAULT_SPIN),
        })
    }

    /// How long a call polls for its answer before blocking on the wake-up event (default
    /// [`DEFAULT_SPIN`]). Polling saves the wake-up latency (tens to hundreds of µs on a VM) for
    /// answers that arrive within the window, at the cost of one busy core meanwhile.
    pub fn set_spin(&self, spin: Duration) {
        self.spin.set(spin);
    }

    /// Send one request, filled in place by `fill` (which starts from an all-default request
    /// with the schema version, a fresh request id and `lambda = 0`/`min_part_points = 0`, i.e.
    /// the defaults), and wait up to `timeout` for the answer. A non-OK status is an error.
    pub fn call(
        &self,
        timeout: Duration,
        fill: impl FnOnce(&mut GraspRequest),
    ) -> Result<Reply, ClientError> {
        let reply = self.call_raw(timeout, fill)?;
        match Status::from_code(reply.status) {
            Status::Ok => Ok(reply),
            status => Err(ClientError::Status {
                status,
                message: read_str(&reply.error).unwrap_or("").to_string(),
            }),
        }
    }

    /// Like [`Client::call`] but returns error-status replies too.
    pub fn call_raw(
        &self,
        timeout: Duration,
        fill: impl FnOnce(&mut GraspRequest),
    ) -> Result<Reply, ClientError> {
        let loaned = self.client.loan_uninit().map_err(ipc("loan request"))?;
        // SAFETY: placement_default initialises the loaned payload in place (no stack copy).
        let mut req = unsafe {
            let mut loaned = loaned;
            GraspRequest::placement_default(loaned.payload_mut().as_mut_ptr());
            loaned.assume_init()
        };
        let id = self.next_id.get();
        self.next_id.set(id + 1);
        req.schema_version = SCHEMA_VERSION;
        req.request_id = id;
        fill(&mut req);
        let pending = req.send().map_err(ipc("send request"))?;
        let _ = self.wake_daemon.notify();
        let start = Instant::now();
        loop {
            if let Some(r) = pending.receive().map_err(ipc("receive response"))? {
                return Ok(r);
            }
            if !pending.is_connected() {
                if let Some(r) = pending.receive().map_err(ipc("receive response"))? {
                    return Ok(r);
                }
                return Err(ClientError::DaemonGone);
            }
            let elapsed = start.elapsed();
            if elapsed < self.spin.get() {
                std::hint::spin_loop();
                continue;
            }
            let left = timeout.saturating_sub(elapsed);
            if left.is_zero() {
                self.node.try_cleanup_dead_nodes();
                if !pending.is_connected() {
                    return Err(ClientError::DaemonGone);
                }
                return Err(ClientError::Timeout(timeout));
            }
            let _ = self.wake_me.timed_wait(|_| {}, left.min(Duration::from_millis(5)));
        }
    }

    /// The newest heartbeat received so far (waits up to `timeout` for one).
    pub fn health(&self, timeout: Duration) -> Result<Option<Health>, ClientError> {
        let start = Instant::now();
        let mut last = None;
        loop {
            while let Some(s) = self.health.receive().map_err(ipc("receive health"))? {
                last = Some(*s);
            }
            if last.is_some() || start.elapsed() >= timeout {
                return Ok(last);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Fill a request's geometry and labels from a point cloud (helper for controllers).
    /// Returns false if something does not fit the layout (too many points or parts).
    pub fn fill_cloud(
        r: &mut GraspRequest,
        category: &str,
        task: &str,
        labels: &[&str],
        points: &[[f32; 3]],
        mask: &[u16],
    ) -> bool {
        if points.len() > MAX_POINTS || labels.len() > MAX_PARTS || mask.len() != points.len() {
            return false;
        }
        let mut ok = write_str(&mut r.category, category) & write_str(&mut r.task, task);
        r.n_parts = labels.len() as u32;
        for (i, l) in labels.iter().enumerate() {
            ok &= write_str(&mut r.part_labels[i], l);
        }
        r.n_points = points.len() as u32;
        r.points[..points.len()].copy_from_slice(points);
        r.part_mask[..points.len()].copy_from_slice(mask);
        ok
    }
}
