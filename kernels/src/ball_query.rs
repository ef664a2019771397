//! Ball query (docs/MODEL.md, "Point encoders"): for each centre, the first `nsample` point indices in index order
//! with squared distance `(dx² + dy²) + dz² < r²` (strict, f32, r² computed as `r·r` in f32);
//! unfilled slots repeat the first hit; a centre with no hit gets index 0 in every slot.

use crate::multiversion;

multiversion! {
    /// Points `x/y/z` (n each), centres `cx/cy/cz` (m each); writes `m × nsample` indices to `out`.
    pub fn ball_query(x: &[f32], y: &[f32], z: &[f32], cx: &[f32], cy: &[f32], cz: &[f32], r2: f32, nsample: usize, out: &mut [u32]) {
        let n = x.len();
        let (y, z) = (&y[..n], &z[..n]);
        for (c, slots) in out.chunks_exact_mut(nsample).enumerate().take(cx.len()) {
            let (px, py, pz) = (cx[c], cy[c], cz[c]);
            let mut cnt = 0usize;
            let mut start = 0usize;
            while start < n && cnt < nsample {
                let end = (start + 16).min(n);
                // the chunk's hits as a bit mask; most chunks have none, and the set bits are
                // visited in index order
                let mut mask = 0u32;
                for i in start..end {
                    let (dx, dy, dz) = (x[i] - px, y[i] - py, z[i] - pz);
                    mask |= (((dx * dx + dy * dy) + dz * dz < r2) as u32) << (i - start);
                }
                while mask != 0 && cnt < nsample {
                    slots[cnt] = start as u32 + mask.trailing_zeros();
                    cnt += 1;
                    mask &= mask - 1;
                }
                start = end;
            }
            let fill = if cnt > 0 { slots[0] } else { 0 };
            for s in slots.iter_mut().skip(cnt) {
                *s = fill;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cpu::supported;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn matches_reference(pts in proptest::collection::vec((-20i32..20, -20i32..20, -5i32..5), 1..300), r in 0.01f32..0.15, ns in 1usize..12) {
            let p: Vec<[f32; 3]> = pts.iter().map(|(a, b, c)| [*a as f32 * 0.01, *b as f32 * 0.01, *c as f32 * 0.01]).collect();
            let centres: Vec<[f32; 3]> = p.iter().step_by(3).copied().chain([[5.0, 5.0, 5.0]]).collect();
            let r2 = r * r;
            let mut want = Vec::new();
            for c in &centres {
                let hits: Vec<u32> = p.iter().enumerate().filter(|(_, q)| {
                    let (dx, dy, dz) = (q[0] - c[0], q[1] - c[1], q[2] - c[2]);
                    (dx * dx + dy * dy) + dz * dz < r2
                }).map(|(i, _)| i as u32).take(ns).collect();
                let first = hits.first().copied().unwrap_or(0);
                want.extend((0..ns).map(|s| hits.get(s).copied().unwrap_or(first)));
            }
            let col = |k: usize, v: &[[f32; 3]]| v.iter().map(|q| q[k]).collect::<Vec<f32>>();
            for v in supported() {
                let mut out = vec![u32::MAX; centres.len() * ns];
                ball_query(v, &col(0, &p), &col(1, &p), &col(2, &p), &col(0, &centres), &col(1, &centres), &col(2, &centres), r2, ns, &mut out);
                prop_assert_eq!(&out, &want);
            }
        }
    }
}
