//! The flags and names the commands share, in `partdex-infer` and in `partdex-lab` (which
//! includes this file): where the engine's files come from and what it is sized for
//! ([`EngineArgs`]), the sampler ([`SamplerArgs`]), the refinement's score and part rule, the
//! labels reports print for them, and `--steps` lists.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use partdex::engine::{Capacities, PartRule, SamplerKind, SamplerOptions, Score};
use partdex::files::EngineFiles;
use partdex::paths::{DaemonConfig, Lookup, Paths};
use partdex::WeightStorage;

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

/// `--score`: the selection score (docs/ENGINE.md, "Refinement").
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ScoreArg {
    /// The highest consistency E.
    Consistency,
    /// E less a penalty for the hand's penetration into the object.
    PenetrationAware,
}

impl From<ScoreArg> for Score {
    fn from(s: ScoreArg) -> Self {
        match s {
            ScoreArg::Consistency => Score::Consistency,
            ScoreArg::PenetrationAware => Score::PenetrationAware,
        }
    }
}

/// `--part-rule`: how the answer's part is chosen on the raw E (docs/MODEL.md, "Consistency and
/// selection").
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PartRuleArg {
    /// The part of the candidate with the highest E (the paper's rule).
    MaxE,
    /// The part with the most samples touching it (E > 0), ties by mean E.
    Votes,
}

impl From<PartRuleArg> for PartRule {
    fn from(p: PartRuleArg) -> Self {
        match p {
            PartRuleArg::MaxE => PartRule::MaxE,
            PartRuleArg::Votes => PartRule::Votes,
        }
    }
}

/// The name of a part rule as `--part-rule` spells it (and the JSON reports it).
pub fn part_rule_name(p: PartRule) -> &'static str {
    match p {
        PartRule::MaxE => "max-e",
        PartRule::Votes => "votes",
    }
}

/// The name of a score as `--score` spells it (and the JSON reports it).
pub fn score_name(s: Score) -> &'static str {
    match s {
        Score::Consistency => "consistency",
        Score::PenetrationAware => "penetration-aware",
    }
}

/// `--sampler`: the sampler's update rule (docs/MODEL.md, "Samplers").
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SamplerArg {
    /// Ancestral DDPM (the paper's sampler at the model's T steps; strided below).
    Ddpm,
    /// DDIM (deterministic at --eta 0).
    Ddim,
}

impl From<SamplerArg> for SamplerKind {
    fn from(s: SamplerArg) -> Self {
        match s {
            SamplerArg::Ddpm => SamplerKind::Ddpm,
            SamplerArg::Ddim => SamplerKind::Ddim,
        }
    }
}

/// The sampler flags of `once`, `bench` and `eval`: unset, the paper's sampler (DDPM over all
/// of the model's T steps).
#[derive(Debug, Clone, clap::Args)]
pub struct SamplerArgs {
    /// Sampler update rule.
    #[arg(long, value_enum, default_value = "ddpm")]
    pub sampler: SamplerArg,
    /// DDIM stochasticity η in [0, 1] (0: deterministic given the seed); must be 0 for ddpm.
    #[arg(long, default_value_t = 0.0)]
    pub eta: f32,
}

impl SamplerArgs {
    /// The options for `steps` denoiser evaluations (0: the model's T).
    pub fn options(&self, steps: usize) -> SamplerOptions {
        SamplerOptions { kind: self.sampler.into(), steps, eta: self.eta }
    }
}

/// A sampler's short label for reports: `ddpm 100`, `ddim 10`, `ddim 5 η0.5`.
pub fn sampler_label(s: &SamplerOptions) -> String {
    if s.eta == 0.0 {
        format!("{} {}", s.kind.name(), s.steps)
    } else {
        format!("{} {} η{}", s.kind.name(), s.steps, s.eta)
    }
}

/// The entries of `--steps` (comma-separated counts).
pub fn parse_steps(list: &str) -> Result<Vec<usize>, String> {
    list.split(',')
        .map(|s| s.trim().parse().map_err(|_| format!("bad steps entry `{s}`")))
        .collect()
}
