//! `partdex-infer once`: one request from a PLY file, its JSON report and the files written
//! for it (object and hand meshes, a picture).

use std::path::{Path, PathBuf};

use partdex::engine::{
    Candidate, Engine, PartRule, PartStatus, RefineOptions, Request, Response, Score,
};
use partdex::object::{ObjectError, RequestParams};
use serde_json::json;

use crate::args::{part_rule_name, score_name, PartRuleArg, SamplerArgs, ScoreArg};

/// `once`'s refinement flags: unset flags take
/// [`RefineOptions::DEFAULT`]'s values; `--no-refine` is [`RefineOptions::OFF`].
#[derive(Debug, Clone, clap::Args)]
pub struct RefineArgs {
    /// Refinement iterations per refined candidate (0: none; at most MAX_REFINE_ITERS, 64)
    /// [default: the engine's, RefineOptions::DEFAULT].
    #[arg(long)]
    pub refine_iters: Option<usize>,
    /// How many candidates are refined, the best by raw E of the part the part rule chooses
    /// (0 = all of that part's) [default: the engine's].
    #[arg(long)]
    pub refine_top: Option<usize>,
    /// Selection score [default: penetration-aware].
    #[arg(long, value_enum)]
    pub score: Option<ScoreArg>,
    /// How the answer's part is chosen on the raw E [default: votes].
    #[arg(long, value_enum)]
    pub part_rule: Option<PartRuleArg>,
    /// Add the refinement's closing term: fingers near the object but off it are pulled onto
    /// it (docs/ENGINE.md, "Refinement"; off by default, measured in docs/RESULTS.md,
    /// "Simulated success").
    #[arg(long)]
    pub refine_close: bool,
    /// No refinement, consistency selection, the paper's part rule (the unrefined pipeline).
    #[arg(long, conflicts_with_all = ["refine_iters", "refine_top", "score", "part_rule", "refine_close"])]
    pub no_refine: bool,
}

impl RefineArgs {
    /// The options these flags ask for.
    pub fn options(&self) -> RefineOptions {
        if self.no_refine {
            return RefineOptions::OFF;
        }
        let d = RefineOptions::DEFAULT;
        RefineOptions {
            iters: self.refine_iters.unwrap_or(d.iters),
            top: self.refine_top.unwrap_or(d.top),
            score: self.score.map_or(d.score, Score::from),
            part: self.part_rule.map_or(d.part, PartRule::from),
            close: self.refine_close,
        }
    }
}

/// Options of `once` (its command-line arguments).
#[derive(Debug, Clone, clap::Args)]
pub struct OnceOptions {
    /// Object point cloud with `part_mask` (PLY, ASCII or binary little-endian).
    pub ply: PathBuf,
    /// Object category (default: the PLY's `comment category`).
    #[arg(long)]
    pub category: Option<String>,
    /// Task (hold, liftup, use, open, …).
    #[arg(long)]
    pub task: String,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Samples per part (more samples: more chances that a candidate holds the task's part).
    #[arg(long, default_value_t = 8)]
    pub samples: usize,
    /// λ of the consistency measure (m).
    #[arg(long, default_value_t = 0.005)]
    pub lambda: f32,
    /// Parts with fewer points are skipped.
    #[arg(long, default_value_t = 64)]
    pub min_part_points: usize,
    #[command(flatten)]
    pub refine: RefineArgs,
    /// Denoiser evaluations of the sampler, 1..=T [default: 0, the model's T: the paper's
    /// 100 steps].
    #[arg(long, default_value_t = 0)]
    pub steps: usize,
    #[command(flatten)]
    pub sampler: SamplerArgs,
    /// Write object.ply, hand.obj, hand.ply and grasp.png here; when the answer was refined,
    /// also the same candidate before refinement (hand-unrefined.obj, grasp-unrefined.png).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Run one request from a PLY file; returns the JSON report.
pub fn once(engine: &mut Engine, o: &OnceOptions) -> Result<serde_json::Value, String> {
    let pc = partdex::ply::read_ply(&o.ply).map_err(|e| e.to_string())?;
    let obj = pc.object(o.category.as_deref()).map_err(|e| match e {
        ObjectError::NoCategory => format!("{e}; pass --category"),
        ObjectError::NoPartMask => e.to_string(),
    })?;
    let params = RequestParams {
        seed: o.seed,
        samples_per_part: o.samples,
        lambda: o.lambda,
        min_part_points: o.min_part_points,
        refine: o.refine.options(),
        sampler: o.sampler.options(o.steps),
    };
    let req = obj.request(&o.task, params);
    let mut resp = engine.response();
    engine.infer(&req, &mut resp).map_err(|e| e.to_string())?;
    let report = report(engine, &req, &resp);
    if let Some(dir) = &o.out {
        let before = unrefined_hand(engine, &req, &resp).map_err(|e| e.to_string())?;
        write_outputs(engine, dir, req.points, req.part_mask, &resp, before.as_deref())
            .map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    Ok(report)
}

/// The selected candidate's hand before refinement (the same request with refinement off,
/// the same part and sample, posed); `None` when the answer was not refined.
fn unrefined_hand(
    engine: &mut Engine,
    req: &Request<'_>,
    resp: &Response,
) -> Result<Option<Vec<[f32; 3]>>, partdex::engine::InferError> {
    let Some(best) = resp.best_candidate().filter(|b| b.refined > 0) else { return Ok(None) };
    let mut raw = engine.response();
    engine.infer(&Request { refine: RefineOptions::OFF, ..*req }, &mut raw)?;
    let Some(c) = raw.candidates.iter().find(|c| (c.part, c.sample) == (best.part, best.sample))
    else {
        return Ok(None);
    };
    let hand = engine.hand();
    let mut verts = vec![[0f32; 3]; hand.hand.n_verts];
    hand.forward(&c.grasp, &mut hand.workspace(), &mut verts, &mut [[0f32; 3]; 21]);
    Ok(Some(verts))
}

/// A measure in metres, `null` when not measured (the engine's −1).
fn measured(m: f32) -> Option<f32> {
    (m >= 0.0).then_some(m)
}

/// A candidate's JSON: its identity, E and the refinement's count and measures.
fn candidate(c: &Candidate, label: &str) -> serde_json::Value {
    json!({
        "part": c.part, "label": label, "sample": c.sample, "e": c.e, "refined": c.refined,
        "penetration_m": measured(c.penetration), "contact_m": measured(c.contact),
    })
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
        "refine": {"iters": req.refine.iters, "top": req.refine.top, "score": score_name(req.refine.score),
            "part_rule": part_rule_name(req.refine.part), "close": req.refine.close},
        "sampler": {"kind": resp.sampler.kind.name(), "steps": resp.sampler.steps, "eta": resp.sampler.eta},
        "best": best.map(|b| {
            let mut v = candidate(b, label(b.part));
            v["theta"] = json!(&b.grasp[..48]);
            v["beta"] = json!(&b.grasp[48..58]);
            v["translation"] = json!(&b.grasp[58..61]);
            v["joints"] = json!(resp.best_joints);
            v
        }),
        "candidates": resp.candidates.iter().map(|c| candidate(c, label(c.part))).collect::<Vec<_>>(),
        "parts": resp.parts.iter().enumerate().map(|(n, s)| match s {
            PartStatus::Used { points } => json!({"label": req.part_labels[n], "status": "used", "points": points}),
            PartStatus::TooFewPoints { points } => json!({"label": req.part_labels[n], "status": "too_few_points", "points": points}),
            PartStatus::UnknownLabel => json!({"label": req.part_labels[n], "status": "unknown_label"}),
        }).collect::<Vec<_>>(),
        "task_part": json!({
            "status": resp.task_part.name(),
            "targets": engine.bank().task_targets(req.category, req.task),
            "part": resp.task_part.part(),
            "label": resp.task_part.part().map(label),
            "points": resp.task_part.points(),
        }),
        "timings_us": {
            "validate": resp.timings.validate_us, "resample": resp.timings.resample_us, "encode": resp.timings.encode_us,
            "context": resp.timings.context_us, "denoise": resp.timings.denoise_us, "select": resp.timings.select_us,
            "refine": resp.timings.refine_us, "total": resp.timings.total_us,
        },
        "warnings": partdex::engine::warning::names(resp.warnings).collect::<Vec<_>>(),
        "warning_text": partdex::engine::warning::describe(resp.warnings).collect::<Vec<_>>(),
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
    unrefined: Option<&[[f32; 3]]>,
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
    let png = pic.png().map_err(std::io::Error::other)?;
    std::fs::write(dir.join("grasp.png"), png)?;
    if let Some(verts) = unrefined {
        crate::render::write_obj(&dir.join("hand-unrefined.obj"), verts, faces)?;
        let pic = crate::render::grasp_picture(pts, colour, verts, faces);
        let png = pic.png().map_err(std::io::Error::other)?;
        std::fs::write(dir.join("grasp-unrefined.png"), png)?;
    }
    Ok(())
}
