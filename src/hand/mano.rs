//! The MANO-format hand file's arrays and bounds ([`HandModel`]), loaded and validated; below
//! the skinning in `lbs`, which reads them.

use std::path::Path;

use crate::error::LoadError;
use crate::tensor_file::TensorFile;

/// Joints of the MANO kinematic tree.
pub const N_JOINTS: usize = 16;
/// Shape coefficients β.
pub const N_BETAS: usize = 10;
/// Pose-corrective features (15 joints × 9).
pub const N_POSE_FEATURES: usize = 135;
/// MANO's parent list (root −1); every file must have exactly this tree.
pub const PARENTS: [i32; N_JOINTS] = [-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14];
/// The limit (rad) of every axis-angle component of a finger joint when the hand file has no
/// `pose_limits`: ±π, i.e. none (an axis-angle's magnitude never needs more).
pub const DEFAULT_POSE_LIMIT: f32 = std::f32::consts::PI;
/// Largest |value| (rad) of a joint limit in a hand file.
pub const MAX_POSE_LIMIT: f32 = 2.0 * std::f32::consts::PI;

/// Per finger joint 1..15 and axis-angle component (x, y, z): `[lo, hi]` (rad).
pub type PoseLimits = [[[f32; 2]; 3]; N_JOINTS - 1];

/// 21-joint output order: 16 posed joints (0..15) then the 5 tips (16..20).
pub const REORDER_21: [usize; 21] =
    [0, 13, 14, 15, 16, 1, 2, 3, 17, 4, 5, 6, 18, 10, 11, 12, 19, 7, 8, 9, 20];

/// A validated hand file.
#[derive(Debug, Clone)]
pub struct HandModel {
    /// Vertex count V (778 for MANO).
    pub n_verts: usize,
    /// Template vertices `[V, 3]` (m).
    pub v_template: Vec<f32>,
    /// Shape blend shapes `[V, 3, 10]`.
    pub shapedirs: Vec<f32>,
    /// Pose blend shapes `[V, 3, 135]`.
    pub posedirs: Vec<f32>,
    /// Joint regressor `[16, V]` (dense; rows sum to 1).
    pub j_regressor: Vec<f32>,
    /// Skinning weights `[V, 16]` (rows sum to 1).
    pub weights: Vec<f32>,
    /// Triangles `[F, 3]`, vertex indices.
    pub faces: Vec<[u32; 3]>,
    /// Fingertip vertices: thumb, index, middle, ring, pinky.
    pub tip_vertex_ids: [u32; 5],
    /// The wrist opening's 16 vertices in loop order.
    pub wrist_boundary: [u32; 16],
    /// Joint limits of the finger joints (optional tensor `pose_limits` `[15, 3, 2]`; without
    /// it every component is limited to ±[`DEFAULT_POSE_LIMIT`], i.e. not at all). The global
    /// rotation (joint 0) has no limits. Used by the refinement (docs/ENGINE.md, "Refinement").
    pub pose_limits: PoseLimits,
    /// Whether `pose_limits` came from the file.
    pub pose_limits_in_file: bool,
    /// Metadata `name`.
    pub name: String,
    /// Metadata `side` (`right` or `left`).
    pub side: String,
    /// Metadata `license`.
    pub license: String,
}

/// Tolerance on the row sums of `weights` and `J_regressor`.
pub const ROW_SUM_TOL: f32 = 1e-4;

/// Largest vertex count V of a hand file (13× MANO's 778): the engine keeps V vertices per
/// candidate (docs/FORMATS.md, "Hand").
pub const MAX_HAND_VERTS: usize = 10_000;
/// Largest face count (13× MANO's 1538).
pub const MAX_HAND_FACES: usize = 20_000;
/// Largest |value| (m) of a template vertex coordinate, a rest joint coordinate, and of a shape
/// or pose blend-shape entry (m per unit coefficient): a hand is about 0.2 m long, MANO's blend
/// shapes are centimetres.
pub const MAX_HAND_COORD_M: f32 = 1.0;

/// The checks of one hand file's arrays; every error names the file and the tensor.
struct Checks<'a> {
    path: &'a Path,
}

impl Checks<'_> {
    fn bad(&self, name: &str, reason: String) -> LoadError {
        LoadError::BadValues { path: self.path.to_path_buf(), name: name.into(), reason }
    }

    /// Every value of `v` is finite.
    fn finite(&self, name: &str, v: Vec<f32>) -> Result<Vec<f32>, LoadError> {
        match v.iter().position(|x| !x.is_finite()) {
            Some(i) => Err(self.bad(name, format!("element {i} is {}", v[i]))),
            None => Ok(v),
        }
    }

    /// Every value of `v` is finite and at most [`MAX_HAND_COORD_M`] in magnitude.
    fn bounded(&self, name: &str, v: Vec<f32>) -> Result<Vec<f32>, LoadError> {
        let v = self.finite(name, v)?;
        match v.iter().position(|x| x.abs() > MAX_HAND_COORD_M) {
            Some(i) => Err(self.bad(
                name,
                format!(
                    "element {i} is {} (|value| must be <= {MAX_HAND_COORD_M} m: not a hand)",
                    v[i]
                ),
            )),
            None => Ok(v),
        }
    }

    /// Every row of `data` (rows of `row` values) sums to 1 within [`ROW_SUM_TOL`] and has no
    /// value below −[`ROW_SUM_TOL`].
    fn row_sums(&self, name: &str, data: &[f32], row: usize) -> Result<(), LoadError> {
        for (r, chunk) in data.chunks_exact(row).enumerate() {
            let s: f32 = chunk.iter().sum();
            if (s - 1.0).abs() > ROW_SUM_TOL || chunk.iter().any(|w| *w < -ROW_SUM_TOL) {
                return Err(
                    self.bad(name, format!("row {r} sums to {s} (must be 1, non-negative)"))
                );
            }
        }
        Ok(())
    }

    /// Vertex indices `v`, each in `0..nv`.
    fn index(&self, name: &str, v: &[i64], nv: usize) -> Result<Vec<u32>, LoadError> {
        v.iter()
            .map(|&i| {
                if i >= 0 && (i as usize) < nv {
                    Ok(i as u32)
                } else {
                    Err(self.bad(name, format!("vertex index {i} outside 0..{nv}")))
                }
            })
            .collect()
    }

    /// The vertex count V from `v_template`'s shape `[V, 3]`, at most [`MAX_HAND_VERTS`].
    fn vertex_count(&self, f: &TensorFile) -> Result<usize, LoadError> {
        let nv = match f.entry("v_template")?.shape.as_slice() {
            [v, 3] if *v > 0 => *v,
            other => {
                return Err(LoadError::Shape {
                    path: self.path.to_path_buf(),
                    name: "v_template".into(),
                    found: other.to_vec(),
                    expected: vec![778, 3],
                })
            }
        };
        if nv > MAX_HAND_VERTS {
            return Err(self.bad("v_template", format!("{nv} vertices exceed {MAX_HAND_VERTS}")));
        }
        Ok(nv)
    }

    /// The `faces` `[F, 3]` (1 ≤ F ≤ [`MAX_HAND_FACES`]), every index a vertex.
    fn faces(&self, f: &TensorFile, nv: usize) -> Result<Vec<[u32; 3]>, LoadError> {
        let fe = f.entry("faces")?;
        if fe.shape.len() != 2
            || fe.shape[1] != 3
            || fe.shape[0] == 0
            || fe.shape[0] > MAX_HAND_FACES
        {
            return Err(LoadError::Shape {
                path: self.path.to_path_buf(),
                name: "faces".into(),
                found: fe.shape.clone(),
                expected: vec![1538, 3],
            });
        }
        Ok(self
            .index("faces", &f.int("faces", None)?, nv)?
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect())
    }

    /// Metadata `side`: `right` or `left`.
    fn side(&self, f: &TensorFile) -> Result<String, LoadError> {
        let side = f.meta("side")?.to_string();
        if side != "right" && side != "left" {
            return Err(LoadError::Metadata {
                path: self.path.to_path_buf(),
                key: "side".into(),
                reason: format!("{side:?} is not right or left"),
            });
        }
        Ok(side)
    }

    /// The optional `pose_limits` `[15, 3, 2]`: finite, `lo <= hi`, |value| at most
    /// [`MAX_POSE_LIMIT`]; `None` when the file has no such tensor.
    fn pose_limits(&self, f: &TensorFile) -> Result<Option<PoseLimits>, LoadError> {
        if f.entry("pose_limits").is_err() {
            return Ok(None);
        }
        let v = self.finite("pose_limits", f.f32("pose_limits", Some(&[N_JOINTS - 1, 3, 2]))?)?;
        let mut out: PoseLimits = [[[0.0; 2]; 3]; N_JOINTS - 1];
        for (i, pair) in v.chunks_exact(2).enumerate() {
            let (lo, hi) = (pair[0], pair[1]);
            if lo > hi || lo.abs() > MAX_POSE_LIMIT || hi.abs() > MAX_POSE_LIMIT {
                let (j, c) = (i / 3 + 1, i % 3);
                return Err(self.bad(
                    "pose_limits",
                    format!(
                        "joint {j} component {c}: [{lo}, {hi}] (need lo <= hi, |value| <= {MAX_POSE_LIMIT} rad)"
                    ),
                ));
            }
            out[i / 3][i % 3] = [lo, hi];
        }
        Ok(Some(out))
    }

    /// Every rest joint coordinate is finite and at most [`MAX_HAND_COORD_M`] in magnitude.
    fn rest_joints(&self, hand: &HandModel) -> Result<(), LoadError> {
        let joints = hand.rest_joints();
        if let Some((j, c)) = joints.iter().enumerate().find_map(|(j, p)| {
            p.iter().find(|c| !(c.is_finite() && c.abs() <= MAX_HAND_COORD_M)).map(|c| (j, *c))
        }) {
            return Err(self.bad(
                "J_regressor",
                format!(
                    "rest joint {j} has coordinate {c} (|value| must be <= {MAX_HAND_COORD_M} m)"
                ),
            ));
        }
        Ok(())
    }
}

impl HandModel {
    /// Load a hand file, checking shapes, index ranges, the kinematic tree, finite values and
    /// row sums; errors name the offending tensor.
    pub fn load(path: &Path) -> Result<Self, LoadError> {
        let f = TensorFile::open(path)?;
        let ck = Checks { path };
        let nv = ck.vertex_count(&f)?;
        let v_template = ck.bounded("v_template", f.f32("v_template", Some(&[nv, 3]))?)?;
        let shapedirs = ck.bounded("shapedirs", f.f32("shapedirs", Some(&[nv, 3, N_BETAS]))?)?;
        let posedirs =
            ck.bounded("posedirs", f.f32("posedirs", Some(&[nv, 3, N_POSE_FEATURES]))?)?;
        let j_regressor = ck.finite("J_regressor", f.f32("J_regressor", Some(&[N_JOINTS, nv]))?)?;
        let weights = ck.finite("weights", f.f32("weights", Some(&[nv, N_JOINTS]))?)?;
        ck.row_sums("weights", &weights, N_JOINTS)?;
        ck.row_sums("J_regressor", &j_regressor, nv)?;
        let parents = f.int("parents", Some(&[N_JOINTS]))?;
        if parents.iter().zip(PARENTS).any(|(a, b)| *a != b as i64) {
            return Err(ck.bad("parents", format!("{parents:?} is not MANO's tree {PARENTS:?}")));
        }
        let faces = ck.faces(&f, nv)?;
        let tips = ck.index("tip_vertex_ids", &f.int("tip_vertex_ids", Some(&[5]))?, nv)?;
        let wrist = ck.index("wrist_boundary", &f.int("wrist_boundary", Some(&[16]))?, nv)?;
        let side = ck.side(&f)?;
        let limits = ck.pose_limits(&f)?;
        let mut hand = Self {
            n_verts: nv,
            v_template,
            shapedirs,
            posedirs,
            j_regressor,
            weights,
            faces,
            tip_vertex_ids: [0; 5],
            wrist_boundary: [0; 16],
            pose_limits: limits
                .unwrap_or([[[-DEFAULT_POSE_LIMIT, DEFAULT_POSE_LIMIT]; 3]; N_JOINTS - 1]),
            pose_limits_in_file: limits.is_some(),
            name: f.meta("name")?.to_string(),
            side,
            license: f.meta("license")?.to_string(),
        };
        hand.tip_vertex_ids.copy_from_slice(&tips);
        hand.wrist_boundary.copy_from_slice(&wrist);
        ck.rest_joints(&hand)?;
        Ok(hand)
    }

    /// Per vertex, the joint whose skinning weight is largest (the first of equals): the
    /// segment the vertex belongs to, in vertex order.
    pub fn dominant_joints(&self) -> impl Iterator<Item = usize> + '_ {
        self.weights
            .chunks_exact(N_JOINTS)
            .map(|w| (0..N_JOINTS).fold(0, |b, j| if w[j] > w[b] { j } else { b }))
    }

    /// Template joints `J_regressor · v_template` `[16][3]` (f64 accumulation).
    pub fn rest_joints(&self) -> [[f32; 3]; N_JOINTS] {
        let mut j = [[0f32; 3]; N_JOINTS];
        for (jj, out) in j.iter_mut().enumerate() {
            let row = &self.j_regressor[jj * self.n_verts..(jj + 1) * self.n_verts];
            for (c, o) in out.iter_mut().enumerate() {
                let s: f64 = row
                    .iter()
                    .enumerate()
                    .map(|(v, w)| *w as f64 * self.v_template[3 * v + c] as f64)
                    .sum();
                *o = s as f32;
            }
        }
        j
    }
}
