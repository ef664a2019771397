//! The refinement's normal equations `JᵀJ δ = −Jᵀr` (51 × 51, docs/ENGINE.md, "Refinement"),
//! accumulated row by row and solved with faer's in-place Cholesky factorisation in memory
//! allocated once ([`Normal::new`]).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch};
use faer::linalg::cholesky::llt::solve::solve_in_place;
use faer::{Mat, Par};

use super::kinematics::N_Q;

/// Absolute damping added to every diagonal entry (keeps a direction without residuals, e.g. a
/// joint nothing touches, from a singular system).
const EPS_DAMPING: f64 = 1e-12;

/// The normal equations of one linearisation, and the solver's memory.
pub struct Normal {
    /// The cost Σ r² at the linearisation point.
    pub cost: f64,
    /// JᵀJ, upper triangle accumulated (row i, column j ≥ i).
    jtj: [[f64; N_Q]; N_Q],
    /// Jᵀr.
    jtr: [f64; N_Q],
    /// The damped system, factorised in place.
    a: Mat<f64>,
    /// Right-hand side / solution.
    rhs: Mat<f64>,
    mem: MemBuffer,
}

impl Normal {
    /// Empty equations and the solver's memory.
    pub fn new() -> Self {
        let req = cholesky_in_place_scratch::<f64>(N_Q, Par::Seq, Default::default());
        Self {
            cost: 0.0,
            jtj: [[0.0; N_Q]; N_Q],
            jtr: [0.0; N_Q],
            a: Mat::zeros(N_Q, N_Q),
            rhs: Mat::zeros(N_Q, 1),
            mem: MemBuffer::new(req),
        }
    }

    /// Reset to no residuals.
    pub fn clear(&mut self) {
        self.cost = 0.0;
        for row in self.jtj.iter_mut() {
            row.fill(0.0);
        }
        self.jtr.fill(0.0);
    }

    /// Add `count` residuals that share the gradient row `g`, whose values sum to `r_sum` and
    /// whose squares sum to `r_sq`.
    pub fn add_rows(&mut self, g: &[f64; N_Q], count: f64, r_sum: f64, r_sq: f64) {
        for i in 0..N_Q {
            if g[i] == 0.0 {
                continue;
            }
            let gi = count * g[i];
            let row = &mut self.jtj[i];
            for j in i..N_Q {
                row[j] += gi * g[j];
            }
            self.jtr[i] += g[i] * r_sum;
        }
        self.cost += r_sq;
    }

    /// Add the residual `r` with gradient `w` along parameter `i` alone.
    pub fn add_axis(&mut self, i: usize, w: f64, r: f64) {
        self.jtj[i][i] += w * w;
        self.jtr[i] += w * r;
        self.cost += r * r;
    }

    /// The Levenberg–Marquardt step `δ = −(JᵀJ + μ·diag(JᵀJ) + ε·I)⁻¹ Jᵀr`; `None` if the damped
    /// system is not positive definite (or not finite).
    pub fn step(&mut self, mu: f64) -> Option<[f64; N_Q]> {
        for i in 0..N_Q {
            for j in 0..N_Q {
                let v = if j >= i { self.jtj[i][j] } else { self.jtj[j][i] };
                self.a[(i, j)] = if i == j { v * (1.0 + mu) + EPS_DAMPING } else { v };
            }
            self.rhs[(i, 0)] = -self.jtr[i];
        }
        let stack = MemStack::new(&mut self.mem);
        let reg = Default::default();
        cholesky_in_place(self.a.as_mut(), reg, Par::Seq, stack, Default::default()).ok()?;
        solve_in_place(self.a.as_ref(), self.rhs.as_mut(), Par::Seq, stack);
        let out: [f64; N_Q] = std::array::from_fn(|i| self.rhs[(i, 0)]);
        out.iter().all(|v| v.is_finite()).then_some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_known_system() {
        // residuals r_i = 2 (q_i − c_i): the step from 0 is c
        let mut n = Normal::new();
        let c: [f64; N_Q] = std::array::from_fn(|i| i as f64 * 0.01 - 0.2);
        for (i, ci) in c.iter().enumerate() {
            n.add_axis(i, 2.0, 2.0 * (0.0 - ci));
        }
        let mut g = [0.0; N_Q];
        g[3] = 1.0;
        g[7] = -1.0;
        n.add_rows(&g, 2.0, 0.0, 0.0); // r = q3 − q7 twice, zero at the solution only if c3 = c7
        let step = n.step(0.0).unwrap();
        let mut want = c;
        // minimise 4Σ(q−c)² + 2(q3 − q7)²: q3 − q7 shrinks by 4 / (4 + 4)
        let d = (c[3] - c[7]) * 0.5;
        want[3] -= d / 2.0;
        want[7] += d / 2.0;
        for i in 0..N_Q {
            assert!((step[i] - want[i]).abs() < 1e-9, "{i}: {} vs {}", step[i], want[i]);
        }
    }
}
