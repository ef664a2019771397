//! `partdex::ipc::Client`: the controller's side of the grasp service (docs/IPC.md).
//!
//! ```no_run
//! use std::time::Duration;
//! let client = partdex::ipc::Client::connect("partdex", Duration::from_secs(5))?;
//! let reply = client.call(Duration::from_secs(10), |r| {
//!     r.seed = 1;
//!     r.samples_per_part = 2;
//!     // refinement: the daemon's defaults unless set (`set_refine_off`, or explicit options)
//!     r.set_refine(partdex::engine::RefineOptions { iters: 16, ..Default::default() });
//!     // … category, task, part labels, points, part_mask written in place …
//! })?;
//! println!("best part {} with E = {}", reply.best_part, reply.best_e);
//! let c = &reply.candidates[0];
//! println!("refined {} times, penetration {} m (−1: not measured)", c.refined, c.penetration);
//! # Ok::<(), partdex::ipc::ClientError>(())
//! ```
//!
//! Every connection draws a random, non-zero `client_id`; every request carries it and a
//! counter, and a call accepts only the reply that echoes both (any other reply is discarded and
//! counted, [`Client::discarded_replies`]). While it waits, a call checks every
//! [`LIVENESS_PERIOD`] that the daemon's process is alive, so a dead daemon is reported as
//! [`ClientError::DaemonGone`] within about that period whatever the timing.

use std::cell::Cell;
use std::hash::{BuildHasher, Hasher};
use std::time::{Duration, Instant, SystemTime};

use iceoryx2::node::NodeState;
use iceoryx2::port::client::Client as IoxClient;
use iceoryx2::prelude::*;

use super::names::ServiceNames;
use super::types::*;

/// Why a call failed.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// No live daemon's services appeared within the connect timeout.
    #[error("no partdex daemon under prefix `{prefix}` within {waited:?}")]
    NoDaemon {
        /// Prefix tried.
        prefix: String,
        /// Time waited.
        waited: Duration,
    },
    /// The daemon already serves as many clients as it accepts.
    #[error("the partdex daemon under prefix `{prefix}` has no room for another client ({what})")]
    TooManyClients {
        /// Prefix tried.
        prefix: String,
        /// Which port ran out.
        what: &'static str,
    },
    /// No response within the call timeout (the daemon is alive but busy or stuck).
    #[error("no response within {0:?}")]
    Timeout(Duration),
    /// The daemon's process has died (before, during or after the request): its answer will
    /// never come. Connect again once a new daemon runs.
    #[error("the daemon is gone (request lost)")]
    DaemonGone,
    /// The daemon's process lives but is stopped (SIGSTOP, a debugger) or has not sent a
    /// heartbeat for more than [`STALE_PERIODS`] periods: it answers nothing meanwhile. The
    /// request stays in its queue and may still be answered if the daemon goes on (a later
    /// reply is discarded by the next call).
    #[error("the daemon (pid {pid}) is stopped or hung: no heartbeat for {silent:?}")]
    DaemonStopped {
        /// The daemon's process.
        pid: u32,
        /// The age of the newest heartbeat (or the time since connecting, when none came).
        silent: Duration,
    },
    /// The IPC root cannot be used ([`super::root`]).
    #[error(transparent)]
    Root(#[from] super::root::RootError),
    /// The daemon answered with an error status (`Busy` included).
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

type Pending =
    iceoryx2::pending_response::PendingResponse<ipc::Service, GraspRequest, (), GraspResponse, ()>;

/// Default poll window of a call before it blocks.
pub const DEFAULT_SPIN: Duration = Duration::from_micros(500);
/// How often a waiting call asks iceoryx2 whether the daemon's node lives (the authoritative
/// check; each one lists iceoryx2's nodes: every 50 ms, 16 waiting controllers took ~0.4 of a
/// core from the engine, docs/IPC.md).
pub const LIVENESS_PERIOD: Duration = Duration::from_millis(200);
/// How often a waiting call reads the daemon's process state (`/proc/<pid>/stat`, a few µs):
/// a dead (or zombie) process is then confirmed by iceoryx2 at once, and a stopped one reported
/// as [`ClientError::DaemonStopped`], so both are noticed within this period plus one check.
pub const PROCESS_PERIOD: Duration = Duration::from_millis(50);
/// A heartbeat older than this many periods is stale ([`HealthReport::stale`]).
pub const STALE_PERIODS: u32 = 3;
/// A heartbeat is never called stale before this age, whatever its period (10 ms periods would
/// otherwise read stale under ordinary scheduling delays on a loaded machine).
pub const MIN_STALE: Duration = Duration::from_millis(500);

/// The newest heartbeat and what it says about the daemon now.
#[derive(Debug, Clone, Copy)]
pub struct HealthReport {
    /// The heartbeat as the daemon sent it.
    pub health: Health,
    /// How long ago it was sent (the monotonic clock, `Health::clock_us`).
    pub age: Duration,
    /// Whether the daemon's process is alive now (iceoryx2's node liveness).
    pub alive: bool,
}

impl HealthReport {
    /// True when the daemon is dead or its last heartbeat is older than [`STALE_PERIODS`] ×
    /// its period (a stopped or hung process: the heartbeat has its own thread and keeps its
    /// period during long requests, which show as `Health::working_ms` instead;
    /// docs/IPC.md, "Liveness").
    pub fn stale(&self) -> bool {
        let limit = Duration::from_millis(self.health.period_ms as u64) * STALE_PERIODS;
        !self.alive || self.age > limit.max(MIN_STALE)
    }
}

/// What `/proc/<pid>/stat` says of a process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ProcState {
    /// Running, sleeping or waiting.
    Running,
    /// Stopped (SIGSTOP) or traced.
    Stopped,
    /// Gone or a zombie.
    Dead,
    /// Cannot tell (no procfs, permissions).
    Unknown,
}

/// The state of process `pid` from procfs.
fn proc_state(pid: u32) -> ProcState {
    let mut buf = [0u8; 512];
    let path = format!("/proc/{pid}/stat");
    let n = match std::fs::File::open(path) {
        Ok(mut f) => std::io::Read::read(&mut f, &mut buf).unwrap_or(0),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return ProcState::Dead,
        Err(_) => return ProcState::Unknown,
    };
    // "pid (comm) S …": the state follows the last ')', the name may hold anything
    let Some(close) = buf[..n].iter().rposition(|&b| b == b')') else {
        return ProcState::Unknown;
    };
    match buf.get(close + 2) {
        // `T` only: `t` (a tracer's stop, e.g. strace) is transient; a traced daemon that
        // stays stopped shows as a stale heartbeat
        Some(b'T') => ProcState::Stopped,
        Some(b'Z' | b'X' | b'x') => ProcState::Dead,
        Some(_) => ProcState::Running,
        None => ProcState::Unknown,
    }
}

type Ports = (
    IoxClient<ipc::Service, GraspRequest, (), GraspResponse, ()>,
    iceoryx2::port::notifier::Notifier<ipc::Service>,
    iceoryx2::port::listener::Listener<ipc::Service>,
    iceoryx2::port::subscriber::Subscriber<ipc::Service, Health, ()>,
    iceoryx2::identifiers::UniqueNodeId,
);

/// What [`Client::silence`] found.
enum Silence {
    /// Beating (or cannot tell otherwise).
    Beating,
    /// The process reads dead: confirm with iceoryx2.
    Dead,
    /// Stopped or silent for this long.
    Stopped(Duration),
}

/// Why one connection attempt did not succeed.
enum Attempt {
    /// Not there (yet): try again until the timeout.
    Retry,
    /// Final.
    Fail(ClientError),
}

/// A connection to the daemon.
pub struct Client {
    node: Node<ipc::Service>,
    client: IoxClient<ipc::Service, GraspRequest, (), GraspResponse, ()>,
    wake_daemon: iceoryx2::port::notifier::Notifier<ipc::Service>,
    wake_me: iceoryx2::port::listener::Listener<ipc::Service>,
    health: iceoryx2::port::subscriber::Subscriber<ipc::Service, Health, ()>,
    daemon: iceoryx2::identifiers::UniqueNodeId,
    /// The daemon's process id (0 when iceoryx2 could not tell).
    pid: u32,
    /// When this client connected (the silence before any heartbeat counts from here).
    connected_at: Instant,
    /// Whether procfs shows the daemon's process (false once it read dead while iceoryx2 said
    /// alive: another pid namespace).
    procfs: Cell<bool>,
    client_id: u64,
    next_id: Cell<u64>,
    spin: Cell<Duration>,
    discarded: Cell<u64>,
    resent: Cell<u64>,
    last_health: Cell<Option<Health>>,
}

impl std::fmt::Debug for Client {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Client")
            .field("client_id", &format_args!("{:016x}", self.client_id))
            .field("next_id", &self.next_id.get())
            .finish()
    }
}

/// A random non-zero id: the standard library's per-process random hash keys mixed with the
/// process id and the time, so connections differ within a process, across processes and
/// across restarts.
fn fresh_client_id() -> u64 {
    loop {
        let mut h = std::collections::hash_map::RandomState::new().build_hasher();
        h.write_u32(std::process::id());
        let now = SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).unwrap_or_default();
        h.write_u128(now.as_nanos());
        let id = h.finish();
        if id != 0 {
            return id;
        }
    }
}

/// Whether the process behind `node_id` is alive. A dead one's resources are removed on the
/// way (so that a later daemon under the same prefix starts clean).
fn alive(node: &Node<ipc::Service>, node_id: &iceoryx2::identifiers::UniqueNodeId) -> bool {
    match Node::<ipc::Service>::state_of(node.config(), *node_id) {
        Ok(Some(NodeState::Dead(_))) => {
            let _ = node.try_cleanup_dead_nodes();
            false
        }
        Ok(None) => false,
        // alive, or cannot tell (permissions, listing failed): not declared dead
        Ok(Some(_)) | Err(_) => true,
    }
}

fn open_ports(node: &Node<ipc::Service>, prefix: &str) -> Result<Ports, Attempt> {
    let names = ServiceNames::new(prefix);
    let name = |n: &str| -> Result<ServiceName, Attempt> {
        n.try_into().map_err(|e| Attempt::Fail(ipc("service name")(e)))
    };
    // the daemon creates the grasp service last: once it is there, the others are too
    let grasp = node
        .service_builder(&name(&names.grasp)?)
        .request_response::<GraspRequest, GraspResponse>()
        .open()
        .map_err(|_| Attempt::Retry)?;
    let mut server_node = None;
    grasp.dynamic_config().list_servers(|s| {
        server_node = Some(s.node_id);
        CallbackProgression::Stop
    });
    let daemon = server_node.ok_or(Attempt::Retry)?;
    if !alive(node, &daemon) {
        return Err(Attempt::Retry);
    }
    // a port iceoryx2 refuses for lack of room means the daemon's client places are taken
    let port = |what: &'static str, full: bool, e: String| {
        Attempt::Fail(if full {
            ClientError::TooManyClients { prefix: prefix.into(), what }
        } else {
            ClientError::Ipc { what, detail: e }
        })
    };
    use iceoryx2::port::listener::ListenerCreateError as L;
    use iceoryx2::port::notifier::NotifierCreateError as N;
    use iceoryx2::port::subscriber::SubscriberCreateError as S;
    use iceoryx2::service::port_factory::client::ClientCreateError as C;
    let client = grasp.client_builder().create().map_err(|e| {
        port("grasp client", matches!(e, C::ExceedsMaxSupportedClients), format!("{e:?}"))
    })?;
    let open_event =
        |n: &str| node.service_builder(&name(n)?).event().open().map_err(|_| Attempt::Retry);
    let notifier = open_event(&names.request_event)?.notifier_builder().create().map_err(|e| {
        port(
            "request-event notifier",
            matches!(e, N::ExceedsMaxSupportedNotifiers),
            format!("{e:?}"),
        )
    })?;
    let listener = open_event(&names.response_event)?.listener_builder().create().map_err(|e| {
        port(
            "response-event listener",
            matches!(e, L::ExceedsMaxSupportedListeners),
            format!("{e:?}"),
        )
    })?;
    let health = node
        .service_builder(&name(&names.health)?)
        .publish_subscribe::<Health>()
        .open()
        .map_err(|_| Attempt::Retry)?
        .subscriber_builder()
        .create()
        .map_err(|e| {
            port(
                "health subscriber",
                matches!(e, S::ExceedsMaxSupportedSubscribers),
                format!("{e:?}"),
            )
        })?;
    Ok((client, notifier, listener, health, daemon))
}

impl Client {
    /// Connect to the live daemon under `prefix`, waiting up to `timeout` for one to appear.
    /// A dead daemon's leftovers are removed first, so right after a crash the answer is
    /// [`ClientError::NoDaemon`] (after `timeout`) until a new daemon serves. A daemon that
    /// has all its client places taken answers [`ClientError::TooManyClients`] at once.
    ///
    /// The IPC root is `PARTDEX_IPC_ROOT`, else `/tmp/partdex-<uid>/`, as the daemon's default
    /// ([`super::root`]); a root another user owns or can write is [`ClientError::Root`].
    pub fn connect(prefix: &str, timeout: Duration) -> Result<Self, ClientError> {
        let config = super::root::IpcRoot::resolve(None)?.config()?;
        let node = NodeBuilder::new()
            .name(&"partdex-client".try_into().map_err(ipc("node name"))?)
            .config(&config)
            .create::<ipc::Service>()
            .map_err(ipc("create node"))?;
        let _ = node.try_cleanup_dead_nodes();
        let start = Instant::now();
        let (client, wake_daemon, wake_me, health, daemon) = loop {
            match open_ports(&node, prefix) {
                Ok(p) => break p,
                Err(Attempt::Fail(e)) => return Err(e),
                Err(Attempt::Retry) if start.elapsed() < timeout => {
                    std::thread::sleep(Duration::from_millis(20))
                }
                Err(Attempt::Retry) => {
                    return Err(ClientError::NoDaemon {
                        prefix: prefix.into(),
                        waited: start.elapsed(),
                    })
                }
            }
        };
        let pid = daemon.pid::<ipc::Service>().map(|p| p.value() as u32).unwrap_or(0);
        Ok(Self {
            node,
            client,
            wake_daemon,
            wake_me,
            health,
            daemon,
            pid,
            connected_at: Instant::now(),
            procfs: Cell::new(pid != 0),
            client_id: fresh_client_id(),
            next_id: Cell::new(1),
            spin: Cell::new(DEFAULT_SPIN),
            discarded: Cell::new(0),
            resent: Cell::new(0),
            last_health: Cell::new(None),
        })
    }

    /// This connection's `client_id` (random, non-zero), carried by each of its requests.
    pub fn client_id(&self) -> u64 {
        self.client_id
    }

    /// Replies received that were not for the request being waited for (another client's
    /// abandoned request that reached this connection, or a stale one of this client's own),
    /// discarded by [`Client::call_raw`] since the connection was made.
    pub fn discarded_replies(&self) -> u64 {
        self.discarded.get()
    }

    /// How long a call polls for its answer before blocking on the wake-up event (default
    /// [`DEFAULT_SPIN`]). Polling saves the wake-up latency (tens to hundreds of µs on a VM) for
    /// answers that arrive within the window, at the cost of one busy core meanwhile.
    pub fn set_spin(&self, spin: Duration) {
        self.spin.set(spin);
    }

    /// Whether the daemon this client connected to is alive (its process exists).
    pub fn daemon_alive(&self) -> bool {
        alive(&self.node, &self.daemon)
    }

    /// Send one request, filled in place by `fill` (which starts from an all-default request
    /// with the schema version, `lambda = 0`/`min_part_points = 0`/`refine = 0`, i.e. the
    /// defaults; [`GraspRequest::set_refine`] and [`GraspRequest::set_refine_off`] choose the
    /// refinement), and wait up to `timeout` for the answer. A non-OK status is an error.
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

    /// Like [`Client::call`] but returns error-status replies too. The request's `client_id`
    /// and `request_id` are set after `fill` (whatever it wrote there); only a reply that
    /// echoes both is returned. Errors: [`ClientError::DaemonGone`] when the daemon's process
    /// is found dead (checked every [`LIVENESS_PERIOD`] while waiting),
    /// [`ClientError::Timeout`] when it lives but did not answer within `timeout`.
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
        fill(&mut req);
        req.client_id = self.client_id;
        req.request_id = id;
        let mut pending = req.send().map_err(ipc("send request"))?;
        let _ = self.wake_daemon.notify();
        let start = Instant::now();
        let mut next_check = LIVENESS_PERIOD;
        let mut next_proc = PROCESS_PERIOD;
        let mut hint_checked = false;
        let mut resent = false;
        loop {
            if let Some(r) = self.own_reply(&pending, id)? {
                return Ok(r);
            }
            let elapsed = start.elapsed();
            if elapsed >= next_proc {
                next_proc = elapsed + PROCESS_PERIOD;
                if let Some(r) = self.watch(&pending, id)? {
                    return Ok(r);
                }
            }
            // iceoryx2's connection state is only a hint: when this client took over the
            // connection of a client that has gone, the daemon finishing that client's request
            // can mark this one closed (docs/IPC.md, "Request identity"). Liveness decides
            // whether the daemon is gone; the hint triggers one check at once.
            let hinted = !hint_checked && !pending.is_connected();
            if elapsed >= next_check || hinted {
                hint_checked |= hinted;
                if !self.daemon_alive() {
                    // an answer that arrived just before the daemon died still counts
                    return self.own_reply(&pending, id)?.ok_or(ClientError::DaemonGone);
                }
                if hinted && !resent {
                    // the daemon lives, yet the request reads closed: iceoryx2 would skip it
                    // unread, so send the same request (same ids) once more
                    if let Some(r) = self.own_reply(&pending, id)? {
                        return Ok(r);
                    }
                    pending = self.resend(&pending)?;
                    resent = true;
                    hint_checked = false;
                }
                next_check = elapsed + LIVENESS_PERIOD;
            }
            if elapsed < self.spin.get() {
                std::hint::spin_loop();
                continue;
            }
            let left = timeout.saturating_sub(elapsed);
            if left.is_zero() {
                if !self.daemon_alive() {
                    return self.own_reply(&pending, id)?.ok_or(ClientError::DaemonGone);
                }
                return Err(ClientError::Timeout(timeout));
            }
            // the daemon's wake-up after each answer ends the wait early; the slice only bounds
            // how late the next liveness check comes
            let slice = left.min(next_check.min(next_proc).saturating_sub(elapsed));
            let _ = self.wake_me.timed_wait(|_| {}, slice.max(Duration::from_micros(100)));
        }
    }

    /// The frequent check of a waiting call ([`PROCESS_PERIOD`]): `DaemonGone` when the
    /// daemon's process reads dead and iceoryx2 agrees, `DaemonStopped` when it is stopped or
    /// silent; a reply that arrived meanwhile still counts (`Ok(Some)`); `Ok(None)`: go on.
    fn watch(&self, pending: &Pending, id: u64) -> Result<Option<Reply>, ClientError> {
        match self.silence()? {
            Silence::Dead => {
                if !self.daemon_alive() {
                    return self.own_reply(pending, id)?.ok_or(ClientError::DaemonGone).map(Some);
                }
                // procfs shows another process under that pid (another pid namespace)
                self.procfs.set(false);
                Ok(None)
            }
            Silence::Stopped(silent) => match self.own_reply(pending, id)? {
                Some(r) => Ok(Some(r)),
                None => Err(ClientError::DaemonStopped { pid: self.pid, silent }),
            },
            Silence::Beating => Ok(None),
        }
    }

    /// Drain the replies that reached `pending`: the one for request `id` of this client, if
    /// there; any other is discarded and counted.
    fn own_reply(&self, pending: &Pending, id: u64) -> Result<Option<Reply>, ClientError> {
        while let Some(r) = pending.receive().map_err(ipc("receive response"))? {
            if r.client_id == self.client_id && r.request_id == id {
                return Ok(Some(r));
            }
            self.discarded.set(self.discarded.get() + 1);
            tracing::warn!(
                client = r.client_id,
                request = r.request_id,
                "discarded a reply that is not for this request"
            );
        }
        Ok(None)
    }

    /// Send a copy of `pending`'s request (ids included) as a new request.
    fn resend(&self, pending: &Pending) -> Result<Pending, ClientError> {
        let loaned = self.client.loan_uninit().map_err(ipc("loan request"))?;
        // SAFETY: GraspRequest is plain old data; the copy writes every byte of the loaned,
        // properly aligned payload before assume_init, from the sent request, which stays
        // borrowed (alive) during the copy.
        let req = unsafe {
            let mut loaned = loaned;
            std::ptr::copy_nonoverlapping(
                &**pending as *const GraspRequest,
                loaned.payload_mut().as_mut_ptr(),
                1,
            );
            loaned.assume_init()
        };
        let again = req.send().map_err(ipc("send request"))?;
        let _ = self.wake_daemon.notify();
        self.resent.set(self.resent.get() + 1);
        tracing::warn!(request = pending.request_id, "request read closed by iceoryx2; sent again");
        Ok(again)
    }

    /// Requests sent a second time because iceoryx2 marked them closed while the daemon lived
    /// (docs/IPC.md, "Request identity"), since the connection was made.
    #[cfg(feature = "testing")]
    pub fn resent_requests(&self) -> u64 {
        self.resent.get()
    }

    /// The newest heartbeat received so far (waits up to `timeout` for one), with its age and
    /// whether the daemon lives now: a dead daemon's last heartbeat reads
    /// [`HealthReport::stale`].
    ///
    /// A heartbeat once received is returned however old it is (its `age` says how old, and
    /// [`HealthReport::stale`] whether that means trouble). When none has come within
    /// `timeout`: [`ClientError::DaemonGone`] if the daemon died,
    /// [`ClientError::DaemonStopped`] if it lives but is stopped or silent for more than
    /// [`STALE_PERIODS`] periods, else `Ok(None)` (no heartbeat yet).
    pub fn health(&self, timeout: Duration) -> Result<Option<HealthReport>, ClientError> {
        let start = Instant::now();
        loop {
            self.drain_health()?;
            if let Some(h) = self.last_health.get() {
                let age = Duration::from_micros(super::clock::now_us().saturating_sub(h.clock_us));
                return Ok(Some(HealthReport { health: h, age, alive: self.daemon_alive() }));
            }
            if start.elapsed() >= timeout {
                return match self.silence()? {
                    Silence::Dead if !self.daemon_alive() => Err(ClientError::DaemonGone),
                    Silence::Stopped(silent) => {
                        Err(ClientError::DaemonStopped { pid: self.pid, silent })
                    }
                    _ => Ok(None),
                };
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Take every heartbeat waiting, keeping the newest.
    fn drain_health(&self) -> Result<(), ClientError> {
        while let Some(s) = self.health.receive().map_err(ipc("receive health"))? {
            self.last_health.set(Some(*s));
        }
        Ok(())
    }

    /// What the daemon's process state and heartbeats say now: dead (to be confirmed by
    /// iceoryx2), stopped (procfs says so, or no new heartbeat for more than [`STALE_PERIODS`]
    /// periods — the last heartbeat's period, or the default 500 ms before any came), or
    /// beating.
    fn silence(&self) -> Result<Silence, ClientError> {
        self.drain_health()?;
        let last = self.last_health.get();
        let silent = match last {
            Some(h) => Duration::from_micros(super::clock::now_us().saturating_sub(h.clock_us)),
            None => self.connected_at.elapsed(),
        };
        if self.procfs.get() {
            match proc_state(self.pid) {
                ProcState::Dead => return Ok(Silence::Dead),
                ProcState::Stopped => return Ok(Silence::Stopped(silent)),
                ProcState::Running | ProcState::Unknown => {}
            }
        }
        // before the first heartbeat the period is unknown (a new subscriber gets the history
        // only when the daemon next beats): then procfs alone decides
        let Some(h) = last else { return Ok(Silence::Beating) };
        let stale = (Duration::from_millis(u64::from(h.period_ms)) * STALE_PERIODS).max(MIN_STALE);
        if silent > stale {
            return Ok(Silence::Stopped(silent));
        }
        Ok(Silence::Beating)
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
