//! Model weights: the `partdex/1` safetensors format (docs/FORMATS.md, "Model weights"), loaded and validated, or
//! synthesised from a seed (docs/FORMATS.md, "The weight synthesiser").
//!
//! Loading checks the format tag, parses and validates the config (size bounds and budgets of
//! [`crate::config::bounds`], before anything is allocated) and schedule, then checks every
//! tensor the config implies: present, PyTorch shape, dtype f32/f16/bf16, finite values, running
//! variances ≥ 0, normaliser scales and offsets within plausible bounds (docs/FORMATS.md).
//! Unknown tensors are refused unless [`LoadOptions::allow_unknown`]; BatchNorm's
//! `num_batches_tracked` is always ignored. Every error names the file and the tensor or key.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::config::{ModelConfig, ScheduleConfig, TensorKind};
use crate::error::LoadError;
use crate::synth::synth_tensor;
use crate::tensor_file::{StoredDtype, TensorFile};

/// The schedule check lives with the sampler; re-exported for the file loader's callers.
pub use crate::diffusion::{validate_schedule, MIN_ALPHA_BAR};

/// The format tag of model files.
pub const MODEL_FORMAT: &str = "partdex/1";

/// Options of [`ModelWeights::load`].
#[derive(Debug, Clone, Copy, Default)]
pub struct LoadOptions {
    /// Accept (and ignore) tensors the configuration does not have.
    pub allow_unknown: bool,
}

/// Descriptive metadata of a model file.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelMeta {
    /// Identifier reported with every response (metadata `model_id`, else the file stem).
    pub model_id: String,
    /// Text encoder whose embeddings the model reads (e.g. `all-MiniLM-L6-v2`).
    pub text_encoder: String,
    /// Free text on the training data (`untrained, seeded init` for synthesised weights).
    pub trained_on: String,
    /// sha256 of the source checkpoint (or of the synthesiser's recipe).
    pub source_sha256: String,
    /// All `__metadata__` pairs, as stored.
    pub all: BTreeMap<String, String>,
}

/// One weight tensor, converted to f32 (the stored dtype is kept for reporting).
#[derive(Debug, Clone)]
pub struct Tensor {
    /// PyTorch shape.
    pub shape: Vec<usize>,
    /// Element type in the file (f32 for synthesised weights).
    pub stored: StoredDtype,
    /// Values, row-major, f32.
    pub data: Vec<f32>,
}

/// A complete, validated set of model weights with its configuration and schedule.
#[derive(Debug, Clone)]
pub struct ModelWeights {
    /// Network sizes.
    pub config: ModelConfig,
    /// Diffusion schedule parameters.
    pub schedule: ScheduleConfig,
    /// Descriptive metadata.
    pub meta: ModelMeta,
    tensors: BTreeMap<String, Tensor>,
}

impl ModelWeights {
    /// Load and validate a model file.
    pub fn load(path: &Path, opts: LoadOptions) -> Result<Self, LoadError> {
        let f = TensorFile::open(path)?;
        let pb = || path.to_path_buf();
        let bad_meta =
            |key: &str, reason: String| LoadError::Metadata { path: pb(), key: key.into(), reason };
        let format = f.meta("format")?;
        if format != MODEL_FORMAT {
            return Err(bad_meta("format", format!("is {format:?}, expected {MODEL_FORMAT:?}")));
        }
        let config: ModelConfig = serde_json::from_str(f.meta("config")?)
            .map_err(|e| bad_meta("config", e.to_string()))?;
        config.validate().map_err(|reason| LoadError::Config { path: pb(), reason })?;
        let schedule: ScheduleConfig = serde_json::from_str(f.meta("schedule")?)
            .map_err(|e| bad_meta("schedule", e.to_string()))?;
        validate_schedule(&schedule).map_err(|r| bad_meta("schedule", r))?;
        let meta = ModelMeta {
            model_id: match f.metadata.get("model_id") {
                Some(id) => id.clone(),
                None => {
                    path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
                }
            },
            text_encoder: f.meta("text_encoder")?.to_string(),
            trained_on: f.meta("trained_on")?.to_string(),
            source_sha256: f.meta("source_sha256")?.to_string(),
            all: f.metadata.clone(),
        };
        let specs = config.tensor_specs();
        let mut tensors = BTreeMap::new();
        for spec in &specs {
            let e = f.entry(&spec.name)?;
            if e.shape != spec.shape {
                return Err(LoadError::Shape {
                    path: pb(),
                    name: spec.name.clone(),
                    found: e.shape.clone(),
                    expected: spec.shape.clone(),
                });
            }
            if !matches!(e.dtype, StoredDtype::F32 | StoredDtype::F16 | StoredDtype::BF16) {
                return Err(LoadError::Dtype {
                    path: pb(),
                    name: spec.name.clone(),
                    found: e.dtype.name().into(),
                    expected: "f32, f16 or bf16".into(),
                });
            }
            let stored = e.dtype;
            let data = f.f32(&spec.name, None)?;
            check_values(path, &spec.name, spec.kind, &data)?;
            tensors.insert(spec.name.clone(), Tensor { shape: spec.shape.clone(), stored, data });
        }
        if !opts.allow_unknown {
            if let Some(name) = f
                .tensors
                .keys()
                .find(|n| !tensors.contains_key(n.as_str()) && !n.ends_with(".num_batches_tracked"))
            {
                return Err(LoadError::UnexpectedTensor { path: pb(), name: name.clone() });
            }
        }
        Ok(Self { config, schedule, meta, tensors })
    }

    /// Synthesise every tensor of `config` under `seed` (the seeded init; bit-identical to the
    /// Python synthesiser). Fails only if `config` is inconsistent.
    pub fn synthesize(config: &ModelConfig, seed: u64, name: &str) -> Result<Self, LoadError> {
        config.validate().map_err(|reason| LoadError::Config {
            path: PathBuf::from(format!("<synth {name}>")),
            reason,
        })?;
        let mut tensors = BTreeMap::new();
        for spec in config.tensor_specs() {
            let mut data = vec![0.0f32; spec.numel()];
            synth_tensor(seed, &spec, &mut data);
            tensors.insert(
                spec.name.clone(),
                Tensor { shape: spec.shape, stored: StoredDtype::F32, data },
            );
        }
        let meta = ModelMeta {
            model_id: format!("{name}-synth-s{seed}"),
            text_encoder: "synthetic".into(),
            trained_on: "untrained, seeded init".into(),
            source_sha256: String::new(),
            all: BTreeMap::new(),
        };
        Ok(Self { config: config.clone(), schedule: ScheduleConfig::default(), meta, tensors })
    }

    /// Tensor `name`, if the configuration has it.
    pub fn get(&self, name: &str) -> Option<&Tensor> {
        self.tensors.get(name)
    }

    /// Mutable access to tensor `name`, bypassing the loader's value checks: for tests of the
    /// engine's own defences against values no valid file can carry (shape and length must be
    /// kept; nothing is re-validated). Feature `testing` only.
    #[cfg(feature = "testing")]
    pub fn tensor_mut_unchecked(&mut self, name: &str) -> Option<&mut Tensor> {
        self.tensors.get_mut(name)
    }

    /// Every tensor, sorted by name.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &Tensor)> {
        self.tensors.iter().map(|(k, v)| (k.as_str(), v))
    }

    /// Number of tensors.
    pub fn len(&self) -> usize {
        self.tensors.len()
    }

    /// True when there are no tensors (never for a loaded model).
    pub fn is_empty(&self) -> bool {
        self.tensors.is_empty()
    }
}

/// Normaliser scales must satisfy `MIN_NORMALISER_SCALE ≤ |scale| ≤ MAX_NORMALISER_SCALE`
/// (radians, β units and metres per unit of the normalised grasp; the shipped model's lie in
/// 0.01..1.4).
pub const MIN_NORMALISER_SCALE: f32 = 1e-4;
/// See [`MIN_NORMALISER_SCALE`].
pub const MAX_NORMALISER_SCALE: f32 = 10.0;
/// Normaliser offsets must satisfy `|offset| ≤ MAX_NORMALISER_OFFSET` (radians, β units, metres;
/// request coordinates are bounded by 10 m, docs/DECISIONS.md).
pub const MAX_NORMALISER_OFFSET: f32 = 10.0;

fn check_values(path: &Path, name: &str, kind: TensorKind, data: &[f32]) -> Result<(), LoadError> {
    let bad = |reason: String| LoadError::BadValues {
        path: path.to_path_buf(),
        name: name.to_string(),
        reason,
    };
    if let Some(i) = data.iter().position(|v| !v.is_finite()) {
        return Err(bad(format!("element {i} is {}", data[i])));
    }
    match kind {
        TensorKind::BnVar if data.iter().any(|v| *v < 0.0) => {
            Err(bad("negative running variance".into()))
        }
        TensorKind::Scale => match data
            .iter()
            .position(|v| !(MIN_NORMALISER_SCALE..=MAX_NORMALISER_SCALE).contains(&v.abs()))
        {
            Some(i) => Err(bad(format!(
                "normaliser scale {} (dimension {i}) is outside \
                 {MIN_NORMALISER_SCALE} <= |scale| <= {MAX_NORMALISER_SCALE}",
                data[i]
            ))),
            None => Ok(()),
        },
        TensorKind::Offset => match data.iter().position(|v| v.abs() > MAX_NORMALISER_OFFSET) {
            Some(i) => Err(bad(format!(
                "normaliser offset {} (dimension {i}) exceeds |offset| <= {MAX_NORMALISER_OFFSET}",
                data[i]
            ))),
            None => Ok(()),
        },
        _ => Ok(()),
    }
}
