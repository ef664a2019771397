//! The daemon loop behind `partdex-infer serve`: answers every request with a status, publishes
//! every response and a heartbeat, never dies on bad input, shuts down on SIGINT/SIGTERM.

use std::time::{Duration, Instant};

use iceoryx2::prelude::*;

use super::convert;
use super::types::*;
use super::ServiceNames;
use crate::engine::Engine;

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

/// Daemon options.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// Service prefix.
    pub prefix: String,
    /// Waiting strategy.
    pub wait: WaitMode,
    /// Poll window of [`WaitMode::SpinThenBlock`].
    pub spin: Duration,
    /// Heartbeat period.
    pub heartbeat: Duration,
    /// Most clients connected at once.
    pub max_clients: usize,
    /// Stop after this many requests (for tests and benchmarks; `None` = serve until signalled).
    pub max_requests: Option<u64>,
}

impl Default for ServeOptions {
    fn default() -> Self {
        Self {
            prefix: super::DEFAULT_PREFIX.into(),
            wait: WaitMode::SpinThenBlock,
            spin: Duration::from_micros(200),
            heartbeat: Duration::from_millis(500),
            max_clients: 16,
            max_requests: None,
        }
    }
}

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
}

fn ipc<E: std::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> ServeError {
    move |e| ServeError::Ipc { what, detail: format!("{e:?}") }
}

/// Counters of a serving session.
#[derive(Debug, Clone, Copy, Default)]
pub struct ServeStats {
    /// Requests answered.
    pub served: u64,
    /// Of which with an error status.
    pub errors: u64,
}

/// Serve requests with `engine` until SIGINT/SIGTERM (or `max_requests`).
pub fn serve(engine: &mut Engine, opts: &ServeOptions) -> Result<ServeStats, ServeError> {
    let names = ServiceNames::new(&opts.prefix);
    let node = NodeBuilder::new()
        .name(&"partdex-infer".try_into().map_err(ipc("node name"))?)
        .create::<ipc::Service>()
        .map_err(ipc("create node"))?;
    let cleaned = node.try_cleanup_dead_nodes();
    tracing::info!(?cleaned, "removed resources of dead nodes");
    let svc =
        |n: &str| -> Result<ServiceName, ServeError> { n.try_into().map_err(ipc("service name")) };
    let grasp = node
        .service_builder(&svc(&names.grasp)?)
        .request_response::<GraspRequest, GraspResponse>()
        .max_clients(opts.max_clients)
        .max_servers(1)
        .max_active_requests_per_client(2)
        .max_response_buffer_size(2)
        .open_or_create()
        .map_err(ipc("open grasp service"))?;
    let server = grasp.server_builder().create().map_err(ipc("create server"))?;
    let results = node
        .service_builder(&svc(&names.results)?)
        .publish_subscribe::<GraspResponse>()
        .max_publishers(1)
        .max_subscribers(8)
        .subscriber_max_buffer_size(4)
        .open_or_create()
        .map_err(ipc("open results service"))?;
    let results_pub =
        results.publisher_builder().create().map_err(ipc("create results publisher"))?;
    let health = node
        .service_builder(&svc(&names.health)?)
        .publish_subscribe::<Health>()
        .max_publishers(1)
        .max_subscribers(8)
        .history_size(1)
        .subscriber_max_buffer_size(2)
        .open_or_create()
        .map_err(ipc("open health service"))?;
    let health_pub = health.publisher_builder().create().map_err(ipc("create health publisher"))?;
    let req_ev = node
        .service_builder(&svc(&names.request_event)?)
        .event()
        .open_or_create()
        .map_err(ipc("open request event"))?;
    let listener = req_ev.listener_builder().create().map_err(ipc("create listener"))?;
    let resp_ev = node
        .service_builder(&svc(&names.response_event)?)
        .event()
        .open_or_create()
        .map_err(ipc("open response event"))?;
    let notifier = resp_ev.notifier_builder().create().map_err(ipc("create notifier"))?;

    let model_id = engine.model().model_id.clone();
    let mut model_id_bytes = [0u8; MODEL_ID_BYTES];
    write_str(&mut model_id_bytes, &model_id);
    let mut answer = engine.response();
    let mut stats = ServeStats::default();
    let mut last_error = [0u8; ERROR_BYTES];
    let started = Instant::now();
    let mut next_beat = Instant::now();
    tracing::info!(prefix = %opts.prefix, wait = ?opts.wait, model = %model_id, variant = %engine.variant(), "serving");
    loop {
        // answer everything that is waiting
        let mut got = false;
        loop {
            let active = match server.receive() {
                Ok(Some(a)) => a,
                Ok(None) => break,
                Err(e) => {
                    tracing::warn!(error = ?e, "receive failed");
                    break;
                }
            };
            got = true;
            let t0 = Instant::now();
            // debug level: at the default info level no span is recorded, so serving stays allocation-free
            let span = tracing::debug_span!("request", id = active.request_id);
            let _enter = span.enter();
            let Ok(loaned) = active.loan_uninit() else {
                tracing::warn!("cannot loan a response; request dropped");
                continue;
            };
            // SAFETY: placement_default fully initialises the loaned, properly aligned payload.
            let mut resp = unsafe {
                let mut loaned = loaned;
                GraspResponse::placement_default(loaned.payload_mut().as_mut_ptr());
                loaned.assume_init()
            };
            let out: &mut GraspResponse = &mut resp;
            convert::begin(out, active.request_id, &model_id);
            match convert::with_request(&active, |r| engine.infer(r, &mut answer)) {
                Ok(Ok(())) => convert::succeed(out, &answer),
                Ok(Err(e)) => {
                    tracing::info!(error = %e, "request refused by the engine");
                    convert::fail(out, &e, &answer)
                }
                Err(refusal) => {
                    tracing::info!(
                        field = refusal.field,
                        reason = refusal.reason,
                        "request refused"
                    );
                    convert::refuse(out, &refusal)
                }
            }
            out.timings_us[7] = t0.elapsed().as_micros().min(u32::MAX as u128) as u32;
            stats.served += 1;
            if out.status != Status::Ok.code() {
                stats.errors += 1;
                last_error = out.error;
            }
            tracing::debug!(status = out.status, engine_us = out.timings_us[6], "answered");
            if let Ok(copy) = results_pub.loan_uninit() {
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
            let _ = notifier.notify();
            drop(active);
        }
        if Instant::now() >= next_beat {
            if let Ok(h) = health_pub.loan_uninit() {
                let h = h.write_payload(Health {
                    schema_version: SCHEMA_VERSION,
                    pid: std::process::id(),
                    uptime_ms: started.elapsed().as_millis() as u64,
                    served: stats.served,
                    errors: stats.errors,
                    last_error,
                    model_id: model_id_bytes,
                });
                let _ = h.send();
            }
            next_beat = Instant::now() + opts.heartbeat;
        }
        if opts.max_requests.is_some_and(|m| stats.served >= m) {
            break;
        }
        if node.wait(Duration::ZERO).is_err() {
            tracing::info!("termination requested");
            break;
        }
        if got && opts.wait == WaitMode::SpinThenBlock {
            let until = Instant::now() + opts.spin;
            while Instant::now() < until && !server.has_requests().unwrap_or(true) {
                std::hint::spin_loop();
            }
            if server.has_requests().unwrap_or(false) {
                continue;
            }
        }
        match opts.wait {
            WaitMode::Spin => std::hint::spin_loop(),
            _ => {
                let timeout = next_beat
                    .saturating_duration_since(Instant::now())
                    .min(Duration::from_millis(100));
                if server.has_requests().unwrap_or(false) {
                    continue;
                }
                if let Err(e) = listener.timed_wait(|_| {}, timeout.max(Duration::from_micros(100)))
                {
                    tracing::info!(error = ?e, "wait interrupted");
                    if node.wait(Duration::ZERO).is_err() {
                        break;
                    }
                }
            }
        }
    }
    tracing::info!(served = stats.served, errors = stats.errors, "stopped");
    Ok(stats)
}
