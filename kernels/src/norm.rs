//! GroupNorm and LayerNorm of single-token rows, with an optional fused SiLU.
//!
//! Rows are independent (one candidate each). Statistics in f32: mean = Σx/n, var = Σ(x−mean)²/n
//! (biased, as PyTorch), each sum in index order; `y = (x − mean)·(1/√(var+eps))·γ + β`.
//! A sum in index order is a chain of dependent adds (512 long for a LayerNorm row), so the
//! kernels advance several independent sums together — the 32 groups of a GroupNorm row at the
//! model's width (other shapes go group by group), up to [`LN_ROWS`] rows of a LayerNorm —
//! which keeps every sum's order, and so its bits.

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

/// LayerNorm rows whose statistics advance together.
pub const LN_ROWS: usize = 8;

/// Means and `1/√(var + eps)` of the 32 groups of 16 channels of `xr` (512 values): each sum in
/// index order, the 32 sums advancing together.
#[inline(always)]
fn group_stats_32x16(xr: &[f32], eps: f32) -> ([f32; 32], [f32; 32]) {
    let xr = &xr[..512];
    let mut mean = [0f32; 32];
    for j in 0..16 {
        for (gi, s) in mean.iter_mut().enumerate() {
            *s += xr[gi * 16 + j];
        }
    }
    let mean = mean.map(|s| s / 16.0);
    let mut q = [0f32; 32];
    for j in 0..16 {
        for (gi, s) in q.iter_mut().enumerate() {
            let d = xr[gi * 16 + j] - mean[gi];
            *s += d * d;
        }
    }
    (mean, q.map(|s| 1.0 / (s / 16.0 + eps).sqrt()))
}

multiversion! {
    /// GroupNorm over each row of `x` (`rows × c`, groups of `c/groups` channels), written to
    /// `out`; `silu` applies SiLU after the affine transform. `c` must be a multiple of `groups`.
    pub fn group_norm(x: &[f32], out: &mut [f32], rows: usize, c: usize, groups: usize, gamma: &[f32], beta: &[f32], eps: f32, silu_after: bool) {
        let g = c / groups;
        for r in 0..rows {
            let xr = &x[r * c..(r + 1) * c];
            let or = &mut out[r * c..(r + 1) * c];
            if groups == 32 && g == 16 {
                // the model's shape (d_model 512): fixed sizes, so the compiler keeps the 32
                // sums in registers and the affine pass runs one 16-wide vector per group
                let (mean, inv) = group_stats_32x16(xr, eps);
                let chunks = or.chunks_exact_mut(16).zip(xr.chunks_exact(16));
                let params = gamma.chunks_exact(16).zip(beta.chunks_exact(16));
                for (gi, ((o, xv), (ga, be))) in chunks.zip(params).enumerate() {
                    let (m, s) = (mean[gi], inv[gi]);
                    for e in 0..16 {
                        o[e] = (xv[e] - m) * s * ga[e] + be[e];
                    }
                }
            } else {
                for gi in 0..groups {
                    let (mean, inv) = stats(&xr[gi * g..(gi + 1) * g], eps);
                    for j in gi * g..(gi + 1) * g {
                        or[j] = (xr[j] - mean) * inv * gamma[j] + beta[j];
                    }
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
        let mut r0 = 0;
        while r0 < rows {
            let rb = (rows - r0).min(LN_ROWS);
            // rows past the last are its repeats: a fixed count of chains, no reads out of range
            let base: [usize; LN_ROWS] = std::array::from_fn(|i| (r0 + i.min(rb - 1)) * c);
            let mut sum = [0f32; LN_ROWS];
            for j in 0..c {
                for (s, b) in sum.iter_mut().zip(&base) {
                    *s += x[b + j];
                }
            }
            let mean = sum.map(|s| s / c as f32);
            let mut q = [0f32; LN_ROWS];
            for j in 0..c {
                for ((s, b), m) in q.iter_mut().zip(&base).zip(&mean) {
                    let d = x[b + j] - *m;
                    *s += d * d;
                }
            }
            for i in 0..rb {
                let inv = 1.0 / (q[i] / c as f32 + eps).sqrt();
                let xr = &x[base[i]..base[i] + c];
                let or = &mut out[base[i]..base[i] + c];
                for j in 0..c {
                    or[j] = (xr[j] - mean[i]) * inv * gamma[j] + beta[j];
                }
            }
            r0 += rb;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cpu::{supported, Isa};
    use proptest::prelude::*;

    #[test]
    fn interleaved_group_statistics_equal_group_by_group() {
        // 32 groups of 16 (the model's shape, fixed sizes); other shapes go group by group
        for (groups, g) in [(32usize, 16usize), (8, 5), (70, 3)] {
            let c = groups * g;
            let x: Vec<f32> = (0..2 * c).map(|i| ((i * 7919) % 1013) as f32 / 97.0 - 5.0).collect();
            let gamma: Vec<f32> = (0..c).map(|i| 1.0 + i as f32 * 0.001).collect();
            let beta: Vec<f32> = (0..c).map(|i| i as f32 * -0.002).collect();
            let mut want = vec![0f32; 2 * c];
            for r in 0..2 {
                for gi in 0..groups {
                    let xs = &x[r * c + gi * g..r * c + (gi + 1) * g];
                    let (mean, inv) = stats(xs, 1e-5);
                    for j in gi * g..(gi + 1) * g {
                        want[r * c + j] = (x[r * c + j] - mean) * inv * gamma[j] + beta[j];
                    }
                }
            }
            for v in supported() {
                let mut out = vec![0f32; 2 * c];
                group_norm(v, &x, &mut out, 2, c, groups, &gamma, &beta, 1e-5, false);
                assert_eq!(out, want, "{v} {groups}");
            }
        }
    }

    proptest! {
        #[test]
        fn variants_agree_and_match_definition(rows in 1usize..20, groups in 1usize..5, g in 1usize..20, seed in 0u32..500, silu_after: bool) {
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
            // LayerNorm: row by row with `stats`, bit for bit (the interleaving keeps the order)
            let mut ln = vec![0f32; rows * c];
            layer_norm(Isa::Scalar, &x, &mut ln, rows, c, &gamma, &beta, 1e-5);
            for r in 0..rows {
                let (mean, inv) = stats(&x[r * c..(r + 1) * c], 1e-5);
                for j in 0..c {
                    let y = (x[r * c + j] - mean) * inv * gamma[j] + beta[j];
                    prop_assert_eq!(ln[r * c + j].to_bits(), y.to_bits());
                }
            }
            // LayerNorm against an f64 evaluation of the definition
            for r in 0..rows {
                let xs: Vec<f64> = (0..c).map(|j| x[r * c + j] as f64).collect();
                let mean = xs.iter().sum::<f64>() / c as f64;
                let var = xs.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / c as f64;
                let mut ln = vec![0f32; rows * c];
                layer_norm(Isa::Scalar, &x, &mut ln, rows, c, &gamma, &beta, 1e-5);
                for j in 0..c {
                    let y = (xs[j] - mean) / (var + 1e-5).sqrt() * gamma[j] as f64 + beta[j] as f64;
                    prop_assert!((ln[r * c + j] as f64 - y).abs() < 1e-4 * (1.0 + y.abs()));
                }
            }
            // GroupNorm against an f64 evaluation of the definition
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
