//! Farthest point sampling (docs/MODEL.md, "Point encoders"): start at index 0, running minimum squared distance
//! (initially 1e10), next = argmax with the first index on ties, no origin skip. Squared
//! distances are `(dx² + dy²) + dz²` in f32. Points are given as separate x/y/z arrays.

use crate::cpu::Isa;
use crate::multiversion;

/// Choose `out.len()` indices of the `n = x.len()` points into `out`; `dist` is scratch of ≥ n.
/// Requires `1 ≤ out.len() ≤ n`. AVX-512 runs `fps_avx512`, written with intrinsics because
/// LLVM's vectorisation of the portable body changed with unrelated edits to this crate (a 5×
/// slower FPS in one build); the others run the portable body. Both give the same indices.
pub fn fps(isa: Isa, x: &[f32], y: &[f32], z: &[f32], dist: &mut [f32], out: &mut [u32]) {
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Avx512 {
        // SAFETY: the kernels' contract (as for `multiversion!`): `isa` comes from
        // `cpu::detect`/`cpu::supported`, which give `Avx512` only on CPUs with AVX-512F and BW.
        return unsafe { fps_avx512(x, y, z, dist, out) };
    }
    fps_portable(isa, x, y, z, dist, out)
}

/// The first index of the maximum of `lanes` (lane values, each with the first index holding
/// it) and of the scalar tail (`best` at `at`, all its indices above the lanes'), as `fps` combines them.
#[inline(always)]
fn combine(lanes: &[f32; 16], first: &[u32; 16], mut best: f32, mut at: u32) -> u32 {
    for (v, i) in lanes.iter().zip(first) {
        if *v > best || (*v == best && *i < at) {
            best = *v;
            at = *i;
        }
    }
    at
}

/// The scalar tail of one FPS pass over `i ∈ start..n`: update and the tail's first maximum.
#[inline(always)]
fn tail(
    x: &[f32],
    y: &[f32],
    z: &[f32],
    dist: &mut [f32],
    start: usize,
    p: [f32; 3],
) -> (f32, u32) {
    let (mut best, mut at) = (f32::NEG_INFINITY, 0u32);
    for i in start..x.len() {
        let (dx, dy, dz) = (x[i] - p[0], y[i] - p[1], z[i] - p[2]);
        let d = (dx * dx + dy * dy) + dz * dz;
        if d < dist[i] {
            dist[i] = d;
        }
        if dist[i] > best {
            best = dist[i];
            at = i as u32;
        }
    }
    (best, at)
}

/// [`fps`] with AVX-512 intrinsics: the portable body's lane loop, 16 lanes in one register.
///
/// # Safety
/// The CPU must support AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn fps_avx512(x: &[f32], y: &[f32], z: &[f32], dist: &mut [f32], out: &mut [u32]) {
    use std::arch::x86_64::*;
    let n = x.len();
    let (y, z, dist) = (&y[..n], &z[..n], &mut dist[..n]);
    dist.fill(1e10);
    if out.is_empty() {
        return;
    }
    out[0] = 0;
    let mut last = 0usize;
    let chunks = n / 16;
    for slot in out.iter_mut().skip(1) {
        let p = [x[last], y[last], z[last]];
        let (px, py, pz) = (_mm512_set1_ps(p[0]), _mm512_set1_ps(p[1]), _mm512_set1_ps(p[2]));
        let mut lanes = _mm512_set1_ps(f32::NEG_INFINITY);
        let mut first = _mm512_setzero_si512();
        let mut idx = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
        let sixteen = _mm512_set1_epi32(16);
        for c in 0..chunks {
            let o = c * 16;
            // SAFETY: o + 16 ≤ chunks · 16 ≤ n, the length of x, y, z and dist.
            let (xs, ys, zs, ds) = unsafe {
                (
                    _mm512_loadu_ps(x.as_ptr().add(o)),
                    _mm512_loadu_ps(y.as_ptr().add(o)),
                    _mm512_loadu_ps(z.as_ptr().add(o)),
                    _mm512_loadu_ps(dist.as_ptr().add(o)),
                )
            };
            let (dx, dy, dz) =
                (_mm512_sub_ps(xs, px), _mm512_sub_ps(ys, py), _mm512_sub_ps(zs, pz));
            // (dx² + dy²) + dz², each product rounded (no FMA), as in the portable body
            let d = _mm512_add_ps(
                _mm512_add_ps(_mm512_mul_ps(dx, dx), _mm512_mul_ps(dy, dy)),
                _mm512_mul_ps(dz, dz),
            );
            // min_ps(a, b) is `a < b ? a : b`: the body's `if d < ds { d } else { ds }`
            let nd = _mm512_min_ps(d, ds);
            // SAFETY: as for the loads.
            unsafe { _mm512_storeu_ps(dist.as_mut_ptr().add(o), nd) };
            let gt = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(nd, lanes);
            lanes = _mm512_mask_blend_ps(gt, lanes, nd);
            first = _mm512_mask_blend_epi32(gt, first, idx);
            idx = _mm512_add_epi32(idx, sixteen);
        }
        let (mut lv, mut fi) = ([0f32; 16], [0u32; 16]);
        // SAFETY: both arrays hold 16 lanes of 4 bytes.
        unsafe {
            _mm512_storeu_ps(lv.as_mut_ptr(), lanes);
            _mm512_storeu_si512(fi.as_mut_ptr() as *mut __m512i, first);
        }
        let (best, at) = tail(x, y, z, dist, chunks * 16, p);
        let at = combine(&lv, &fi, best, at);
        *slot = at;
        last = at as usize;
    }
}

multiversion! {
    /// The portable [`fps`] body (every instruction set; AVX-512 normally runs `fps_avx512`).
    pub fn fps_portable(x: &[f32], y: &[f32], z: &[f32], dist: &mut [f32], out: &mut [u32]) {
        let n = x.len();
        let (y, z, dist) = (&y[..n], &z[..n], &mut dist[..n]);
        dist.fill(1e10);
        let mut last = 0usize;
        if out.is_empty() {
            return;
        }
        out[0] = 0;
        for slot in out.iter_mut().skip(1) {
            let (px, py, pz) = (x[last], y[last], z[last]);
            // one pass: update, and per lane the maximum and the first index holding it (a
            // later equal value does not replace it); the first index of the global maximum is
            // then the smallest lane index among the lanes that hold it
            let mut lanes = [f32::NEG_INFINITY; 16];
            let mut first = [0u32; 16];
            let chunks = n / 16;
            let body = x.chunks_exact(16).zip(y.chunks_exact(16)).zip(z.chunks_exact(16));
            let mut base = 0u32;
            for (((xs, ys), zs), ds) in body.zip(dist.chunks_exact_mut(16)) {
                for l in 0..16 {
                    let (dx, dy, dz) = (xs[l] - px, ys[l] - py, zs[l] - pz);
                    let d = (dx * dx + dy * dy) + dz * dz;
                    let nd = if d < ds[l] { d } else { ds[l] };
                    ds[l] = nd;
                    let gt = nd > lanes[l];
                    lanes[l] = if gt { nd } else { lanes[l] };
                    first[l] = if gt { base + l as u32 } else { first[l] };
                }
                base += 16;
            }
            let (best, at) = tail(x, y, z, dist, chunks * 16, [px, py, pz]);
            let at = combine(&lanes, &first, best, at);
            *slot = at;
            last = at as usize;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cpu::{supported, Isa};
    use proptest::prelude::*;

    fn reference(p: &[[f32; 3]], m: usize) -> Vec<u32> {
        let mut dist = vec![1e10f32; p.len()];
        let mut out = vec![0u32];
        let mut last = 0;
        for _ in 1..m {
            for (i, q) in p.iter().enumerate() {
                let (dx, dy, dz) = (q[0] - p[last][0], q[1] - p[last][1], q[2] - p[last][2]);
                dist[i] = dist[i].min((dx * dx + dy * dy) + dz * dz);
            }
            let mut bi = 0;
            for i in 0..p.len() {
                if dist[i] > dist[bi] {
                    bi = i;
                }
            }
            out.push(bi as u32);
            last = bi;
        }
        out
    }

    proptest! {
        #[test]
        fn matches_reference(pts in proptest::collection::vec((-10i32..10, -10i32..10, -10i32..10), 1..200), frac in 0.1f64..1.0) {
            // integer grid → many exact ties, exercising first-index tie-breaking
            let p: Vec<[f32; 3]> = pts.iter().map(|(a, b, c)| [*a as f32 * 0.01, *b as f32 * 0.01, *c as f32 * 0.01]).collect();
            let m = ((p.len() as f64 * frac).ceil() as usize).max(1);
            let want = reference(&p, m);
            let (x, y, z): (Vec<f32>, Vec<f32>, Vec<f32>) = (p.iter().map(|q| q[0]).collect(), p.iter().map(|q| q[1]).collect(), p.iter().map(|q| q[2]).collect());
            for v in supported() {
                let mut out = vec![0u32; m];
                let mut dist = vec![0f32; p.len()];
                fps(v, &x, &y, &z, &mut dist, &mut out);
                prop_assert_eq!(&out, &want);
                // the portable body too, in every variant (AVX-512 normally takes the intrinsics)
                let mut out = vec![0u32; m];
                fps_portable(v, &x, &y, &z, &mut dist, &mut out);
                prop_assert_eq!(&out, &want);
            }
        }
    }

    #[test]
    fn ties_take_first_index() {
        let x = [0.0, 1.0, 0.1, 1.0, 0.5];
        let zero = [0.0; 5];
        let mut out = [0u32; 3];
        let mut d = [0f32; 5];
        fps(Isa::Scalar, &x, &zero, &zero, &mut d, &mut out);
        assert_eq!(out, [0, 1, 4]);
    }
}
