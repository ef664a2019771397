//! Radius queries for the geometric-consistency measure E (docs/MODEL.md, "Consistency and selection"): does any of a set of points
//! lie strictly within λ of a query point? A hashed uniform grid with cell size λ, built in
//! preallocated buffers (no allocation after [`RadiusGrid::with_capacity`]).

/// A hashed grid over up to `capacity` points.
#[derive(Debug, Clone)]
pub struct RadiusGrid {
    cell: f32,
    inv: f32,
    r2: f32,
    mask: usize,
    start: Vec<u32>,
    items: Vec<[f32; 3]>,
    /// `ids[s]`: index in the built slice of the point in sorted slot `s`.
    ids: Vec<u32>,
    keys: Vec<u32>,
}

#[inline(always)]
fn hash(ix: i32, iy: i32, iz: i32) -> u32 {
    (ix as u32).wrapping_mul(0x8DA6_B343)
        ^ (iy as u32).wrapping_mul(0xD816_3841)
        ^ (iz as u32).wrapping_mul(0xCB1A_B31F)
}

impl RadiusGrid {
    /// Buffers for up to `capacity` points.
    pub fn with_capacity(capacity: usize) -> Self {
        let buckets = (2 * capacity.max(1)).next_power_of_two();
        Self {
            cell: 1.0,
            inv: 1.0,
            r2: 1.0,
            mask: buckets - 1,
            start: vec![0; buckets + 1],
            items: vec![[0.0; 3]; capacity],
            ids: vec![0; capacity],
            keys: vec![0; capacity],
        }
    }

    /// Points this grid can hold.
    pub fn capacity(&self) -> usize {
        self.items.len()
    }

    fn cell_of(&self, p: &[f32; 3]) -> (i32, i32, i32) {
        // clamp keeps far-away (validated, finite) coordinates inside i32
        let f = |v: f32| (v * self.inv).floor().clamp(-1e9, 1e9) as i32;
        (f(p[0]), f(p[1]), f(p[2]))
    }

    /// Rebuild over `points` (≤ capacity) for radius `radius` (> 0). Returns false (and leaves
    /// the grid empty) if there are too many points or the radius is not positive and finite.
    pub fn build(&mut self, points: &[[f32; 3]], radius: f32) -> bool {
        self.start.fill(0);
        if points.len() > self.items.len() || !(radius.is_finite() && radius > 0.0) {
            return false;
        }
        self.cell = radius;
        self.inv = 1.0 / radius;
        self.r2 = radius * radius;
        let nb = self.mask + 1;
        for (i, p) in points.iter().enumerate() {
            let (a, b, c) = self.cell_of(p);
            let k = hash(a, b, c) as usize & self.mask;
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

    /// Whether some built point has squared distance `(dx² + dy²) + dz² < radius²` to `q`.
    pub fn any_within(&self, q: &[f32; 3]) -> bool {
        let (a, b, c) = self.cell_of(q);
        for da in -1..=1 {
            for db in -1..=1 {
                for dc in -1..=1 {
                    let k = hash(a + da, b + db, c + dc) as usize & self.mask;
                    for p in &self.items[self.start[k] as usize..self.start[k + 1] as usize] {
                        let (dx, dy, dz) = (p[0] - q[0], p[1] - q[1], p[2] - q[2]);
                        if (dx * dx + dy * dy) + dz * dz < self.r2 {
                            return true;
                        }
                    }
                }
            }
        }
        false
    }

    /// The built point nearest to `q` among those strictly within the radius: its index in the
    /// slice given to [`RadiusGrid::build`] and its squared distance (same arithmetic as
    /// [`RadiusGrid::any_within`]); ties go to the lower index. `None` when no point is within.
    pub fn nearest_within(&self, q: &[f32; 3]) -> Option<(u32, f32)> {
        let (a, b, c) = self.cell_of(q);
        let mut best: Option<(u32, f32)> = None;
        for da in -1..=1 {
            for db in -1..=1 {
                for dc in -1..=1 {
                    let k = hash(a + da, b + db, c + dc) as usize & self.mask;
                    let (s0, s1) = (self.start[k] as usize, self.start[k + 1] as usize);
                    for (p, &id) in self.items[s0..s1].iter().zip(&self.ids[s0..s1]) {
                        let (dx, dy, dz) = (p[0] - q[0], p[1] - q[1], p[2] - q[2]);
                        let d2 = (dx * dx + dy * dy) + dz * dz;
                        let better = match best {
                            None => true,
                            Some((bi, bd)) => d2 < bd || (d2 == bd && id < bi),
                        };
                        if d2 < self.r2 && better {
                            best = Some((id, d2));
                        }
                    }
                }
            }
        }
        best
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
                let mut want: Option<(u32, f32)> = None;
                for (i, x) in p.iter().enumerate() {
                    let (dx, dy, dz) = (x[0] - q[0], x[1] - q[1], x[2] - q[2]);
                    let d2 = (dx * dx + dy * dy) + dz * dz;
                    if d2 < r * r && want.is_none_or(|(_, bd)| d2 < bd) {
                        want = Some((i as u32, d2));
                    }
                }
                prop_assert_eq!(g.nearest_within(&q), want);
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
