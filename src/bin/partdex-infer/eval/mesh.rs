//! Geometry of the evaluation: the wrist-closed hand mesh (point containment, distance to its
//! surface) and a voxel solid of an object's point cloud.
//!
//! Containment is a ray-parity test (Möller–Trumbore) along three fixed, non-axis-aligned
//! directions with a majority vote, so a ray grazing an edge cannot flip the answer alone.

/// A closed triangle mesh: the posed hand plus a fan that closes its wrist opening.
#[derive(Debug, Clone)]
pub struct ClosedMesh {
    /// Vertices (m): the hand's, then the wrist cap's centre.
    pub verts: Vec<[f32; 3]>,
    /// Triangles (indices into `verts`), outward oriented like the hand's.
    pub faces: Vec<[u32; 3]>,
    lo: [f32; 3],
    hi: [f32; 3],
}

const DIRS: [[f64; 3]; 3] = [
    [0.577_350_3, 0.577_350_3, 0.577_350_3],
    [-0.267_261_2, 0.534_522_5, 0.801_783_7],
    [0.872_871_6, -0.218_217_9, 0.436_435_8],
];

impl ClosedMesh {
    /// Close the hand `verts` (V × 3, m; faces `faces`) with a fan over the `wrist` boundary loop
    /// (in boundary order). The fan's orientation is chosen so that the mesh's signed volume is
    /// positive (outward normals).
    pub fn hand(verts: &[[f32; 3]], faces: &[[u32; 3]], wrist: &[u32]) -> Self {
        let mut v = verts.to_vec();
        let mut f = faces.to_vec();
        let n = wrist.len().max(1) as f32;
        let mut c = [0f32; 3];
        for &w in wrist {
            for k in 0..3 {
                c[k] += verts[w as usize][k] / n;
            }
        }
        let ci = v.len() as u32;
        v.push(c);
        let cap: Vec<[u32; 3]> =
            (0..wrist.len()).map(|i| [wrist[i], wrist[(i + 1) % wrist.len()], ci]).collect();
        f.extend_from_slice(&cap);
        let mut m = Self { verts: v, faces: f, lo: [0.0; 3], hi: [0.0; 3] };
        if m.signed_volume() < 0.0 {
            let base = faces.len();
            for t in &mut m.faces[base..] {
                t.swap(0, 1);
            }
        }
        m.bounds();
        m
    }

    fn bounds(&mut self) {
        (self.lo, self.hi) = bounds(&self.verts);
    }

    /// Signed volume (m³) by the divergence theorem; positive for an outward-oriented closed mesh.
    pub fn signed_volume(&self) -> f64 {
        let mut s = 0.0;
        for t in &self.faces {
            let [a, b, c] = t.map(|i| self.verts[i as usize].map(f64::from));
            s += a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                + a[2] * (b[0] * c[1] - b[1] * c[0]);
        }
        s / 6.0
    }

    /// Whether `p` lies in the mesh's bounding box grown by `margin` (m).
    pub fn near_box(&self, p: [f32; 3], margin: f32) -> bool {
        (0..3).all(|k| p[k] >= self.lo[k] - margin && p[k] <= self.hi[k] + margin)
    }

    /// Whether `p` (m) is inside the closed mesh (majority of three ray-parity tests).
    pub fn contains(&self, p: [f32; 3]) -> bool {
        if !self.near_box(p, 0.0) {
            return false;
        }
        let o = p.map(f64::from);
        let votes = DIRS.iter().filter(|d| self.crossings(o, **d) % 2 == 1).count();
        votes >= 2
    }

    fn crossings(&self, o: [f64; 3], d: [f64; 3]) -> usize {
        let mut n = 0;
        for t in &self.faces {
            let [a, b, c] = t.map(|i| self.verts[i as usize].map(f64::from));
            let e1 = sub(b, a);
            let e2 = sub(c, a);
            let pv = cross(d, e2);
            let det = dot(e1, pv);
            if det.abs() < 1e-18 {
                continue;
            }
            let inv = 1.0 / det;
            let tv = sub(o, a);
            let u = dot(tv, pv) * inv;
            if !(0.0..=1.0).contains(&u) {
                continue;
            }
            let qv = cross(tv, e1);
            let v = dot(d, qv) * inv;
            if v < 0.0 || u + v > 1.0 {
                continue;
            }
            if dot(e2, qv) * inv > 0.0 {
                n += 1;
            }
        }
        n
    }

    /// Distance (m) from `p` to the mesh surface (exact point–triangle distance, minimum over
    /// triangles).
    pub fn distance(&self, p: [f32; 3]) -> f32 {
        let p = p.map(f64::from);
        let mut best = f64::MAX;
        for t in &self.faces {
            let [a, b, c] = t.map(|i| self.verts[i as usize].map(f64::from));
            best = best.min(point_triangle_sq(p, a, b, c));
        }
        best.sqrt() as f32
    }
}

/// Axis-aligned bounding box (lower, upper corner) of `points`.
fn bounds(points: &[[f32; 3]]) -> ([f32; 3], [f32; 3]) {
    let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
    for p in points {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// Squared distance from `p` to triangle `abc` (Ericson, closest point by Voronoi regions).
fn point_triangle_sq(p: [f64; 3], a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> f64 {
    let ab = sub(b, a);
    let ac = sub(c, a);
    let ap = sub(p, a);
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    let q = if d1 <= 0.0 && d2 <= 0.0 {
        a
    } else {
        let bp = sub(p, b);
        let d3 = dot(ab, bp);
        let d4 = dot(ac, bp);
        let cp = sub(p, c);
        let d5 = dot(ab, cp);
        let d6 = dot(ac, cp);
        let vc = d1 * d4 - d3 * d2;
        let vb = d5 * d2 - d1 * d6;
        let va = d3 * d6 - d5 * d4;
        if d3 >= 0.0 && d4 <= d3 {
            b
        } else if d6 >= 0.0 && d5 <= d6 {
            c
        } else if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
            let v = d1 / (d1 - d3);
            [a[0] + v * ab[0], a[1] + v * ab[1], a[2] + v * ab[2]]
        } else if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
            let w = d2 / (d2 - d6);
            [a[0] + w * ac[0], a[1] + w * ac[1], a[2] + w * ac[2]]
        } else if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
            let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
            [b[0] + w * (c[0] - b[0]), b[1] + w * (c[1] - b[1]), b[2] + w * (c[2] - b[2])]
        } else {
            let denom = 1.0 / (va + vb + vc);
            let v = vb * denom;
            let w = vc * denom;
            [
                a[0] + ab[0] * v + ac[0] * w,
                a[1] + ab[1] * v + ac[1] * w,
                a[2] + ab[2] * v + ac[2] * w,
            ]
        }
    };
    let d = sub(p, q);
    dot(d, d)
}

/// A voxel solid of an object given as surface points: voxels holding a point, grown by one
/// voxel (26-neighbourhood) to close the gaps between samples, plus every cavity not reachable
/// from outside (6-connected flood fill from the padded grid's border), then eroded by one voxel
/// (a morphological closing). An open container (a mug) stays hollow with walls about one voxel
/// thick; a closed one (a bottle) becomes solid.
#[derive(Debug, Clone)]
pub struct VoxelSolid {
    /// Voxel edge (m).
    pub voxel: f32,
    origin: [f32; 3],
    dims: [usize; 3],
    solid: Vec<bool>,
}

/// The voxel grid's dimensions and index arithmetic.
#[derive(Clone, Copy)]
struct Grid {
    dims: [usize; 3],
}

impl Grid {
    fn len(self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    fn idx(self, x: usize, y: usize, z: usize) -> usize {
        (z * self.dims[1] + y) * self.dims[0] + x
    }

    /// The index of the voxel at `(x, y, z) + (dx, dy, dz)`, if inside the grid.
    fn offset(self, [x, y, z]: [usize; 3], dx: i64, dy: i64, dz: i64) -> Option<usize> {
        let (a, b, c) = (x as i64 + dx, y as i64 + dy, z as i64 + dz);
        let inside = a >= 0
            && b >= 0
            && c >= 0
            && (a as usize) < self.dims[0]
            && (b as usize) < self.dims[1]
            && (c as usize) < self.dims[2];
        inside.then(|| self.idx(a as usize, b as usize, c as usize))
    }

    /// Voxels holding a point of `points`, grown by one voxel (26-neighbourhood).
    fn occupied(self, points: &[[f32; 3]], origin: [f32; 3], voxel: f32) -> Vec<bool> {
        let mut occ = vec![false; self.len()];
        for p in points {
            let c: [usize; 3] = std::array::from_fn(|k| {
                (((p[k] - origin[k]) / voxel) as usize).min(self.dims[k] - 1)
            });
            for dz in -1i64..=1 {
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        if let Some(i) = self.offset(c, dx, dy, dz) {
                            occ[i] = true;
                        }
                    }
                }
            }
        }
        occ
    }

    /// The voxels reachable from the (empty, padded) corner without crossing `occ`
    /// (6-connected flood fill).
    fn outside(self, occ: &[bool]) -> Vec<bool> {
        let dims = self.dims;
        let mut outside = vec![false; self.len()];
        let mut stack = vec![(0usize, 0usize, 0usize)];
        outside[0] = true;
        while let Some((x, y, z)) = stack.pop() {
            let mut visit = |x: usize, y: usize, z: usize| {
                let i = self.idx(x, y, z);
                if !occ[i] && !outside[i] {
                    outside[i] = true;
                    stack.push((x, y, z));
                }
            };
            if x > 0 {
                visit(x - 1, y, z);
            }
            if x + 1 < dims[0] {
                visit(x + 1, y, z);
            }
            if y > 0 {
                visit(x, y - 1, z);
            }
            if y + 1 < dims[1] {
                visit(x, y + 1, z);
            }
            if z > 0 {
                visit(x, y, z - 1);
            }
            if z + 1 < dims[2] {
                visit(x, y, z + 1);
            }
        }
        outside
    }

    /// Erode `filled` by one voxel: a voxel stays if its whole 26-neighbourhood (inside the grid)
    /// is filled.
    fn erode(self, filled: &[bool]) -> Vec<bool> {
        let mut solid = filled.to_vec();
        for z in 0..self.dims[2] {
            for y in 0..self.dims[1] {
                for x in 0..self.dims[0] {
                    let i = self.idx(x, y, z);
                    if !filled[i] {
                        continue;
                    }
                    let mut all = true;
                    'n: for dz in -1i64..=1 {
                        for dy in -1i64..=1 {
                            for dx in -1i64..=1 {
                                if !self.offset([x, y, z], dx, dy, dz).is_some_and(|j| filled[j]) {
                                    all = false;
                                    break 'n;
                                }
                            }
                        }
                    }
                    solid[i] = all;
                }
            }
        }
        solid
    }
}

impl VoxelSolid {
    /// Build the solid of `points` (m) with voxel edge `voxel` (m, > 0).
    pub fn new(points: &[[f32; 3]], voxel: f32) -> Self {
        let (lo, hi) = if points.is_empty() { ([0.0; 3], [0.0; 3]) } else { bounds(points) };
        let pad = 3.0 * voxel;
        let origin = lo.map(|l| l - pad);
        let dims: [usize; 3] =
            std::array::from_fn(|k| (((hi[k] - lo[k] + 2.0 * pad) / voxel).ceil() as usize).max(1));
        let grid = Grid { dims };
        let occ = grid.occupied(points, origin, voxel);
        // fill every cavity not reachable from outside, then erode the filled solid by one
        // voxel, undoing the growth (a morphological closing)
        let filled: Vec<bool> = grid.outside(&occ).iter().map(|o| !o).collect();
        let solid = grid.erode(&filled);
        Self { voxel, origin, dims, solid }
    }

    /// Volume (m³) of the solid voxels whose centres `inside` accepts, visiting only voxels whose
    /// centres lie in the box `lo..hi` (m).
    pub fn volume_where(
        &self,
        lo: [f32; 3],
        hi: [f32; 3],
        mut inside: impl FnMut([f32; 3]) -> bool,
    ) -> f64 {
        let range = |k: usize| {
            let a = ((lo[k] - self.origin[k]) / self.voxel).floor().max(0.0) as usize;
            let b = (((hi[k] - self.origin[k]) / self.voxel).ceil().max(0.0) as usize)
                .min(self.dims[k]);
            a..b
        };
        let mut n = 0usize;
        for z in range(2) {
            for y in range(1) {
                for x in range(0) {
                    if !self.solid[(z * self.dims[1] + y) * self.dims[0] + x] {
                        continue;
                    }
                    let c = [
                        self.origin[0] + (x as f32 + 0.5) * self.voxel,
                        self.origin[1] + (y as f32 + 0.5) * self.voxel,
                        self.origin[2] + (z as f32 + 0.5) * self.voxel,
                    ];
                    if inside(c) {
                        n += 1;
                    }
                }
            }
        }
        n as f64 * (self.voxel as f64).powi(3)
    }
}

impl ClosedMesh {
    /// Lower corner of the bounding box (m).
    pub fn lo(&self) -> [f32; 3] {
        self.lo
    }
    /// Upper corner of the bounding box (m).
    pub fn hi(&self) -> [f32; 3] {
        self.hi
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit cube (outward faces), open at one face whose 4 corners form the "wrist".
    fn open_cube() -> (Vec<[f32; 3]>, Vec<[u32; 3]>, Vec<u32>) {
        let v: Vec<[f32; 3]> = (0..8)
            .map(|i| [(i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32])
            .collect();
        // faces of x=0, x=1, y=0, y=1, z=0 (z=1 open); outward
        let f = vec![
            [0, 4, 6],
            [0, 6, 2],
            [1, 3, 7],
            [1, 7, 5],
            [0, 1, 5],
            [0, 5, 4],
            [2, 6, 7],
            [2, 7, 3],
            [0, 2, 3],
            [0, 3, 1],
        ];
        (v, f, vec![4, 5, 7, 6])
    }

    #[test]
    fn closed_cube_contains_and_measures() {
        let (v, f, w) = open_cube();
        let m = ClosedMesh::hand(&v, &f, &w);
        assert!((m.signed_volume() - 1.0).abs() < 1e-9, "{}", m.signed_volume());
        assert!(m.contains([0.5, 0.5, 0.5]));
        assert!(m.contains([0.1, 0.9, 0.95]));
        assert!(!m.contains([1.5, 0.5, 0.5]));
        assert!(!m.contains([0.5, 0.5, 1.01]));
        assert!((m.distance([0.5, 0.5, 0.5]) - 0.5).abs() < 1e-6);
        assert!((m.distance([0.5, 0.5, 0.9]) - 0.1).abs() < 1e-6);
        assert!((m.distance([2.0, 0.5, 0.5]) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn voxel_solid_fills_closed_shells_only() {
        // points on a closed sphere shell of radius 2 cm: the solid is the ball (4/3 π r³)
        let mut pts = Vec::new();
        let n = 4000;
        for i in 0..n {
            let z = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
            let r = (1.0 - z * z).sqrt();
            let t = i as f32 * 2.399_963;
            pts.push([0.02 * r * t.cos(), 0.02 * r * t.sin(), 0.02 * z]);
        }
        let s = VoxelSolid::new(&pts, 0.002);
        let vol = s.volume_where([-1.0; 3], [1.0; 3], |_| true);
        let ball = 4.0 / 3.0 * std::f64::consts::PI * 0.02f64.powi(3);
        assert!(vol > 0.8 * ball && vol < 1.25 * ball, "{vol} vs {ball}");
        // a quarter of the box: roughly an octant
        let oct = s.volume_where([0.0; 3], [1.0; 3], |_| true);
        assert!(oct > 0.1 * vol && oct < 0.2 * vol, "{oct} of {vol}");
    }
}
