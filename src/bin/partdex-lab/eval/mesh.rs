//! Geometry of the evaluation: the wrist-closed hand mesh (point containment, distance to its
//! surface) and a voxel solid of an object's point cloud.
//!
//! The hand's queries are parry3d's: the closed hand is a [`TriMesh`] marked oriented (outward
//! normals), so a point's projection on it also says whether the point is inside (the sign of
//! the offset along the angle-weighted pseudo-normal of the closest face, edge or vertex). The
//! voxel solid stays this project's own (parry voxelises occupied cells, without the closing and
//! cavity fill below). docs/DECISIONS.md, "evaluation geometry", says why.

use std::sync::Arc;

use parry3d::math::Vector;
use parry3d::query::PointQuery;
use parry3d::shape::{SharedShape, TriMesh, TriMeshFlags};

/// A closed triangle mesh: the posed hand plus a fan that closes its wrist opening (vertices:
/// the hand's, then the fan's centre; triangles outward oriented like the hand's), as a parry3d
/// mesh for the point queries and the physics.
#[derive(Clone)]
pub struct ClosedMesh {
    mesh: Arc<TriMesh>,
    lo: [f32; 3],
    hi: [f32; 3],
}

/// parry3d flags of the closed hand: `ORIENTED` computes the pseudo-normals that make the mesh
/// a solid for point queries; `MERGE_DUPLICATE_VERTICES` joins vertices with equal coordinates,
/// so a hand file with split seams still gets one pseudo-normal per edge (the stand-in hand has
/// none, docs/ASSETS.md, "Stand-in hand").
pub const HAND_FLAGS: TriMeshFlags =
    TriMeshFlags::ORIENTED.union(TriMeshFlags::MERGE_DUPLICATE_VERTICES);

impl ClosedMesh {
    /// Close the hand `verts` (V × 3, m; faces `faces`) with a fan over the `wrist` boundary loop
    /// (in boundary order) around the loop's centroid. The fan runs against the hand's own
    /// boundary edges (in a closed oriented mesh every edge is used once in each direction), so
    /// the closed mesh has outward normals like the hand; if the loop is no boundary of `faces`,
    /// the fan's orientation that makes the signed volume positive. Fails when parry3d refuses
    /// the mesh (no triangle).
    pub fn hand(verts: &[[f32; 3]], faces: &[[u32; 3]], wrist: &[u32]) -> Result<Self, String> {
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
        let uses =
            |a: u32, b: u32| faces.iter().any(|t| (0..3).any(|k| t[k] == a && t[(k + 1) % 3] == b));
        let flip = match wrist {
            [a, b, ..] if uses(*a, *b) => true,
            [a, b, ..] if uses(*b, *a) => false,
            _ => signed_volume(&v, &f) < 0.0,
        };
        if flip {
            for t in &mut f[faces.len()..] {
                t.swap(0, 1);
            }
        }
        Self::new(v, f)
    }

    /// The closed, outward-oriented mesh `faces` over `verts` (m) as it is.
    pub fn new(verts: Vec<[f32; 3]>, faces: Vec<[u32; 3]>) -> Result<Self, String> {
        let pv: Vec<Vector> = verts.iter().map(|p| Vector::from_array(*p)).collect();
        let mesh = TriMesh::with_flags(pv, faces, HAND_FLAGS)
            .map_err(|e| format!("closed hand mesh: {e}"))?;
        let (lo, hi) = bounds(&verts);
        Ok(Self { mesh: Arc::new(mesh), lo, hi })
    }

    /// Whether `p` lies in the mesh's bounding box grown by `margin` (m).
    pub fn near_box(&self, p: [f32; 3], margin: f32) -> bool {
        (0..3).all(|k| p[k] >= self.lo[k] - margin && p[k] <= self.hi[k] + margin)
    }

    /// Whether `p` (m) is inside the closed mesh (a point on the surface counts as inside).
    pub fn contains(&self, p: [f32; 3]) -> bool {
        self.near_box(p, 0.0) && self.mesh.contains_local_point(Vector::from_array(p))
    }

    /// Whether `p` (m) is inside the closed mesh, and its distance (m) to the mesh surface.
    pub fn project(&self, p: [f32; 3]) -> (bool, f32) {
        let q = Vector::from_array(p);
        let proj = self.mesh.project_local_point(q, true);
        (proj.is_inside, (proj.point - q).length())
    }

    /// The mesh as a parry3d shape (shared, not copied): the hand's collider in the physics.
    pub fn shape(&self) -> SharedShape {
        SharedShape(self.mesh.clone())
    }

    /// Lower corner of the bounding box (m).
    pub fn lo(&self) -> [f32; 3] {
        self.lo
    }

    /// Upper corner of the bounding box (m).
    pub fn hi(&self) -> [f32; 3] {
        self.hi
    }
}

/// Signed volume (m³) of the triangles `faces` over `verts` (divergence theorem).
fn signed_volume(verts: &[[f32; 3]], faces: &[[u32; 3]]) -> f64 {
    let mut s = 0.0;
    for t in faces {
        let [a, b, c] = t.map(|i| verts[i as usize].map(f64::from));
        s += a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
            + a[2] * (b[0] * c[1] - b[1] * c[0]);
    }
    s / 6.0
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

    /// The solid as disjoint boxes of whole voxels, `(lower corner, upper corner)` (m), which
    /// together are exactly the solid: greedily, from the first voxel not yet covered (x fastest,
    /// then y, then z), the longest run along x, grown along y while every voxel of the next
    /// row is solid and uncovered, then along z likewise.
    pub fn boxes(&self) -> Vec<([f32; 3], [f32; 3])> {
        let grid = Grid { dims: self.dims };
        let [nx, ny, nz] = self.dims;
        let mut todo = self.solid.clone();
        let mut out = Vec::new();
        let free = |todo: &[bool], xs: std::ops::Range<usize>, y: usize, z: usize| {
            xs.into_iter().all(|x| todo[grid.idx(x, y, z)])
        };
        for (i, _) in self.solid.iter().enumerate().filter(|(_, s)| **s) {
            if !todo[i] {
                continue;
            }
            let (x0, y0, z0) = (i % nx, (i / nx) % ny, i / (nx * ny));
            let mut x1 = x0 + 1;
            while x1 < nx && todo[grid.idx(x1, y0, z0)] {
                x1 += 1;
            }
            let mut y1 = y0 + 1;
            while y1 < ny && free(&todo, x0..x1, y1, z0) {
                y1 += 1;
            }
            let mut z1 = z0 + 1;
            while z1 < nz && (y0..y1).all(|y| free(&todo, x0..x1, y, z1)) {
                z1 += 1;
            }
            for z in z0..z1 {
                for y in y0..y1 {
                    for x in x0..x1 {
                        todo[grid.idx(x, y, z)] = false;
                    }
                }
            }
            let corner =
                |c: [usize; 3]| std::array::from_fn(|k| self.origin[k] + c[k] as f32 * self.voxel);
            out.push((corner([x0, y0, z0]), corner([x1, y1, z1])));
        }
        out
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

#[cfg(test)]
mod tests {
    use super::*;

    impl ClosedMesh {
        /// The mesh's vertices (m) and triangles, as parry3d holds them.
        fn triangles(&self) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
            (
                self.mesh.vertices().iter().map(|v| v.to_array()).collect(),
                self.mesh.indices().to_vec(),
            )
        }

        fn signed_volume(&self) -> f64 {
            let (v, f) = self.triangles();
            signed_volume(&v, &f)
        }

        fn distance(&self, p: [f32; 3]) -> f32 {
            self.project(p).1
        }
    }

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
        let m = ClosedMesh::hand(&v, &f, &w).unwrap();
        assert!((m.signed_volume() - 1.0).abs() < 1e-9, "{}", m.signed_volume());
        assert!(m.contains([0.5, 0.5, 0.5]));
        assert!(m.contains([0.1, 0.9, 0.95]));
        // near the wrist cap's centre vertex and along its fan edges
        assert!(m.contains([0.5, 0.5, 0.999]));
        assert!(m.contains([0.25, 0.25, 0.999]));
        assert!(!m.contains([0.5, 0.5, 1.001]));
        assert!(!m.contains([1.5, 0.5, 0.5]));
        assert!(!m.contains([0.5, 0.5, 1.01]));
        // outside but within the bounding box's reach of a corner
        assert!(!m.contains([1.0001, 1.0001, 0.5]));
        assert!((m.distance([0.5, 0.5, 0.5]) - 0.5).abs() < 1e-6);
        assert!((m.distance([0.5, 0.5, 0.9]) - 0.1).abs() < 1e-6);
        assert!((m.distance([2.0, 0.5, 0.5]) - 1.0).abs() < 1e-6);
        // closest feature an edge, then a vertex (√2/10, √3/10)
        assert!((m.distance([1.1, 0.5, 1.1]) - 0.141_421_36).abs() < 1e-6);
        assert!((m.distance([-0.1, -0.1, -0.1]) - 0.173_205_08).abs() < 1e-6);
        let (inside, d) = m.project([0.2, 0.7, 0.6]);
        assert!(inside && (d - 0.2).abs() < 1e-6, "{inside} {d}");
        let (inside, d) = m.project([0.5, -0.3, 0.5]);
        assert!(!inside && (d - 0.3).abs() < 1e-6, "{inside} {d}");
    }

    #[test]
    fn a_reversed_fan_is_turned_outward() {
        // the wrist loop given the other way round: the fan is flipped, the volume stays +1
        let (v, f, mut w) = open_cube();
        w.reverse();
        let m = ClosedMesh::hand(&v, &f, &w).unwrap();
        assert!((m.signed_volume() - 1.0).abs() < 1e-9, "{}", m.signed_volume());
        assert!(m.contains([0.5, 0.5, 0.99]) && !m.contains([0.5, 0.5, 1.01]));
    }

    /// Every directed edge of the closed hand is used exactly once, and its reverse too (closed,
    /// consistently oriented), wherever the grasp puts the hand: the fan's orientation comes
    /// from the hand's boundary edges, not from a volume whose sign depends on the position.
    #[test]
    fn the_closed_hand_is_closed_and_oriented_in_any_pose() {
        let hand = shipped_hand();
        let h = &hand.hand;
        let mut g = [0f32; 61];
        for tau in [[0.0, 0.0, 0.0], [0.3, -0.2, 0.1], [-0.5, 0.4, -0.3]] {
            g[58..61].copy_from_slice(&tau);
            g[0] = 1.3;
            let (verts, _) = posed(&hand, &g);
            let m = ClosedMesh::hand(&verts, &h.faces, &h.wrist_boundary).unwrap();
            let mut used = std::collections::HashMap::new();
            for t in &m.triangles().1 {
                for k in 0..3 {
                    *used.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
                }
            }
            assert!(used.values().all(|n| *n == 1), "{tau:?}: an edge used twice");
            assert!(used.keys().all(|(a, b)| used.contains_key(&(*b, *a))), "{tau:?}: open");
            assert!((m.signed_volume() * 1e6 - 244.0).abs() < 5.0, "{}", m.signed_volume());
        }
    }

    #[test]
    fn the_rest_hand_holds_its_palm_centre_not_the_space_before_it() {
        let hand = shipped_hand();
        let h = &hand.hand;
        let (verts, _) = posed(&hand, &[0.0; 61]);
        let m = ClosedMesh::hand(&verts, &h.faces, &h.wrist_boundary).unwrap();
        // signed volume of the closed stand-in hand (docs/ASSETS.md: ≈ +244 cm³)
        assert!((m.signed_volume() * 1e6 - 244.0).abs() < 5.0, "{}", m.signed_volume());
        // the palm's centre: the mean of the wrist and the four knuckle joints, inside; the
        // same point 5 cm in front of the palm (palm faces −y), outside
        let j = hand.hand.rest_joints();
        let c: [f32; 3] =
            std::array::from_fn(|k| [0, 1, 4, 7, 10].iter().map(|&i| j[i][k]).sum::<f32>() / 5.0);
        assert!(m.contains(c), "{c:?}");
        let (inside, d) = m.project(c);
        assert!(inside && d > 0.005 && d < 0.02, "{d}");
        assert!(!m.contains([c[0], c[1] - 0.05, c[2]]));
    }

    /// Old (ray parity, exact point–triangle distance) and parry3d answers for random points
    /// around the shipped hand, at rest and in one ground-truth grasp of every eval object and
    /// task. Distances agree to float precision. Containment agrees everywhere at rest; in a
    /// posed hand it differs only where the closest hand surface is no plain boundary between
    /// outside (winding number 0) and inside (1): a finger's surface buried in another finger or
    /// the palm, or an LBS fold. There both tests fail the union of the hand's volumes in
    /// different ways (parity calls doubly covered points outside, the pseudo-normal test calls
    /// points next to a buried surface outside). Measured: 95 of 164 000 points (0.06 %).
    #[test]
    fn parry_containment_agrees_with_ray_parity_on_the_shipped_hand() {
        let hand = shipped_hand();
        let h = &hand.hand;
        let (st, objs) = super::super::read_set(&root().join("weights/eval")).unwrap();
        let mut grasps = vec![[0f32; 61]];
        for o in &objs {
            for t in o.tasks.keys() {
                let g = super::super::ground_truth(&st, &format!("{}/{t}", o.name)).unwrap();
                grasps.extend(g.first());
            }
        }
        let mut rng = partdex::rng::Xoshiro256pp::new(7);
        let (mut n, mut differ, mut max_dd) = (0usize, 0usize, 0f64);
        for (gi, g) in grasps.iter().enumerate() {
            let (verts, _) = posed(&hand, g);
            let m = ClosedMesh::hand(&verts, &h.faces, &h.wrist_boundary).unwrap();
            let tri = m.triangles();
            let (lo, hi) = (m.lo(), m.hi());
            for _ in 0..2000 {
                let p: [f32; 3] = std::array::from_fn(|k| {
                    lo[k] - 0.005 + (hi[k] - lo[k] + 0.01) * rng.u01() as f32
                });
                n += 1;
                let (inside, d) = m.project(p);
                max_dd = max_dd.max((d as f64 - reference_distance(&tri, p)).abs());
                if inside == ray_parity(&m, &tri, p) {
                    continue;
                }
                differ += 1;
                assert!(gi > 0, "the rest hand: {p:?}");
                // the winding numbers just in front of and behind the closest surface point
                let pv = Vector::from_array(p);
                let q = m.mesh.project_local_point(pv, true).point;
                let out = if inside { (q - pv).normalize() } else { (pv - q).normalize() };
                let sides = [1e-5, -1e-5].map(|e| winding(&tri, (q + out * e).to_array()).round());
                assert_ne!(
                    sides,
                    [0.0, 1.0],
                    "grasp {gi}: {p:?} parry {inside} at a plain surface"
                );
            }
        }
        eprintln!(
            "{n} points, {} grasps: {differ} differ; distances within {max_dd:e} m",
            grasps.len()
        );
        assert!(max_dd < 1e-6, "{max_dd}");
        assert!(differ < n / 1000, "{differ} of {n}");
    }

    fn root() -> std::path::PathBuf {
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
    }

    fn shipped_hand() -> partdex::hand::lbs::HandLbs {
        let path = root().join("weights/hand-standin-right.safetensors");
        partdex::hand::lbs::HandLbs::new(partdex::hand::HandModel::load(&path).unwrap())
    }

    fn posed(hand: &partdex::hand::lbs::HandLbs, g: &[f32; 61]) -> (Vec<[f32; 3]>, [[f32; 3]; 21]) {
        let mut verts = vec![[0f32; 3]; hand.hand.n_verts];
        let mut joints = [[0f32; 3]; 21];
        hand.forward(g, &mut hand.workspace(), &mut verts, &mut joints);
        (verts, joints)
    }

    /// A mesh's vertices (m) and triangles.
    type Tris = (Vec<[f32; 3]>, Vec<[u32; 3]>);

    /// The containment this module had before parry3d: ray parity along three fixed,
    /// non-axis-aligned directions (Möller–Trumbore), majority vote.
    fn ray_parity(m: &ClosedMesh, tri: &Tris, p: [f32; 3]) -> bool {
        const DIRS: [[f64; 3]; 3] = [
            [0.577_350_3, 0.577_350_3, 0.577_350_3],
            [-0.267_261_2, 0.534_522_5, 0.801_783_7],
            [0.872_871_6, -0.218_217_9, 0.436_435_8],
        ];
        if !m.near_box(p, 0.0) {
            return false;
        }
        let o = p.map(f64::from);
        let votes = DIRS.iter().filter(|d| crossings(tri, o, **d) % 2 == 1).count();
        votes >= 2
    }

    fn crossings((verts, faces): &Tris, o: [f64; 3], d: [f64; 3]) -> usize {
        let mut n = 0;
        for t in faces {
            let [a, b, c] = t.map(|i| verts[i as usize].map(f64::from));
            let (e1, e2) = (sub(b, a), sub(c, a));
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

    /// Generalised winding number of `p`: the triangles' signed solid angles over 4π (0 outside,
    /// 1 inside, 2 where the mesh overlaps itself).
    fn winding((verts, faces): &Tris, p: [f32; 3]) -> f64 {
        let o = p.map(f64::from);
        let mut s = 0.0;
        for t in faces {
            let [a, b, c] = t.map(|i| sub(verts[i as usize].map(f64::from), o));
            let (la, lb, lc) = (norm(a), norm(b), norm(c));
            let num = dot(a, cross(b, c));
            let den = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la;
            s += 2.0 * num.atan2(den);
        }
        s / (4.0 * std::f64::consts::PI)
    }

    /// Distance to the surface by brute force: the minimum over triangles of the exact
    /// point–triangle distance (closest point by Voronoi regions).
    fn reference_distance((verts, faces): &Tris, p: [f32; 3]) -> f64 {
        let p = p.map(f64::from);
        let mut best = f64::MAX;
        for t in faces {
            let [a, b, c] = t.map(|i| verts[i as usize].map(f64::from));
            best = best.min(norm(sub(p, closest_on_triangle(p, a, b, c))));
        }
        best
    }

    fn closest_on_triangle(p: [f64; 3], a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> [f64; 3] {
        let (ab, ac, ap) = (sub(b, a), sub(c, a), sub(p, a));
        let (d1, d2) = (dot(ab, ap), dot(ac, ap));
        if d1 <= 0.0 && d2 <= 0.0 {
            return a;
        }
        let bp = sub(p, b);
        let (d3, d4) = (dot(ab, bp), dot(ac, bp));
        let cp = sub(p, c);
        let (d5, d6) = (dot(ab, cp), dot(ac, cp));
        let vc = d1 * d4 - d3 * d2;
        let vb = d5 * d2 - d1 * d6;
        let va = d3 * d6 - d5 * d4;
        let at =
            |o: [f64; 3], e: [f64; 3], t: f64| [o[0] + t * e[0], o[1] + t * e[1], o[2] + t * e[2]];
        if d3 >= 0.0 && d4 <= d3 {
            b
        } else if d6 >= 0.0 && d5 <= d6 {
            c
        } else if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
            at(a, ab, d1 / (d1 - d3))
        } else if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
            at(a, ac, d2 / (d2 - d6))
        } else if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
            at(b, sub(c, b), (d4 - d3) / ((d4 - d3) + (d5 - d6)))
        } else {
            let denom = 1.0 / (va + vb + vc);
            at(at(a, ab, vb * denom), ac, vc * denom)
        }
    }

    fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
        [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
    }
    fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    }
    fn norm(a: [f64; 3]) -> f64 {
        dot(a, a).sqrt()
    }
    fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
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
        // the same solid as boxes: every solid voxel's centre in exactly one box, no other
        let boxes = s.boxes();
        assert!(boxes.len() < s.solid.iter().filter(|v| **v).count() / 4, "{}", boxes.len());
        let [nx, ny, _] = s.dims;
        for (i, solid) in s.solid.iter().enumerate() {
            let c: [f32; 3] = std::array::from_fn(|k| {
                let x = [i % nx, (i / nx) % ny, i / (nx * ny)][k];
                s.origin[k] + (x as f32 + 0.5) * s.voxel
            });
            let n = boxes.iter().filter(|(lo, hi)| (0..3).all(|k| lo[k] < c[k] && c[k] < hi[k]));
            assert_eq!(n.count(), *solid as usize, "voxel {i}");
        }
    }
}
