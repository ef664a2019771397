//! `partdex-infer`: the partdex command-line tool (see `--help`).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Args, Parser, Subcommand, ValueEnum};
use partdex::cli::{EngineFiles, OnceOptions, DEFAULT_BANK, DEFAULT_HAND, DEFAULT_WEIGHTS};
use partdex::engine::Capacities;
use partdex::ipc::server::{ServeOptions, WaitMode};
use partdex::model::WeightStorage;

/// partdex: task-oriented dexterous grasps (PartDexTOG) on the robot.
#[derive(Parser)]
#[command(name = "partdex-infer", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum Storage {
    AsStored,
    F32,
    F16,
    Bf16,
}

#[derive(Args, Clone)]
struct EngineArgs {
    /// Model file, or `synth:CONFIG:SEED` for the seeded init of a preset (paper, tiny, compact).
    #[arg(long, default_value = DEFAULT_WEIGHTS)]
    weights: String,
    /// Description bank.
    #[arg(long, default_value = DEFAULT_BANK)]
    bank: PathBuf,
    /// Hand model file (MANO format).
    #[arg(long, default_value = DEFAULT_HAND)]
    hand: PathBuf,
    /// How weights are kept in memory.
    #[arg(long, value_enum, default_value = "as-stored")]
    storage: Storage,
    /// Worker threads (≤ 64).
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Capacity: points per request (≤ 1048576).
    #[arg(long, default_value_t = 8192)]
    max_points: usize,
    /// Capacity: parts per request (≤ 16).
    #[arg(long, default_value_t = 16)]
    max_parts: usize,
    /// Capacity: samples per part (≤ 1024).
    #[arg(long, default_value_t = 8)]
    max_samples: usize,
    /// Capacity: candidates per request (≤ 1024).
    #[arg(long, default_value_t = 64)]
    max_candidates: usize,
    /// Run even if the model's `text_encoder` differs from the bank's (logs a warning).
    #[arg(long)]
    allow_encoder_mismatch: bool,
}

impl EngineArgs {
    fn files(&self) -> EngineFiles {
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
enum Wait {
    Block,
    SpinThenBlock,
    Spin,
}

#[derive(Subcommand)]
enum Command {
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
        #[arg(long, default_value = partdex::eval::DEFAULT_SET)]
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
}

#[allow(clippy::too_many_arguments)]
fn bench(
    object: &std::path::Path,
    task: &str,
    threads: &str,
    sweep: &str,
    reps: usize,
    warmup: usize,
    json: bool,
    engine: &EngineArgs,
) -> Result<(), String> {
    use partdex::bench::*;
    let pc = partdex::ply::read_ply(object).map_err(|e| e.to_string())?;
    let category = pc.category.clone().ok_or("object has no category")?;
    let mask0 = pc.part_mask.clone().ok_or("object has no part_mask")?;
    let labels: Vec<&str> = pc.part_labels.iter().map(String::as_str).collect();
    let pairs: Vec<(usize, usize)> = sweep
        .split(',')
        .map(|p| {
            let (a, b) = p.split_once('x').ok_or(format!("bad sweep entry `{p}`"))?;
            Ok((
                a.trim().parse().map_err(|_| format!("bad parts in `{p}`"))?,
                b.trim().parse().map_err(|_| format!("bad samples in `{p}`"))?,
            ))
        })
        .collect::<Result<_, String>>()?;
    let opts = BenchOptions { reps, warmup, sweep: pairs };
    let mut rows = Vec::new();
    let mut variant = String::new();
    let mut model_id = String::new();
    for t in threads.split(',') {
        let t: usize = t.trim().parse().map_err(|_| format!("bad thread count `{t}`"))?;
        let mut a = engine.clone();
        a.threads = t;
        let mut eng = partdex::cli::load_engine(&a.files())?;
        variant = eng.isa().name().to_string();
        model_id = eng.model().model_id.clone();
        let req = partdex::engine::Request {
            seed: 0,
            samples_per_part: 1,
            lambda: 0.005,
            min_part_points: 32,
            category: &category,
            task,
            part_labels: &labels,
            points: &pc.points,
            part_mask: &mask0,
        };
        let mut mask = Vec::with_capacity(mask0.len());
        for &(p, k) in &opts.sweep {
            rows.push(measure(&mut eng, &req, &mut mask, p.min(labels.len()), k, &opts)?);
        }
    }
    let machine = serde_json::json!({
        "cpu": cpu_model(), "kernels": variant, "model": model_id, "object": object.display().to_string(),
        "storage": format!("{:?}", engine.files().storage), "cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
    });
    if json {
        println!("{}", serde_json::to_string_pretty(&to_json(&rows, machine)).unwrap_or_default());
    } else {
        let header = format!("partdex-infer bench — {} | kernels {} | model {} | object {} | {} reps after {} warm-up", machine["cpu"].as_str().unwrap_or("?"), variant, model_id, object.display(), reps, warmup);
        println!("{}", markdown(&rows, &header));
    }
    Ok(())
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("PARTDEX_LOG")
                .unwrap_or_else(|_| "info,iceoryx2_bb_loggers=error".into()),
        )
        .with_writer(std::io::stderr)
        .with_span_events(tracing_subscriber::fmt::format::FmtSpan::CLOSE)
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Inspect { file, json } => match partdex::inspect::report(&file, json) {
            Ok(r) => {
                println!("{}", r.text);
                if !r.valid {
                    return ExitCode::from(partdex::inspect::EXIT_INVALID);
                }
                Ok(())
            }
            Err(e) => Err(e.to_string()),
        },
        Command::Once {
            ply,
            category,
            task,
            seed,
            samples,
            lambda,
            min_part_points,
            out,
            engine,
        } => partdex::cli::load_engine(&engine.files()).and_then(|mut eng| {
            let o =
                OnceOptions { ply, category, task, seed, samples, lambda, min_part_points, out };
            partdex::cli::once(&mut eng, &o)
                .map(|v| println!("{}", serde_json::to_string_pretty(&v).unwrap_or_default()))
        }),
        Command::Bench { object, task, threads_list, sweep, reps, warmup, json, engine } => {
            bench(&object, &task, &threads_list, &sweep, reps, warmup, json, &engine)
        }
        Command::Eval { set, seeds, samples, lambda, only, json, engine } => {
            partdex::cli::load_engine(&engine.files()).and_then(|mut eng| {
                let o = partdex::eval::EvalOptions { set, seeds, samples, lambda, filter: only };
                let rep = partdex::eval::run(&mut eng, &o, |l| eprintln!("{l}"))?;
                println!("{}", partdex::eval::markdown(&rep));
                if let Some(path) = json {
                    let text = serde_json::to_string_pretty(&rep).map_err(|e| e.to_string())?;
                    std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))?;
                }
                Ok(())
            })
        }
        Command::Serve {
            prefix,
            wait,
            spin_us,
            heartbeat_ms,
            max_clients,
            queue,
            max_requests,
            engine,
        } => partdex::cli::load_engine(&engine.files()).and_then(|mut eng| {
            let opts = ServeOptions {
                prefix,
                wait: match wait {
                    Wait::Block => WaitMode::Block,
                    Wait::SpinThenBlock => WaitMode::SpinThenBlock,
                    Wait::Spin => WaitMode::Spin,
                },
                spin: Duration::from_micros(spin_us),
                heartbeat: Duration::from_millis(heartbeat_ms),
                max_clients,
                queue_capacity: queue.unwrap_or(2 * max_clients),
                max_requests,
                before_work: None,
            };
            partdex::ipc::server::serve(&mut eng, &opts).map(|_| ()).map_err(|e| e.to_string())
        }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}
