//! Grouping for a set-abstraction layer and the max-pool that ends it.
//!
//! `group` writes, for each (centre, neighbour slot), the row `[p − c (3), features (C)]` —
//! relative xyz first, then the neighbour's previous features — which the shared MLP (a chain of
//! [`crate::gemm::PackedLinear`] with ReLU) consumes; `max_pool` reduces each centre's
//! `nsample` rows to one.

use crate::multiversion;

multiversion! {
    /// Rows `[centres × nsample][3 + c]` into `out` from point coordinates `x/y/z`, previous
    /// features `feats` (`n × c`, may be empty when `c == 0`), centre coordinates and the ball
    /// query's indices `idx` (`centres × nsample`).
    pub fn group(x: &[f32], y: &[f32], z: &[f32], feats: &[f32], c: usize, cx: &[f32], cy: &[f32], cz: &[f32], idx: &[u32], nsample: usize, out: &mut [f32]) {
        let w = 3 + c;
        for (row, (&i, o)) in idx.iter().zip(out.chunks_exact_mut(w)).enumerate() {
            let ce = row / nsample;
            let i = i as usize;
            o[0] = x[i] - cx[ce];
            o[1] = y[i] - cy[ce];
            o[2] = z[i] - cz[ce];
            o[3..].copy_from_slice(&feats[i * c..(i + 1) * c]);
        }
    }
}

multiversion! {
    /// `out[g][j] = max over s < nsample of rows[g·nsample + s][j]` for `groups` groups of width `c`.
    pub fn max_pool(rows: &[f32], groups: usize, nsample: usize, c: usize, out: &mut [f32]) {
        for g in 0..groups {
            let o = &mut out[g * c..(g + 1) * c];
            o.copy_from_slice(&rows[g * nsample * c..(g * nsample + 1) * c]);
            for s in 1..nsample {
                let r = &rows[(g * nsample + s) * c..(g * nsample + s + 1) * c];
                for (a, b) in o.iter_mut().zip(r) {
                    *a = if *b > *a { *b } else { *a };
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cpu::{supported, Isa};

    #[test]
    fn group_and_pool() {
        let (x, y, z) = ([0.0, 1.0, 2.0], [0.0, 0.5, 0.0], [0.0, 0.0, 3.0]);
        let feats = [10.0, 11.0, 20.0, 21.0, 30.0, 31.0];
        let idx = [2u32, 1];
        for v in supported() {
            let mut out = [0f32; 10];
            group(v, &x, &y, &z, &feats, 2, &[1.0], &[0.0], &[1.0], &idx, 2, &mut out);
            assert_eq!(out, [1.0, 0.0, 2.0, 30.0, 31.0, 0.0, 0.5, -1.0, 20.0, 21.0]);
            let mut pooled = [0f32; 5];
            max_pool(v, &out, 1, 2, 5, &mut pooled);
            assert_eq!(pooled, [1.0, 0.5, 2.0, 30.0, 31.0]);
        }
        let mut out = [0f32; 3];
        group(Isa::Scalar, &x, &y, &z, &[], 0, &[0.0], &[0.0], &[0.0], &[1], 1, &mut out);
        assert_eq!(out, [1.0, 0.5, 0.0]);
    }
}
