//! Farthest point sampling (docs/MODEL.md, "Point encoders"): start at index 0, running minimum squared distance
//! (initially 1e10), next = argmax with the first index on ties, no origin skip. Squared
//! distances are `(dx² + dy²) + dz²` in f32. Points are given as separate x/y/z arrays.

use crate::multiversion;

multiversion! {
    /// Choose `out.len()` indices of the `n = x.len()` points into `out`; `dist` is scratch of ≥ n.
    /// Requires `1 ≤ out.len() ≤ n`.
    pub fn fps(x: &[f32], y: &[f32], z: &[f32], dist: &mut [f32], out: &mut [u32]) {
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
            let (mut best, mut at) = (f32::NEG_INFINITY, 0u32);
            for i in chunks * 16..n {
                let (dx, dy, dz) = (x[i] - px, y[i] - py, z[i] - pz);
                let d = (dx * dx + dy * dy) + dz * dz;
                if d < dist[i] {
                    dist[i] = d;
                }
                if dist[i] > best {
                    best = dist[i];
                    at = i as u32;
                }
            }
            // every lane index is below every tail index
            for (v, i) in lanes.iter().zip(&first) {
                if *v > best || (*v == best && *i < at) {
                    best = *v;
                    at = *i;
                }
            }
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
