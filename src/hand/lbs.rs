//! Batched MANO forward pass (docs/MODEL.md, "Hand model"): shape and pose blend shapes, the kinematic chain, linear
//! blend skinning, translation, and the 21-joint output. Computed in f64 per candidate (the cost
//! is small next to the denoiser), results stored f32.

use nalgebra::{Matrix3, Matrix4, Vector3};

use super::mano::{HandModel, N_BETAS, N_JOINTS, N_POSE_FEATURES, PARENTS, REORDER_21};

/// Below this rotation angle (rad) Rodrigues uses `I + [r]× + ½[r]×²`.
pub const SMALL_ANGLE: f64 = 1e-6;

/// Rodrigues' formula for an axis-angle vector (exact; series for tiny angles).
pub fn rodrigues(r: [f64; 3]) -> Matrix3<f64> {
    let k = Matrix3::new(0.0, -r[2], r[1], r[2], 0.0, -r[0], -r[1], r[0], 0.0);
    let phi = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
    let k2 = k * k;
    if phi < SMALL_ANGLE {
        Matrix3::identity() + k + k2 * 0.5
    } else {
        Matrix3::identity() + k * (phi.sin() / phi) + k2 * ((1.0 - phi.cos()) / (phi * phi))
    }
}

/// Pose-corrective features: `R_j − I` of joints 1..15, row-major.
#[inline(always)]
fn pose_features(rot: &[Matrix3<f64>; N_JOINTS]) -> [f64; N_POSE_FEATURES] {
    let mut feat = [0f64; N_POSE_FEATURES];
    for j in 1..N_JOINTS {
        for a in 0..3 {
            for b in 0..3 {
                feat[9 * (j - 1) + 3 * a + b] = rot[j][(a, b)] - if a == b { 1.0 } else { 0.0 };
            }
        }
    }
    feat
}

/// The kinematic chain: each joint's world transform, as the skinning transform `a[j]` (3 × 4,
/// row-major: rotation | translation minus the rotated rest joint); the posed joints plus `tau`
/// into `joints[..16]`.
#[inline(always)]
fn chain(
    jn: &[Vector3<f64>; N_JOINTS],
    rot: &[Matrix3<f64>; N_JOINTS],
    tau: &Vector3<f64>,
    joints: &mut [[f32; 3]; 21],
) -> [[f64; 12]; N_JOINTS] {
    let mut gm = [Matrix4::<f64>::identity(); N_JOINTS];
    for j in 0..N_JOINTS {
        let p = PARENTS[j];
        let t = if p < 0 { jn[j] } else { jn[j] - jn[p as usize] };
        let mut l = Matrix4::identity();
        l.fixed_view_mut::<3, 3>(0, 0).copy_from(&rot[j]);
        l.fixed_view_mut::<3, 1>(0, 3).copy_from(&t);
        gm[j] = if p < 0 { l } else { gm[p as usize] * l };
    }
    let mut a = [[0f64; 12]; N_JOINTS];
    for j in 0..N_JOINTS {
        let rg = gm[j].fixed_view::<3, 3>(0, 0).into_owned();
        let jp: Vector3<f64> = gm[j].fixed_view::<3, 1>(0, 3).into_owned();
        let tr = jp - rg * jn[j];
        for r in 0..3 {
            for c in 0..3 {
                a[j][r * 4 + c] = rg[(r, c)];
            }
            a[j][r * 4 + 3] = tr[r];
        }
        let posed = jp + tau;
        joints[j] = [posed[0] as f32, posed[1] as f32, posed[2] as f32];
    }
    a
}

/// Precomputed hand data for the forward pass (shared read-only).
#[derive(Debug)]
pub struct HandLbs {
    /// The hand file's arrays.
    pub hand: HandModel,
    j_template: Vec<f64>,
    j_shape: Vec<f64>,
    /// `shapedirs` k-major: `[N_BETAS × 3V]` (row l holds coefficient l of every coordinate).
    shapedirs_t: Vec<f32>,
    /// `posedirs` k-major: `[N_POSE_FEATURES × 3V]`.
    posedirs_t: Vec<f32>,
}

/// `[rows × cols]` row-major into `[cols × rows]`.
fn transpose(a: &[f32], rows: usize, cols: usize) -> Vec<f32> {
    let mut t = vec![0f32; rows * cols];
    for r in 0..rows {
        for c in 0..cols {
            t[c * rows + r] = a[r * cols + c];
        }
    }
    t
}

/// Per-thread scratch of the forward pass.
#[derive(Debug, Clone)]
pub struct HandWorkspace {
    v_shaped: Vec<f64>,
}

impl HandLbs {
    /// Precompute `J_regressor·v_template` and `J_regressor·shapedirs` (f64).
    pub fn new(hand: HandModel) -> Self {
        let nv = hand.n_verts;
        let mut j_template = vec![0f64; N_JOINTS * 3];
        let mut j_shape = vec![0f64; N_JOINTS * 3 * N_BETAS];
        for j in 0..N_JOINTS {
            for v in 0..nv {
                let w = hand.j_regressor[j * nv + v] as f64;
                if w == 0.0 {
                    continue;
                }
                for c in 0..3 {
                    j_template[j * 3 + c] += w * hand.v_template[v * 3 + c] as f64;
                    for l in 0..N_BETAS {
                        j_shape[(j * 3 + c) * N_BETAS + l] +=
                            w * hand.shapedirs[(v * 3 + c) * N_BETAS + l] as f64;
                    }
                }
            }
        }
        let shapedirs_t = transpose(&hand.shapedirs, nv * 3, N_BETAS);
        let posedirs_t = transpose(&hand.posedirs, nv * 3, N_POSE_FEATURES);
        Self { hand, j_template, j_shape, shapedirs_t, posedirs_t }
    }

    /// Scratch for one thread.
    pub fn workspace(&self) -> HandWorkspace {
        HandWorkspace { v_shaped: vec![0.0; self.hand.n_verts * 3] }
    }

    /// Forward pass of one denormalised grasp `g` (θ 48 | β 10 | τ 3): vertices (`V × 3`, m)
    /// into `verts`, the 21 joints into `joints`.
    ///
    /// The steps below are `#[inline(always)]`: this is the request's hot path, and the split is
    /// for reading only (same loops, same arithmetic order as one function).
    pub fn forward(
        &self,
        g: &[f32],
        ws: &mut HandWorkspace,
        verts: &mut [[f32; 3]],
        joints: &mut [[f32; 3]; 21],
    ) {
        let beta: [f64; N_BETAS] = std::array::from_fn(|l| g[48 + l] as f64);
        let tau = Vector3::new(g[58] as f64, g[59] as f64, g[60] as f64);
        let jn = self.shaped_joints(&beta);
        let rot: [Matrix3<f64>; N_JOINTS] = std::array::from_fn(|j| {
            rodrigues([g[3 * j] as f64, g[3 * j + 1] as f64, g[3 * j + 2] as f64])
        });
        let feat = pose_features(&rot);
        self.shape_and_pose(&beta, &feat, &mut ws.v_shaped);
        let a = chain(&jn, &rot, &tau, joints);
        self.skin(&a, &ws.v_shaped, &tau, verts);
        self.reorder(verts, joints);
    }

    /// Joints of the shaped template: `J = J_tmpl + JS·β`.
    #[inline(always)]
    pub(crate) fn shaped_joints(&self, beta: &[f64; N_BETAS]) -> [Vector3<f64>; N_JOINTS] {
        let mut jn = [Vector3::zeros(); N_JOINTS];
        for (j, jv) in jn.iter_mut().enumerate() {
            for c in 0..3 {
                let mut s = self.j_template[j * 3 + c];
                for l in 0..N_BETAS {
                    s += self.j_shape[(j * 3 + c) * N_BETAS + l] * beta[l];
                }
                jv[c] = s;
            }
        }
        jn
    }

    /// The shaped and posed template `v_template + shapedirs·β + posedirs·feat` into `v_shaped`.
    ///
    /// Each coordinate's sum runs in the order template, β₀…β₉, feat₀…feat₁₃₄, as written; the
    /// loops run over coefficients outside and coordinates inside (the k-major copies), so the
    /// coordinates' chains are independent and vectorise without reordering any sum.
    #[inline(always)]
    fn shape_and_pose(
        &self,
        beta: &[f64; N_BETAS],
        feat: &[f64; N_POSE_FEATURES],
        v_shaped: &mut [f64],
    ) {
        let n = self.hand.n_verts * 3;
        let s = &mut v_shaped[..n];
        for (o, t) in s.iter_mut().zip(&self.hand.v_template[..n]) {
            *o = *t as f64;
        }
        for (l, b) in beta.iter().enumerate() {
            for (o, d) in s.iter_mut().zip(&self.shapedirs_t[l * n..(l + 1) * n]) {
                *o += *d as f64 * b;
            }
        }
        for (k, f) in feat.iter().enumerate() {
            for (o, d) in s.iter_mut().zip(&self.posedirs_t[k * n..(k + 1) * n]) {
                *o += *d as f64 * f;
            }
        }
    }

    /// Linear blend skinning of `v_shaped` by the joint transforms `a`, plus `tau`, into `verts`.
    #[inline(always)]
    fn skin(
        &self,
        a: &[[f64; 12]; N_JOINTS],
        v_shaped: &[f64],
        tau: &Vector3<f64>,
        verts: &mut [[f32; 3]],
    ) {
        let h = &self.hand;
        for v in 0..h.n_verts {
            let w = &h.weights[v * N_JOINTS..(v + 1) * N_JOINTS];
            let mut t = [0f64; 12];
            for j in 0..N_JOINTS {
                let wj = w[j] as f64;
                if wj != 0.0 {
                    for e in 0..12 {
                        t[e] += wj * a[j][e];
                    }
                }
            }
            let p = &v_shaped[v * 3..v * 3 + 3];
            for r in 0..3 {
                let val = t[r * 4] * p[0]
                    + t[r * 4 + 1] * p[1]
                    + t[r * 4 + 2] * p[2]
                    + t[r * 4 + 3]
                    + tau[r];
                verts[v][r] = val as f32;
            }
        }
    }

    /// The 21-joint output: the 16 posed joints in `joints` and the 5 fingertip vertices, in
    /// [`REORDER_21`] order.
    #[inline(always)]
    fn reorder(&self, verts: &[[f32; 3]], joints: &mut [[f32; 3]; 21]) {
        let j16 = *joints;
        let mut all = [[0f32; 3]; 21];
        all[..16].copy_from_slice(&j16[..16]);
        for (i, &tip) in self.hand.tip_vertex_ids.iter().enumerate() {
            all[16 + i] = verts[tip as usize];
        }
        for (o, &src) in joints.iter_mut().zip(REORDER_21.iter()) {
            *o = all[src];
        }
    }

    /// Hand surface points for E: the vertices, then every face centroid `(a + b + c)/3`.
    pub fn surface(&self, verts: &[[f32; 3]], out: &mut [[f32; 3]]) {
        let nv = self.hand.n_verts;
        out[..nv].copy_from_slice(&verts[..nv]);
        for (o, f) in out[nv..].iter_mut().zip(&self.hand.faces) {
            let (a, b, c) = (verts[f[0] as usize], verts[f[1] as usize], verts[f[2] as usize]);
            *o = std::array::from_fn(|k| (a[k] + b[k] + c[k]) / 3.0);
        }
    }

    /// Number of surface points (vertices + faces).
    pub fn surface_len(&self) -> usize {
        self.hand.n_verts + self.hand.faces.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The blends as first written: one coordinate at a time, vertex-major arrays.
    fn vertex_major(
        h: &HandModel,
        beta: &[f64; N_BETAS],
        feat: &[f64; N_POSE_FEATURES],
    ) -> Vec<f64> {
        (0..h.n_verts * 3)
            .map(|i| {
                let mut s = h.v_template[i] as f64;
                for l in 0..N_BETAS {
                    s += h.shapedirs[i * N_BETAS + l] as f64 * beta[l];
                }
                for k in 0..N_POSE_FEATURES {
                    s += h.posedirs[i * N_POSE_FEATURES + k] as f64 * feat[k];
                }
                s
            })
            .collect()
    }

    #[test]
    fn k_major_blends_equal_the_vertex_major_loop_bit_for_bit() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("weights/hand-standin-right.safetensors");
        let lbs = HandLbs::new(HandModel::load(&path).unwrap());
        let mut ws = lbs.workspace();
        for seed in 0..4u64 {
            let val = |i: u64| {
                (((i + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ seed) % 2001) as f64 / 1000.0 - 1.0
            };
            let beta: [f64; N_BETAS] = std::array::from_fn(|l| 2.0 * val(l as u64));
            let feat: [f64; N_POSE_FEATURES] = std::array::from_fn(|k| val(100 + k as u64));
            lbs.shape_and_pose(&beta, &feat, &mut ws.v_shaped);
            let want = vertex_major(&lbs.hand, &beta, &feat);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&ws.v_shaped), bits(&want), "seed {seed}");
        }
    }
}
