//! `partdex-lab eval`: the model's grasps on a held-out set, measured on the stand-in hand.
//!
//! The set ([`DEFAULT_SET`] `weights/eval-wide/`, written by `tools/make_dataset.py --world wide`;
//! the six-category world's `weights/eval/`) is a folder of PLY objects and
//! `ground-truth.safetensors`: metadata `format = "partdex-eval/1"`, `objects` (JSON list of
//! `{name, file, category, split, tasks: {task: part_label}}`) and one `[G, 61]` f32 tensor of
//! ground-truth grasps per `{name}/{task}`.
//!
//! For every object × task × seed the engine answers one request (its seed drawn from the run's
//! seed, the object and the task: [`request_seed`]); the answer is measured under every
//! selection of `MODES` (docs/MODEL.md, "Consistency and selection"): unrefined with the paper's
//! max-E part rule ("consistency"), refined under the run's part rule (the engine's default,
//! votes, unless `--part-rule`; "refined, E − pen." is the engine's default answer), the
//! part-mean and part-vote rules on the unrefined candidates, and a *random part* (the paper's
//! ablation: a part drawn from the request seed and the object × task among the used parts, its
//! first sample). The
//! ground-truth grasps themselves are measured too, as the reference row. Metrics
//! (definitions in `docs/RESULTS.md`):
//! - part-selection accuracy: the selected part is the task's part (strict), or a part whose
//!   points lie ≥ 90 % inside the task's part (a fine part of it, e.g. a mug's rim of its body);
//! - on-part contact: a point of the task's part lies within 5 mm of a hand surface point (the
//!   778 vertices and the face centroids, as E) or inside the hand;
//! - contact ratio: the same for any object point;
//! - penetration depth: the largest distance to the hand surface of an object point inside the
//!   wrist-closed hand mesh (mm; 0 when none; containment and distance by parry3d, [`mesh`]);
//! - penetration volume: the volume of the object's voxel solid (3 mm voxels) inside the hand (cm³);
//! - Grasp Displace: the displacement of the object's centre of mass when the posed hand, fixed,
//!   holds it under gravity for 0.15 s ([`physics`]; cm, mean and variance over requests);
//! - diversity: per object × task, the variance over seeds of each grasp parameter, averaged over
//!   the 48 pose parameters (rad²) and the 3 translation parameters (cm²);
//! - nearest ground truth: the mean distance of the 21 joints to those of the closest
//!   ground-truth grasp of the same object and task (cm).

pub mod mesh;
pub mod physics;
pub mod sim;

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use mesh::{ClosedMesh, VoxelSolid};
use partdex::engine::request::DEFAULT_MIN_PART_POINTS;
use partdex::engine::{
    warning, Candidate, Engine, InferError, PartStatus, RefineOptions, Response, SamplerOptions,
    Score,
};
use partdex::hand::lbs::{HandLbs, HandWorkspace};
use partdex::object::{Object, RequestParams};
use partdex::refine::PENETRATION_SCALE_M;
use partdex::rng::{stream_seed, Xoshiro256pp};
use partdex::select::closure::{Closure, ClosureWorkspace};
use partdex::tensor_file::TensorFile;
use partdex_kernels::neighbors::RadiusGrid;

/// Default location of the evaluation set: the default model's test split (the 18-category
/// world's held-out objects and categories, docs/DATASET.md, "The wider world"); the
/// six-category model's is `weights/eval`.
pub const DEFAULT_SET: &str = "weights/eval-wide";
/// Contact distance of the contact metrics (m).
pub const CONTACT_M: f32 = 0.005;
/// No point inside the stand-in hand is farther than this from its surface points (m): the
/// palm, its thickest part, is about 32 mm thick.
pub const INTERIOR_M: f32 = 0.025;
/// Voxel edge of the object solids (m).
pub const VOXEL_M: f32 = 0.003;
/// Object points the closure measure takes (the eval's objects have 6000 or fewer).
const CLOSURE_POINTS: usize = 1 << 16;
/// Stream tag of the request seeds ([`request_seed`]).
const TAG_REQUEST: u64 = 0x72_6571_7565_7374; // "request"
/// Stream tag of the random-part ablation's draw.
const TAG_RANDOM_PART: u64 = 0x72_616e_6470; // "randp"

/// One object of the set, as listed in the metadata.
#[derive(Debug, Clone, Deserialize, Serialize)]
pub struct SetObject {
    /// Unique name.
    pub name: String,
    /// PLY file, relative to the set folder.
    pub file: String,
    /// Category.
    pub category: String,
    /// "held-out object" or "held-out category".
    pub split: String,
    /// Task → the part label the task calls for.
    pub tasks: BTreeMap<String, String>,
    /// For a partial view (`weights/eval-partial`, docs/DATASET.md, "Partial views"): the
    /// complete object's PLY, relative to the set folder. The request sends the view; every
    /// measure (part, contact, penetration, Grasp Displace) is taken on the complete object.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub complete: Option<String>,
}

/// Options of one evaluation run.
#[derive(Debug, Clone)]
pub struct EvalOptions {
    /// The set folder.
    pub set: PathBuf,
    /// Seeds per object × task (seeds `first_seed..first_seed + seeds`).
    pub seeds: u64,
    /// The first seed of the run.
    pub first_seed: u64,
    /// Samples per part.
    pub samples: usize,
    /// λ of the consistency measure (m).
    pub lambda: f32,
    /// Keep only objects whose name contains this.
    pub filter: Option<String>,
    /// Iterations, top and part rule of the two refined rows (their scores are fixed: E, and
    /// E − penetration), docs/ENGINE.md, "Refinement". The part rule is the engine's default
    /// (votes) unless `--part-rule` names another; the unrefined rows keep theirs
    /// ("consistency": the paper's max E; "part mean E", "part votes").
    pub refine: RefineOptions,
    /// The sampler of every engine request (docs/MODEL.md, "Samplers").
    pub sampler: SamplerOptions,
    /// Also run the language ablation (the row "shuffled part texts"): the same request with
    /// its part labels rotated by one, so that every part is described by another part's
    /// texts of the category; if the texts carry the part knowledge, it selects worse.
    pub language_ablation: bool,
    /// Send the run's seed itself as every request's seed (`--shared-seeds`), as evaluations
    /// before 2026-12-17 did: then all objects and tasks of one seed start from the same noise,
    /// their answers are correlated, and the table's spread is much larger than its request
    /// count suggests (docs/results/record.md, "Seeds of the evaluation"). Off: [`request_seed`].
    pub shared_seeds: bool,
    /// Write every simulated grasp here as JSON lines (`--dump`, [`sim::Dump`]).
    pub dump: Option<PathBuf>,
    /// Run the grasp-success simulation on them (`--sim`, docs/SIMULATION.md).
    pub sim: Option<sim::SimOptions>,
    /// Ground-truth grasps dumped (and simulated) per object × task: the first ones.
    pub dump_ground_truth: usize,
}

/// The engine request seed of the run's seed `seed` for the object × task `pair_key`
/// (FNV-1a of `"{object}/{task}"`): `stream_seed(seed, "request", pair_key, 0)`, or `seed`
/// itself with `shared`. Distinct pairs get unrelated seeds, so one run's requests are
/// independent noise draws; the same run, object and task always get the same seed.
pub fn request_seed(seed: u64, pair_key: u64, shared: bool) -> u64 {
    if shared {
        seed
    } else {
        stream_seed(seed, TAG_REQUEST, pair_key, 0)
    }
}

/// Sums of one (split, selection) cell of the table.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Cell {
    /// Requests measured.
    pub n: usize,
    /// Selected part is the task's part.
    pub part_strict: usize,
    /// Selected part is the task's part or lies inside it.
    pub part_within: usize,
    /// The hand touches the task's part.
    pub on_part: usize,
    /// The hand touches the object.
    pub contact: usize,
    /// Sum of penetration depths (m).
    pub pen_depth: f64,
    /// Sum of penetration volumes (m³).
    pub pen_volume: f64,
    /// Sum of the engine's refinement stage times (µs; 0 for rows without an engine run).
    pub refine_us: f64,
    /// Sum of the engine's whole request times (µs; 0 for rows without an engine run of
    /// their own).
    pub total_us: f64,
    /// Sum of Grasp Displace distances (m).
    pub disp: f64,
    /// Sum of their squares (m²).
    pub disp_sq: f64,
    /// Sum of nearest-ground-truth joint distances (m) and how many requests had ground truth.
    pub gt_dist: f64,
    /// Requests with ground truth.
    pub gt_n: usize,
    /// Sums of per-(object, task) diversities: pose (rad²), translation (m²), and their count.
    pub div_theta: f64,
    /// See `div_theta`.
    pub div_tau: f64,
    /// See `div_theta`.
    pub div_n: usize,
    /// Grasps simulated (docs/SIMULATION.md), …
    pub sim_n: usize,
    /// … of which held in every direction with penetration within the bound, …
    pub sim_ok: usize,
    /// … and held in every direction, whatever the penetration.
    pub sim_held: usize,
    /// Sum of the simulated hands' start depths in the object's solid (mm).
    pub sim_depth_mm: f64,
    /// Grasps simulated that met the move criterion alone (any turn) and the penetration bound.
    pub sim_moved_ok: usize,
    /// Grasps with a contact (the closure measure's), the sum of their closure residuals and of
    /// their contacts.
    pub closure_n: usize,
    /// See `closure_n`.
    pub closure_sum: f64,
    /// See `closure_n`.
    pub closure_contacts: usize,
}

/// One row of the result table (means).
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// "held-out object", "held-out category" or "all".
    pub split: String,
    /// The category of a per-category row ([`Report::categories`]); none in the split rows.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub category: Option<String>,
    /// One of the selections of the table: "consistency" (the unrefined answer with the paper's
    /// max-E part rule), "refined", "refined, E − pen." (the default answer: the run's part
    /// rule, refined), "part mean E", "part votes" (the unrefined candidates' part by those
    /// rules), "random part", "shuffled part texts", "refined, E − pen. − closure" or "ground truth".
    pub selection: String,
    /// Requests.
    pub requests: usize,
    /// Part-selection accuracy, strict.
    pub part_accuracy: f64,
    /// Part-selection accuracy counting fine parts of the task's part.
    pub part_accuracy_within: f64,
    /// Share of grasps touching the task's part.
    pub on_part_contact: f64,
    /// Contact ratio.
    pub contact_ratio: f64,
    /// Mean penetration depth (mm).
    pub penetration_depth_mm: f64,
    /// Mean penetration volume (cm³).
    pub penetration_volume_cm3: f64,
    /// Mean Grasp Displace: displacement of the object's centre of mass under gravity with the
    /// hand fixed (cm).
    pub displacement_mean_cm: f64,
    /// Variance of Grasp Displace over the requests (population variance, cm²).
    pub displacement_var_cm2: f64,
    /// Mean per-parameter pose variance (rad²).
    pub diversity_theta: f64,
    /// Mean per-axis translation variance (cm²).
    pub diversity_translation_cm2: f64,
    /// Mean joint distance to the nearest ground-truth grasp (cm).
    pub nearest_gt_cm: f64,
    /// Mean time of the engine's refinement stage (ms; 0 for the unrefined rows).
    pub refine_ms: f64,
    /// Mean time of the engine's whole request (ms; 0 for the rows without a request of their
    /// own: random part, ground truth).
    pub request_ms: f64,
    /// Simulated grasp success (0–1, docs/SIMULATION.md): held under gravity in all six
    /// directions with at most the stated penetration; none when not simulated.
    pub sim_success: Option<f64>,
    /// Share held in all six directions whatever the penetration.
    pub sim_held: Option<f64>,
    /// Grasps simulated for this row.
    pub sim_requests: usize,
    /// Mean depth of the simulated hand's pieces in the object's solid at the start (mm).
    pub sim_start_depth_mm: Option<f64>,
    /// Success by the move criterion alone (any turn; docs/SIMULATION.md).
    pub sim_success_move_only: Option<f64>,
    /// Mean closure residual of the grasps that touch the object (docs/MODEL.md, "Closure":
    /// 0 balanced, 1 pushing from one side through the centroid, more off it).
    pub closure_residual: f64,
    /// Mean number of joint segments in contact, over the same grasps.
    pub closure_contacts: f64,
    /// Share of grasps that touch the object by the closure measure's contact distance.
    pub closure_touching: f64,
}

/// The whole report.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Model id of the weights.
    pub model_id: String,
    /// `trained_on` of the weights.
    pub trained_on: String,
    /// Seeds per object × task.
    pub seeds: u64,
    /// The first seed (seeds `first_seed..first_seed + seeds`).
    pub first_seed: u64,
    /// How requests are seeded: `per object and task` ([`request_seed`]) or `shared`
    /// (`--shared-seeds`).
    pub seeding: &'static str,
    /// Samples per part.
    pub samples: usize,
    /// Objects evaluated.
    pub objects: usize,
    /// Grasp Displace of an object the hand does not touch: its free fall in the simulated
    /// time (cm), the metric's bound.
    pub displacement_free_fall_cm: f64,
    /// The sampler of the engine's requests (`ddpm 100`, `ddim 10`, …).
    pub sampler: String,
    /// Sampler steps that ran (the model's T for the paper's sampler).
    pub steps: usize,
    /// The part rule of the refined rows (`max-e` or `votes`, as `--part-rule` spells it).
    pub part_rule: &'static str,
    /// Table rows (over the object × task pairs whose task part the request shows).
    pub rows: Vec<Row>,
    /// Whether the task's part was in each request, and whether the engine said so (docs/
    /// ENGINE.md, "Task part"), per split and overall.
    pub task_part: Vec<Visibility>,
    /// The rows of each category (its split in `split`, the category in `category`), for the
    /// engine's selections and the ablations (not the ground truth): held-out objects first,
    /// then categories in name order, selections in table order; every column as in `rows`.
    pub categories: Vec<Row>,
}

/// The task-part check of one split: requests whose task part has at least
/// `min_part_points` points in the cloud sent (`visible`) or fewer (`hidden`, counted by the
/// eval from the PLY's mask), and how many of each carried the engine's `task_part_missing`
/// warning. Hidden pairs are not in the table rows: no candidate can be on their part. The eval
/// and the engine count the same mask against the same threshold, so this checks that the flag
/// reaches every such answer, not how well "seen" matches what a hand could grasp.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Visibility {
    /// "held-out object", "held-out category" or "all".
    pub split: String,
    /// Requests whose task part was seen.
    pub visible: usize,
    /// … of which flagged (wrongly).
    pub visible_flagged: usize,
    /// Requests whose task part had too few points and that were answered.
    pub hidden: usize,
    /// … of which flagged.
    pub hidden_flagged: usize,
    /// Requests refused because no part of the cloud had enough points (`NoUsablePart`).
    pub refused: usize,
}

/// One grasp measured against its object.
struct Measured {
    joints: [[f32; 3]; 21],
    strict: bool,
    within: bool,
    contact: Contact,
    /// Grasp Displace (m).
    displacement: f32,
    /// Wall time of the simulation (s), for the progress line.
    sim_s: f64,
    gt: Option<f32>,
    /// Force closure on the measured object ([`partdex::select::closure`]).
    closure: Closure,
}

/// Contact and penetration of one grasp.
#[derive(Default)]
struct Contact {
    /// The hand touches (or holds inside) an object point.
    any: bool,
    /// … a point of the task's part.
    on_part: bool,
    /// Penetration depth (m).
    depth: f32,
    /// Penetration volume (m³).
    volume: f64,
}

/// Read the set's object list.
pub fn read_set(set: &Path) -> Result<(TensorFile, Vec<SetObject>), String> {
    let gt_path = set.join("ground-truth.safetensors");
    let st = TensorFile::open(&gt_path).map_err(|e| e.to_string())?;
    let fmt = st.meta("format").map_err(|e| e.to_string())?;
    if fmt != "partdex-eval/1" {
        return Err(format!("{}: format `{fmt}`, expected `partdex-eval/1`", gt_path.display()));
    }
    let objs: Vec<SetObject> = serde_json::from_str(st.meta("objects").map_err(|e| e.to_string())?)
        .map_err(|e| format!("{}: metadata `objects`: {e}", gt_path.display()))?;
    Ok((st, objs))
}

/// Run the evaluation; `progress` receives one line per object.
pub fn run(
    engine: &mut Engine,
    o: &EvalOptions,
    mut progress: impl FnMut(&str),
) -> Result<Report, String> {
    let (st, objs) = read_set(&o.set)?;
    let hand_arc = engine.hand_shared();
    let resp = engine.response();
    let mut ev = Evaluation {
        engine,
        o,
        st: &st,
        hand: &hand_arc,
        pose: Pose::new(&hand_arc),
        cells: BTreeMap::new(),
        by_category: BTreeMap::new(),
        seen: BTreeMap::new(),
        resp,
        sims: (0, 0.0),
        steps: 0,
        dump: None,
    };
    let (dump, _temp) = open_dump(o, &hand_arc)?;
    ev.dump = dump;
    let mut n_objects = 0;
    for obj in &objs {
        if o.filter.as_deref().is_some_and(|f| !obj.name.contains(f)) {
            continue;
        }
        n_objects += 1;
        progress(&ev.object(obj)?);
    }
    ev.simulate(&mut progress)?;
    let mut rows = Vec::new();
    for split in ["held-out object", "held-out category", "all"] {
        for mode in MODES {
            if let Some(c) = ev.cells.get(&(split.to_string(), mode)) {
                rows.push(row(split, mode, c));
            }
        }
    }
    let mut categories: Vec<Row> = ev
        .by_category
        .iter()
        .map(|((split, cat, mode), c)| Row { category: Some(cat.clone()), ..row(split, mode, c) })
        .collect();
    categories.sort_by_key(|r| {
        let mode = MODES.iter().position(|m| *m == r.selection);
        (r.split != "held-out object", r.category.clone(), mode)
    });
    let task_part = ["held-out object", "held-out category", "all"]
        .iter()
        .filter_map(|s| ev.seen.get(*s).map(|v| Visibility { split: s.to_string(), ..v.clone() }))
        .collect();
    let model = ev.engine.model();
    Ok(Report {
        model_id: model.model_id.clone(),
        trained_on: model.trained_on.clone(),
        seeds: o.seeds,
        first_seed: o.first_seed,
        seeding: if o.shared_seeds { "shared" } else { "per object and task" },
        samples: o.samples,
        objects: n_objects,
        displacement_free_fall_cm: physics::free_fall_m() * 1e2,
        sampler: crate::args::sampler_label(&SamplerOptions { steps: ev.steps, ..o.sampler }),
        steps: ev.steps,
        part_rule: crate::args::part_rule_name(o.refine.part),
        rows,
        task_part,
        categories,
    })
}

/// The dump of `o` (`--dump`, or a temporary file for `--sim` alone), its hand line written.
/// With `--sim` alone the dump is a new file in the temporary directory (never an existing
/// one), removed with its verdicts when the returned guard drops, whatever the run's outcome.
fn open_dump(
    o: &EvalOptions,
    hand: &HandLbs,
) -> Result<(Option<sim::Dump>, Option<sim::TempFiles>), String> {
    match (&o.dump, &o.sim) {
        (Some(p), _) => Ok((Some(sim::Dump::create(p, hand, false)?), None)),
        (None, Some(_)) => {
            let nanos = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.subsec_nanos());
            let name = format!("partdex-sim-{}-{nanos:09}.jsonl", std::process::id());
            let temp = std::env::temp_dir().join(name);
            let dump = sim::Dump::create(&temp, hand, true)?;
            let verdicts = temp.with_extension("verdicts.jsonl");
            Ok((Some(dump), Some(sim::TempFiles(vec![temp, verdicts]))))
        }
        (None, None) => Ok((None, None)),
    }
}

/// One evaluation run's state: the engine and its response, the reused posed hand, the sums.
struct Evaluation<'a> {
    engine: &'a mut Engine,
    o: &'a EvalOptions,
    st: &'a TensorFile,
    hand: &'a HandLbs,
    pose: Pose,
    cells: Cells,
    /// The same sums per (split, category, selection): the engine's answers and the ablations.
    by_category: BTreeMap<(String, String, &'static str), Cell>,
    /// The task-part check per split.
    seen: BTreeMap<String, Visibility>,
    resp: Response,
    /// Simulations of the current object and their wall time (s).
    sims: (usize, f64),
    /// Sampler steps the engine ran (from its responses).
    steps: usize,
    /// The simulation's grasps (`--dump`, `--sim`).
    dump: Option<sim::Dump>,
}

impl Evaluation<'_> {
    /// Measure every task of one object; returns its progress line.
    fn object(&mut self, obj: &SetObject) -> Result<String, String> {
        let read = |file: &str| {
            let path = self.o.set.join(file);
            let pc = partdex::ply::read_ply(&path).map_err(|e| e.to_string())?;
            if pc.part_mask.is_none() {
                return Err(format!("{}: no part_mask", path.display()));
            }
            Ok::<_, String>(pc)
        };
        let sent = read(&obj.file)?;
        let whole = match &obj.complete {
            Some(file) => Some(read(file)?),
            None => None,
        };
        let object = sent.object(Some(&obj.category)).map_err(|e| e.to_string())?;
        let measured = match &whole {
            Some(pc) => {
                let o = pc.object(Some(&obj.category)).map_err(|e| e.to_string())?;
                if o.part_labels != object.part_labels {
                    return Err(format!(
                        "{}: the view's part labels {:?} differ from its complete object's {:?}",
                        obj.name, object.part_labels, o.part_labels
                    ));
                }
                o
            }
            None => sent.object(Some(&obj.category)).map_err(|e| e.to_string())?,
        };
        let solid = VoxelSolid::new(measured.points, VOXEL_M);
        let scene = Scene {
            hand: self.hand,
            points: measured.points,
            mask: measured.part_mask,
            body: physics::ObjectShape::boxes(&solid)
                .ok_or_else(|| format!("{}: empty voxel solid", obj.name))?,
            solid,
        };
        if let Some(d) = &mut self.dump {
            let ply = self.o.set.join(obj.complete.as_deref().unwrap_or(&obj.file));
            let mesh = ply.with_extension("obj");
            let mesh = mesh.is_file().then_some(mesh.as_path());
            d.object(&obj.name, &ply, mesh, || scene.solid.boxes())?;
        }
        self.sims = (0, 0.0);
        let mut line = format!("{:<26}", obj.name);
        for (task, part) in &obj.tasks {
            let target = object.part_labels.iter().position(|l| l == part).ok_or_else(|| {
                format!("{}: task `{task}` names part `{part}` the object lacks", obj.name)
            })?;
            let shown = object.part_mask.iter().filter(|&&m| m >> target & 1 == 1).count();
            if shown < DEFAULT_MIN_PART_POINTS {
                let flagged = self.hidden(obj, &object, task)?;
                let _ = write!(line, " {task}:hidden, flagged {flagged}/{}", self.o.seeds);
                continue;
            }
            let strict = self.task(obj, &object, &scene, task, target)?;
            let _ = write!(line, " {task}:{strict}/{}", self.o.seeds);
        }
        let (n, t) = self.sims;
        let ms = 1e3 * t / n.max(1) as f64;
        let _ =
            write!(line, "  ({} boxes, Grasp Displace {ms:.1} ms per grasp)", scene.body.parts());
        Ok(line)
    }

    /// The request settings of the run's `seed` for the object × task `pair_key` (unrefined;
    /// [`Evaluation::answer`] sets each row's).
    fn params(&self, seed: u64, pair_key: u64) -> RequestParams {
        RequestParams {
            seed: request_seed(seed, pair_key, self.o.shared_seeds),
            samples_per_part: self.o.samples,
            lambda: self.o.lambda,
            min_part_points: DEFAULT_MIN_PART_POINTS,
            refine: RefineOptions::OFF,
            sampler: self.o.sampler,
        }
    }

    /// Count one request's task-part check for `split` and "all".
    fn count_seen(&mut self, split: &str, hidden: bool, flagged: bool) {
        for s in [split, "all"] {
            let v = self.seen.entry(s.to_string()).or_default();
            if hidden {
                v.hidden += 1;
                v.hidden_flagged += flagged as usize;
            } else {
                v.visible += 1;
                v.visible_flagged += flagged as usize;
            }
        }
    }

    /// A pair whose task part the cloud does not show (enough of): the engine's unrefined
    /// answer for every seed, counted only for the task-part check. Returns how many were
    /// flagged.
    fn hidden(
        &mut self,
        obj: &SetObject,
        object: &Object<'_>,
        task: &str,
    ) -> Result<usize, String> {
        let mut flagged = 0;
        let pair_key = pair_key(obj, task);
        for seed in self.o.first_seed..self.o.first_seed + self.o.seeds {
            let params = self.params(seed, pair_key);
            match self.engine.infer(&object.request(task, params), &mut self.resp) {
                Ok(()) => {}
                // a view so sparse that no part has enough points: refused, which a robot
                // sees as an error status (not a silent OK); counted apart
                Err(InferError::NoUsablePart { .. }) => {
                    for s in [obj.split.as_str(), "all"] {
                        self.seen.entry(s.to_string()).or_default().refused += 1;
                    }
                    continue;
                }
                Err(e) => return Err(format!("{} {task} seed {seed}: {e}", obj.name)),
            }
            let f = self.resp.warnings & warning::TASK_PART_MISSING != 0;
            flagged += f as usize;
            self.count_seen(&obj.split, true, f);
        }
        Ok(flagged)
    }

    /// Measure one object × task: its ground truth, then every seed's answer as selected and
    /// with a random part. Returns how many selected answers hold the task's part.
    fn task(
        &mut self,
        obj: &SetObject,
        object: &Object<'_>,
        scene: &Scene<'_>,
        task: &str,
        target: usize,
    ) -> Result<usize, String> {
        let gt_grasps = ground_truth(self.st, &format!("{}/{}", obj.name, task))?;
        let mut gt_joints = Vec::with_capacity(gt_grasps.len());
        for (gi, g) in gt_grasps.iter().enumerate() {
            let m = scene.measure(&mut self.pose, target, target, g, &[])?;
            if gi < self.o.dump_ground_truth {
                self.dump_grasp(obj, task, GROUND_TRUTH, (None, Some(gi)), g, &m)?;
            }
            self.sims = (self.sims.0 + 1, self.sims.1 + m.sim_s);
            gt_joints.push(m.joints);
            record(&mut self.cells, &obj.split, MODES[GROUND_TRUTH], &m);
        }
        record_diversity(&mut self.cells, &obj.split, MODES[GROUND_TRUTH], &gt_grasps);
        let pair_key = pair_key(obj, task);
        let mut picked: [Vec<[f32; 61]>; ANSWERS] = Default::default();
        let mut ok = [0usize; ANSWERS];
        for seed in self.o.first_seed..self.o.first_seed + self.o.seeds {
            let params = self.params(seed, pair_key);
            let choices = self
                .answer(object, task, params, pair_key)
                .map_err(|e| format!("{} {task} seed {seed}: {e}", obj.name))?;
            let flagged = self.resp.warnings & warning::TASK_PART_MISSING != 0;
            self.count_seen(&obj.split, false, flagged);
            for (mode, ch) in choices.into_iter().enumerate() {
                let Some((part_n, grasp, refine_us, total_us)) = ch else { continue };
                let m = scene
                    .measure(&mut self.pose, part_n as usize, target, &grasp, &gt_joints)
                    .map_err(|e| format!("{} {task} seed {seed}: {e}", obj.name))?;
                if SIM_MODES.contains(&mode) {
                    self.dump_grasp(obj, task, mode, (Some(seed), None), &grasp, &m)?;
                }
                self.sims = (self.sims.0 + 1, self.sims.1 + m.sim_s);
                ok[mode] += m.strict as usize;
                picked[mode].push(grasp);
                record(&mut self.cells, &obj.split, MODES[mode], &m);
                let key = (obj.split.clone(), obj.category.clone(), MODES[mode]);
                let own = self.by_category.entry(key).or_default();
                add(own, &m);
                own.refine_us += refine_us as f64;
                own.total_us += total_us as f64;
                for s in [obj.split.as_str(), "all"] {
                    if let Some(c) = self.cells.get_mut(&(s.to_string(), MODES[mode])) {
                        c.refine_us += refine_us as f64;
                        c.total_us += total_us as f64;
                    }
                }
            }
        }
        for (mode, grasps) in picked.iter().enumerate() {
            record_diversity(&mut self.cells, &obj.split, MODES[mode], grasps);
            let key = (obj.split.clone(), obj.category.clone(), MODES[mode]);
            if let (Some(c), true) = (self.by_category.get_mut(&key), grasps.len() >= 2) {
                add_diversity(c, diversity(grasps));
            }
        }
        Ok(ok[CONSISTENCY])
    }

    /// The closure-aware selection over the refined candidates of the last response (those the
    /// engine measured): the highest [`closure_score`], first of equals. The closure is taken
    /// on the cloud the engine saw (for a partial view, the view; the closure columns measure
    /// the complete object), docs/MODEL.md, "Closure".
    fn closure_choice(&mut self, points: &[[f32; 3]]) -> Option<(u16, [f32; 61])> {
        let measured: Vec<Candidate> =
            self.resp.candidates.iter().filter(|c| c.penetration >= 0.0).copied().collect();
        let mut best: Option<(f32, u16, [f32; 61])> = None;
        let mut joints = [[0f32; 3]; 21];
        for c in measured {
            let p = &mut self.pose;
            self.hand.forward(&c.grasp, &mut p.ws, &mut p.verts, &mut joints);
            let residual = p.closure.measure(self.hand, &p.verts, points).residual;
            let score = closure_score(c.e, c.penetration, residual);
            if best.is_none_or(|(b, _, _)| score > b) {
                best = Some((score, c.part, c.grasp));
            }
        }
        best.map(|(_, p, g)| (p, g))
    }

    /// Close the dump and, with `--sim`, run the simulator on it and count its verdicts.
    fn simulate(&mut self, progress: &mut impl FnMut(&str)) -> Result<(), String> {
        let Some(d) = self.dump.take() else { return Ok(()) };
        let (path, meta) = d.finish()?;
        let Some(so) = &self.o.sim else { return Ok(()) };
        progress(&format!("simulating {} grasps ({})", meta.len(), path.display()));
        // with --dump both files stay (the verdicts beside the dump); else run() removes them
        let results = path.with_extension("verdicts.jsonl");
        let verdicts = sim::simulate(so, &path, &results, meta.len())?;
        self.count_verdicts(&meta, &verdicts)
    }

    /// Write one measured grasp (posed in `self.pose` by [`Scene::measure`]) to the dump.
    fn dump_grasp(
        &mut self,
        obj: &SetObject,
        task: &str,
        mode: usize,
        (seed, gt_index): (Option<u64>, Option<usize>),
        grasp: &[f32; 61],
        m: &Measured,
    ) -> Result<(), String> {
        let Some(d) = &mut self.dump else { return Ok(()) };
        let meta = sim::Meta {
            split: obj.split.clone(),
            category: obj.category.clone(),
            mode: MODES[mode],
        };
        let verts = &self.pose.verts;
        d.grasp(
            meta,
            &obj.name,
            task,
            seed,
            gt_index,
            grasp,
            verts,
            &m.joints,
            m.contact.depth,
            m.closure,
        )
    }

    /// Count the simulator's verdicts into the cells of their split, "all" and (but for the
    /// ground truth) their category.
    fn count_verdicts(
        &mut self,
        meta: &[sim::Meta],
        verdicts: &[sim::Verdict],
    ) -> Result<(), String> {
        if verdicts.len() != meta.len() {
            return Err(format!(
                "--sim: {} verdicts for {} simulated grasps",
                verdicts.len(),
                meta.len()
            ));
        }
        let mut seen = vec![false; meta.len()];
        for v in verdicts {
            let m = meta.get(v.id).ok_or_else(|| format!("--sim: a verdict for grasp {}", v.id))?;
            if std::mem::replace(&mut seen[v.id], true) {
                return Err(format!("--sim: two verdicts for grasp {}", v.id));
            }
            // the cells record() filled for this grasp's measure
            for s in [m.split.as_str(), "all"] {
                if let Some(c) = self.cells.get_mut(&(s.to_string(), m.mode)) {
                    add_verdict(c, v);
                }
            }
            if m.mode != MODES[GROUND_TRUTH] {
                let key = (m.split.clone(), m.category.clone(), m.mode);
                if let Some(c) = self.by_category.get_mut(&key) {
                    add_verdict(c, v);
                }
            }
        }
        Ok(())
    }

    /// Answer the request for `task` with `params` in [`MODES`] order: the engine's unrefined
    /// answer (max E), its two refined answers (the run's part rule; score E, score
    /// E − penetration), the unrefined candidates' part by the part-mean and part-vote rules,
    /// the random-part ablation of the unrefined candidates (a part drawn from the request seed
    /// among the used parts, its first sample) and, with `language_ablation`, the unrefined
    /// answer with the part labels rotated; each as (part, grasp, refinement µs, request µs).
    /// The unrefined request runs last: its response stays in `self.resp`.
    fn answer(
        &mut self,
        object: &Object<'_>,
        task: &str,
        params: RequestParams,
        pair_key: u64,
    ) -> Result<[Choice; ANSWERS], InferError> {
        let mut out: [Choice; ANSWERS] = [None; ANSWERS];
        if self.o.language_ablation && object.part_labels.len() > 1 {
            let mut shuffled = object.clone();
            shuffled.part_labels.rotate_left(1); // part n described as part n + 1
            let req =
                shuffled.request(task, RequestParams { refine: RefineOptions::OFF, ..params });
            self.engine.infer(&req, &mut self.resp)?;
            let total = self.resp.timings.total_us;
            out[SHUFFLED_TEXT] = self.resp.best_candidate().map(|c| (c.part, c.grasp, 0, total));
        }
        for (mode, score) in [(REFINED, Score::Consistency), (REFINED_PEN, Score::PenetrationAware)]
        {
            let refine = RefineOptions { score, ..self.o.refine };
            self.engine
                .infer(&object.request(task, RequestParams { refine, ..params }), &mut self.resp)?;
            let t = self.resp.timings;
            out[mode] =
                self.resp.best_candidate().map(|c| (c.part, c.grasp, t.refine_us, t.total_us));
            if mode == REFINED_PEN {
                out[REFINED_CLOSURE] = self
                    .closure_choice(object.points)
                    .map(|(p, g)| (p, g, t.refine_us, t.total_us));
            }
        }
        let req = object.request(task, RequestParams { refine: RefineOptions::OFF, ..params });
        let resp = &mut self.resp;
        self.engine.infer(&req, resp)?;
        let used: Vec<u16> = resp
            .parts
            .iter()
            .enumerate()
            .filter(|(_, s)| matches!(s, PartStatus::Used { .. }))
            .map(|(n, _)| n as u16)
            .collect();
        let mut rng = Xoshiro256pp::new(stream_seed(req.seed, TAG_RANDOM_PART, pair_key, 0));
        let draw = (rng.next_u64() % used.len().max(1) as u64) as usize;
        // no used part (an answer always has one): no ablation candidate
        let rand_part = used.get(draw).copied().unwrap_or(u16::MAX);
        let total = resp.timings.total_us;
        self.steps = resp.sampler.steps;
        out[CONSISTENCY] = resp.best_candidate().map(|c| (c.part, c.grasp, 0, total));
        out[RANDOM_PART] = resp
            .candidates
            .iter()
            .find(|c| c.part == rand_part && c.sample == 0)
            .map(|c| (c.part, c.grasp, 0, 0));
        // the part rules over the same unrefined candidates (docs/results/record.md, "Part rules")
        let e: Vec<f32> = resp.candidates.iter().map(|c| c.e).collect();
        let k = params.samples_per_part;
        for (mode, pick) in [
            (PART_MEAN, partdex::select::select_part_mean(&e, k)),
            (PART_VOTES, partdex::select::select_part_votes(&e, k)),
        ] {
            out[mode] = pick.and_then(|i| resp.candidates.get(i)).map(|c| (c.part, c.grasp, 0, 0));
        }
        Ok(out)
    }
}

/// The closure-aware score of a measured candidate: `E − penetration / PENETRATION_SCALE_M −
/// closure residual`; a hand without contact scores −∞, below every hand that touches the
/// object (a residual can exceed 1: one push whose line misses the centroid).
fn closure_score(e: f32, penetration: f32, residual: Option<f32>) -> f32 {
    residual.map_or(f32::NEG_INFINITY, |r| e - penetration / PENETRATION_SCALE_M - r)
}

/// A selected candidate: its part, grasp and the refinement stage's time (µs).
type Choice = Option<(u16, [f32; 61], u32, u32)>;

/// Selection modes, in table order: the engine's unrefined answer (the paper's pipeline), its
/// refined answers selected by E and by E − penetration (docs/ENGINE.md, "Refinement"), the
/// unrefined candidates' part chosen by the part rules instead of the highest E (the part with
/// the highest mean E, or with the most samples touching it, then its best E:
/// [`partdex::select::select_part_mean`], [`partdex::select::select_part_votes`]), the
/// random-part ablation, the language ablation (unrefined, part texts rotated; with
/// `--language-ablation`), the closure-aware choice among the default's refined candidates
/// ([`Evaluation::closure_choice`]), and the ground-truth grasps themselves (the data's own
/// quality under the same measures).
const MODES: [&str; 9] = [
    "consistency",
    "refined",
    "refined, E − pen.",
    "part mean E",
    "part votes",
    "random part",
    "shuffled part texts",
    "refined, E − pen. − closure",
    "ground truth",
];
/// Indices into [`MODES`].
const CONSISTENCY: usize = 0;
const REFINED: usize = 1;
const REFINED_PEN: usize = 2;
const PART_MEAN: usize = 3;
const PART_VOTES: usize = 4;
const RANDOM_PART: usize = 5;
const SHUFFLED_TEXT: usize = 6;
const REFINED_CLOSURE: usize = 7;
const GROUND_TRUTH: usize = 8;
/// Selections an engine answer fills ([`Evaluation::answer`]): every mode but the ground truth.
const ANSWERS: usize = GROUND_TRUTH;
/// The engine's selections that are simulated (`--sim`), with the ground truth: the default
/// answer, the unrefined pipeline, the random part and the closure-aware choice.
const SIM_MODES: [usize; 4] = [REFINED_PEN, CONSISTENCY, RANDOM_PART, REFINED_CLOSURE];

/// Ground-truth grasps of `key` (empty when the pair has none).
fn ground_truth(st: &TensorFile, key: &str) -> Result<Vec<[f32; 61]>, String> {
    let Ok(e) = st.entry(key) else { return Ok(Vec::new()) };
    if e.shape.len() != 2 || e.shape[1] != 61 {
        return Err(format!("ground truth `{key}`: shape {:?}, expected [G, 61]", e.shape));
    }
    let g = st.f32(key, None).map_err(|e| e.to_string())?;
    Ok(g.chunks_exact(61).map(|row| std::array::from_fn(|k| row[k])).collect())
}

/// One object of the set with what every measurement of it needs.
struct Scene<'a> {
    hand: &'a HandLbs,
    points: &'a [[f32; 3]],
    mask: &'a [u16],
    solid: VoxelSolid,
    /// The object's collider in the Grasp Displace simulation.
    body: physics::ObjectShape,
}

/// The posed hand of one measurement, reused across measurements: LBS workspace, vertices,
/// surface points (as E uses them) and their neighbour grids at the contact and interior radii.
struct Pose {
    ws: HandWorkspace,
    verts: Vec<[f32; 3]>,
    surf: Vec<[f32; 3]>,
    near: RadiusGrid,
    shell: RadiusGrid,
    closure: ClosureWorkspace,
}

impl Pose {
    fn new(hand: &HandLbs) -> Self {
        let n = hand.surface_len();
        Self {
            ws: hand.workspace(),
            verts: vec![[0f32; 3]; hand.hand.n_verts],
            surf: vec![[0f32; 3]; n],
            near: RadiusGrid::with_capacity(n),
            shell: RadiusGrid::with_capacity(n),
            closure: ClosureWorkspace::new(hand, CLOSURE_POINTS),
        }
    }
}

impl Scene<'_> {
    /// Pose the hand for `grasp` and measure it against the object (`part_n` selected, `target`
    /// the task's part, `gt` the ground-truth joints of the pair): part selection, contact,
    /// penetration, Grasp Displace and the distance to the nearest ground truth.
    fn measure(
        &self,
        pose: &mut Pose,
        part_n: usize,
        target: usize,
        grasp: &[f32; 61],
        gt: &[[[f32; 3]; 21]],
    ) -> Result<Measured, String> {
        let h = &self.hand.hand;
        let mut joints = [[0f32; 3]; 21];
        self.hand.forward(grasp, &mut pose.ws, &mut pose.verts, &mut joints);
        let closed = ClosedMesh::hand(&pose.verts, &h.faces, &h.wrist_boundary)?;
        let contact = self.contact(pose, &closed, target);
        let t0 = Instant::now();
        let displacement =
            physics::displacement(&self.body, &[(parry3d::math::Pose::IDENTITY, closed.shape())])?;
        Ok(Measured {
            joints,
            strict: part_n == target,
            within: self.within(part_n, target),
            contact,
            displacement,
            sim_s: t0.elapsed().as_secs_f64(),
            gt: nearest(&joints, gt),
            closure: pose.closure.measure(self.hand, &pose.verts, self.points),
        })
    }

    fn bit(&self, i: usize, n: usize) -> bool {
        (self.mask[i] >> n) & 1 == 1
    }

    /// Whether part `part_n` is the `target` part or lies ≥ 90 % inside it.
    fn within(&self, part_n: usize, target: usize) -> bool {
        let (mut in_sel, mut n_sel) = (0usize, 0usize);
        for i in 0..self.points.len() {
            if self.bit(i, part_n) {
                n_sel += 1;
                in_sel += self.bit(i, target) as usize;
            }
        }
        part_n == target || (n_sel > 0 && in_sel as f64 >= 0.9 * n_sel as f64)
    }

    /// Contact and penetration of the posed hand `closed` (its vertices in `pose`).
    fn contact(&self, pose: &mut Pose, closed: &ClosedMesh, target: usize) -> Contact {
        // contact is "within 5 mm of a surface point"; no point farther than the hand's
        // half-thickness bound from all of them is inside
        self.hand.surface(&pose.verts, &mut pose.surf);
        pose.near.build(&pose.surf, CONTACT_M);
        pose.shell.build(&pose.surf, INTERIOR_M);
        let (near, shell) = (&pose.near, &pose.shell);
        let mut c = Contact::default();
        for (i, p) in self.points.iter().enumerate() {
            if !shell.any_within(p) {
                continue;
            }
            let (inside, d) =
                if closed.near_box(*p, 0.0) { closed.project(*p) } else { (false, 0.0) };
            if inside {
                c.depth = c.depth.max(d);
            }
            if inside || near.any_within(p) {
                c.any = true;
                c.on_part |= self.bit(i, target);
            }
        }
        c.volume = self
            .solid
            .volume_where(closed.lo(), closed.hi(), |v| shell.any_within(&v) && closed.contains(v));
        c
    }
}

/// The mean joint distance (m) of `joints` to the nearest of the ground-truth joints `gt`.
fn nearest(joints: &[[f32; 3]; 21], gt: &[[[f32; 3]; 21]]) -> Option<f32> {
    gt.iter()
        .map(|g| {
            let s: f32 = (0..21)
                .map(|j| {
                    let d: [f32; 3] = std::array::from_fn(|k| joints[j][k] - g[j][k]);
                    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
                })
                .sum();
            s / 21.0
        })
        .fold(None, |a: Option<f32>, d| Some(a.map_or(d, |a| a.min(d))))
}

/// Add `m` to the cells of `split` and of "all" for `mode`.
fn record(cells: &mut Cells, split: &str, mode: &'static str, m: &Measured) {
    for s in [split, "all"] {
        add(cells.entry((s.to_string(), mode)).or_default(), m);
    }
}

/// Add the diversity of one (object, task)'s `grasps` (if ≥ 2) to `split` and "all" for `mode`.
fn record_diversity(cells: &mut Cells, split: &str, mode: &'static str, grasps: &[[f32; 61]]) {
    if grasps.len() < 2 {
        return;
    }
    let d = diversity(grasps);
    for s in [split, "all"] {
        add_diversity(cells.entry((s.to_string(), mode)).or_default(), d);
    }
}

/// Add one (object, task)'s diversity `(θ, τ)` to `c`.
fn add_diversity(c: &mut Cell, (dt, dtau): (f64, f64)) {
    c.div_theta += dt;
    c.div_tau += dtau;
    c.div_n += 1;
}

type Cells = BTreeMap<(String, &'static str), Cell>;

/// The key of an object × task, FNV-1a of `"{object}/{task}"`: the request seed
/// ([`request_seed`]) and the random-part draw depend on it.
fn pair_key(obj: &SetObject, task: &str) -> u64 {
    fnv1a(&format!("{}/{task}", obj.name))
}

/// FNV-1a of a string (64-bit, over the UTF-8 bytes).
fn fnv1a(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

fn add(c: &mut Cell, m: &Measured) {
    c.n += 1;
    c.part_strict += m.strict as usize;
    c.part_within += m.within as usize;
    c.on_part += m.contact.on_part as usize;
    c.contact += m.contact.any as usize;
    c.pen_depth += m.contact.depth as f64;
    c.pen_volume += m.contact.volume;
    c.disp += m.displacement as f64;
    c.disp_sq += (m.displacement as f64).powi(2);
    if let Some(d) = m.gt {
        c.gt_dist += d as f64;
        c.gt_n += 1;
    }
    if let Some(r) = m.closure.residual {
        c.closure_n += 1;
        c.closure_sum += r as f64;
        c.closure_contacts += m.closure.contacts as usize;
    }
}

/// Add one simulator verdict to `c`.
fn add_verdict(c: &mut Cell, v: &sim::Verdict) {
    c.sim_n += 1;
    c.sim_ok += v.success as usize;
    c.sim_held += v.held as usize;
    c.sim_depth_mm += v.start_depth_mm;
    c.sim_moved_ok += (v.kept_within_move && v.shallow) as usize;
}

/// Mean per-parameter variance over `grasps` of the pose (48) and translation (3) parameters.
fn diversity(grasps: &[[f32; 61]]) -> (f64, f64) {
    let n = grasps.len() as f64;
    let var = |k: usize| {
        let mean = grasps.iter().map(|g| g[k] as f64).sum::<f64>() / n;
        grasps.iter().map(|g| (g[k] as f64 - mean).powi(2)).sum::<f64>() / (n - 1.0)
    };
    let theta = (0..48).map(var).sum::<f64>() / 48.0;
    let tau = (58..61).map(var).sum::<f64>() / 3.0;
    (theta, tau)
}

fn row(split: &str, mode: &str, c: &Cell) -> Row {
    let r = |a: usize| if c.n == 0 { 0.0 } else { a as f64 / c.n as f64 };
    let m = |a: f64, n: usize| if n == 0 { f64::NAN } else { a / n as f64 };
    Row {
        split: split.to_string(),
        category: None,
        selection: mode.to_string(),
        requests: c.n,
        part_accuracy: r(c.part_strict),
        part_accuracy_within: r(c.part_within),
        on_part_contact: r(c.on_part),
        contact_ratio: r(c.contact),
        penetration_depth_mm: m(c.pen_depth, c.n) * 1e3,
        penetration_volume_cm3: m(c.pen_volume, c.n) * 1e6,
        displacement_mean_cm: m(c.disp, c.n) * 1e2,
        displacement_var_cm2: (m(c.disp_sq, c.n) - m(c.disp, c.n).powi(2)).max(0.0) * 1e4,
        diversity_theta: m(c.div_theta, c.div_n),
        diversity_translation_cm2: m(c.div_tau, c.div_n) * 1e4,
        nearest_gt_cm: m(c.gt_dist, c.gt_n) * 1e2,
        refine_ms: m(c.refine_us, c.n) * 1e-3,
        request_ms: m(c.total_us, c.n) * 1e-3,
        sim_success: (c.sim_n > 0).then(|| c.sim_ok as f64 / c.sim_n as f64),
        sim_held: (c.sim_n > 0).then(|| c.sim_held as f64 / c.sim_n as f64),
        sim_requests: c.sim_n,
        sim_start_depth_mm: (c.sim_n > 0).then(|| c.sim_depth_mm / c.sim_n as f64),
        sim_success_move_only: (c.sim_n > 0).then(|| c.sim_moved_ok as f64 / c.sim_n as f64),
        closure_residual: m(c.closure_sum, c.closure_n),
        closure_contacts: m(c.closure_contacts as f64, c.closure_n),
        closure_touching: r(c.closure_n),
    }
}

/// The report as a Markdown table.
pub fn markdown(r: &Report) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "model `{}` ({}); {} objects, seeds {}..{}, request seeds {}, {} samples per part, sampler \
         {}, refined rows' part rule {}; Grasp Displace over {:.2} s (free fall {:.1} cm)\n",
        r.model_id,
        r.trained_on,
        r.objects,
        r.first_seed,
        r.first_seed + r.seeds,
        r.seeding,
        r.samples,
        r.sampler,
        r.part_rule,
        physics::STEPS as f64 * physics::STEP_S as f64,
        r.displacement_free_fall_cm
    );
    let _ = writeln!(
        s,
        "| split | selection | requests | part acc. | part acc. (incl. sub-parts) | on-part contact | contact ratio | pen. depth (mm) | pen. volume (cm³) | displace mean (cm) | displace var (cm²) | diversity θ (rad²) | diversity τ (cm²) | nearest GT (cm) | refine (ms) | request (ms) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for w in &r.rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.1} % | {:.1} % | {:.1} % | {:.1} % | {:.2} | {:.2} | {:.2} | {:.2} | {:.4} | {:.2} | {} | {:.1} | {:.1} |",
            w.split,
            w.selection,
            w.requests,
            100.0 * w.part_accuracy,
            100.0 * w.part_accuracy_within,
            100.0 * w.on_part_contact,
            100.0 * w.contact_ratio,
            w.penetration_depth_mm,
            w.penetration_volume_cm3,
            w.displacement_mean_cm,
            w.displacement_var_cm2,
            w.diversity_theta,
            w.diversity_translation_cm2,
            if w.nearest_gt_cm.is_nan() { "—".to_string() } else { format!("{:.2}", w.nearest_gt_cm) },
            w.refine_ms,
            w.request_ms
        );
    }
    category_table(&mut s, &r.categories);
    closure_table(&mut s, &r.rows);
    sim_tables(&mut s, r);
    if r.task_part.iter().any(|v| v.hidden + v.refused > 0) {
        let _ = writeln!(
            s,
            "\nTask part not in the cloud (fewer than {DEFAULT_MIN_PART_POINTS} points; not in the rows above) and the engine's `task_part_missing` flag:\n"
        );
        let _ =
            writeln!(s, "| split | task part seen | … flagged | task part hidden | … flagged |");
        let _ = writeln!(s, "|---|---|---|---|---|");
        for v in &r.task_part {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} ({:.1} %) |",
                v.split,
                v.visible,
                v.visible_flagged,
                v.hidden,
                v.hidden_flagged,
                100.0 * v.hidden_flagged as f64 / v.hidden.max(1) as f64
            );
        }
    }
    s
}

/// The per-category rows (split, category, selection; part accuracy, contact, penetration).
fn category_table(s: &mut String, rows: &[Row]) {
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(s, "\nPer category:\n");
    let _ = writeln!(
        s,
        "| split | category | selection | requests | part acc. | part acc. (incl. sub-parts) | on-part contact | contact ratio | pen. depth (mm) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    for w in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.1} % | {:.1} % | {:.1} % | {:.1} % | {:.2} |",
            w.split,
            w.category.as_deref().unwrap_or("—"),
            w.selection,
            w.requests,
            100.0 * w.part_accuracy,
            100.0 * w.part_accuracy_within,
            100.0 * w.on_part_contact,
            100.0 * w.contact_ratio,
            w.penetration_depth_mm
        );
    }
}

/// The closure measure per split and selection (docs/MODEL.md, "Closure").
fn closure_table(s: &mut String, rows: &[Row]) {
    let _ = writeln!(s, "\nForce closure on the object (docs/MODEL.md, \"Closure\"):\n");
    let _ =
        writeln!(s, "| split | selection | touching | segments in contact | closure residual |");
    let _ = writeln!(s, "|---|---|---|---|---|");
    for w in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {:.1} % | {:.2} | {:.3} |",
            w.split,
            w.selection,
            100.0 * w.closure_touching,
            w.closure_contacts,
            w.closure_residual
        );
    }
}

/// The simulated grasp success per split and per category (docs/SIMULATION.md), when run.
fn sim_tables(s: &mut String, r: &Report) {
    if !r.rows.iter().any(|w| w.sim_success.is_some()) {
        return;
    }
    let _ = writeln!(
        s,
        "\nSimulated grasp success (MuJoCo, the MANO-format hand squeezing, gravity from six \
         directions; docs/SIMULATION.md):\n"
    );
    let _ = writeln!(
        s,
        "| split | category | selection | simulated | sim success | held (any penetration) | success, move only (any turn) | hand depth in solid (mm) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for w in r.rows.iter().chain(&r.categories) {
        let (Some(ok), Some(held), Some(depth), Some(moved)) =
            (w.sim_success, w.sim_held, w.sim_start_depth_mm, w.sim_success_move_only)
        else {
            continue;
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.1} % | {:.1} % | {:.1} % | {:.1} |",
            w.split,
            w.category.as_deref().unwrap_or("all"),
            w.selection,
            w.sim_requests,
            100.0 * ok,
            100.0 * held,
            100.0 * moved,
            depth
        );
    }
}

/// Quality against sampler steps: for each report (one sampler setting), the engine's rows —
/// unrefined and the default refined selection — of the held-out objects and the held-out
/// category, with the mean request time of each.
pub fn steps_summary(reports: &[Report]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| sampler | split | selection | part acc. | part acc. (incl. sub-parts) | on-part contact | contact ratio | pen. depth (mm) | diversity θ (rad²) | diversity τ (cm²) | nearest GT (cm) | request (ms) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in reports {
        for w in r.rows.iter().filter(|w| {
            w.split != "all"
                && [MODES[CONSISTENCY], MODES[REFINED_PEN]].contains(&w.selection.as_str())
        }) {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {:.1} % | {:.1} % | {:.1} % | {:.1} % | {:.2} | {:.4} | {:.2} | {:.2} | {:.1} |",
                r.sampler,
                w.split,
                w.selection,
                100.0 * w.part_accuracy,
                100.0 * w.part_accuracy_within,
                100.0 * w.on_part_contact,
                100.0 * w.contact_ratio,
                w.penetration_depth_mm,
                w.diversity_theta,
                w.diversity_translation_cm2,
                w.nearest_gt_cm,
                w.request_ms
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One run's seed gives each object × task its own request seed (so that a seed's requests
    /// are not one noise draw shared by every object: before, every request of seed s had seed
    /// s), always the same one; `--shared-seeds` sends the seed itself.
    #[test]
    fn the_closure_aware_score_never_prefers_a_hand_that_touches_nothing() {
        // one push off the centroid's line: residual sqrt(1 + (0.03 / 0.05)²) ≈ 1.17 > 1
        let one = partdex::select::closure::residual(
            [([0.02, 0.03, 0.0], [-1.0, 0.0, 0.0])].into_iter(),
            [0.0; 3],
        );
        let r = one.residual.unwrap_or(0.0);
        assert!(r > 1.1, "{one:?}");
        // the same E and penetration: touching beats touching nothing
        assert!(closure_score(0.2, 0.0, Some(r)) > closure_score(0.2, 0.0, None));
        assert!((closure_score(0.5, 0.001, Some(0.25)) - 0.15).abs() < 1e-6);
    }

    #[test]
    fn each_object_and_task_draws_its_own_request_seed() {
        let keys: Vec<u64> = ["test-mug-00/use", "test-mug-01/use", "test-mug-00/hold"]
            .iter()
            .map(|k| fnv1a(k))
            .collect();
        for seed in [0u64, 4, 7] {
            let s: Vec<u64> = keys.iter().map(|&k| request_seed(seed, k, false)).collect();
            assert!(s[0] != s[1] && s[0] != s[2] && s[1] != s[2], "{s:?}");
            assert!(s.iter().all(|&x| x != seed), "{s:?}");
            assert_eq!(s[0], request_seed(seed, keys[0], false));
            assert!(keys.iter().all(|&k| request_seed(seed, k, true) == seed));
        }
        // distinct run seeds stay distinct for one pair
        assert_ne!(request_seed(4, keys[0], false), request_seed(5, keys[0], false));
    }

    /// Grasp Displace through [`Scene::measure`] on a shipped mug: its ground-truth grasps hold
    /// it (a few mm at most), the same grasps 30 cm away let it fall freely, and measuring again
    /// on a rebuilt scene gives the same bits.
    #[test]
    fn ground_truth_grasps_hold_the_mug_and_distant_ones_drop_it() {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
        let set = root.join(DEFAULT_SET);
        let (st, objs) = read_set(&set).unwrap();
        let hand_path = root.join("weights/hand-standin-right.safetensors");
        let hand = HandLbs::new(partdex::hand::HandModel::load(&hand_path).unwrap());
        let obj = objs.iter().find(|o| o.name == "test-mug-00").unwrap();
        let pc = partdex::ply::read_ply(&set.join(&obj.file)).unwrap();
        let object = pc.object(Some(&obj.category)).unwrap();
        let scene = || {
            let solid = VoxelSolid::new(object.points, VOXEL_M);
            Scene {
                hand: &hand,
                points: object.points,
                mask: object.part_mask,
                body: physics::ObjectShape::boxes(&solid).unwrap(),
                solid,
            }
        };
        let (a, b) = (scene(), scene());
        let mut pose = Pose::new(&hand);
        let free = physics::free_fall_m() as f32;
        for g in ground_truth(&st, "test-mug-00/use").unwrap().iter().take(4) {
            let m = a.measure(&mut pose, 1, 1, g, &[]).unwrap();
            assert!(m.displacement < 0.005, "{}", m.displacement);
            let again = b.measure(&mut pose, 1, 1, g, &[]).unwrap();
            assert_eq!(m.displacement.to_bits(), again.displacement.to_bits());
            let mut away = *g;
            away[58] += 0.3;
            let m = a.measure(&mut pose, 1, 1, &away, &[]).unwrap();
            assert!((m.displacement - free).abs() < 1e-4 * free, "{} vs {free}", m.displacement);
        }
    }
}
