//! The daemon loop behind `partdex-infer serve`: takes every waiting request into one
//! first-come-first-served queue (bounded; beyond it the answer is [`Status::Busy`]), drops the
//! requests whose client has gone, answers the rest with a status, publishes every response (and
//! a heartbeat from its own thread, `super::heartbeat`), never dies on bad input (a panic while answering becomes [`Status::Internal`]),
//! shuts down on SIGINT/SIGTERM (after the answer in progress), and swaps in a reloaded engine
//! between answers when asked ([`Reload`]). The contract is docs/IPC.md.

use std::collections::VecDeque;
use std::fmt::Write as _;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use iceoryx2::active_request::ActiveRequest;
use iceoryx2::prelude::*;

use super::admin::{AdminRequest, AdminResponse};
use super::convert;
pub use super::error::{ServeError, ServeStats};
use super::heartbeat::{Fixed, Heartbeat};
use super::names::ServiceNames;
use super::types::*;
use crate::engine::{Engine, Response};

/// How the daemon waits between requests.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitMode {
    /// Block on the request event (no CPU when idle; one wake-up per request).
    Block,
    /// Poll for `spin` after each request, then block (low latency for back-to-back requests).
    SpinThenBlock,
    /// Poll forever (lowest latency, one core busy).
    Spin,
}

/// Most clients a daemon can be configured for ([`ServeOptions::max_clients`]).
pub const MAX_CLIENTS_LIMIT: usize = 256;
/// Requests one client may have in flight at once (iceoryx2's per-client bound). A client that
/// abandoned a request (timeout) can send the next one while the daemon still holds the first.
pub(crate) const REQUESTS_PER_CLIENT: usize = 4;
/// Monitor subscribers of the results and health services besides the clients.
pub(crate) const MONITORS: usize = 8;

/// Builds a fresh engine for a reload, or says why it cannot.
pub type ReloadFn = dyn Fn() -> Result<Engine, String> + Send + Sync;

/// A reload on request: when `requested` is set (the binary sets it from SIGHUP), the daemon
/// clears it and, between two answers, calls `load`. A new engine with the same capacities
/// whose answers fit the layouts replaces the serving one; otherwise the old engine serves on
/// and the failure is logged and counted on the health service (`errors`, `last_error`).
#[derive(Clone)]
pub struct Reload {
    /// Set to ask for a reload.
    pub requested: Arc<AtomicBool>,
    /// Loads and validates the new engine.
    pub load: Arc<ReloadFn>,
}

impl std::fmt::Debug for Reload {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Reload").field("requested", &self.requested).finish_non_exhaustive()
    }
}

/// Daemon options.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// Service prefix.
    pub prefix: String,
    /// Waiting strategy.
    pub wait: WaitMode,
    /// Poll window of [`WaitMode::SpinThenBlock`].
    pub spin: Duration,
    /// Heartbeat period (10 ms ..= 60 s).
    pub heartbeat: Duration,
    /// Most clients connected at once (1..=[`MAX_CLIENTS_LIMIT`]; default 16).
    pub max_clients: usize,
    /// Most requests waiting in the daemon's queue (≥ 1; default 2 per client). A request that
    /// arrives when the queue is full is answered [`Status::Busy`] at once.
    pub queue_capacity: usize,
    /// Stop after this many requests (for tests and benchmarks; `None` = serve until signalled).
    pub max_requests: Option<u64>,
    /// Fault injection for tests (feature `testing`): called with each request just before
    /// its work, inside the panic boundary (a panic here is answered like a bug in the engine).
    #[cfg(feature = "testing")]
    pub before_work: Option<fn(&GraspRequest)>,
    /// Hot reload (`None`: the engine never changes).
    pub reload: Option<Reload>,
    /// Least time between the starts of two reloads
    /// ([`super::admin::DEFAULT_RELOAD_INTERVAL`]); one asked sooner is refused.
    pub reload_interval: Duration,
    /// The directory iceoryx2 keeps its files in (`None`: `PARTDEX_IPC_ROOT`, else
    /// `/tmp/partdex-<uid>/`; [`super::root`]).
    pub ipc_root: Option<std::path::PathBuf>,
}

impl Default for ServeOptions {
    fn default() -> Self {
        Self {
            prefix: super::names::DEFAULT_PREFIX.into(),
            wait: WaitMode::SpinThenBlock,
            spin: Duration::from_micros(200),
            heartbeat: Duration::from_millis(500),
            max_clients: 16,
            queue_capacity: 32,
            max_requests: None,
            #[cfg(feature = "testing")]
            before_work: None,
            reload: None,
            reload_interval: super::admin::DEFAULT_RELOAD_INTERVAL,
            ipc_root: None,
        }
    }
}

fn ipc<E: std::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> ServeError {
    move |e| ServeError::Ipc { what, detail: format!("{e:?}") }
}

type Active = ActiveRequest<ipc::Service, GraspRequest, (), GraspResponse, ()>;

/// A request taken in, waiting for its turn, with what the daemon read of it on arrival: its
/// identity (echoed) and its deadline (scheduling only; the request itself is read once, when
/// its turn comes, into the daemon's own copy).
struct Queued {
    active: Active,
    taken_at: Instant,
    position: u32,
    id: Identity,
}

/// The fields of a request the daemon reads when it arrives.
#[derive(Debug, Clone, Copy)]
struct Identity {
    client_id: u64,
    request_id: u64,
    deadline_us: u64,
}

impl Identity {
    fn of(r: &GraspRequest) -> Self {
        Self { client_id: r.client_id, request_id: r.request_id, deadline_us: r.deadline_us }
    }

    /// Whether the deadline (if any) is at or before `now_us`.
    fn expired(&self, now_us: u64) -> bool {
        self.deadline_us != 0 && now_us >= self.deadline_us
    }
}

/// The daemon's ports, created in an order that lets a client trust what it sees: the grasp
/// service (which a client waits for) is created last, when everything else exists.
struct Ports {
    grasp: iceoryx2::service::port_factory::request_response::PortFactory<
        ipc::Service,
        GraspRequest,
        (),
        GraspResponse,
        (),
    >,
    server: iceoryx2::port::server::Server<ipc::Service, GraspRequest, (), GraspResponse, ()>,
    results: iceoryx2::port::publisher::Publisher<ipc::Service, GraspResponse, ()>,
    // kept open by the daemon's main node too, so the service outlives a failing beat thread
    _health:
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, Health, ()>,
    heartbeat: Heartbeat,
    listener: iceoryx2::port::listener::Listener<ipc::Service>,
    notifier: iceoryx2::port::notifier::Notifier<ipc::Service>,
    _admin_service: AdminService,
    admin: AdminServer,
}

fn check_options(opts: &ServeOptions) -> Result<(), ServeError> {
    if opts.max_clients == 0 || opts.max_clients > MAX_CLIENTS_LIMIT {
        return Err(ServeError::Option {
            option: "max_clients",
            value: opts.max_clients,
            reason: "must be in 1..=256",
        });
    }
    if opts.heartbeat < Duration::from_millis(10) || opts.heartbeat > Duration::from_secs(60) {
        return Err(ServeError::Option {
            option: "heartbeat_ms",
            value: opts.heartbeat.as_millis().min(usize::MAX as u128) as usize,
            reason: "must be in 10..=60000",
        });
    }
    if opts.spin > Duration::from_secs(1) {
        return Err(ServeError::Option {
            option: "spin_us",
            value: opts.spin.as_micros().min(usize::MAX as u128) as usize,
            reason: "must be at most 1000000 (a longer spin delays signals and reloads)",
        });
    }
    if opts.queue_capacity == 0 || opts.queue_capacity > opts.max_clients * REQUESTS_PER_CLIENT {
        return Err(ServeError::Option {
            option: "queue_capacity",
            value: opts.queue_capacity,
            reason: "must be at least 1 and at most 4 per client (max_clients × 4)",
        });
    }
    Ok(())
}

/// Refuse an engine whose answers the response layout could not carry whole: more candidates
/// than [`crate::limits::LAYOUT_CANDIDATES`], or a hand whose vertex count is not the layout's.
/// (More points or samples than a request layout holds only leave capacity unused: requests are
/// bounded by their layout before the engine sees them.)
fn check_engine(engine: &Engine) -> Result<(), ServeError> {
    use crate::limits::{LAYOUT_CANDIDATES, LAYOUT_VERTS};
    let c = engine.capacities();
    if c.max_candidates > LAYOUT_CANDIDATES {
        let (capacity, value, layout) = ("max_candidates", c.max_candidates, LAYOUT_CANDIDATES);
        return Err(ServeError::Layout { capacity, value, layout });
    }
    let verts = engine.hand().hand.n_verts;
    if verts != LAYOUT_VERTS {
        return Err(ServeError::HandVerts { verts, layout: LAYOUT_VERTS });
    }
    Ok(())
}

fn open_ports(
    node: &Node<ipc::Service>,
    opts: &ServeOptions,
    model_id: &str,
) -> Result<Ports, ServeError> {
    let names = ServiceNames::new(&opts.prefix);
    let svc =
        |n: &str| -> Result<ServiceName, ServeError> { n.try_into().map_err(ipc("service name")) };
    // every client has a node on each service; monitors and the daemon come on top
    let nodes = opts.max_clients + MONITORS + 2;
    let results = node
        .service_builder(&svc(&names.results)?)
        .publish_subscribe::<GraspResponse>()
        .max_publishers(1)
        .max_subscribers(MONITORS)
        .max_nodes(nodes)
        .subscriber_max_buffer_size(4)
        .open_or_create()
        .map_err(ipc("open results service"))?;
    let results = results.publisher_builder().create().map_err(ipc("create results publisher"))?;
    let health = node
        .service_builder(&svc(&names.health)?)
        .publish_subscribe::<Health>()
        .max_publishers(1)
        .max_subscribers(opts.max_clients + MONITORS)
        .max_nodes(nodes)
        .history_size(1)
        .subscriber_max_buffer_size(2)
        .open_or_create()
        .map_err(ipc("open health service"))?;
    let heartbeat = Heartbeat::start(Fixed {
        service: names.health.clone(),
        period: opts.heartbeat,
        max_clients: opts.max_clients,
        queue_capacity: opts.queue_capacity,
        model_id: model_id.into(),
        config: node.config().clone(),
    })?;
    let req_ev = node
        .service_builder(&svc(&names.request_event)?)
        .event()
        .max_notifiers(opts.max_clients + MONITORS)
        .max_listeners(2)
        .max_nodes(nodes)
        .open_or_create()
        .map_err(ipc("open request event"))?;
    let listener = req_ev.listener_builder().create().map_err(ipc("create listener"))?;
    let resp_ev = node
        .service_builder(&svc(&names.response_event)?)
        .event()
        .max_notifiers(2)
        .max_listeners(opts.max_clients + MONITORS)
        .max_nodes(nodes)
        .open_or_create()
        .map_err(ipc("open response event"))?;
    let notifier = resp_ev.notifier_builder().create().map_err(ipc("create notifier"))?;
    let grasp = node
        .service_builder(&svc(&names.grasp)?)
        .request_response::<GraspRequest, GraspResponse>()
        .max_clients(opts.max_clients)
        .max_servers(1)
        .max_nodes(nodes)
        .max_active_requests_per_client(REQUESTS_PER_CLIENT)
        .max_response_buffer_size(REQUESTS_PER_CLIENT)
        .open_or_create()
        .map_err(ipc("open grasp service"))?;
    let server = grasp.server_builder().create().map_err(ipc("create server"))?;
    let (admin_service, admin) = open_admin(node, &svc(&names.admin)?)?;
    Ok(Ports {
        grasp,
        server,
        results,
        _health: health,
        heartbeat,
        listener,
        notifier,
        _admin_service: admin_service,
        admin,
    })
}

type AdminService = iceoryx2::service::port_factory::request_response::PortFactory<
    ipc::Service,
    AdminRequest,
    (),
    AdminResponse,
    (),
>;
type AdminServer =
    iceoryx2::port::server::Server<ipc::Service, AdminRequest, (), AdminResponse, ()>;

/// The admin service `{prefix}/admin` and its server port (up to [`MONITORS`] admin clients).
fn open_admin(
    node: &Node<ipc::Service>,
    name: &ServiceName,
) -> Result<(AdminService, AdminServer), ServeError> {
    let service = node
        .service_builder(name)
        .request_response::<AdminRequest, AdminResponse>()
        .max_clients(MONITORS)
        .max_servers(1)
        .max_nodes(MONITORS + 2)
        .open_or_create()
        .map_err(ipc("open admin service"))?;
    let server = service.server_builder().create().map_err(ipc("create admin server"))?;
    Ok((service, server))
}

/// The serving state: engine, ports, queue and counters.
struct Daemon<'e> {
    engine: &'e mut Engine,
    ports: Ports,
    queue: VecDeque<Queued>,
    capacity: usize,
    answer: Response,
    model_id: String,
    /// [`ServeOptions::before_work`] (always `None` without the feature `testing`).
    before_work: Option<fn(&GraspRequest)>,
    /// The daemon's own copy of the request being answered (docs/IPC.md, "Read once"): the
    /// request is copied here from the client's shared memory once, then validated and
    /// computed on; a client that rewrites its sent request cannot reach the arithmetic.
    request: Box<GraspRequest>,
    /// Engine time of recent answers (µs, moving average; 0 before the first): what the
    /// deadline check expects each queued request to cost.
    engine_us: u64,
    /// A reload loading on its own thread (requests are answered meanwhile).
    loading: Option<std::thread::JoinHandle<Result<Engine, String>>>,
    /// Admin requests waiting for the outcome of that reload.
    admin_waiting: Vec<AdminActive>,
    /// When the last reload started (the reload interval's rate limit).
    last_reload: Option<Instant>,
    /// [`ServeOptions::reload_interval`].
    reload_interval: Duration,
    /// A SIGHUP arrived within the reload interval: reload once it has passed.
    reload_deferred: bool,
}

type AdminActive =
    iceoryx2::active_request::ActiveRequest<ipc::Service, AdminRequest, (), AdminResponse, ()>;

impl Daemon<'_> {
    /// Stage 1: take every request waiting in shared memory into the queue, in the order
    /// found; when the queue is full, answer `Busy` at once. Returns whether any arrived.
    fn take_in(&mut self) -> bool {
        let mut got = false;
        loop {
            let active = match self.ports.server.receive() {
                Ok(Some(a)) => a,
                Ok(None) => break,
                Err(e) => {
                    tracing::warn!(error = ?e, "receive failed");
                    break;
                }
            };
            got = true;
            let id = Identity::of(active.payload());
            let t0 = Instant::now();
            let (ports, model_id) = (&self.ports, self.model_id.as_str());
            let now = super::clock::now_us();
            if id.expired(now) {
                if respond(ports, model_id, &active, &id, t0, 0, convert::expired) {
                    ports.heartbeat.beat().expired();
                }
                continue;
            }
            if self.queue.len() >= self.capacity {
                let capacity = self.capacity;
                if respond(ports, model_id, &active, &id, t0, 0, |out| convert::busy(out, capacity))
                {
                    ports.heartbeat.beat().busy();
                }
                continue;
            }
            // the work ahead: the queued requests and this one, at the recent engine time
            let ahead_us = (self.queue.len() as u64 + 1).saturating_mul(self.engine_us);
            if id.deadline_us != 0 && now.saturating_add(ahead_us) > id.deadline_us {
                let left_us = id.deadline_us - now;
                if respond(ports, model_id, &active, &id, t0, 0, |out| {
                    convert::busy_deadline(out, ahead_us, left_us)
                }) {
                    ports.heartbeat.beat().busy();
                }
                continue;
            }
            let position = self.queue.len() as u32;
            self.queue.push_back(Queued { active, taken_at: t0, position, id });
        }
        self.ports.heartbeat.beat().queued(self.queue.len());
        got
    }

    /// Whether the client of `active` is gone: its port is no longer registered with the
    /// service (it exited, or was killed and its node cleaned up). iceoryx2's
    /// `ActiveRequest::is_connected` is not used: when a new client takes a gone client's
    /// connection, the two requests' channel states collide and a live request reads as
    /// disconnected (docs/IPC.md, "Request identity"). A request abandoned by a client that
    /// lives on (timeout) is answered; that client discards the late reply.
    fn abandoned(&self, active: &Active) -> bool {
        let origin = active.origin();
        let mut listed = false;
        self.ports.grasp.dynamic_config().list_clients(|c| {
            if c.client_id == origin {
                listed = true;
                CallbackProgression::Stop
            } else {
                CallbackProgression::Continue
            }
        });
        !listed
    }

    /// Stage 2: answer the request at the head of the queue (or drop it if its client has
    /// gone). Returns false when the queue is empty.
    fn answer_next(&mut self) -> bool {
        let Some(q) = self.queue.pop_front() else { return false };
        self.ports.heartbeat.beat().queued(self.queue.len());
        if self.abandoned(&q.active) {
            self.ports.heartbeat.beat().abandoned();
            tracing::info!(request = q.id.request_id, "client gone; request dropped");
            return true;
        }
        let queue_us = q.taken_at.elapsed().as_micros().min(u32::MAX as u128) as u32;
        if q.id.expired(super::clock::now_us()) {
            let (ports, model_id) = (&self.ports, self.model_id.as_str());
            if respond(ports, model_id, &q.active, &q.id, q.taken_at, q.position, |out| {
                out.queue_us = queue_us;
                convert::expired(out);
            }) {
                ports.heartbeat.beat().expired();
            }
            return true;
        }
        // read once: from here on only the daemon's copy is read (docs/IPC.md, "Read once")
        copy_request(&mut self.request, q.active.payload() as *const GraspRequest);
        let Daemon { engine, answer, ports, model_id, before_work, request, engine_us, .. } = self;
        let request: &GraspRequest = request;
        let beat = ports.heartbeat.beat();
        let work = |out: &mut GraspResponse| {
            out.queue_us = queue_us;
            beat.working(true);
            let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                if let Some(hook) = before_work {
                    hook(request);
                }
                convert::with_request(request, |r| (r.refine, engine.infer(r, answer)))
            }));
            beat.working(false);
            match outcome {
                Ok(Ok((refine, Ok(())))) => {
                    if answer.warnings != 0 {
                        // one line per request, at info level: the reply carries the bits
                        tracing::info!(
                            warnings = format_args!("{:#x}", answer.warnings),
                            "implausible request answered (docs/ENGINE.md, plausibility warnings)"
                        );
                    }
                    convert::succeed(out, &refine, answer);
                    let t = u64::from(out.timings_us[timing::ENGINE_TOTAL]);
                    *engine_us = if *engine_us == 0 { t } else { (3 * *engine_us + t) / 4 };
                }
                Ok(Ok((_, Err(e)))) => {
                    tracing::info!(error = %e, "request refused by the engine");
                    convert::fail(out, &e, answer)
                }
                Ok(Err(refusal)) => {
                    tracing::info!(refusal = %refusal, "request refused");
                    convert::refuse(out, &refusal)
                }
                Err(_) => {
                    tracing::error!("answering panicked; answered Internal, serving on");
                    convert::internal(out)
                }
            }
        };
        let _ = respond(ports, model_id, &q.active, &q.id, q.taken_at, q.position, work);
        true
    }
}

impl Daemon<'_> {
    /// Whether a new reload must wait: the last one started less than the reload interval ago and none is loading now (a request while one loads
    /// joins it). Returns how long to wait.
    fn reload_too_soon(&self) -> Option<Duration> {
        if self.loading.is_some() {
            return None;
        }
        let since = self.last_reload?.elapsed();
        self.reload_interval.checked_sub(since).filter(|w| !w.is_zero())
    }

    /// Start loading a new engine with `r` on its own thread, unless a load is in flight.
    fn start_reload(&mut self, r: &Reload) {
        if self.loading.is_some() {
            return;
        }
        self.last_reload = Some(Instant::now());
        tracing::info!("reload requested; loading beside the serving thread");
        let load = Arc::clone(&r.load);
        match std::thread::Builder::new().name("partdex-reload".into()).spawn(move || load()) {
            Ok(h) => self.loading = Some(h),
            Err(e) => {
                let _ = self.finish_reload(Err(format!("cannot start the loading thread: {e}")));
            }
        }
    }

    /// If the load in flight is done, swap its engine in (or keep the old one) and answer the
    /// admin requests that wait for it.
    fn poll_reload(&mut self) {
        if !self.loading.as_ref().is_some_and(|h| h.is_finished()) {
            return;
        }
        let Some(h) = self.loading.take() else { return };
        let loaded = h.join().unwrap_or_else(|_| Err("the loading thread panicked".into()));
        let outcome = self.finish_reload(loaded);
        for active in std::mem::take(&mut self.admin_waiting) {
            let (code, error) = match &outcome {
                Ok(()) => (super::admin::outcome::OK, ""),
                Err(e) => (super::admin::outcome::FAILED, e.as_str()),
            };
            answer_admin_request(active, AdminResponse::new(code, &self.model_id, error));
        }
    }

    /// Check a loaded engine like the first (layouts, the same capacities) and swap it in, or
    /// keep the old one and report why not (logged, on the health service, and returned).
    fn finish_reload(&mut self, loaded: Result<Engine, String>) -> Result<(), String> {
        let caps = self.engine.capacities();
        let fresh = loaded.and_then(|e| {
            check_engine(&e).map_err(|x| x.to_string())?;
            if e.capacities() != caps {
                return Err(format!(
                    "capacities {:?} differ from the serving {caps:?}",
                    e.capacities()
                ));
            }
            Ok(e)
        });
        let beat = self.ports.heartbeat.beat();
        match fresh {
            Ok(engine) => {
                *self.engine = engine;
                self.answer = self.engine.response();
                self.model_id = shown_model_id(self.engine);
                beat.set_model_id(&self.model_id);
                beat.reload_succeeded();
                tracing::info!(model = %self.model_id, "reloaded; serving the new engine");
                Ok(())
            }
            Err(e) => {
                tracing::error!(error = %e, "reload failed; the old engine serves on");
                let mut text = [0; ERROR_BYTES];
                let _ = write!(convert::FixedText::new(&mut text), "reload failed: {e}");
                beat.failed(&text);
                Err(format!("reload failed: {}", crate::escape::escaped_max(&e, 512)))
            }
        }
    }

    /// Take every waiting admin request (docs/IPC.md, "Running as a service"): a reload starts
    /// one (or joins the one in flight) and is answered when it is done; anything else at once.
    fn take_admin(&mut self, reload: Option<&Reload>) {
        use super::admin::{command, outcome};
        while let Ok(Some(active)) = self.ports.admin.receive() {
            let req = *active.payload();
            let refusal = if req.schema_version != SCHEMA_VERSION {
                (outcome::SCHEMA_MISMATCH, "schema_version differs from the daemon's".to_string())
            } else if req.command != command::RELOAD {
                (outcome::UNKNOWN_COMMAND, format!("unknown admin command {}", req.command))
            } else if let Some(wait) = reload.and(self.reload_too_soon()) {
                let why = format!(
                    "a reload started less than {} ms ago; ask again in {} ms",
                    self.reload_interval.as_millis(),
                    wait.as_millis()
                );
                (outcome::RATE_LIMITED, why)
            } else if let Some(r) = reload {
                self.start_reload(r);
                self.admin_waiting.push(active);
                continue;
            } else {
                let why = "this daemon has no reload source (started without one)";
                (outcome::NOT_CONFIGURED, why.to_string())
            };
            answer_admin_request(active, AdminResponse::new(refusal.0, &self.model_id, &refusal.1));
        }
    }
}

/// Send `reply` to an admin request (logged if it cannot be sent).
fn answer_admin_request(active: AdminActive, reply: AdminResponse) {
    match active.loan_uninit() {
        Ok(l) => {
            if let Err(e) = l.write_payload(reply).send() {
                tracing::warn!(error = ?e, "admin answer not sent");
            }
        }
        Err(e) => tracing::warn!(error = ?e, "cannot loan an admin answer"),
    }
}

/// A request of all zeros on the heap (115 KiB: not through the stack).
fn zeroed_request() -> Box<GraspRequest> {
    let layout = std::alloc::Layout::new::<GraspRequest>();
    // SAFETY: the layout is GraspRequest's (not zero-sized); GraspRequest is integers, floats
    // and arrays of them, for which all-zero bytes are a valid value; the pointer comes from
    // the global allocator with that layout, as Box::from_raw requires.
    unsafe {
        let p = std::alloc::alloc_zeroed(layout).cast::<GraspRequest>();
        if p.is_null() {
            std::alloc::handle_alloc_error(layout);
        }
        Box::from_raw(p)
    }
}

/// Fail with [`ServeError::AlreadyServing`] when a live daemon serves `prefix` already (its
/// grasp service has a server whose process lives), instead of iceoryx2's error about a
/// second server port.
fn refuse_a_second_daemon(node: &Node<ipc::Service>, prefix: &str) -> Result<(), ServeError> {
    let names = ServiceNames::new(prefix);
    let Ok(name) = ServiceName::new(names.grasp.as_str()) else { return Ok(()) };
    let Ok(grasp) =
        node.service_builder(&name).request_response::<GraspRequest, GraspResponse>().open()
    else {
        return Ok(());
    };
    let mut server = None;
    grasp.dynamic_config().list_servers(|s| {
        server = Some(s.node_id);
        CallbackProgression::Stop
    });
    let Some(id) = server else { return Ok(()) };
    match Node::<ipc::Service>::state_of(node.config(), id) {
        Ok(Some(NodeState::Alive(_))) => {
            let pid = id.pid::<ipc::Service>().map(|p| p.value() as u32).unwrap_or(0);
            Err(ServeError::AlreadyServing { prefix: prefix.into(), pid })
        }
        _ => Ok(()),
    }
}

/// The engine's model id as replies, the heartbeat and the log show it: it comes from the
/// model file, so it is escaped (`crate::escape`) and bounded to the layout's bytes.
fn shown_model_id(engine: &Engine) -> String {
    crate::escape::escaped_max(&engine.model().model_id, MODEL_ID_BYTES - 1).to_string()
}

/// Serve requests with `engine` until SIGINT/SIGTERM (or `max_requests`).
///
/// Refuses to start if an option is out of range or the engine's answers would not fit the
/// response layout ([`ServeError::Layout`], [`ServeError::HandVerts`]).
pub fn serve(engine: &mut Engine, opts: &ServeOptions) -> Result<ServeStats, ServeError> {
    check_options(opts)?;
    check_engine(engine)?;
    let root = super::root::IpcRoot::resolve(opts.ipc_root.as_deref())?;
    let config = root.config()?;
    let node = NodeBuilder::new()
        .name(&"partdex-infer".try_into().map_err(ipc("node name"))?)
        .config(&config)
        .create::<ipc::Service>()
        .map_err(ipc("create node"))?;
    let cleaned = node.try_cleanup_dead_nodes();
    tracing::info!(?cleaned, root = %root.path().display(), "removed resources of dead nodes");
    refuse_a_second_daemon(&node, &opts.prefix)?;
    let model_id = shown_model_id(engine);
    let ports = open_ports(&node, opts, &model_id)?;
    let answer = engine.response();
    tracing::info!(prefix = %opts.prefix, wait = ?opts.wait, model = %model_id, isa = %engine.isa(),
        max_clients = opts.max_clients, queue = opts.queue_capacity, "serving");
    let mut d = Daemon {
        engine,
        ports,
        queue: VecDeque::with_capacity(opts.queue_capacity),
        capacity: opts.queue_capacity,
        answer,
        model_id,
        #[cfg(feature = "testing")]
        before_work: opts.before_work,
        #[cfg(not(feature = "testing"))]
        before_work: None,
        request: zeroed_request(),
        engine_us: 0,
        loading: None,
        admin_waiting: Vec::new(),
        last_reload: None,
        reload_interval: opts.reload_interval,
        reload_deferred: false,
    };
    let mut upkeep = Upkeep { node: &node, opts, next_cleanup: Instant::now() };
    'serving: loop {
        // take in, answer one, take in again: a request waits behind at most the requests
        // that were queued when it was taken in
        let mut got = d.take_in();
        while d.answer_next() {
            got |= d.take_in();
            if !upkeep.go_on(&mut d) {
                break 'serving;
            }
        }
        if !upkeep.go_on(&mut d) || !idle(&mut d, &mut upkeep, got) {
            break;
        }
    }
    let s = d.ports.heartbeat.beat().stats();
    tracing::info!(
        served = s.served,
        errors = s.errors,
        busy = s.busy,
        abandoned = s.abandoned,
        "stopped"
    );
    Ok(s)
}

/// What runs between answers too, so that neither a signal nor the cleanup waits for the
/// queue to run dry: dead-node cleanup (a killed client's ports stay registered until someone
/// removes them) once per heartbeat period, a requested reload ([`Reload`]), and the stop
/// conditions.
struct Upkeep<'n> {
    node: &'n Node<ipc::Service>,
    opts: &'n ServeOptions,
    next_cleanup: Instant,
}

impl Upkeep<'_> {
    /// Do the periodic work; false when the daemon must stop (signal or `max_requests`).
    fn go_on(&mut self, d: &mut Daemon<'_>) -> bool {
        if let Some(r) = &self.opts.reload {
            if r.requested.swap(false, Ordering::AcqRel) {
                match d.reload_too_soon() {
                    Some(wait) if !d.reload_deferred => {
                        tracing::warn!(
                            wait_ms = wait.as_millis() as u64,
                            "reload signal deferred: the last reload started too recently"
                        );
                        d.reload_deferred = true;
                    }
                    Some(_) => {}
                    None => d.start_reload(r),
                }
            }
            // a deferred SIGHUP reloads once the interval has passed (files replaced twice in
            // quick succession still end up served)
            if d.reload_deferred && d.reload_too_soon().is_none() {
                d.reload_deferred = false;
                d.start_reload(r);
            }
        }
        d.take_admin(self.opts.reload.as_ref());
        d.poll_reload();
        if Instant::now() >= self.next_cleanup {
            let _ = self.node.try_cleanup_dead_nodes();
            self.next_cleanup = Instant::now() + self.opts.heartbeat;
        }
        if self.opts.max_requests.is_some_and(|m| d.ports.heartbeat.beat().stats().served >= m) {
            return false;
        }
        if self.node.wait(Duration::ZERO).is_err() {
            tracing::info!("termination requested");
            return false;
        }
        true
    }
}

/// Wait for the next request as `--wait` says (spin a while after work if `got`, then block on
/// the listener with a timeout of at most 100 ms and the heartbeat period). False when the
/// daemon must stop.
fn idle(d: &mut Daemon<'_>, upkeep: &mut Upkeep<'_>, got: bool) -> bool {
    let (opts, server) = (upkeep.opts, &d.ports.server);
    if got && opts.wait == WaitMode::SpinThenBlock {
        let until = Instant::now() + opts.spin;
        while Instant::now() < until && !server.has_requests().unwrap_or(true) {
            std::hint::spin_loop();
        }
        if server.has_requests().unwrap_or(false) {
            return true;
        }
    }
    if opts.wait == WaitMode::Spin {
        std::hint::spin_loop();
        return true;
    }
    let timeout = Duration::from_millis(100).min(opts.heartbeat);
    if server.has_requests().unwrap_or(false) {
        return true;
    }
    if let Err(e) = d.ports.listener.timed_wait(|_| {}, timeout.max(Duration::from_micros(100))) {
        tracing::info!(error = ?e, "wait interrupted");
        return upkeep.go_on(d);
    }
    true
}

/// Copy the request in the client's shared memory into the daemon's own `dst`, once: the
/// bytes the daemon then validates are the bytes it computes on, whatever the client writes
/// into its sent request afterwards (docs/IPC.md, "Read once").
fn copy_request(dst: &mut GraspRequest, src: *const GraspRequest) {
    const WORDS: usize = std::mem::size_of::<GraspRequest>() / 8;
    const _: () = assert!(std::mem::size_of::<GraspRequest>().is_multiple_of(8));
    const _: () = assert!(std::mem::align_of::<GraspRequest>() >= 8);
    let (src, dst) = (src.cast::<u64>(), (dst as *mut GraspRequest).cast::<u64>());
    for i in 0..WORDS {
        // SAFETY: `src` points to a whole GraspRequest in the received sample, which stays
        // mapped while the active request lives, and `dst` to the daemon's own, not
        // overlapping; both are 8-aligned and `WORDS` words long (asserted above). The client
        // may write its segment meanwhile, so the sample is read with volatile word loads (the
        // usual reading of memory another process shares) and the copy can be torn; every bit
        // pattern is a valid GraspRequest (integers, floats and byte arrays), and validation
        // runs on the copy, so a torn copy is at worst refused or answered for what it holds.
        unsafe { dst.add(i).write(src.add(i).read_volatile()) };
    }
}

/// Loan a response for `active`, let `fill` write it, stamp the identity, sequence and
/// timings, publish a copy on the results service, send it and wake the clients. Returns false
/// if no response could be loaned (the request is lost; counted as an error).
fn respond(
    ports: &Ports,
    model_id: &str,
    active: &Active,
    id: &Identity,
    t0: Instant,
    position: u32,
    fill: impl FnOnce(&mut GraspResponse),
) -> bool {
    // debug level: at the default info level no span is recorded, so serving stays allocation-free
    let span = tracing::debug_span!("request", id = id.request_id);
    let _enter = span.enter();
    let Ok(loaned) = active.loan_uninit() else {
        // cannot happen while each request gets one response and the service holds
        // REQUESTS_PER_CLIENT per client; counted as an error so that it shows in the heartbeat
        tracing::error!("cannot loan a response; request dropped unanswered");
        let mut text = [0; ERROR_BYTES];
        let _ = write_str(&mut text, "a response could not be loaned; request lost");
        ports.heartbeat.beat().failed(&text);
        return false;
    };
    // SAFETY: placement_default fully initialises the loaned, properly aligned payload.
    let mut resp = unsafe {
        let mut loaned = loaned;
        GraspResponse::placement_default(loaned.payload_mut().as_mut_ptr());
        loaned.assume_init()
    };
    let out: &mut GraspResponse = &mut resp;
    convert::begin(out, id.client_id, id.request_id, model_id);
    fill(out);
    let failed = out.status != Status::Ok.code();
    out.daemon_seq = ports.heartbeat.beat().answered(failed.then_some(&out.error));
    out.queue_position = position;
    out.timings_us[timing::DAEMON_TOTAL] = t0.elapsed().as_micros().min(u32::MAX as u128) as u32;
    tracing::debug!(
        status = out.status,
        engine_us = out.timings_us[timing::ENGINE_TOTAL],
        "answered"
    );
    if let Ok(copy) = ports.results.loan_uninit() {
        // SAFETY: GraspResponse is plain old data; the copy writes every byte of the
        // loaned payload before assume_init.
        let copy = unsafe {
            let mut copy = copy;
            std::ptr::copy_nonoverlapping(
                out as *const GraspResponse,
                copy.payload_mut().as_mut_ptr(),
                1,
            );
            copy.assume_init()
        };
        let _ = copy.send();
    }
    if let Err(e) = resp.send() {
        tracing::info!(error = ?e, "client gone before its response was sent");
    }
    let _ = ports.notifier.notify();
    true
}
