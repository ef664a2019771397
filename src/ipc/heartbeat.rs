//! The daemon's heartbeat, published from a thread of its own (with its own iceoryx2 node), so
//! that it keeps its period while the serving loop works on a long request. The serving loop
//! counts into it (the daemon keeps no other copy of its counters) and marks when a request's
//! work starts and ends;
//! the heartbeat says how long the current request has been running (`Health::working_ms`), so
//! a stuck engine shows as a fresh heartbeat with a growing `working_ms`, and a stopped or dead
//! process as a stale one (docs/IPC.md, "Liveness").

use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime};

use iceoryx2::prelude::*;

use super::error::{ServeError, ServeStats};
use super::types::*;

/// Microseconds since the Unix epoch (0 if the clock is before it).
pub fn unix_us() -> u64 {
    SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map(|d| d.as_micros().min(u64::MAX as u128) as u64)
        .unwrap_or(0)
}

/// The daemon's counters, written by the serving loop and read by the heartbeat thread
/// (atomics and one short lock; nothing allocates).
#[derive(Debug)]
pub struct Beat {
    served: AtomicU64,
    errors: AtomicU64,
    busy: AtomicU64,
    expired: AtomicU64,
    abandoned: AtomicU64,
    queued: AtomicU32,
    /// Unix µs when the current request's work started; 0 when idle.
    working_since_us: AtomicU64,
    last_error: Mutex<[u8; ERROR_BYTES]>,
    /// The serving model's id (changes on a reload).
    model_id: Mutex<[u8; MODEL_ID_BYTES]>,
    stop: AtomicBool,
}

impl Beat {
    /// Count an answer sent; `error` is its error text when its status is not `Ok`. Returns
    /// the answer's number among all answers (1, 2, …: `GraspResponse::daemon_seq`).
    pub fn answered(&self, error: Option<&[u8; ERROR_BYTES]>) -> u64 {
        if let Some(text) = error {
            self.failed(text);
        }
        self.served.fetch_add(1, Ordering::Relaxed) + 1
    }

    /// Count an error (with its text) that is not an answer sent.
    pub fn failed(&self, text: &[u8; ERROR_BYTES]) {
        self.errors.fetch_add(1, Ordering::Relaxed);
        // a second guard besides the escaping of every error text (docs/INPUTS.md): no
        // control character reaches the heartbeat every client reads
        let mut clean = *text;
        crate::escape::scrub(&mut clean);
        if let Ok(mut e) = self.last_error.lock() {
            *e = clean;
        }
    }

    /// Count a request answered `Busy`.
    pub fn busy(&self) {
        self.busy.fetch_add(1, Ordering::Relaxed);
    }

    /// Count a request answered `Expired`.
    pub fn expired(&self) {
        self.expired.fetch_add(1, Ordering::Relaxed);
    }

    /// Count a request dropped because its client had gone.
    pub fn abandoned(&self) {
        self.abandoned.fetch_add(1, Ordering::Relaxed);
    }

    /// Record the queue's length.
    pub fn queued(&self, n: usize) {
        self.queued.store(n.min(u32::MAX as usize) as u32, Ordering::Relaxed);
    }

    /// The counters so far.
    pub fn stats(&self) -> ServeStats {
        ServeStats {
            served: self.served.load(Ordering::Relaxed),
            errors: self.errors.load(Ordering::Relaxed),
            busy: self.busy.load(Ordering::Relaxed),
            expired: self.expired.load(Ordering::Relaxed),
            abandoned: self.abandoned.load(Ordering::Relaxed),
        }
    }

    /// Clear `last_error` if it reports a failed reload (after a reload that succeeded).
    pub fn reload_succeeded(&self) {
        if let Ok(mut e) = self.last_error.lock() {
            if e.starts_with(b"reload failed") {
                *e = [0; ERROR_BYTES];
            }
        }
    }

    /// Record the model id the heartbeats carry from now on (after a reload).
    pub fn set_model_id(&self, id: &str) {
        let mut text = [0u8; MODEL_ID_BYTES];
        let _ = write_str(&mut text, id);
        if let Ok(mut m) = self.model_id.lock() {
            *m = text;
        }
    }

    /// Mark the start (`true`) or the end (`false`) of a request's work.
    pub fn working(&self, on: bool) {
        self.working_since_us.store(if on { unix_us().max(1) } else { 0 }, Ordering::Relaxed);
    }
}

/// The heartbeat thread; stopped and joined when dropped.
#[derive(Debug)]
pub struct Heartbeat {
    beat: Arc<Beat>,
    thread: Option<JoinHandle<()>>,
}

/// What every heartbeat repeats.
#[derive(Debug, Clone)]
pub struct Fixed {
    /// The health service's name.
    pub service: String,
    /// Period.
    pub period: Duration,
    /// Clients the daemon accepts.
    pub max_clients: usize,
    /// Capacity of the request queue.
    pub queue_capacity: usize,
    /// Model identifier at the start ([`Beat::set_model_id`] changes it).
    pub model_id: String,
    /// The iceoryx2 settings of the daemon's nodes (its IPC root, [`super::root`]).
    pub config: Config,
}

impl Heartbeat {
    /// Start the thread; returns once its publisher exists (the health service must exist).
    pub fn start(fixed: Fixed) -> Result<Self, ServeError> {
        let beat = Arc::new(Beat {
            served: AtomicU64::new(0),
            errors: AtomicU64::new(0),
            busy: AtomicU64::new(0),
            expired: AtomicU64::new(0),
            abandoned: AtomicU64::new(0),
            queued: AtomicU32::new(0),
            working_since_us: AtomicU64::new(0),
            last_error: Mutex::new([0; ERROR_BYTES]),
            model_id: Mutex::new([0; MODEL_ID_BYTES]),
            stop: AtomicBool::new(false),
        });
        beat.set_model_id(&fixed.model_id);
        let (ready_tx, ready_rx) = mpsc::channel();
        let shared = beat.clone();
        let thread = std::thread::Builder::new()
            .name("partdex-heartbeat".into())
            .spawn(move || run(shared, fixed, ready_tx))
            .map_err(|e| ServeError::Ipc {
                what: "start heartbeat thread",
                detail: e.to_string(),
            })?;
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(Self { beat, thread: Some(thread) }),
            Ok(Err(e)) => {
                let _ = thread.join();
                Err(e)
            }
            Err(_) => {
                let _ = thread.join();
                Err(ServeError::Ipc { what: "start heartbeat thread", detail: "it exited".into() })
            }
        }
    }

    /// The shared state the serving loop writes.
    pub fn beat(&self) -> &Beat {
        &self.beat
    }
}

impl Drop for Heartbeat {
    fn drop(&mut self) {
        self.beat.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            t.thread().unpark();
            let _ = t.join();
        }
    }
}

fn ipc<E: std::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> ServeError {
    move |e| ServeError::Ipc { what, detail: format!("{e:?}") }
}

fn run(beat: Arc<Beat>, fixed: Fixed, ready: mpsc::Sender<Result<(), ServeError>>) {
    let setup = || -> Result<_, ServeError> {
        let node = NodeBuilder::new()
            .name(&"partdex-infer-heartbeat".try_into().map_err(ipc("node name"))?)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .config(&fixed.config)
            .create::<ipc::Service>()
            .map_err(ipc("create heartbeat node"))?;
        let name: ServiceName = fixed.service.as_str().try_into().map_err(ipc("service name"))?;
        let service = node
            .service_builder(&name)
            .publish_subscribe::<Health>()
            .open()
            .map_err(ipc("open health service"))?;
        let publisher =
            service.publisher_builder().create().map_err(ipc("create health publisher"))?;
        Ok((node, service, publisher))
    };
    let (_node, _service, publisher) = match setup() {
        Ok(p) => {
            let _ = ready.send(Ok(()));
            p
        }
        Err(e) => {
            let _ = ready.send(Err(e));
            return;
        }
    };
    let started = Instant::now();
    while !beat.stop.load(Ordering::Acquire) {
        let now = unix_us();
        let since = beat.working_since_us.load(Ordering::Relaxed);
        let last_error = beat.last_error.lock().map(|e| *e).unwrap_or([0; ERROR_BYTES]);
        let model_id = beat.model_id.lock().map(|m| *m).unwrap_or([0; MODEL_ID_BYTES]);
        if let Ok(h) = publisher.loan_uninit() {
            let h = h.write_payload(Health {
                schema_version: SCHEMA_VERSION,
                pid: std::process::id(),
                sent_unix_us: now,
                period_ms: fixed.period.as_millis().min(u32::MAX as u128) as u32,
                max_clients: fixed.max_clients as u32,
                queue_capacity: fixed.queue_capacity as u32,
                queued: beat.queued.load(Ordering::Relaxed),
                busy: beat.busy.load(Ordering::Relaxed),
                abandoned: beat.abandoned.load(Ordering::Relaxed),
                working_ms: if since == 0 { 0 } else { now.saturating_sub(since) / 1000 },
                uptime_ms: started.elapsed().as_millis() as u64,
                served: beat.served.load(Ordering::Relaxed),
                errors: beat.errors.load(Ordering::Relaxed),
                last_error,
                model_id,
                clock_us: super::clock::now_us(),
                expired: beat.expired.load(Ordering::Relaxed),
            });
            let _ = h.send();
        }
        let next = Instant::now() + fixed.period;
        while !beat.stop.load(Ordering::Acquire) {
            let left = next.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            std::thread::park_timeout(left);
        }
    }
}
