//! `partdex-lab`: the evaluation lab, apart from what a robot runs (`partdex-infer`). Today one
//! command, `eval`: the held-out evaluation (part selection, contact, penetration, diversity,
//! distance to ground truth, Grasp Displace in rapier3d) against the random part, as a
//! Markdown table and JSON (docs/RESULTS.md, "What the numbers are"). Built with the feature `lab`:
//!
//!   cargo run --release --features lab --bin partdex-lab -- eval --set weights/eval-wide
//!
//! Modules: [`eval`](mod@eval) the evaluation, its meshes (`eval::mesh`) and physics
//! (`eval::physics`); the engine and sampler flags and the output helpers are the robot
//! binary's ([`args`], [`output`], included from `src/bin/partdex-infer/`).

// Numeric code indexes several arrays by one loop variable; iterator chains would obscure it.
#![allow(clippy::needless_range_loop)]

// shared with partdex-infer, which uses parts of them that the lab does not
#[allow(dead_code)]
#[path = "../partdex-infer/args.rs"]
mod args;
mod eval;
#[allow(dead_code)]
#[path = "../partdex-infer/output.rs"]
mod output;

use std::path::PathBuf;
use std::process::ExitCode;

use args::EngineArgs;
use clap::{Args, Parser, Subcommand};
use partdex::engine::{Engine, SamplerOptions};

/// partdex's evaluation lab: the held-out evaluation of the model.
#[derive(Parser)]
#[command(name = "partdex-lab", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Evaluate the model on the held-out set (part selection, contact, penetration, diversity,
    /// distance to ground truth) against random part selection; prints a Markdown table.
    Eval {
        #[command(flatten)]
        eval: EvalArgs,
        #[command(flatten)]
        engine: EngineArgs,
    },
}

/// The flags of `eval` (docs/RESULTS.md, "What the numbers are").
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
    /// Add the closing term to the refined rows' refinement (docs/ENGINE.md, "Refinement").
    #[arg(long)]
    pub refine_close: bool,
    /// Part rule of the two refined rows [default: the engine's, votes]; `max-e` reproduces
    /// the refined rows of reports made before the switch (the part-rule choice on seeds 24–25
    /// included), which kept the paper's part.
    #[arg(long, value_enum)]
    pub part_rule: Option<crate::args::PartRuleArg>,
    /// Sampler steps, comma-separated (0 = the model's T): the whole evaluation runs once
    /// per entry, then a quality-against-steps summary; e.g. `--steps 100,50,20,10,5
    /// --sampler ddim`.
    #[arg(long, default_value = "0")]
    pub steps: String,
    #[command(flatten)]
    pub sampler: crate::args::SamplerArgs,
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
    /// Simulate the grasps in MuJoCo and add the grasp-success table (docs/SIMULATION.md):
    /// the default answer, the unrefined pipeline, the random part, the closure-aware choice
    /// and the first `--sim-ground-truth` ground-truth grasps of each object and task. Needs
    /// the tools' Python (`bash tools/setup.sh`); takes minutes. One `--steps` entry only.
    #[arg(long, value_enum)]
    pub sim: Option<SimHandArg>,
    /// Write the grasps the simulation takes to this file (JSON lines, docs/SIMULATION.md,
    /// "The dump"), with or without `--sim` (with it, the verdicts stay beside it);
    /// `tools/simulate.py --dump FILE` reads it. One `--steps` entry only.
    #[arg(long)]
    pub dump: Option<PathBuf>,
    /// Ground-truth grasps simulated per object and task.
    #[arg(long, default_value_t = 2)]
    pub sim_ground_truth: usize,
    /// The Python that runs `tools/simulate.py` [default: $PARTDEX_PYTHON, else
    /// tools/.venv/bin/python].
    #[arg(long)]
    pub python: Option<PathBuf>,
}

/// The hands `--sim` closes.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum SimHandArg {
    /// The MANO-format hand the engine loaded.
    Mano,
}

impl EvalArgs {
    /// The evaluation's options and the sampler steps of its runs (0 = the model's T);
    /// refuses a seed range past u64 and malformed steps.
    pub fn options(&self) -> Result<(crate::eval::EvalOptions, Vec<usize>), String> {
        let steps = crate::args::parse_steps(&self.steps)?;
        let (first_seed, seeds) = (self.first_seed, self.seeds);
        if first_seed.checked_add(seeds).is_none() {
            return Err(format!("--first-seed {first_seed} + --seeds {seeds} overflows u64"));
        }
        let d = partdex::engine::RefineOptions::DEFAULT;
        let refine = partdex::engine::RefineOptions {
            iters: self.refine_iters,
            top: self.refine_top,
            close: self.refine_close,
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
            dump: self.dump.clone(),
            sim: self.sim.map(|SimHandArg::Mano| eval::sim::SimOptions {
                hand: eval::sim::SimHand::Mano,
                python: self.python.clone().unwrap_or_else(|| {
                    std::env::var_os("PARTDEX_PYTHON")
                        .map_or_else(|| PathBuf::from("tools/.venv/bin/python"), PathBuf::from)
                }),
            }),
            dump_ground_truth: self.sim_ground_truth,
        };
        Ok((o, steps))
    }
}

/// `eval`: print the Markdown table, and write the JSON report to `json` if given.
/// `eval` once per entry of `steps` (the sampler's steps; 0 = the model's T): one table each,
/// then, for more than one entry, the quality-against-steps summary (docs/RESULTS.md).
fn eval(
    eng: &mut Engine,
    o: &eval::EvalOptions,
    steps: &[usize],
    json: Option<PathBuf>,
) -> Result<(), String> {
    let mut reports = Vec::new();
    for &s in steps {
        let o =
            eval::EvalOptions { sampler: SamplerOptions { steps: s, ..o.sampler }, ..o.clone() };
        let rep = eval::run(eng, &o, output::eprintln)?;
        output::println(&eval::markdown(&rep))?;
        reports.push(rep);
    }
    if reports.len() > 1 {
        output::println(&eval::steps_summary(&reports))?;
    }
    if let Some(path) = json {
        let text = match reports.as_slice() {
            [one] => serde_json::to_string_pretty(one),
            all => serde_json::to_string_pretty(all),
        }
        .map_err(|e| e.to_string())?;
        std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(())
}

fn main() -> ExitCode {
    output::init_logging();
    let Command::Eval { eval: a, engine } = Cli::parse().command;
    let result = (|| {
        let mut eng = partdex::files::load_engine(&engine.files()?).map_err(|e| e.to_string())?;
        let (o, steps) = a.options()?;
        if steps.len() > 1 && (o.dump.is_some() || o.sim.is_some()) {
            return Err("--dump and --sim take one --steps entry (each run would overwrite the \
                        last one's grasps)"
                .to_string());
        }
        eval(&mut eng, &o, &steps, a.json.clone())
    })();
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(_) if output::pipe_closed() => ExitCode::SUCCESS,
        Err(e) => {
            output::eprintln(&format!("error: {}", partdex::escape::escaped_max(&e, 4096)));
            ExitCode::from(1)
        }
    }
}
