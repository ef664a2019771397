//! The grasp-success simulation of `eval` (docs/SIMULATION.md).
//!
//! `eval --dump FILE` writes every grasp it simulates as JSON lines ([`Dump`]): one `hand`
//! line (the kinematic tree, each vertex's segment, the rest keypoints), one `object` line per
//! object (its solid: the `.obj` beside its PLY, else the eval's voxel boxes) and one `grasp`
//! line per grasp (the grasp, the posed joints and vertices, the penetration the eval measured).
//! `eval --sim mano` runs `tools/simulate.py` (MuJoCo, in the tools' Python) on that file and
//! reads back one verdict per grasp ([`simulate`]), which `eval` counts per split, category and
//! selection.

use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::process::Command;

use serde::{Deserialize, Serialize};

use partdex::hand::lbs::HandLbs;
use partdex::hand::{N_JOINTS, PARENTS, REORDER_21};

/// The hand the simulation closes (`--sim`). The robot hands join once the retargeting stage
/// exists.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimHand {
    /// The engine's MANO-format hand (the stand-in or a user's MANO file).
    Mano,
}

/// How `eval` runs the simulator.
#[derive(Debug, Clone)]
pub struct SimOptions {
    /// The hand.
    pub hand: SimHand,
    /// The Python with `partdex_tools` and `mujoco` installed (`tools/setup.sh`).
    pub python: PathBuf,
}

/// Where one grasp of the dump belongs in the report.
#[derive(Debug, Clone)]
pub struct Meta {
    /// The object's split.
    pub split: String,
    /// The object's category.
    pub category: String,
    /// The selection (one of the eval's modes).
    pub mode: &'static str,
}

/// The JSON-lines writer of `--dump`.
pub struct Dump {
    out: BufWriter<File>,
    path: PathBuf,
    meta: Vec<Meta>,
}

#[derive(Serialize)]
struct HandLine<'a> {
    kind: &'static str,
    format: &'static str,
    name: &'a str,
    parents: [i32; N_JOINTS],
    /// Per vertex the joint whose skinning weight is largest (the first of equals).
    segment: Vec<usize>,
    /// The rest pose's 16 joints then its 5 tip vertices (m).
    rest_keypoints: Vec<[f32; 3]>,
}

#[derive(Serialize)]
struct ObjectLine<'a> {
    kind: &'static str,
    name: &'a str,
    /// The object's PLY (absolute): its points, for pictures.
    ply: String,
    /// The solid's OBJ (absolute), or none.
    mesh: Option<String>,
    /// Voxel boxes `(lo, hi)` (m) when there is no mesh.
    boxes: Vec<([f32; 3], [f32; 3])>,
}

/// One grasp of the dump.
#[derive(Serialize)]
pub struct GraspLine<'a> {
    kind: &'static str,
    id: usize,
    /// The object's name (its `object` line).
    pub object: &'a str,
    /// The object's split and category, the task and the selection.
    pub split: &'a str,
    /// See `split`.
    pub category: &'a str,
    /// See `split`.
    pub task: &'a str,
    /// See `split`.
    pub selection: &'static str,
    /// The eval's seed (none for ground truth) and the index of a ground-truth grasp.
    pub seed: Option<u64>,
    /// See `seed`.
    pub ground_truth_index: Option<usize>,
    /// The grasp (θ 48 | β 10 | τ 3).
    pub grasp: &'a [f32],
    /// θ (rad, axis-angle per joint), the first 48 of `grasp`.
    theta: &'a [f32],
    /// The 16 posed joints in MANO order (m).
    joints: [[f32; 3]; N_JOINTS],
    /// The posed vertices (m).
    verts: &'a [[f32; 3]],
    /// The eval's penetration depth of this grasp (mm).
    pub penetration_mm: f32,
    /// The closure residual on the measured object, and its contacts (docs/MODEL.md,
    /// "Closure").
    pub closure_residual: Option<f32>,
    /// See `closure_residual`.
    pub closure_contacts: u8,
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> String + '_ {
    move |e| format!("{}: {e}", path.display())
}

impl Dump {
    /// Create `path` (with `new_only`, only if nothing is there: no existing file or link is
    /// followed or truncated) and write the hand line of `hand`.
    pub fn create(path: &Path, hand: &HandLbs, new_only: bool) -> Result<Self, String> {
        let h = &hand.hand;
        let segment = h.dominant_joints().collect();
        let mut rest_keypoints = h.rest_joints().to_vec();
        for &t in &h.tip_vertex_ids {
            let v = t as usize * 3;
            rest_keypoints.push([h.v_template[v], h.v_template[v + 1], h.v_template[v + 2]]);
        }
        let line = HandLine {
            kind: "hand",
            format: "partdex-sim-dump/1",
            name: &h.name,
            parents: PARENTS,
            segment,
            rest_keypoints,
        };
        let mut d = Self {
            out: BufWriter::new(if new_only {
                File::options().write(true).create_new(true).open(path).map_err(io(path))?
            } else {
                File::create(path).map_err(io(path))?
            }),
            path: path.to_path_buf(),
            meta: Vec::new(),
        };
        d.line(&line)?;
        Ok(d)
    }

    fn line(&mut self, v: &impl Serialize) -> Result<(), String> {
        serde_json::to_writer(&mut self.out, v)
            .map_err(|e| format!("{}: {e}", self.path.display()))?;
        self.out.write_all(b"\n").map_err(io(&self.path))
    }

    /// One object: its solid `mesh` if it has one, else the voxel `boxes`.
    pub fn object(
        &mut self,
        name: &str,
        ply: &Path,
        mesh: Option<&Path>,
        boxes: impl FnOnce() -> Vec<([f32; 3], [f32; 3])>,
    ) -> Result<(), String> {
        let ply = std::fs::canonicalize(ply).map_err(io(ply))?.display().to_string();
        let mesh = match mesh {
            Some(m) => Some(std::fs::canonicalize(m).map_err(io(m))?.display().to_string()),
            None => None,
        };
        let boxes = if mesh.is_some() { Vec::new() } else { boxes() };
        self.line(&ObjectLine { kind: "object", name, ply, mesh, boxes })
    }

    /// One grasp posed as `verts` and `joints21` (the hand's 21-keypoint output order).
    #[allow(clippy::too_many_arguments)]
    pub fn grasp(
        &mut self,
        meta: Meta,
        object: &str,
        task: &str,
        seed: Option<u64>,
        ground_truth_index: Option<usize>,
        grasp: &[f32; 61],
        verts: &[[f32; 3]],
        joints21: &[[f32; 3]; 21],
        penetration_m: f32,
        closure: partdex::select::closure::Closure,
    ) -> Result<(), String> {
        let mut joints = [[0f32; 3]; N_JOINTS];
        for (o, &src) in REORDER_21.iter().enumerate() {
            if src < N_JOINTS {
                joints[src] = joints21[o];
            }
        }
        let line = GraspLine {
            kind: "grasp",
            id: self.meta.len(),
            object,
            split: &meta.split,
            category: &meta.category,
            task,
            selection: meta.mode,
            seed,
            ground_truth_index,
            grasp: grasp.as_slice(),
            theta: &grasp[..48],
            joints,
            verts,
            penetration_mm: penetration_m * 1e3,
            closure_residual: closure.residual,
            closure_contacts: closure.contacts,
        };
        self.line(&line)?;
        self.meta.push(meta);
        Ok(())
    }

    /// Flush; the file and where each grasp id belongs.
    pub fn finish(mut self) -> Result<(PathBuf, Vec<Meta>), String> {
        self.out.flush().map_err(io(&self.path))?;
        Ok((self.path, self.meta))
    }
}

/// One verdict of `tools/simulate.py` (docs/SIMULATION.md, "Verdicts").
#[derive(Debug, Clone, Deserialize)]
pub struct Verdict {
    /// The grasp's id in the dump.
    pub id: usize,
    /// Held in all six directions and penetration within the bound.
    pub success: bool,
    /// Held in all six directions.
    pub held: bool,
    /// Every direction under the move bound, however far the object turned (the penetration
    /// bound is `shallow`; `eval` counts both for its move-only column).
    #[serde(default)]
    pub kept_within_move: bool,
    /// Penetration within the bound.
    #[serde(default)]
    pub shallow: bool,
    /// How deep the hand's convex pieces start inside the object's (mm, MuJoCo's contact
    /// distance): the hand's depth in the solid, which the eval's point-based penetration
    /// (object points inside the hand) does not see once a segment is wholly inside.
    pub start_depth_mm: f64,
}

/// Files removed when this drops (the temporary dump and its verdicts of `--sim` alone).
pub struct TempFiles(pub Vec<PathBuf>);

impl Drop for TempFiles {
    fn drop(&mut self) {
        for p in &self.0 {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// Longest verdict line read back (bytes): a verdict is about 300.
const MAX_VERDICT_LINE: u64 = 4096;

/// Run the simulator on `dump` (its verdicts go to `results`), its progress on our stderr;
/// the verdicts as written, at most `expected` lines of at most [`MAX_VERDICT_LINE`] bytes
/// each (more is an error naming the line).
pub fn simulate(
    o: &SimOptions,
    dump: &Path,
    results: &Path,
    expected: usize,
) -> Result<Vec<Verdict>, String> {
    let SimHand::Mano = o.hand;
    let status = Command::new(&o.python)
        .args(["-m", "partdex_tools.simulate", "--dump"])
        .arg(dump)
        .arg("--out")
        .arg(results)
        .status()
        .map_err(|e| {
            format!(
                "--sim: cannot run {} ({e}); `bash tools/setup.sh` makes the tools' Python, or \
                 name one with --python",
                o.python.display()
            )
        })?;
    if !status.success() {
        return Err(format!(
            "--sim: {} -m partdex_tools.simulate failed ({status})",
            o.python.display()
        ));
    }
    let mut r = BufReader::new(File::open(results).map_err(io(results))?);
    let mut out = Vec::with_capacity(expected);
    let mut line = String::new();
    for n in 1.. {
        line.clear();
        let len = (&mut r).take(MAX_VERDICT_LINE).read_line(&mut line).map_err(io(results))?;
        if len == 0 {
            break;
        }
        let at = || format!("{} line {n}", results.display());
        if n > expected {
            return Err(format!("{}: more verdicts than the {expected} grasps", at()));
        }
        if !line.ends_with('\n') && len as u64 == MAX_VERDICT_LINE {
            return Err(format!("{}: longer than {MAX_VERDICT_LINE} bytes", at()));
        }
        let v: Verdict = serde_json::from_str(line.trim_end())
            .map_err(|e| format!("{}: not a verdict: {e}", at()))?;
        out.push(v);
    }
    Ok(out)
}
