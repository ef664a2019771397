//! `partdex-infer`: the partdex command-line tool (see `--help`).
//!
//! What a robot runs: `serve` (the daemon), `once`, `inspect`, `reload`, `paths`, `ipc-layout`,
//! `bench`. The evaluation lab (`eval`, its meshes and physics) is the other binary,
//! `partdex-lab` (feature `lab`).
//!
//! Modules: [`cli`] the command line, [`args`] the flags shared with `partdex-lab`, [`daemon`]
//! `serve`, `paths` and `reload`, [`once`] one request and its files, [`bench`](mod@bench) the latency
//! report, [`ipc_layout`] the Python layouts, [`render`] the mesh files and the picture,
//! [`output`] writing without panicking.

// Numeric code indexes several arrays by one loop variable; iterator chains would obscure it.
#![allow(clippy::needless_range_loop)]

mod args;
mod bench;
mod cli;
mod daemon;
mod ipc_layout;
mod once;
mod output;
mod render;

use std::process::ExitCode;

use args::EngineArgs;
use clap::Parser;
use cli::{Cli, Command};
use partdex::engine::Engine;

/// Load the engine the options name, then run `f` on it.
fn with_engine(
    engine: &EngineArgs,
    f: impl FnOnce(&mut Engine) -> Result<(), String>,
) -> Result<(), String> {
    let mut eng = partdex::files::load_engine(&engine.files()?).map_err(|e| e.to_string())?;
    f(&mut eng)
}

/// `inspect`: print the report; exit status 0 valid, 1 unreadable, 2 invalid.
fn inspect(file: &std::path::Path, json: bool) -> ExitCode {
    match partdex::inspect::report(file, json) {
        Ok(r) => {
            if let Err(e) = output::println(&r.text) {
                return fail(&e);
            }
            if r.valid {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(partdex::inspect::EXIT_INVALID)
            }
        }
        Err(e) => fail(&e.to_string()),
    }
}

/// Run a subcommand; errors are printed as `error: …` with exit status 1, except that a closed
/// stdout ends it quietly with status 0 ([`output`]).
fn run(command: Command) -> ExitCode {
    let result = match command {
        Command::Inspect { file, json } => return inspect(&file, json),
        Command::IpcLayout { python: _ } => ipc_layout::python().and_then(|m| output::print(&m)),
        Command::Once { once: o, engine } => with_engine(&engine, |eng| {
            let v = once::once(eng, &o)?;
            let text = serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?;
            output::println(&text)
        }),
        Command::Bench { bench: b, engine } => bench::command(&b, &engine),
        Command::Serve {
            config,
            prefix,
            wait,
            spin_us,
            heartbeat_ms,
            max_clients,
            queue,
            max_requests,
            reload_interval_ms,
            ipc_root,
            engine,
        } => {
            let f = daemon::ServeFlags {
                config,
                prefix,
                wait,
                spin_us,
                heartbeat_ms,
                max_clients,
                queue,
                max_requests,
                reload_interval_ms,
                ipc_root,
            };
            daemon::serve(f, engine)
        }
        Command::Paths { config, engine } => daemon::paths(config, &engine),
        Command::Reload { prefix, config, ipc_root, timeout_ms } => {
            daemon::reload(prefix, config, ipc_root, timeout_ms)
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(_) if output::pipe_closed() => ExitCode::SUCCESS,
        Err(e) => fail(&e),
    }
}

/// Print `error: {e}` and exit with status 1.
fn fail(e: &str) -> ExitCode {
    if output::pipe_closed() {
        return ExitCode::SUCCESS;
    }
    output::eprintln(&format!("error: {}", partdex::escape::escaped_max(e, 4096)));
    ExitCode::from(1)
}

fn main() -> ExitCode {
    output::init_logging();
    run(Cli::parse().command)
}
