//! GroupNorm and LayerNorm of single-token rows, with an optional fused SiLU.
//!
//! Rows are independent (one candidate each). Statistics in f32: mean = Σx/n, var = Σ(x−mean)²/n
//! (biased, as PyTorch), summed in index order; `y = (x − mean)·(1/√(var+eps))·γ + β`.

use crate::math::silu;
use crate::multiversion;

/// Mean and `1/√(var + eps)` of `xs` (biased variance, sums in index order).
#[inline(always)]
fn stats(xs: &[f32], eps: f32) -> (f32, f32) {
    let mut s = 0f32;
    for v in xs {
        s += *v;
    }
    let mean = s / xs.len() as f32;
    let mut q = 0f32;
    for v in xs {
        let d = *v - mean;
        q += d * d;
    }
    (mean, 1.0 / (q / xs.len() as f32 + eps).sqrt())
}

multiversion! {
    /// GroupNorm over each row of `x` (`rows × c`, groups of `c/groups` channels), written to
    /// `out`; `silu` applies SiLU after the affine transform. `c` must be a multiple of `groups`.
    pub fn group_norm(x: &[f32], out: &mut [f32], rows: usize, c: usize, groups: usize, gamma: &[f32], beta: &[f32], eps: f32, silu_after: bool) {
        let g = c / groups;
        for r in 0..rows {
            let xr = &x[r * c..(r + 1) * c];
            let or = &mut out[r * c..(r + 1) * c];
            for gi in 0..groups {
                let (mean, inv) = stats(&xr[gi * g..(gi + 1) * g], eps);
                for j in gi * g..(gi + 1) * g {
                    or[j] = (xr[j] - mean) * inv * gamma[j] + beta[j];
                }
            }
            if silu_after {
                // a separate pass so that the activation vectorises over the whole row
                for o in or.iter_mut() {
                    *o = silu(*o);
                }
            }
        }
    }
}

multiversion! {
    /// LayerNorm over each row of `x` (`rows × c`) into `out`.
    pub fn layer_norm(x: &[f32], out: &mut [f32], rows: usize, c: usize, gamma: &[f32], beta: &[f32], eps: f32) {
        for r in 0..rows {
            let xr = &x[r * c..(r + 1) * c];
            let (mean, inv) = stats(xr, eps);
            let or = &mut out[r * c..(r + 1) * c];
            for j in 0..c {
                or[j] = (xr[j] - mean) * inv * gamma[j] + beta[j];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cpu::{supported, Isa};
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn variants_agree_and_match_definition(rows in 1usize..5, groups in 1usize..5, g in 1usize..20, seed in 0u32..500, silu_after: bool) {
            let c = groups * g;
            let x: Vec<f32> = (0..rows * c).map(|i| ((i as u32 * 7919 + seed) % 1000) as f32 / 100.0 - 5.0).collect();
            let gamma: Vec<f32> = (0..c).map(|i| 1.0 + i as f32 * 0.01).collect();
            let beta: Vec<f32> = (0..c).map(|i| i as f32 * -0.02).collect();
            let mut want = vec![0f32; rows * c];
            group_norm(Isa::Scalar, &x, &mut want, rows, c, groups, &gamma, &beta, 1e-5, silu_after);
            for v in supported() {
                let mut out = vec![0f32; rows * c];
                group_norm(v, &x, &mut out, rows, c, groups, &gamma, &beta, 1e-5, silu_after);
                prop_assert_eq!(&out, &want);
                let mut ln = vec![0f32; rows * c];
                let mut ln0 = vec![0f32; rows * c];
                layer_norm(v, &x, &mut ln, rows, c, &gamma, &beta, 1e-5);
                layer_norm(Isa::Scalar, &x, &mut ln0, rows, c, &gamma, &beta, 1e-5);
                prop_assert_eq!(&ln, &ln0);
            }
            // against an f64 evaluation of the definition
            for r in 0..rows {
                for gi in 0..groups {
                    let xs: Vec<f64> = (0..g).map(|j| x[r * c + gi * g + j] as f64).collect();
                    let mean = xs.iter().sum::<f64>() / g as f64;
                    let var = xs.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / g as f64;
                    for j in 0..g {
                        let ch = gi * g + j;
                        let mut y = (xs[j] - mean) / (var + 1e-5).sqrt() * gamma[ch] as f64 + beta[ch] as f64;
                        if silu_after { y /= 1.0 + (-y).exp(); }
                        prop_assert!((want[r * c + ch] as f64 - y).abs() < 1e-4 * (1.0 + y.abs()));
                    }
                }
            }
        }
    }
}
