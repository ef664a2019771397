//! The hand's forward pass in f64 with the analytic Jacobian of any vertex with respect to the
//! refined parameters `q = (θ 48 | τ 3)` (β fixed), docs/ENGINE.md, "Refinement".
//!
//! The forward pass is the one of [`crate::hand::lbs`] (shape and pose blend shapes, the
//! kinematic chain, linear blend skinning, translation); it is re-done here in f64 because the
//! optimiser needs the intermediate transforms. The Jacobian of vertex `v` has, per joint `k`
//! and axis-angle component `a`:
//! - the rigid part `ω_ka × (Σ_{j ∈ sub(k)} w_vj y_vj − (Σ_{j ∈ sub(k)} w_vj) P_k)`, where
//!   `y_vj` is the vertex moved by joint j alone, `P_k` the posed joint k, `sub(k)` the joint and
//!   its descendants, and `ω_ka = R_parent(k) · J_l(r_k) e_a` the world axis of the rotation that
//!   `∂/∂r_ka` applies (`J_l` the left Jacobian of SO(3));
//! - for k ≥ 1, the pose blend shapes' part `T_v · P_vk · vec(∂R_k/∂r_ka)` with
//!   `∂R_k/∂r_ka = [J_l(r_k) e_a]× R_k`, `T_v = Σ_j w_vj R_j` the skinning rotation and `P_vk` the
//!   vertex's 3 × 9 block of `posedirs` for joint k;
//! - and the identity for τ.

use nalgebra::{Matrix3, Vector3};

use crate::hand::lbs::{rodrigues, HandLbs, SMALL_ANGLE};
use crate::hand::{N_BETAS, N_JOINTS, N_POSE_FEATURES, PARENTS};

/// Refined parameters: θ (48, rad, axis-angle per joint) then τ (3, m).
pub const N_Q: usize = 51;

/// One vertex's Jacobian: `[3][N_Q]` (m per rad for θ, m per m for τ).
pub type VertexJacobian = [[f64; N_Q]; 3];

/// The skew matrix `[u]×`.
fn skew(u: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -u[2], u[1], u[2], 0.0, -u[0], -u[1], u[0], 0.0)
}

/// The left Jacobian of SO(3) at axis-angle `r`: `exp([r + δ]×) ≈ exp([J_l δ]×) exp([r]×)`.
pub fn left_jacobian(r: &Vector3<f64>) -> Matrix3<f64> {
    let k = skew(r);
    let phi = r.norm();
    if phi < SMALL_ANGLE {
        Matrix3::identity() + k * 0.5 + k * k * (1.0 / 6.0)
    } else {
        let p2 = phi * phi;
        Matrix3::identity()
            + k * ((1.0 - phi.cos()) / p2)
            + k * k * ((phi - phi.sin()) / (p2 * phi))
    }
}

/// The hand at one `q`: transforms, skinning inputs and every posed vertex (f64).
#[derive(Debug, Clone)]
pub struct Kinematics {
    /// Shaped rest joints `J_tmpl + JS·β`.
    jn: [Vector3<f64>; N_JOINTS],
    /// `v_template + shapedirs·β`, `[V × 3]` (fixed while refining one candidate).
    v_shape: Vec<f64>,
    /// `v_shape + posedirs·feat(θ)`, `[V × 3]`.
    v_posed_rest: Vec<f64>,
    /// Local rotations `R_k`.
    rot: [Matrix3<f64>; N_JOINTS],
    /// Left Jacobians `J_l(r_k)`.
    jl: [Matrix3<f64>; N_JOINTS],
    /// World rotations of the joints.
    rg: [Matrix3<f64>; N_JOINTS],
    /// World positions of the posed joints (without τ).
    pj: [Vector3<f64>; N_JOINTS],
    /// τ.
    tau: Vector3<f64>,
    /// Posed vertices (m).
    pub verts: Vec<[f64; 3]>,
    /// Per vertex, bit k set when its `posedirs` block of joint k (≥ 1) has a non-zero entry.
    pose_blocks: Vec<u16>,
}

impl Kinematics {
    /// Buffers for `hand`.
    pub fn new(hand: &HandLbs) -> Self {
        let nv = hand.hand.n_verts;
        Self {
            jn: [Vector3::zeros(); N_JOINTS],
            v_shape: vec![0.0; nv * 3],
            v_posed_rest: vec![0.0; nv * 3],
            rot: [Matrix3::identity(); N_JOINTS],
            jl: [Matrix3::identity(); N_JOINTS],
            rg: [Matrix3::identity(); N_JOINTS],
            pj: [Vector3::zeros(); N_JOINTS],
            tau: Vector3::zeros(),
            verts: vec![[0.0; 3]; nv],
            pose_blocks: (0..nv)
                .map(|v| {
                    let rows =
                        &hand.hand.posedirs[3 * v * N_POSE_FEATURES..][..3 * N_POSE_FEATURES];
                    (1..N_JOINTS).fold(0u16, |bits, k| {
                        let block = |c: usize| &rows[c * N_POSE_FEATURES + 9 * (k - 1)..][..9];
                        let any = (0..3).any(|c| block(c).iter().any(|x| *x != 0.0));
                        bits | (u16::from(any) << k)
                    })
                })
                .collect(),
        }
    }

    /// Fix the shape β (`[10]`) of the candidate about to be refined.
    pub fn set_shape(&mut self, hand: &HandLbs, beta: &[f32]) {
        let h = &hand.hand;
        let b: [f64; N_BETAS] = std::array::from_fn(|l| beta[l] as f64);
        for (i, o) in self.v_shape.iter_mut().enumerate() {
            let sd = &h.shapedirs[i * N_BETAS..(i + 1) * N_BETAS];
            *o =
                h.v_template[i] as f64 + sd.iter().zip(&b).map(|(s, b)| *s as f64 * b).sum::<f64>();
        }
        let rest = hand.shaped_joints(&b);
        self.jn = rest;
    }

    /// Pose the hand at `q` (θ 48 | τ 3): every transform and every vertex.
    pub fn pose(&mut self, hand: &HandLbs, q: &[f64; N_Q]) {
        for k in 0..N_JOINTS {
            let r = Vector3::new(q[3 * k], q[3 * k + 1], q[3 * k + 2]);
            self.rot[k] = rodrigues([r[0], r[1], r[2]]);
            self.jl[k] = left_jacobian(&r);
        }
        for k in 0..N_JOINTS {
            let p = PARENTS[k];
            if p < 0 {
                self.rg[k] = self.rot[k];
                self.pj[k] = self.jn[k];
            } else {
                let p = p as usize;
                self.rg[k] = self.rg[p] * self.rot[k];
                self.pj[k] = self.pj[p] + self.rg[p] * (self.jn[k] - self.jn[p]);
            }
        }
        self.tau = Vector3::new(q[48], q[49], q[50]);
        self.blend(hand);
        self.skin(hand);
    }

    /// `v_posed_rest = v_shape + posedirs · (R_k − I)_{k ≥ 1}`.
    fn blend(&mut self, hand: &HandLbs) {
        let mut feat = [0f64; N_POSE_FEATURES];
        for k in 1..N_JOINTS {
            for a in 0..3 {
                for b in 0..3 {
                    feat[9 * (k - 1) + 3 * a + b] =
                        self.rot[k][(a, b)] - if a == b { 1.0 } else { 0.0 };
                }
            }
        }
        let pd = &hand.hand.posedirs;
        for (i, o) in self.v_posed_rest.iter_mut().enumerate() {
            let row = &pd[i * N_POSE_FEATURES..(i + 1) * N_POSE_FEATURES];
            let (mut s, mut bits) = (self.v_shape[i], self.pose_blocks[i / 3]);
            // only the joints whose blocks are not all zero (most of the stand-in's are)
            while bits != 0 {
                let k = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                let r = 9 * (k - 1)..9 * k;
                s += row[r.clone()].iter().zip(&feat[r]).map(|(p, f)| *p as f64 * f).sum::<f64>();
            }
            *o = s;
        }
    }

    /// Vertex `v` moved by joint `j` alone (without τ): `R_j (x − J_j) + P_j`.
    #[inline]
    fn moved(&self, v: usize, j: usize) -> Vector3<f64> {
        let x = Vector3::new(
            self.v_posed_rest[3 * v],
            self.v_posed_rest[3 * v + 1],
            self.v_posed_rest[3 * v + 2],
        );
        self.rg[j] * (x - self.jn[j]) + self.pj[j]
    }

    /// Linear blend skinning of every vertex, plus τ.
    fn skin(&mut self, hand: &HandLbs) {
        let w = &hand.hand.weights;
        for v in 0..self.verts.len() {
            let mut s = self.tau;
            for j in 0..N_JOINTS {
                let wj = w[v * N_JOINTS + j] as f64;
                if wj != 0.0 {
                    s += self.moved(v, j) * wj;
                }
            }
            self.verts[v] = [s[0], s[1], s[2]];
        }
    }

    /// The Jacobian of vertex `v` at the last [`Kinematics::pose`] into `out`.
    pub fn jacobian(&self, hand: &HandLbs, v: usize, out: &mut VertexJacobian) {
        let w = &hand.hand.weights[v * N_JOINTS..(v + 1) * N_JOINTS];
        let mut sub = [Vector3::<f64>::zeros(); N_JOINTS];
        let mut wsub = [0f64; N_JOINTS];
        let mut t = Matrix3::<f64>::zeros();
        for j in 0..N_JOINTS {
            let wj = w[j] as f64;
            if wj != 0.0 {
                sub[j] = self.moved(v, j) * wj;
                wsub[j] = wj;
                t += self.rg[j] * wj;
            }
        }
        // parents precede their children in MANO's order: sum each subtree into its root
        for j in (1..N_JOINTS).rev() {
            let p = PARENTS[j] as usize;
            let (s, ws) = (sub[j], wsub[j]);
            sub[p] += s;
            wsub[p] += ws;
        }
        let pd = &hand.hand.posedirs;
        let blocks = self.pose_blocks[v];
        for k in 0..N_JOINTS {
            let posed = k >= 1 && blocks & (1 << k) != 0;
            if wsub[k] == 0.0 && !posed {
                // joint k moves neither the vertex's bones nor its pose blend shapes
                for o in out.iter_mut() {
                    o[3 * k..3 * k + 3].fill(0.0);
                }
                continue;
            }
            let c = sub[k] - self.pj[k] * wsub[k];
            let rp = if k == 0 { Matrix3::identity() } else { self.rg[PARENTS[k] as usize] };
            for a in 0..3 {
                let u = self.jl[k].column(a).into_owned();
                let mut col = (rp * u).cross(&c);
                if posed {
                    let d_r = skew(&u) * self.rot[k];
                    let mut dvs = Vector3::zeros();
                    for (ci, d) in dvs.iter_mut().enumerate() {
                        let row = &pd[(3 * v + ci) * N_POSE_FEATURES + 9 * (k - 1)..][..9];
                        *d = (0..9).map(|f| row[f] as f64 * d_r[(f / 3, f % 3)]).sum();
                    }
                    col += t * dvs;
                }
                for (r, o) in out.iter_mut().enumerate() {
                    o[3 * k + a] = col[r];
                }
            }
        }
        for (r, o) in out.iter_mut().enumerate() {
            o[48..].fill(0.0);
            o[48 + r] = 1.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn left_jacobian_is_the_derivative_of_rodrigues() {
        for r in [[0.3, -0.7, 0.2], [0.0, 0.0, 0.0], [2.5, 0.4, -1.0], [1e-8, 0.0, 2e-8]] {
            let rv = Vector3::new(r[0], r[1], r[2]);
            let (rot, jl) = (rodrigues(r), left_jacobian(&rv));
            for a in 0..3 {
                let h = 1e-6;
                let mut rp = r;
                rp[a] += h;
                let mut rm = r;
                rm[a] -= h;
                let fd = (rodrigues(rp) - rodrigues(rm)) / (2.0 * h);
                let an = skew(&jl.column(a).into_owned()) * rot;
                assert!((fd - an).abs().max() < 1e-8, "r {r:?} axis {a}: {fd} vs {an}");
            }
        }
    }
}
