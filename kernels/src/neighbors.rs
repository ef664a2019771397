//! Radius queries for the geometric-consistency measure E (docs/MODEL.md, "Consistency and selection"): does any of a set of points
//! lie strictly within λ of a query point? A uniform grid with cell size λ, built in
//! preallocated buffers (no allocation after [`RadiusGrid::with_capacity`]).
//!
//! Cells are `λ·(1 + 2⁻²⁰)` wide and a point's cell is computed in f64, so every point that the
//! f32 test `(dx² + dy²) + dz² < λ²` accepts lies within one cell of the query's (the f32 test
//! can accept a true distance up to λ·(1 + 2⁻²²); f64 rounding is far below the slack for cell
//! indices under the ±1e9 clamp): the answers equal a full scan's.
//!
//! Two layouts give the same answers: when the points' cells fit in a box of at most
//! [`DENSE_CELLS`] cells (a hand, a part), the cells are numbered densely with z fastest, so a
//! query scans 9 contiguous runs of 3 cells and a query outside the box returns at once;
//! otherwise cells are hashed (27 lookups). Answers never depend on the scan order: `any_within`
//! is a yes/no and `nearest_within` breaks ties by index.

/// Largest cell box numbered densely; larger extents fall back to hashing.
pub const DENSE_CELLS: usize = 1 << 16;

/// Cell side over the radius: a little above 1, so that rounding can never put a point the
/// distance test accepts two cells away from the query.
pub const CELL_SLACK: f64 = 1.0 + 1.0 / (1u64 << 20) as f64;

/// A uniform grid over up to `capacity` points.
#[derive(Debug, Clone)]
pub struct RadiusGrid {
    /// `1 / (radius · CELL_SLACK)` in f64.
    inv: f64,
    r2: f32,
    mask: usize,
    /// Dense layout: the cell box's first cell and its size; `None` when hashed.
    dense: Option<([i64; 3], [i64; 3])>,
    start: Vec<u32>,
    items: Vec<[f32; 3]>,
    /// `ids[s]`: index in the built slice of the point in sorted slot `s`.
    ids: Vec<u32>,
    keys: Vec<u32>,
    /// Each built point's cell (build scratch).
    cells: Vec<[i32; 3]>,
}

#[inline(always)]
fn hash(ix: i32, iy: i32, iz: i32) -> u32 {
    (ix as u32).wrapping_mul(0x8DA6_B343)
        ^ (iy as u32).wrapping_mul(0xD816_3841)
        ^ (iz as u32).wrapping_mul(0xCB1A_B31F)
}

/// `floor(x)` clamped to ±1e9, as an integer (NaN → 0), without a libm call: truncation,
/// corrected down for negative non-integers. Equal to `x.floor().clamp(-1e9, 1e9) as i32`.
#[inline(always)]
fn floor_clamped(x: f64) -> i32 {
    let c = x.clamp(-1e9, 1e9);
    let t = c as i32;
    // |c| ≤ 1e9 < 2^31: the truncation is exact and converts back exactly
    if (t as f64) > c {
        t - 1
    } else {
        t
    }
}

impl RadiusGrid {
    /// Buffers for up to `capacity` points.
    pub fn with_capacity(capacity: usize) -> Self {
        let buckets = (2 * capacity.max(1)).next_power_of_two();
        Self {
            inv: 1.0,
            r2: 1.0,
            mask: buckets - 1,
            dense: None,
            start: vec![0; buckets.max(DENSE_CELLS) + 1],
            items: vec![[0.0; 3]; capacity],
            ids: vec![0; capacity],
            keys: vec![0; capacity],
            cells: vec![[0; 3]; capacity],
        }
    }

    /// Points this grid can hold.
    pub fn capacity(&self) -> usize {
        self.items.len()
    }

    #[inline(always)]
    fn cell_of(&self, p: &[f32; 3]) -> (i32, i32, i32) {
        // clamp keeps far-away (validated, finite) coordinates inside i32
        let f = |v: f32| floor_clamped(v as f64 * self.inv);
        (f(p[0]), f(p[1]), f(p[2]))
    }

    /// The slot key of cell `(a, b, c)` in the current layout (dense: inside the box).
    #[inline(always)]
    fn key(&self, a: i32, b: i32, c: i32) -> usize {
        match self.dense {
            Some((o, n)) => {
                (((a as i64 - o[0]) * n[1] + (b as i64 - o[1])) * n[2] + (c as i64 - o[2])) as usize
            }
            None => hash(a, b, c) as usize & self.mask,
        }
    }

    /// Rebuild over `points` (≤ capacity) for radius `radius` (> 0). Returns false (and leaves
    /// the grid empty) if there are too many points or the radius is not positive and finite.
    pub fn build(&mut self, points: &[[f32; 3]], radius: f32) -> bool {
        self.dense = None;
        let ok = points.len() <= self.items.len() && radius.is_finite() && radius > 0.0;
        if ok {
            self.inv = 1.0 / (radius as f64 * CELL_SLACK);
            self.r2 = radius * radius;
        }
        if !ok || points.is_empty() {
            // hashed, every bucket empty: no query finds anything
            self.start[..self.mask + 2].fill(0);
            return ok;
        }
        // one pass: every point's cell, and the cells' box
        let (mut lo, mut hi) = ([i64::MAX; 3], [i64::MIN; 3]);
        for (i, p) in points.iter().enumerate() {
            let (a, b, c) = self.cell_of(p);
            self.cells[i] = [a, b, c];
            for (i, v) in [a, b, c].into_iter().enumerate() {
                lo[i] = lo[i].min(v as i64);
                hi[i] = hi[i].max(v as i64);
            }
        }
        let n: [i64; 3] = std::array::from_fn(|i| hi[i] - lo[i] + 1);
        let nb = match n.iter().try_fold(1i64, |acc, &v| acc.checked_mul(v)) {
            Some(cells) if cells as usize <= DENSE_CELLS => {
                self.dense = Some((lo, n));
                cells as usize
            }
            _ => self.mask + 1,
        };
        self.start[..nb + 1].fill(0);
        for i in 0..points.len() {
            let [a, b, c] = self.cells[i];
            let k = self.key(a, b, c);
            self.keys[i] = k as u32;
            self.start[k + 1] += 1;
        }
        for k in 0..nb {
            self.start[k + 1] += self.start[k];
        }
        // counting sort; `start[k]` is advanced while filling and restored afterwards
        for (i, p) in points.iter().enumerate() {
            let k = self.keys[i] as usize;
            let slot = self.start[k] as usize;
            self.items[slot] = *p;
            self.ids[slot] = i as u32;
            self.start[k] += 1;
        }
        for k in (1..=nb).rev() {
            self.start[k] = self.start[k - 1];
        }
        self.start[0] = 0;
        true
    }

    /// Calls `visit` on the slot ranges `s0..s1` of every cell within one cell of `q`'s (in
    /// any order) until it returns true; returns whether one did.
    #[inline(always)]
    fn scan(&self, q: &[f32; 3], mut visit: impl FnMut(usize, usize) -> bool) -> bool {
        let (a, b, c) = self.cell_of(q);
        match self.dense {
            Some((o, n)) => {
                let (a, b, c) = (a as i64 - o[0], b as i64 - o[1], c as i64 - o[2]);
                let (c0, c1) = ((c - 1).max(0), (c + 1).min(n[2] - 1));
                if c0 > c1 {
                    return false;
                }
                for ia in (a - 1).max(0)..=(a + 1).min(n[0] - 1) {
                    for ib in (b - 1).max(0)..=(b + 1).min(n[1] - 1) {
                        let row = (ia * n[1] + ib) * n[2];
                        let (k0, k1) = ((row + c0) as usize, (row + c1) as usize);
                        if visit(self.start[k0] as usize, self.start[k1 + 1] as usize) {
                            return true;
                        }
                    }
                }
                false
            }
            None => {
                for da in -1..=1 {
                    for db in -1..=1 {
                        for dc in -1..=1 {
                            let k = hash(a + da, b + db, c + dc) as usize & self.mask;
                            if visit(self.start[k] as usize, self.start[k + 1] as usize) {
                                return true;
                            }
                        }
                    }
                }
                false
            }
        }
    }

    /// Whether some built point has squared distance `(dx² + dy²) + dz² < radius²` to `q`.
    pub fn any_within(&self, q: &[f32; 3]) -> bool {
        let r2 = self.r2;
        self.scan(q, |s0, s1| {
            self.items[s0..s1].iter().any(|p| {
                let (dx, dy, dz) = (p[0] - q[0], p[1] - q[1], p[2] - q[2]);
                (dx * dx + dy * dy) + dz * dz < r2
            })
        })
    }

    /// The built point nearest to `q` among those strictly within the radius: its index in the
    /// slice given to [`RadiusGrid::build`] and its squared distance (same arithmetic as
    /// [`RadiusGrid::any_within`]); ties go to the lower index. `None` when no point is within.
    pub fn nearest_within(&self, q: &[f32; 3]) -> Option<(u32, f32)> {
        // (best d², its index); starting at (r², 0) admits only d² < r² (no index is < 0)
        let (mut bd, mut bi, mut found) = (self.r2, 0u32, false);
        self.scan(q, |s0, s1| {
            for (p, &id) in self.items[s0..s1].iter().zip(&self.ids[s0..s1]) {
                let (dx, dy, dz) = (p[0] - q[0], p[1] - q[1], p[2] - q[2]);
                let d2 = (dx * dx + dy * dy) + dz * dz;
                if d2 < bd || (d2 == bd && id < bi) {
                    (bd, bi, found) = (d2, id, true);
                }
            }
            false
        });
        found.then_some((bi, bd))
    }

    /// Number of `queries` with a built point strictly within the radius.
    pub fn count_within(&self, queries: &[[f32; 3]]) -> usize {
        queries.iter().filter(|q| self.any_within(q)).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The nearest point strictly within `r` by a scan of every point, ties to the lower index.
    fn full_scan(pts: &[[f32; 3]], q: &[f32; 3], r: f32) -> Option<(u32, f32)> {
        let mut best: Option<(u32, f32)> = None;
        for (i, p) in pts.iter().enumerate() {
            let (dx, dy, dz) = (p[0] - q[0], p[1] - q[1], p[2] - q[2]);
            let d2 = (dx * dx + dy * dy) + dz * dz;
            if d2 < r * r && best.is_none_or(|(_, bd)| d2 < bd) {
                best = Some((i as u32, d2));
            }
        }
        best
    }

    proptest! {
        #[test]
        fn matches_brute_force(pts in proptest::collection::vec((-50i32..50, -50i32..50, -50i32..50), 0..200),
                               qs in proptest::collection::vec((-60i32..60, -60i32..60, -60i32..60), 1..100),
                               r in 0.001f32..0.03) {
            let f = |(a, b, c): &(i32, i32, i32)| [*a as f32 * 1e-3, *b as f32 * 1e-3, *c as f32 * 1e-3];
            let p: Vec<[f32; 3]> = pts.iter().map(f).collect();
            let q: Vec<[f32; 3]> = qs.iter().map(f).collect();
            let mut g = RadiusGrid::with_capacity(200);
            prop_assert!(g.build(&p, r));
            let r2 = r * r;
            let want = q.iter().filter(|q| p.iter().any(|p| {
                let (dx, dy, dz) = (p[0] - q[0], p[1] - q[1], p[2] - q[2]);
                (dx * dx + dy * dy) + dz * dz < r2
            })).count();
            prop_assert_eq!(g.count_within(&q), want);
        }
    }

    proptest! {
        #[test]
        fn nearest_matches_brute_force(pts in proptest::collection::vec((-50i32..50, -50i32..50, -50i32..50), 1..200),
                                       qs in proptest::collection::vec((-60i32..60, -60i32..60, -60i32..60), 1..50),
                                       r in 0.001f32..0.03) {
            let f = |(a, b, c): &(i32, i32, i32)| [*a as f32 * 1e-3, *b as f32 * 1e-3, *c as f32 * 1e-3];
            let p: Vec<[f32; 3]> = pts.iter().map(f).collect();
            let mut g = RadiusGrid::with_capacity(200);
            prop_assert!(g.build(&p, r));
            for q in qs.iter().map(f) {
                prop_assert_eq!(g.nearest_within(&q), full_scan(&p, &q, r));
            }
        }
    }

    proptest! {
        #[test]
        fn floor_matches_libm(x in proptest::num::f64::ANY) {
            prop_assert_eq!(floor_clamped(x), x.floor().clamp(-1e9, 1e9) as i32);
        }
    }

    /// The same cluster of points answered in the dense layout and, with one far-away point
    /// added (so the cell box no longer fits), in the hashed one: both equal a full scan.
    #[test]
    fn dense_and_hashed_layouts_agree_with_a_full_scan() {
        let r = 0.004f32;
        let mut pts: Vec<[f32; 3]> = (0..300)
            .map(|i| {
                let t = i as f32 * 0.37;
                [0.05 * t.sin(), 0.03 * (1.3 * t).cos(), 0.02 * (0.7 * t).sin()]
            })
            .collect();
        let queries: Vec<[f32; 3]> = (0..500)
            .map(|i| {
                let t = i as f32 * 0.23;
                [0.06 * (1.1 * t).cos(), 0.04 * t.sin(), 0.03 * (0.9 * t).cos()]
            })
            .chain([[1e6, 0.0, 0.0], [-3.0, 2.0, 1.0]])
            .collect();
        let mut g = RadiusGrid::with_capacity(301);
        for dense in [true, false] {
            if !dense {
                pts.push([5.0, 5.0, 5.0]);
            }
            assert!(g.build(&pts, r));
            assert_eq!(g.dense.is_some(), dense);
            let mut hits = 0;
            for q in &queries {
                let want = full_scan(&pts, q, r);
                assert_eq!(g.nearest_within(q), want, "{q:?}");
                assert_eq!(g.any_within(q), want.is_some(), "{q:?}");
                hits += want.is_some() as usize;
            }
            assert!(hits > 20, "the queries must hit the cloud ({hits})");
        }
    }

    #[test]
    fn an_empty_build_answers_nothing() {
        let mut g = RadiusGrid::with_capacity(4);
        assert!(g.build(&[[0.0; 3]; 4], 0.01));
        assert!(g.any_within(&[0.0; 3]));
        assert!(g.build(&[], 0.01));
        assert!(!g.any_within(&[0.0; 3]));
        assert_eq!(g.nearest_within(&[0.0; 3]), None);
    }

    proptest! {
        /// One grid rebuilt many times, alternating sizes (0 included) and layouts, with points
        /// on cell boundaries (multiples of the radius) and far away: every answer is a full
        /// scan's.
        #[test]
        fn a_reused_grid_matches_a_full_scan(builds in proptest::collection::vec(
                (proptest::collection::vec((-8i32..8, -8i32..8, -8i32..8), 0..60), 0u8..3), 1..6),
                qs in proptest::collection::vec((-20i32..20, -20i32..20, -20i32..20), 1..40)) {
            let r = 0.01f32;
            let mut g = RadiusGrid::with_capacity(60);
            for (pts, kind) in &builds {
                // kind 0: points on multiples of r (dense); 1: thirds of r (dense);
                // 2: the same spread over 3000 cells per axis (hashed)
                let scale = [r, r / 3.0, r * 400.0][*kind as usize];
                let p: Vec<[f32; 3]> = pts.iter().map(|(a, b, c)| [*a as f32 * scale, *b as f32 * scale, *c as f32 * scale]).collect();
                prop_assert!(g.build(&p, r));
                for (a, b, c) in &qs {
                    let q = [*a as f32 * scale * 0.5, *b as f32 * scale * 0.5, *c as f32 * scale * 0.5];
                    let want = full_scan(&p, &q, r);
                    prop_assert_eq!(g.nearest_within(&q), want);
                    prop_assert_eq!(g.any_within(&q), want.is_some());
                }
            }
        }
    }

    #[test]
    fn refuses_overflow_and_bad_radius() {
        let mut g = RadiusGrid::with_capacity(2);
        assert!(!g.build(&[[0.0; 3]; 3], 0.1));
        assert!(!g.build(&[[0.0; 3]], 0.0));
        assert!(!g.build(&[[0.0; 3]], f32::NAN));
        assert!(!g.any_within(&[0.0; 3]));
    }
}
