//! Attention of one query token against a cached context (the denoiser's cross-attention).
//!
//! Cached layouts (built once per request per part): keys transposed per head `kt[h][d][m]`
//! (row stride `ld` ≥ number of keys), values `v[h][m][d]`. For head h:
//! `s_j = (Σ_d q[h·D+d]·kt[h][d][j]) · scale` (d ascending), softmax over the `m` keys
//! (max-subtracted, exp, sum in key order), `out[h·D+d] = Σ_j p_j·v[h][j][d]` (j ascending).

use crate::math::exp;
use crate::multiversion;

multiversion! {
    /// One query (`heads·dim_head`) against `m` cached keys. `scores` is scratch of ≥ `ld`.
    pub fn attend(q: &[f32], kt: &[f32], v: &[f32], heads: usize, dim_head: usize, m: usize, ld: usize, scale: f32, scores: &mut [f32], out: &mut [f32]) {
        let s = &mut scores[..m];
        for h in 0..heads {
            s.fill(0.0);
            let kh = &kt[h * dim_head * ld..(h + 1) * dim_head * ld];
            for d in 0..dim_head {
                let qd = q[h * dim_head + d];
                let row = &kh[d * ld..d * ld + m];
                for (sj, kj) in s.iter_mut().zip(row) {
                    *sj += qd * *kj;
                }
            }
            let mut mx = f32::NEG_INFINITY;
            for sj in s.iter_mut() {
                *sj *= scale;
                mx = mx.max(*sj);
            }
            for sj in s.iter_mut() {
                *sj = exp(*sj - mx); // vectorises: no reduction in this loop
            }
            let mut sum = 0f32;
            for sj in s.iter() {
                sum += *sj;
            }
            let inv = 1.0 / sum;
            let oh = &mut out[h * dim_head..(h + 1) * dim_head];
            oh.fill(0.0);
            let vh = &v[h * ld * dim_head..(h + 1) * ld * dim_head];
            for (j, sj) in s.iter().enumerate() {
                let p = *sj * inv;
                for (o, vv) in oh.iter_mut().zip(&vh[j * dim_head..(j + 1) * dim_head]) {
                    *o += p * *vv;
                }
            }
        }
    }
}

multiversion! {
    /// Masked softmax of a row in place: entries with `valid[j] == false` become 0 and take no
    /// part in the max or the sum. If no entry is valid the row becomes all zeros.
    pub fn masked_softmax(x: &mut [f32], valid: &[bool]) {
        let mut mx = f32::NEG_INFINITY;
        for (v, ok) in x.iter().zip(valid) {
            if *ok {
                mx = mx.max(*v);
            }
        }
        let mut sum = 0f32;
        for (v, ok) in x.iter_mut().zip(valid) {
            *v = if *ok { exp(*v - mx) } else { 0.0 };
            sum += *v;
        }
        let inv = if sum > 0.0 { 1.0 / sum } else { 0.0 };
        for v in x.iter_mut() {
            *v *= inv;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cpu::{supported, Isa};

    #[test]
    fn attend_matches_a_direct_evaluation_and_variants_agree() {
        let (heads, d, m, ld) = (3, 8, 11, 13);
        let q: Vec<f32> = (0..heads * d).map(|i| (i as f32 * 0.3).cos()).collect();
        let keys: Vec<f32> = (0..m * heads * d).map(|i| (i as f32 * 0.17).sin()).collect(); // [m][h·d]
        let vals: Vec<f32> = (0..m * heads * d).map(|i| (i as f32 * 0.11).cos()).collect();
        let mut kt = vec![0f32; heads * d * ld];
        let mut v = vec![0f32; heads * ld * d];
        for h in 0..heads {
            for j in 0..m {
                for e in 0..d {
                    kt[(h * d + e) * ld + j] = keys[j * heads * d + h * d + e];
                    v[(h * ld + j) * d + e] = vals[j * heads * d + h * d + e];
                }
            }
        }
        let scale = 1.0 / (d as f32).sqrt();
        let mut want = vec![0f32; heads * d];
        let mut sc = vec![0f32; ld];
        attend(Isa::Scalar, &q, &kt, &v, heads, d, m, ld, scale, &mut sc, &mut want);
        for h in 0..heads {
            let s: Vec<f64> = (0..m)
                .map(|j| {
                    (0..d)
                        .map(|e| q[h * d + e] as f64 * keys[j * heads * d + h * d + e] as f64)
                        .sum::<f64>()
                        * scale as f64
                })
                .collect();
            let mx = s.iter().cloned().fold(f64::MIN, f64::max);
            let z: f64 = s.iter().map(|x| (x - mx).exp()).sum();
            for e in 0..d {
                let o: f64 = (0..m)
                    .map(|j| (s[j] - mx).exp() / z * vals[j * heads * d + h * d + e] as f64)
                    .sum();
                assert!((want[h * d + e] as f64 - o).abs() < 1e-5);
            }
        }
        for var in supported() {
            let mut out = vec![0f32; heads * d];
            attend(var, &q, &kt, &v, heads, d, m, ld, scale, &mut sc, &mut out);
            assert_eq!(out, want, "{var}");
        }
    }

    #[test]
    fn masked_softmax_ignores_masked_entries() {
        let mut x = vec![1.0, 100.0, 2.0, f32::NAN];
        masked_softmax(Isa::Scalar, &mut x, &[true, false, true, false]);
        assert_eq!(x[1], 0.0);
        assert_eq!(x[3], 0.0);
        assert!((x[0] + x[2] - 1.0).abs() < 1e-6 && x[2] > x[0]);
        let mut y = vec![3.0, 4.0];
        masked_softmax(Isa::Scalar, &mut y, &[false, false]);
        assert_eq!(y, vec![0.0, 0.0]);
    }
}
