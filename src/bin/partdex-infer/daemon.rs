//! `serve` and `paths`: the daemon's settings from flags, its config file and the defaults
//! (`partdex::paths`), and its reload on SIGHUP.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

use partdex::engine::Engine;
use partdex::files::load_engine;
use partdex::ipc::server::{Reload, ServeOptions, WaitMode};
use partdex::paths::{DaemonConfig, Lookup, Paths};

use crate::args::EngineArgs;
use crate::cli::Wait;

/// `serve`'s own flags (the engine's are [`EngineArgs`]).
pub struct ServeFlags {
    /// `--config`.
    pub config: Option<PathBuf>,
    /// `--prefix`.
    pub prefix: Option<String>,
    /// `--wait`.
    pub wait: Option<Wait>,
    /// `--spin-us`.
    pub spin_us: Option<u64>,
    /// `--heartbeat-ms`.
    pub heartbeat_ms: Option<u64>,
    /// `--max-clients`.
    pub max_clients: Option<usize>,
    /// `--queue`.
    pub queue: Option<usize>,
    /// `--max-requests`.
    pub max_requests: Option<u64>,
    /// `--reload-interval-ms`.
    pub reload_interval_ms: Option<u64>,
    /// `--ipc-root`.
    pub ipc_root: Option<PathBuf>,
}

/// Read the config file (flag, then `PARTDEX_CONFIG`, if any) and resolve the paths; the
/// daemon's (`serve`) never fall back to `weights/` in the current directory.
fn settings(
    config: Option<PathBuf>,
    engine: &EngineArgs,
    daemon: bool,
) -> Result<(Paths, DaemonConfig), String> {
    let mut lookup = engine.lookup(config);
    lookup.no_checkout = daemon;
    let cfg = match lookup.config_file().value {
        Some(p) => DaemonConfig::load(&p).map_err(|e| e.to_string())?,
        None => DaemonConfig::default(),
    };
    let paths = lookup.resolve(Some(&cfg));
    Ok((paths, cfg))
}

/// `paths`: print what was resolved and from where; exit status 1 if a file is missing.
pub fn paths(config: Option<PathBuf>, engine: &EngineArgs) -> Result<(), String> {
    let (paths, _) = settings(config, engine, false)?;
    crate::output::print(&paths.report())?;
    paths.check().map_err(|e| e.to_string())
}

/// `reload`: ask the daemon under `prefix` (else the config's `prefix`, else the default) to
/// reload, and print the model it then serves.
pub fn reload(
    prefix: Option<String>,
    config: Option<PathBuf>,
    ipc_root: Option<PathBuf>,
    timeout_ms: u64,
) -> Result<(), String> {
    let lookup = Lookup { config_flag: config, ..Lookup::default() }.with_env();
    let cfg = match lookup.config_file().value {
        Some(f) => DaemonConfig::load(&f).map_err(|e| e.to_string())?,
        None => DaemonConfig::default(),
    };
    let prefix = prefix.or(cfg.prefix).unwrap_or_else(|| partdex::ipc::DEFAULT_PREFIX.to_string());
    let root = ipc_root.or(cfg.ipc_root);
    let timeout = std::time::Duration::from_millis(timeout_ms);
    let model = partdex::ipc::admin::request_reload(&prefix, root.as_deref(), timeout)
        .map_err(|e| e.to_string())?;
    crate::output::println(&format!("reloaded: serving {model}"))
}

/// The daemon's options: flags, then the config, then the defaults.
// the struct update fills the test hook `before_work`, which exists with the feature `testing`
#[allow(clippy::needless_update)]
fn options(f: &ServeFlags, cfg: &DaemonConfig, reload: Reload) -> ServeOptions {
    let max_clients = f.max_clients.or(cfg.max_clients).unwrap_or(16);
    ServeOptions {
        prefix: f
            .prefix
            .clone()
            .or_else(|| cfg.prefix.clone())
            .unwrap_or_else(|| partdex::ipc::DEFAULT_PREFIX.into()),
        wait: f
            .wait
            .map(Wait::mode)
            .or(cfg.wait.map(WaitMode::from))
            .unwrap_or(WaitMode::SpinThenBlock),
        spin: Duration::from_micros(f.spin_us.or(cfg.spin_us).unwrap_or(200)),
        heartbeat: Duration::from_millis(f.heartbeat_ms.or(cfg.heartbeat_ms).unwrap_or(500)),
        max_clients,
        queue_capacity: f.queue.or(cfg.queue).unwrap_or(max_clients.saturating_mul(2)),
        max_requests: f.max_requests,
        reload: Some(reload),
        reload_interval: f
            .reload_interval_ms
            .or(cfg.reload_interval_ms)
            .map_or(partdex::ipc::admin::DEFAULT_RELOAD_INTERVAL, Duration::from_millis),
        ipc_root: f.ipc_root.clone().or_else(|| cfg.ipc_root.clone()),
        ..ServeOptions::default()
    }
}

/// `serve`: SIGHUP handler first (so that a reload request never kills the daemon once it is
/// registered), then the settings, the engine, and the serving loop.
pub fn serve(f: ServeFlags, engine: EngineArgs) -> Result<(), String> {
    let requested = Arc::new(AtomicBool::new(false));
    signal_hook::flag::register(signal_hook::consts::SIGHUP, requested.clone())
        .map_err(|e| format!("cannot handle SIGHUP: {e}"))?;
    let (paths, cfg) = settings(f.config.clone(), &engine, true)?;
    paths.check().map_err(|e| e.to_string())?;
    let files = engine.files_with(&paths, &cfg);
    let caps = files.caps;
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    if caps.threads > cores {
        tracing::warn!(
            threads = caps.threads,
            cores,
            "more worker threads than cores: they compete with each other and answers slow down"
        );
    }
    let mut eng = load_engine(&files).map_err(|e| e.to_string())?;
    let config = f.config.clone();
    // a reload reads the config file again for the files (capacities stay as started)
    let load = move || -> Result<Engine, String> {
        let (paths, cfg) = settings(config.clone(), &engine, true)?;
        paths.check().map_err(|e| e.to_string())?;
        let mut files = engine.files_with(&paths, &cfg);
        files.caps = caps;
        tracing::info!(model = %files.weights, bank = %files.bank.display(),
            hand = %files.hand.display(), "reloading");
        load_engine(&files).map_err(|e| e.to_string())
    };
    let opts = options(&f, &cfg, Reload { requested, load: Arc::new(load) });
    partdex::ipc::server::serve(&mut eng, &opts).map(|_| ()).map_err(|e| e.to_string())
}
