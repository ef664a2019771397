//! `partdex-infer`'s command line: the robot's subcommands and their options (the engine and
//! sampler flags they share with `partdex-lab` are in [`crate::args`]).

use std::path::PathBuf;

use clap::{Parser, Subcommand, ValueEnum};
use partdex::ipc::server::WaitMode;

use crate::args::EngineArgs;

/// partdex: task-oriented dexterous grasps (PartDexTOG) on the robot.
#[derive(Parser)]
#[command(name = "partdex-infer", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum Wait {
    Block,
    SpinThenBlock,
    Spin,
}

impl Wait {
    /// The daemon's wait mode.
    pub fn mode(self) -> WaitMode {
        match self {
            Wait::Block => WaitMode::Block,
            Wait::SpinThenBlock => WaitMode::SpinThenBlock,
            Wait::Spin => WaitMode::Spin,
        }
    }
}

#[derive(Subcommand)]
pub enum Command {
    /// Print the metadata and tensor table of a model, bank or hand file (and validate it).
    /// Exit status: 0 valid (or not a partdex kind), 1 unreadable / not safetensors, 2 INVALID.
    Inspect {
        /// The safetensors file.
        file: PathBuf,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Answer one request from a PLY file in-process and print the result as JSON.
    Once {
        #[command(flatten)]
        once: crate::once::OnceOptions,
        #[command(flatten)]
        engine: EngineArgs,
    },
    /// Latency report (llama-bench style) over a threads × parts × samples × refinement sweep.
    Bench {
        #[command(flatten)]
        bench: crate::bench::BenchArgs,
        #[command(flatten)]
        engine: EngineArgs,
    },
    /// Run the daemon: serve grasp requests over iceoryx2 until SIGINT/SIGTERM; SIGHUP reloads
    /// model, bank and hand. Settings: flags, then the config file, then the defaults.
    Serve {
        /// Config file (TOML, docs/partdex.toml; default: $PARTDEX_CONFIG).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Service prefix [default: partdex].
        #[arg(long)]
        prefix: Option<String>,
        /// How to wait between requests [default: spin-then-block].
        #[arg(long, value_enum)]
        wait: Option<Wait>,
        /// Poll window after each request in spin-then-block mode (µs) [default: 200].
        #[arg(long)]
        spin_us: Option<u64>,
        /// Heartbeat period (ms, 10..=60000) [default: 500].
        #[arg(long, value_parser = clap::value_parser!(u64).range(10..=60_000))]
        heartbeat_ms: Option<u64>,
        /// Most clients connected at once (1..=256) [default: 16].
        #[arg(long)]
        max_clients: Option<usize>,
        /// Most requests waiting in the daemon's queue; beyond it a request is answered `Busy`
        /// (1..=4 × max-clients; default 2 × max-clients).
        #[arg(long)]
        queue: Option<usize>,
        /// Stop after this many requests.
        #[arg(long)]
        max_requests: Option<u64>,
        /// Least time between the starts of two reloads (SIGHUP or `reload`); one asked sooner
        /// is refused [default: 2000].
        #[arg(long)]
        reload_interval_ms: Option<u64>,
        /// The directory iceoryx2 keeps its files in, private to this user (absolute; default:
        /// $PARTDEX_IPC_ROOT, else /tmp/partdex-UID/; docs/IPC.md, "The IPC root").
        #[arg(long)]
        ipc_root: Option<PathBuf>,
        #[command(flatten)]
        engine: EngineArgs,
    },
    /// Print the IPC layouts for controllers in other languages (docs/IPC.md).
    IpcLayout {
        /// As a Python module of `ctypes.Structure` classes (examples/partdex_ipc.py).
        #[arg(long, required = true)]
        python: bool,
    },
    /// Ask the running daemon to reload its model, bank and hand (as SIGHUP does) and print the
    /// model it serves then; exit status 1 if the reload failed (the old model serves on).
    Reload {
        /// Service prefix of the daemon [default: the config's `prefix`, else partdex].
        #[arg(long)]
        prefix: Option<String>,
        /// The daemon's config file, for its prefix and IPC root (default: $PARTDEX_CONFIG).
        #[arg(long)]
        config: Option<PathBuf>,
        /// The daemon's IPC root [default: the config's `ipc_root`, else $PARTDEX_IPC_ROOT,
        /// else /tmp/partdex-UID/].
        #[arg(long)]
        ipc_root: Option<PathBuf>,
        /// How long to wait for the answer, in milliseconds (a reload reads whole files).
        #[arg(long, default_value_t = 30_000)]
        timeout_ms: u64,
    },
    /// Print where the data directory, model, bank, hand, objects and config file come from
    /// (flag, env, config or default).
    Paths {
        /// Config file (default: $PARTDEX_CONFIG).
        #[arg(long)]
        config: Option<PathBuf>,
        #[command(flatten)]
        engine: EngineArgs,
    },
}
