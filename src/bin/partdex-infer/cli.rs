//! `partdex-infer`'s command line: subcommands, their options, and the engine options they share.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use partdex::engine::Capacities;
use partdex::files::{EngineFiles, DEFAULT_BANK, DEFAULT_HAND, DEFAULT_WEIGHTS};
use partdex::ipc::server::WaitMode;
use partdex::model::WeightStorage;

/// partdex: task-oriented dexterous grasps (PartDexTOG) on the robot.
#[derive(Parser)]
#[command(name = "partdex-infer", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum Storage {
    AsStored,
    F32,
    F16,
    Bf16,
}

#[derive(Args, Clone)]
pub struct EngineArgs {
    /// Model file, or `synth:CONFIG:SEED` for the seeded init of a preset (paper, tiny, compact).
    #[arg(long, default_value = DEFAULT_WEIGHTS)]
    pub weights: String,
    /// Description bank.
    #[arg(long, default_value = DEFAULT_BANK)]
    pub bank: PathBuf,
    /// Hand model file (MANO format).
    #[arg(long, default_value = DEFAULT_HAND)]
    pub hand: PathBuf,
    /// How weights are kept in memory.
    #[arg(long, value_enum, default_value = "as-stored")]
    pub storage: Storage,
    /// Worker threads (≤ 64).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Capacity: points per request (≤ 1048576).
    #[arg(long, default_value_t = 8192)]
    pub max_points: usize,
    /// Capacity: parts per request (≤ 16).
    #[arg(long, default_value_t = 16)]
    pub max_parts: usize,
    /// Capacity: samples per part (≤ 1024).
    #[arg(long, default_value_t = 8)]
    pub max_samples: usize,
    /// Capacity: candidates per request (≤ 1024).
    #[arg(long, default_value_t = 64)]
    pub max_candidates: usize,
    /// Run even if the model's `text_encoder` differs from the bank's (logs a warning).
    #[arg(long)]
    pub allow_encoder_mismatch: bool,
}

impl EngineArgs {
    /// The engine files and settings these options name.
    pub fn files(&self) -> EngineFiles {
        EngineFiles {
            weights: self.weights.clone(),
            bank: self.bank.clone(),
            hand: self.hand.clone(),
            storage: match self.storage {
                Storage::AsStored => WeightStorage::AsStored,
                Storage::F32 => WeightStorage::F32,
                Storage::F16 => WeightStorage::F16,
                Storage::Bf16 => WeightStorage::BF16,
            },
            caps: Capacities {
                max_points: self.max_points,
                max_parts: self.max_parts,
                max_samples: self.max_samples,
                max_candidates: self.max_candidates,
                threads: self.threads,
            },
            allow_encoder_mismatch: self.allow_encoder_mismatch,
        }
    }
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
        /// Object point cloud with `part_mask` (PLY, ASCII or binary little-endian).
        ply: PathBuf,
        /// Object category (default: the PLY's `comment category`).
        #[arg(long)]
        category: Option<String>,
        /// Task (hold, liftup, use, open, …).
        #[arg(long)]
        task: String,
        /// Seed of every random choice.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Samples per part (more samples: more chances that a candidate holds the task's part).
        #[arg(long, default_value_t = 8)]
        samples: usize,
        /// λ of the consistency measure (m).
        #[arg(long, default_value_t = 0.005)]
        lambda: f32,
        /// Parts with fewer points are skipped.
        #[arg(long, default_value_t = 64)]
        min_part_points: usize,
        /// Write object.ply, hand.obj, hand.ply and grasp.png here.
        #[arg(long)]
        out: Option<PathBuf>,
        #[command(flatten)]
        engine: EngineArgs,
    },
    /// Latency report (llama-bench style) over a threads × parts × samples sweep.
    Bench {
        /// Object to request grasps for.
        #[arg(long, default_value = "weights/objects/trigger_sprayer.ply")]
        object: PathBuf,
        /// Task.
        #[arg(long, default_value = "use")]
        task: String,
        /// Thread counts to run (comma-separated).
        #[arg(long, default_value = "2")]
        threads_list: String,
        /// parts x samples pairs (comma-separated, e.g. 5x1,3x4).
        #[arg(long, default_value = "1x1,5x1,3x4,5x2")]
        sweep: String,
        /// Repetitions per configuration.
        #[arg(long, default_value_t = 10)]
        reps: usize,
        /// Warm-up requests per configuration.
        #[arg(long, default_value_t = 2)]
        warmup: usize,
        /// Print JSON instead of markdown.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        engine: EngineArgs,
    },
    /// Evaluate the model on the held-out set (part selection, contact, penetration, diversity,
    /// distance to ground truth) against random part selection; prints a Markdown table.
    Eval {
        /// The set folder (PLY objects + ground-truth.safetensors, from tools/make_dataset.py).
        #[arg(long, default_value = crate::eval::DEFAULT_SET)]
        set: PathBuf,
        /// Seeds per object and task (0..n).
        #[arg(long, default_value_t = 4)]
        seeds: u64,
        /// Samples per part.
        #[arg(long, default_value_t = 4)]
        samples: usize,
        /// λ of the consistency measure (m).
        #[arg(long, default_value_t = 0.005)]
        lambda: f32,
        /// Only objects whose name contains this.
        #[arg(long)]
        only: Option<String>,
        /// Also write the report as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
        #[command(flatten)]
        engine: EngineArgs,
    },
    /// Run the daemon: serve grasp requests over iceoryx2 until SIGINT/SIGTERM.
    Serve {
        /// Service prefix.
        #[arg(long, default_value = partdex::ipc::DEFAULT_PREFIX)]
        prefix: String,
        /// How to wait between requests.
        #[arg(long, value_enum, default_value = "spin-then-block")]
        wait: Wait,
        /// Poll window after each request in spin-then-block mode (µs).
        #[arg(long, default_value_t = 200)]
        spin_us: u64,
        /// Heartbeat period (ms, 10..=60000).
        #[arg(long, default_value_t = 500, value_parser = clap::value_parser!(u64).range(10..=60_000))]
        heartbeat_ms: u64,
        /// Most clients connected at once (1..=256).
        #[arg(long, default_value_t = 16)]
        max_clients: usize,
        /// Most requests waiting in the daemon's queue; beyond it a request is answered `Busy`
        /// (1..=4 × max-clients; default 2 × max-clients).
        #[arg(long)]
        queue: Option<usize>,
        /// Stop after this many requests.
        #[arg(long)]
        max_requests: Option<u64>,
        #[command(flatten)]
        engine: EngineArgs,
    },
    /// Print the IPC layouts for controllers in other languages (docs/IPC.md).
    IpcLayout {
        /// As a Python module of `ctypes.Structure` classes (examples/partdex_ipc.py).
        #[arg(long, required = true)]
        python: bool,
    },
}
