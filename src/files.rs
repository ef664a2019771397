//! Loading an engine from files: the shipped default files, where the engine's parts come from
//! ([`EngineFiles`]), and [`load_engine`], which checks the capacities, loads and validates model,
//! bank and hand, and checks that model and bank come from the same text encoder.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::bank::Bank;
use crate::config::ModelConfig;
use crate::engine::{Capacities, Engine, EngineError};
use crate::error::LoadError;
use crate::hand::lbs::HandLbs;
use crate::hand::HandModel;
use crate::model::{Model, ModelError, WeightStorage};
use crate::weights::{LoadOptions, ModelWeights};

/// Default model: the `compact` config trained on the synthetic task-oriented grasps of the
/// 18-category world with partial views (`tools/make_dataset.py --world wide`, `tools/train.py`;
/// `docs/RESULTS.md`, "The default model"), stored f16. The six-category model it replaced is
/// `weights/partdex-compact-synth.safetensors`.
pub const DEFAULT_WEIGHTS: &str = "weights/partdex-compact-wide.safetensors";
/// Model id of the default model.
pub const DEFAULT_MODEL_ID: &str = "partdex-compact-wide";
/// Default description bank.
pub const DEFAULT_BANK: &str = "weights/descriptions-minilm.safetensors";
/// Default hand.
pub const DEFAULT_HAND: &str = "weights/hand-standin-right.safetensors";

/// Where the engine's parts come from.
#[derive(Debug, Clone)]
pub struct EngineFiles {
    /// Model file, or `synth:CONFIG:SEED` for a seeded init of a preset.
    pub weights: String,
    /// Bank file.
    pub bank: PathBuf,
    /// Hand file.
    pub hand: PathBuf,
    /// Weight storage in memory.
    pub storage: WeightStorage,
    /// Capacities (checked by [`Capacities::check`] before any file is read).
    pub caps: Capacities,
    /// Accept a model whose `text_encoder` metadata differs from the bank's (logged as a
    /// warning); `false` refuses such a pair. Seeded inits (`synth:…`) read any bank.
    pub allow_encoder_mismatch: bool,
}

/// Why an engine could not be built from files. Each variant says which step (and so which
/// file) failed; the messages are those of the underlying errors.
#[derive(Debug, thiserror::Error)]
pub enum EngineFilesError {
    /// The model was trained on another text encoder than the one that produced the bank.
    #[error(
        "the model reads `{model}` embeddings (metadata text_encoder of {weights}) but the bank \
         holds `{bank}` embeddings ({bank_path}); pass --allow-encoder-mismatch to run anyway"
    )]
    EncoderMismatch {
        /// The model's `text_encoder`.
        model: String,
        /// The bank's `text_encoder`.
        bank: String,
        /// Model file (or spec).
        weights: String,
        /// Bank file.
        bank_path: PathBuf,
    },
    /// A `synth:CONFIG:SEED` spec names no preset.
    #[error("unknown config `{name}` in `{spec}` (paper, tiny, compact)")]
    UnknownConfig {
        /// The config name.
        name: String,
        /// The whole spec.
        spec: String,
    },
    /// A `synth:CONFIG:SEED` spec's seed is not a number.
    #[error("bad seed in `{spec}`")]
    BadSeed {
        /// The whole spec.
        spec: String,
    },
    /// The model file (or its seeded init) failed to load or validate.
    #[error(transparent)]
    Weights(LoadError),
    /// The bank file failed to load or validate.
    #[error(transparent)]
    Bank(LoadError),
    /// The hand file failed to load or validate.
    #[error(transparent)]
    Hand(LoadError),
    /// The network could not be built from the weights.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A capacity is out of range, or the engine refused its parts.
    #[error(transparent)]
    Engine(#[from] EngineError),
}

/// Check that the model and the bank come from the same text encoder. Seeded inits (weights spec
/// `synth:…`, whose metadata says `synthetic`) have no encoder and pass; with `allow` a mismatch
/// only logs a warning.
pub(crate) fn check_encoders(
    f: &EngineFiles,
    model_encoder: &str,
    bank_encoder: &str,
) -> Result<(), EngineFilesError> {
    if model_encoder == bank_encoder || f.weights.starts_with("synth:") {
        return Ok(());
    }
    let err = EngineFilesError::EncoderMismatch {
        model: model_encoder.to_string(),
        bank: bank_encoder.to_string(),
        weights: f.weights.clone(),
        bank_path: f.bank.clone(),
    };
    if f.allow_encoder_mismatch {
        tracing::warn!("{err} (allowed by --allow-encoder-mismatch)");
        return Ok(());
    }
    Err(err)
}

/// Load weights from a path or a `synth:CONFIG:SEED` spec.
pub fn load_weights(spec: &str) -> Result<ModelWeights, EngineFilesError> {
    if let Some(rest) = spec.strip_prefix("synth:") {
        let (name, seed) = rest.split_once(':').unwrap_or((rest, "0"));
        let cfg = ModelConfig::named(name).ok_or_else(|| EngineFilesError::UnknownConfig {
            name: name.to_string(),
            spec: spec.to_string(),
        })?;
        let seed: u64 =
            seed.parse().map_err(|_| EngineFilesError::BadSeed { spec: spec.to_string() })?;
        return ModelWeights::synthesize(&cfg, seed, name).map_err(EngineFilesError::Weights);
    }
    ModelWeights::load(Path::new(spec), LoadOptions::default()).map_err(EngineFilesError::Weights)
}

/// Build an engine from files: capacities checked ([`Capacities::check`]) before any file is
/// read, then model, bank (its `text_encoder` must match the model's, `check_encoders`) and
/// hand loaded and validated.
pub fn load_engine(f: &EngineFiles) -> Result<Engine, EngineFilesError> {
    f.caps.check()?;
    let w = load_weights(&f.weights)?;
    let bank = Bank::load(&f.bank).map_err(EngineFilesError::Bank)?;
    check_encoders(f, &w.meta.text_encoder, &bank.text_encoder)?;
    let isa = partdex_kernels::cpu::detect();
    let model = Model::new(&w, f.storage, isa)?;
    let hand = HandModel::load(&f.hand).map_err(EngineFilesError::Hand)?;
    tracing::info!(model = %model.model_id, kernels = %isa, threads = f.caps.threads, "engine ready");
    Ok(Engine::new(Arc::new(model), Arc::new(bank), Arc::new(HandLbs::new(hand)), f.caps)?)
}
