//! Attention of one query token against a cached context (the denoiser's cross-attention).
//!
//! Cached layouts (built once per request per part): keys transposed per head `kt[h][d][m]`
//! (row stride `ld` ≥ number of keys), values `v[h][m][d]`. For head h:
//! `s_j = (Σ_d q[h·D+d]·kt[h][d][j]) · scale` (d ascending), softmax over the `m` keys
//! (max-subtracted, exp, sum in key order), `out[h·D+d] = Σ_j p_j·v[h][j][d]` (j ascending).

use crate::math::exp;
use crate::multiversion;

/// Keys (for the scores) or output channels (for the weighted sum) per register-sized chunk.
const L: usize = 16;
/// Chunks kept in registers at once (independent accumulation chains).
const CHUNKS: usize = 4;

/// `s[j] = Σ_d q[d]·kh[d·ld + j]` (d ascending, from 0) for `j < s.len()`: up to [`CHUNKS`]
/// chunks of [`L`] keys accumulate in registers together, then single chunks, then the tail.
#[inline(always)]
fn scores_into(q: &[f32], kh: &[f32], ld: usize, s: &mut [f32]) {
    let m = s.len();
    let mut j0 = 0;
    while j0 + CHUNKS * L <= m {
        let mut acc = [[0f32; L]; CHUNKS];
        for (d, qd) in q.iter().enumerate() {
            let row = &kh[d * ld + j0..d * ld + j0 + CHUNKS * L];
            for (a, k) in acc.iter_mut().zip(row.chunks_exact(L)) {
                for (ae, ke) in a.iter_mut().zip(k) {
                    *ae += *qd * *ke;
                }
            }
        }
        for (dst, a) in s[j0..j0 + CHUNKS * L].chunks_exact_mut(L).zip(&acc) {
            dst.copy_from_slice(a);
        }
        j0 += CHUNKS * L;
    }
    while j0 + L <= m {
        let mut acc = [0f32; L];
        for (d, qd) in q.iter().enumerate() {
            for (ae, ke) in acc.iter_mut().zip(&kh[d * ld + j0..d * ld + j0 + L]) {
                *ae += *qd * *ke;
            }
        }
        s[j0..j0 + L].copy_from_slice(&acc);
        j0 += L;
    }
    // the tail (< L keys): still one chain per key, all advancing together over d
    let rem = m - j0;
    if rem > 0 {
        let mut acc = [0f32; L];
        for (d, qd) in q.iter().enumerate() {
            for (ae, ke) in acc[..rem].iter_mut().zip(&kh[d * ld + j0..d * ld + m]) {
                *ae += *qd * *ke;
            }
        }
        s[j0..].copy_from_slice(&acc[..rem]);
    }
}

/// `o[e] = Σ_j (s[j]·inv)·vh[j·D + e]` (j ascending, from 0), `D = o.len()`: up to
/// [`CHUNKS`] chunks of [`L`] channels accumulate in registers together, then the tail.
#[inline(always)]
fn weighted_sum_into(s: &[f32], inv: f32, vh: &[f32], o: &mut [f32]) {
    let dh = o.len();
    let mut e0 = 0;
    while e0 + CHUNKS * L <= dh {
        let mut acc = [[0f32; L]; CHUNKS];
        for (j, sj) in s.iter().enumerate() {
            let p = *sj * inv;
            let row = &vh[j * dh + e0..j * dh + e0 + CHUNKS * L];
            for (a, v) in acc.iter_mut().zip(row.chunks_exact(L)) {
                for (ae, ve) in a.iter_mut().zip(v) {
                    *ae += p * *ve;
                }
            }
        }
        for (dst, a) in o[e0..e0 + CHUNKS * L].chunks_exact_mut(L).zip(&acc) {
            dst.copy_from_slice(a);
        }
        e0 += CHUNKS * L;
    }
    while e0 < dh {
        let width = (dh - e0).min(L);
        let mut acc = [0f32; L];
        for (j, sj) in s.iter().enumerate() {
            let p = *sj * inv;
            for (ae, ve) in acc[..width].iter_mut().zip(&vh[j * dh + e0..j * dh + e0 + width]) {
                *ae += p * *ve;
            }
        }
        o[e0..e0 + width].copy_from_slice(&acc[..width]);
        e0 += width;
    }
}

multiversion! {
    /// One query (`heads·dim_head`) against `m` cached keys. `scores` is scratch of ≥ `ld`.
    pub fn attend(q: &[f32], kt: &[f32], v: &[f32], heads: usize, dim_head: usize, m: usize, ld: usize, scale: f32, scores: &mut [f32], out: &mut [f32]) {
        let s = &mut scores[..m];
        for h in 0..heads {
            let kh = &kt[h * dim_head * ld..(h + 1) * dim_head * ld];
            scores_into(&q[h * dim_head..(h + 1) * dim_head], kh, ld, s);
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
            let vh = &v[h * ld * dim_head..(h + 1) * ld * dim_head];
            weighted_sum_into(s, inv, vh, &mut out[h * dim_head..(h + 1) * dim_head]);
        }
    }
}

multiversion! {
    /// `out[j] = Σ_kk q[kk]·k[j·d + kk]` for every `j < out.len()` (`k`: keys as rows of `d`),
    /// each a fused multiply-add chain `acc = q[kk].mul_add(k[j·d + kk], acc)` over kk = 0..d in
    /// order from 0. Four keys advance together (independent chains); with FMA enabled each
    /// step is one instruction, without it the same fused result comes from libm.
    pub fn dot_rows_fma(q: &[f32], k: &[f32], d: usize, out: &mut [f32]) {
        let q = &q[..d];
        let n = out.len();
        let mut j = 0;
        while j + 4 <= n {
            let rows = &k[j * d..(j + 4) * d];
            let (k0, rest) = rows.split_at(d);
            let (k1, rest) = rest.split_at(d);
            let (k2, k3) = rest.split_at(d);
            let mut a = [0f32; 4];
            for kk in 0..d {
                let x = q[kk];
                a[0] = x.mul_add(k0[kk], a[0]);
                a[1] = x.mul_add(k1[kk], a[1]);
                a[2] = x.mul_add(k2[kk], a[2]);
                a[3] = x.mul_add(k3[kk], a[3]);
            }
            out[j..j + 4].copy_from_slice(&a);
            j += 4;
        }
        for (jj, o) in out.iter_mut().enumerate().skip(j) {
            let mut acc = 0f32;
            for (x, y) in q.iter().zip(&k[jj * d..(jj + 1) * d]) {
                acc = x.mul_add(*y, acc);
            }
            *o = acc;
        }
    }
}

multiversion! {
    /// `o[c] = p.mul_add(v[c], o[c])` for every `c < o.len()` (one fused multiply-add each).
    pub fn axpy_fma(p: f32, v: &[f32], o: &mut [f32]) {
        for (oo, vv) in o.iter_mut().zip(v) {
            *oo = p.mul_add(*vv, *oo);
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
    use proptest::prelude::*;

    proptest! {
        /// Every variant of the text path's products equals the written fused chains bit for bit.
        #[test]
        fn fused_products_match_the_chains(d in 1usize..70, n in 0usize..11, seed in 0u32..1000) {
            let val = |i: usize| (((i as u32).wrapping_mul(2654435761) ^ seed) % 2001) as f32 / 1000.0 - 1.0;
            let q: Vec<f32> = (0..d).map(val).collect();
            let k: Vec<f32> = (0..n * d).map(|i| val(i + 7919)).collect();
            let want: Vec<f32> = (0..n).map(|j| {
                let mut acc = 0f32;
                for kk in 0..d {
                    acc = q[kk].mul_add(k[j * d + kk], acc);
                }
                acc
            }).collect();
            let o0: Vec<f32> = (0..d).map(|i| val(i + 31)).collect();
            let want_axpy: Vec<f32> = o0.iter().zip(&q).map(|(o, v)| 0.37f32.mul_add(*v, *o)).collect();
            for v in supported() {
                let mut out = vec![f32::NAN; n];
                dot_rows_fma(v, &q, &k, d, &mut out);
                prop_assert_eq!(out.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), want.iter().map(|x| x.to_bits()).collect::<Vec<_>>());
                let mut o = o0.clone();
                axpy_fma(v, 0.37, &q, &mut o);
                prop_assert_eq!(o.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), want_axpy.iter().map(|x| x.to_bits()).collect::<Vec<_>>());
            }
        }
    }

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

    /// The loops as first written (scores and outputs accumulated through memory): the
    /// register-blocked kernel must give the same bits.
    fn attend_plain(
        q: &[f32],
        kt: &[f32],
        v: &[f32],
        heads: usize,
        dh: usize,
        m: usize,
        ld: usize,
        scale: f32,
    ) -> Vec<f32> {
        let mut out = vec![0f32; heads * dh];
        let mut s = vec![0f32; m];
        for h in 0..heads {
            s.fill(0.0);
            for d in 0..dh {
                let qd = q[h * dh + d];
                for j in 0..m {
                    s[j] += qd * kt[(h * dh + d) * ld + j];
                }
            }
            let mut mx = f32::NEG_INFINITY;
            for sj in s.iter_mut() {
                *sj *= scale;
                mx = mx.max(*sj);
            }
            for sj in s.iter_mut() {
                *sj = exp(*sj - mx);
            }
            let sum = s.iter().fold(0f32, |a, b| a + b);
            let inv = 1.0 / sum;
            for j in 0..m {
                let p = s[j] * inv;
                for e in 0..dh {
                    out[h * dh + e] += p * v[(h * ld + j) * dh + e];
                }
            }
        }
        out
    }

    #[test]
    fn register_blocking_keeps_the_bits_of_the_plain_loops() {
        for (heads, dh, m, ld) in [
            (8usize, 64usize, 72usize, 72usize),
            (2, 48, 70, 80),
            (3, 8, 11, 13),
            (1, 80, 130, 130),
            (2, 16, 16, 20),
        ] {
            let q: Vec<f32> = (0..heads * dh).map(|i| (i as f32 * 0.31).sin()).collect();
            let kt: Vec<f32> = (0..heads * dh * ld).map(|i| (i as f32 * 0.13).cos()).collect();
            let v: Vec<f32> = (0..heads * ld * dh).map(|i| (i as f32 * 0.07).sin()).collect();
            let scale = 1.0 / (dh as f32).sqrt();
            let want = attend_plain(&q, &kt, &v, heads, dh, m, ld, scale);
            for var in supported() {
                let mut sc = vec![0f32; ld];
                let mut out = vec![f32::NAN; heads * dh];
                attend(var, &q, &kt, &v, heads, dh, m, ld, scale, &mut sc, &mut out);
                assert!(
                    out.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{var} {heads} {dh} {m}"
                );
            }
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
