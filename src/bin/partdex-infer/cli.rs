//! `partdex-infer`'s command line: subcommands, their options, and the engine options they share.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use partdex::engine::Capacities;
use partdex::files::EngineFiles;
use partdex::ipc::server::WaitMode;
use partdex::model::WeightStorage;
use partdex::paths::{DaemonConfig, Lookup, Paths};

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
    /// Data directory holding the default model, bank, hand and objects/ (default: $PARTDEX_DATA,
    /// the config's data_dir, ./weights if it exists, else the source tree's weights/).
    #[arg(long)]
    pub data_dir: Option<PathBuf>,
    /// Model file, or `synth:CONFIG:SEED` for the seeded init of a preset (paper, tiny, compact)
    /// [default: DATA_DIR/partdex-compact-wide.safetensors].
    #[arg(long)]
    pub weights: Option<String>,
    /// Description bank [default: DATA_DIR/descriptions-minilm.safetensors].
    #[arg(long)]
    pub bank: Option<PathBuf>,
    /// Hand model file (MANO format) [default: DATA_DIR/hand-standin-right.safetensors].
    #[arg(long)]
    pub hand: Option<PathBuf>,
    /// How weights are kept in memory [default: as-stored].
    #[arg(long, value_enum)]
    pub storage: Option<Storage>,
    /// Worker threads (≤ 64) [default: 2].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Capacity: points per request (≤ 1048576) [default: 8192].
    #[arg(long)]
    pub max_points: Option<usize>,
    /// Capacity: parts per request (≤ 16) [default: 16].
    #[arg(long)]
    pub max_parts: Option<usize>,
    /// Capacity: samples per part (≤ 1024) [default: 8].
    #[arg(long)]
    pub max_samples: Option<usize>,
    /// Capacity: candidates per request (≤ 1024) [default: 64].
    #[arg(long)]
    pub max_candidates: Option<usize>,
    /// Run even if the model's `text_encoder` differs from the bank's (logs a warning).
    #[arg(long)]
    pub allow_encoder_mismatch: bool,
}

impl EngineArgs {
    /// Where the flags (and the environment, and `config` if given) put the files.
    pub fn lookup(&self, config: Option<PathBuf>) -> Lookup {
        Lookup {
            config_flag: config,
            data_dir_flag: self.data_dir.clone(),
            weights: self.weights.clone(),
            bank: self.bank.clone(),
            hand: self.hand.clone(),
            ..Lookup::default()
        }
        .with_env()
    }

    /// The engine files and settings these options name, over the config's (flags win).
    pub fn files_with(&self, paths: &Paths, cfg: &DaemonConfig) -> EngineFiles {
        let d = Capacities::default();
        let storage = match self.storage {
            Some(Storage::AsStored) => WeightStorage::AsStored,
            Some(Storage::F32) => WeightStorage::F32,
            Some(Storage::F16) => WeightStorage::F16,
            Some(Storage::Bf16) => WeightStorage::BF16,
            None => cfg.storage.map(Into::into).unwrap_or(WeightStorage::AsStored),
        };
        let caps = Capacities {
            max_points: self.max_points.or(cfg.max_points).unwrap_or(d.max_points),
            max_parts: self.max_parts.or(cfg.max_parts).unwrap_or(d.max_parts),
            max_samples: self.max_samples.or(cfg.max_samples).unwrap_or(d.max_samples),
            max_candidates: self.max_candidates.or(cfg.max_candidates).unwrap_or(d.max_candidates),
            threads: self.threads.or(cfg.threads).unwrap_or(d.threads),
        };
        let allow = self.allow_encoder_mismatch || cfg.allow_encoder_mismatch.unwrap_or(false);
        paths.engine_files(storage, caps, allow)
    }

    /// The engine files and settings these options name (no config file): the defaults in the
    /// data directory, which must be there.
    pub fn files(&self) -> Result<EngineFiles, String> {
        let paths = self.lookup(None).resolve(None);
        paths.check().map_err(|e| e.to_string())?;
        Ok(self.files_with(&paths, &DaemonConfig::default()))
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
    /// Evaluate the model on the held-out set (part selection, contact, penetration, diversity,
    /// distance to ground truth) against random part selection; prints a Markdown table.
    Eval {
        #[command(flatten)]
        eval: EvalArgs,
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
        /// $PARTDEX_IPC_ROOT, else /tmp/partdex-<uid>/; docs/IPC.md, "The IPC root").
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
        /// else /tmp/partdex-<uid>/].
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

/// The flags of `eval` (docs/RESULTS.md, "Evaluation").
#[derive(Args, Clone)]
pub struct EvalArgs {
    /// The set folder (PLY objects + ground-truth.safetensors, from tools/make_dataset.py).
    #[arg(long, default_value = crate::eval::DEFAULT_SET)]
    pub set: PathBuf,
    /// Seeds per object and task (first-seed..first-seed + n).
    #[arg(long, default_value_t = 4)]
    pub seeds: u64,
    /// The first seed: `--first-seed 4 --seeds 4` evaluates seeds 4..8, a fresh noise
    /// realisation to check a number chosen on seeds 0..4.
    #[arg(long, default_value_t = 0)]
    pub first_seed: u64,
    /// Samples per part.
    #[arg(long, default_value_t = 4)]
    pub samples: usize,
    /// λ of the consistency measure (m).
    #[arg(long, default_value_t = 0.005)]
    pub lambda: f32,
    /// Only objects whose name contains this.
    #[arg(long)]
    pub only: Option<String>,
    /// Refinement iterations of the two refined rows (docs/ENGINE.md, "Refinement").
    #[arg(long, default_value_t = partdex::engine::request::DEFAULT_REFINE_ITERS)]
    pub refine_iters: usize,
    /// Candidates refined in the two refined rows (the best by raw E of the selected part;
    /// 0 = all of that part's).
    #[arg(long, default_value_t = partdex::engine::request::DEFAULT_REFINE_TOP)]
    pub refine_top: usize,
    /// Part rule of the two refined rows [default: the engine's, votes]; `max-e` reproduces
    /// the refined rows of reports made before the switch (the part-rule choice on seeds 24–25
    /// included), which kept the paper's part.
    #[arg(long, value_enum)]
    pub part_rule: Option<crate::once::PartRuleArg>,
    /// Sampler steps, comma-separated (0 = the model's T): the whole evaluation runs once
    /// per entry, then a quality-against-steps summary; e.g. `--steps 100,50,20,10,5
    /// --sampler ddim`.
    #[arg(long, default_value = "0")]
    pub steps: String,
    #[command(flatten)]
    pub sampler: crate::once::SamplerArgs,
    /// Also write the report as JSON here (an array of reports for several steps).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Add the language ablation: every request again with its part labels rotated by one
    /// (each part described by another part's texts), row "shuffled part texts".
    #[arg(long)]
    pub language_ablation: bool,
    /// Send the seed itself as every request's seed, as evaluations before 2026-12-17 did
    /// (to reproduce their reports). Without it each object × task draws its own request
    /// seed from the seed, so that the requests are independent (docs/RESULTS.md, "Seeds of
    /// the evaluation").
    #[arg(long)]
    pub shared_seeds: bool,
}

impl EvalArgs {
    /// The evaluation's options and the sampler steps of its runs (0 = the model's T);
    /// refuses a seed range past u64 and malformed steps.
    pub fn options(&self) -> Result<(crate::eval::EvalOptions, Vec<usize>), String> {
        let steps = crate::bench::parse_steps(&self.steps)?;
        let (first_seed, seeds) = (self.first_seed, self.seeds);
        if first_seed.checked_add(seeds).is_none() {
            return Err(format!("--first-seed {first_seed} + --seeds {seeds} overflows u64"));
        }
        let d = partdex::engine::RefineOptions::DEFAULT;
        let refine = partdex::engine::RefineOptions {
            iters: self.refine_iters,
            top: self.refine_top,
            part: self.part_rule.map_or(d.part, Into::into),
            ..d
        };
        let o = crate::eval::EvalOptions {
            set: self.set.clone(),
            seeds,
            first_seed,
            samples: self.samples,
            lambda: self.lambda,
            filter: self.only.clone(),
            refine,
            sampler: self.sampler.options(0),
            language_ablation: self.language_ablation,
            shared_seeds: self.shared_seeds,
        };
        Ok((o, steps))
    }
}
