//! The work behind `partdex-infer`'s subcommands (kept in the library so tests and examples can
//! reuse it): loading an engine from files, `once`, `serve`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde_json::json;

use crate::bank::Bank;
use crate::config::ModelConfig;
use crate::engine::{Capacities, Engine, PartStatus, Request, Response};
use crate::hand::lbs::HandLbs;
use crate::hand::HandModel;
use crate::model::{Model, WeightStorage};
use crate::weights::{LoadOptions, ModelWeights};

/// Default model: the `compact` config trained on the synthetic task-oriented grasps
/// (`tools/make_dataset.py`, `tools/train.py`; `docs/RESULTS.md`), stored f16.
pub const DEFAULT_WEIGHTS: &str = "weights/partdex-compact-synth.safetensors";
/// Model id of the default model.
pub const DEFAULT_MODEL_ID: &str = "partdex-compact-synth";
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

/// Why an engine could not be built from files.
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
}

/// Check that the model and the bank come from the same text encoder. Seeded inits (weights spec
/// `synth:…`, whose metadata says `synthetic`) have no encoder and pass; with `allow` a mismatch
/// only logs a warning.
pub fn check_encoders(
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
pub fn load_weights(spec: &str) -> Result<ModelWeights, String> {
    if let Some(rest) = spec.strip_prefix("synth:") {
        let (name, seed) = rest.split_once(':').unwrap_or((rest, "0"));
        let cfg = ModelConfig::named(name)
            .ok_or_else(|| format!("unknown config `{name}` in `{spec}` (paper, tiny, compact)"))?;
        let seed: u64 = seed.parse().map_err(|_| format!("bad seed in `{spec}`"))?;
        return ModelWeights::synthesize(&cfg, seed, name).map_err(|e| e.to_string());
    }
    ModelWeights::load(Path::new(spec), LoadOptions::default()).map_err(|e| e.to_string())
}

/// Build an engine from files: capacities checked ([`Capacities::check`]) before any file is
/// read, then model, bank (its `text_encoder` must match the model's, [`check_encoders`]) and
/// hand loaded and validated.
pub fn load_engine(f: &EngineFiles) -> Result<Engine, String> {
    f.caps.check().map_err(|e| e.to_string())?;
    let w = load_weights(&f.weights)?;
    let bank = Bank::load(&f.bank).map_err(|e| e.to_string())?;
    check_encoders(f, &w.meta.text_encoder, &bank.text_encoder).map_err(|e| e.to_string())?;
    let isa = partdex_kernels::cpu::detect();
    let model = Model::new(&w, f.storage, isa).map_err(|e| e.to_string())?;
    let hand = HandModel::load(&f.hand).map_err(|e| e.to_string())?;
    tracing::info!(model = %model.model_id, kernels = %isa, threads = f.caps.threads, "engine ready");
    Engine::new(Arc::new(model), Arc::new(bank), Arc::new(HandLbs::new(hand)), f.caps)
        .map_err(|e| e.to_string())
}

/// Options of `once`.
#[derive(Debug, Clone)]
pub struct OnceOptions {
    /// The object.
    pub ply: PathBuf,
    /// Category (default: the PLY's `comment category`).
    pub category: Option<String>,
    /// Task.
    pub task: String,
    /// Seed.
    pub seed: u64,
    /// Samples per part.
    pub samples: usize,
    /// λ (m).
    pub lambda: f32,
    /// Minimum points per part.
    pub min_part_points: usize,
    /// Directory for the object/hand files and the picture.
    pub out: Option<PathBuf>,
}

/// Run one request from a PLY file; returns the JSON report.
pub fn once(engine: &mut Engine, o: &OnceOptions) -> Result<serde_json::Value, String> {
    let pc = crate::ply::read_ply(&o.ply).map_err(|e| e.to_string())?;
    let category = o
        .category
        .clone()
        .or(pc.category.clone())
        .ok_or("the PLY has no `comment category`; pass --category")?;
    let mask = pc.part_mask.clone().ok_or("the PLY has no part_mask property")?;
    let labels: Vec<&str> = pc.part_labels.iter().map(String::as_str).collect();
    let req = Request {
        seed: o.seed,
        samples_per_part: o.samples,
        lambda: o.lambda,
        min_part_points: o.min_part_points,
        category: &category,
        task: &o.task,
        part_labels: &labels,
        points: &pc.points,
        part_mask: &mask,
    };
    let mut resp = engine.response();
    engine.infer(&req, &mut resp).map_err(|e| e.to_string())?;
    let report = report(engine, &req, &resp);
    if let Some(dir) = &o.out {
        write_outputs(engine, dir, &pc.points, &mask, &resp)
            .map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    Ok(report)
}

fn report(engine: &Engine, req: &Request<'_>, resp: &Response) -> serde_json::Value {
    let label = |n: u16| req.part_labels.get(n as usize).copied().unwrap_or("?");
    let best = resp.best_candidate();
    json!({
        "model_id": engine.model().model_id,
        "category": req.category,
        "task": req.task,
        "seed": req.seed,
        "description_variant": resp.variant,
        "best": best.map(|b| json!({
            "part": b.part, "label": label(b.part), "sample": b.sample, "e": b.e,
            "theta": &b.grasp[..48], "beta": &b.grasp[48..58], "translation": &b.grasp[58..61],
            "joints": resp.best_joints,
        })),
        "candidates": resp.candidates.iter().map(|c| json!({"part": c.part, "label": label(c.part), "sample": c.sample, "e": c.e})).collect::<Vec<_>>(),
        "parts": resp.parts.iter().enumerate().map(|(n, s)| match s {
            PartStatus::Used { points } => json!({"label": req.part_labels[n], "status": "used", "points": points}),
            PartStatus::TooFewPoints { points } => json!({"label": req.part_labels[n], "status": "too_few_points", "points": points}),
            PartStatus::UnknownLabel => json!({"label": req.part_labels[n], "status": "unknown_label"}),
        }).collect::<Vec<_>>(),
        "timings_us": {
            "validate": resp.timings.validate_us, "resample": resp.timings.resample_us, "encode": resp.timings.encode_us,
            "context": resp.timings.context_us, "denoise": resp.timings.denoise_us, "select": resp.timings.select_us,
            "total": resp.timings.total_us,
        },
        "warnings": crate::engine::warning::names(resp.warnings).collect::<Vec<_>>(),
        "warning_text": crate::engine::warning::describe(resp.warnings).collect::<Vec<_>>(),
        "kernels": engine.isa().name(),
        "threads": engine.capacities().threads,
    })
}

fn write_outputs(
    engine: &Engine,
    dir: &Path,
    pts: &[[f32; 3]],
    mask: &[u16],
    resp: &Response,
) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let best_part = resp.best_candidate().map_or(u16::MAX, |b| b.part);
    let colour = |i: usize| {
        let m = mask[i];
        if best_part < 16 && (m >> best_part) & 1 == 1 {
            [220, 30, 30]
        } else if m == 0 {
            [160, 160, 160]
        } else {
            let c = crate::render::part_colour(m.trailing_zeros() as usize);
            [
                (c[0] as u16 / 2 + 100) as u8,
                (c[1] as u16 / 2 + 100) as u8,
                (c[2] as u16 / 2 + 100) as u8,
            ]
        }
    };
    crate::render::write_points_ply(&dir.join("object.ply"), pts, colour)?;
    let faces = &engine.hand().hand.faces;
    crate::render::write_obj(&dir.join("hand.obj"), &resp.best_vertices, faces)?;
    crate::render::write_mesh_ply(&dir.join("hand.ply"), &resp.best_vertices, faces)?;
    let pic = crate::render::grasp_picture(pts, colour, &resp.best_vertices, faces);
    std::fs::write(dir.join("grasp.png"), pic.png())
}
