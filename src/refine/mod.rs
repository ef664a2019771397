//! Test-time refinement of a posed hand (docs/ENGINE.md, "Refinement"): a fixed number of
//! Levenberg–Marquardt iterations on the pose θ and translation τ (β fixed) that push the hand
//! out of the object while keeping it on its part, near the sampled pose and inside the hand's
//! joint limits.
//!
//! The cost is a sum of squared residuals, all in metres or radians:
//! - **penetration**: every object point `p` (a stride subsample of the request, at most
//!   [`REFINE_POINTS`]) whose nearest hand vertex `h` (within [`HAND_QUERY_M`]) has it behind the
//!   hand's surface, `s = n_h · (p − h) < 0` with `n_h` the outward vertex normal, adds
//!   `W_PENETRATION · s`;
//! - **contact**: the hand vertices within [`CONTACT_ATTRACT_M`] of the candidate's part before
//!   refinement are *held*. Per segment of the hand (the palm and each finger, by the joint that
//!   skins a vertex most), the held vertex nearest to the part adds
//!   `W_CONTACT · max(0, d − CONTACT_TOUCH_M)`, `d` its distance to the nearest part point: every
//!   segment that touched the part keeps touching it, without holding every vertex where it was
//!   (which would resist pushing the hand out);
//! - **prior**: `W_PRIOR_ROOT · (θ₀ − θ₀⁰)` for the global rotation, `W_PRIOR_FINGER · (θ_k −
//!   θ_k⁰)` for the fingers, `W_PRIOR_TAU · (τ − τ⁰)`;
//! - **joint limits**: `W_LIMIT · (θ − hi)` above and `W_LIMIT · (lo − θ)` below the hand file's
//!   limits of each finger joint component;
//! - **closing** (only with [`RefineWorkspace::set_closing`], `RefineOptions::close`): each
//!   finger that holds no vertex but whose fingertip segment (the vertices its last joint skins
//!   most) comes within [`CLOSE_REACH_M`] of the object before refinement is pulled onto it:
//!   that segment's vertex nearest to an object point (a stride subsample of at most
//!   [`CLOSE_POINTS`]) adds `W_CLOSE · max(0, d − CONTACT_TOUCH_M)`. More fingers on the object
//!   give the pushes a chance to oppose each other (docs/MODEL.md, "Closure").
//!
//! The Jacobians are analytic ([`kinematics`]); the 51 × 51 normal equations are solved with
//! faer's in-place Cholesky (`solve`). A step is taken only when it lowers the cost;
//! otherwise the damping grows. Everything is allocated by [`RefineWorkspace::new`].

pub mod kinematics;
mod solve;

use partdex_kernels::neighbors::RadiusGrid;

use crate::hand::lbs::HandLbs;
use crate::hand::N_JOINTS;
use kinematics::{Kinematics, VertexJacobian, N_Q};
use solve::Normal;

/// At most this many object points (a stride subsample) enter the penetration residuals.
pub const REFINE_POINTS: usize = 8192;
/// Search radius (m) of an object point's nearest hand vertex: deeper points are not seen
/// (the stand-in's palm is about 32 mm thick, its fingers 15–20 mm).
pub const HAND_QUERY_M: f32 = 0.012;
/// Search radius (m) of the measures' nearest hand vertex ([`RefineWorkspace::measure`]):
/// larger than the residuals' [`HAND_QUERY_M`], so that the reported penetration also sees the
/// points the optimiser does not.
pub const MEASURE_QUERY_M: f32 = 0.016;
/// Hand vertices closer than this (m) to the candidate's part before refinement are held on it.
pub const CONTACT_ATTRACT_M: f32 = 0.01;
/// Distance (m) within which a held vertex counts as touching (no contact residual).
pub const CONTACT_TOUCH_M: f64 = 0.002;
/// The reported contact distance is capped here (m): "2 cm or more".
pub const CONTACT_RANGE_M: f32 = 0.02;
/// The penetration-aware score is `E − penetration / PENETRATION_SCALE_M`: 1 mm costs 0.1 of E.
pub const PENETRATION_SCALE_M: f32 = 0.01;

/// Weight of a penetration residual (per m).
pub const W_PENETRATION: f64 = 1.0;
/// Weight of a contact residual (per m).
pub const W_CONTACT: f64 = 0.5;
/// Weight of the global rotation's prior (m per rad: 1 rad is worth this many metres).
pub const W_PRIOR_ROOT: f64 = 0.02;
/// Weight of a finger joint's prior (m per rad).
pub const W_PRIOR_FINGER: f64 = 0.005;
/// Weight of the translation's prior (m per m).
pub const W_PRIOR_TAU: f64 = 0.1;
/// Weight of a joint-limit violation (m per rad).
pub const W_LIMIT: f64 = 0.2;
/// Weight of a closing residual (per m).
pub const W_CLOSE: f64 = 0.5;
/// A finger whose fingertip segment comes within this distance (m) of the object is closed
/// onto it.
pub const CLOSE_REACH_M: f32 = 0.03;
/// At most this many object points (a stride subsample) enter the closing residuals.
pub const CLOSE_POINTS: usize = 1024;
/// Initial Levenberg–Marquardt damping (relative to the diagonal of JᵀJ), and its factors
/// after a taken and a refused step.
const MU0: f64 = 0.1;
const MU_DOWN: f64 = 3.0;
const MU_UP: f64 = 4.0;

/// The candidate's object: the request's points and the indices of the candidate's part.
#[derive(Debug, Clone, Copy)]
pub struct Target<'a> {
    /// Every point of the request (m).
    pub points: &'a [[f32; 3]],
    /// Indices into `points` of the candidate's part.
    pub part: &'a [u32],
}

/// What refinement and measurement report for one hand.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measures {
    /// Deepest object point behind the hand's surface (m; 0 when none), by the nearest-vertex
    /// normal test within [`MEASURE_QUERY_M`].
    pub penetration: f32,
    /// Distance from the hand's vertices to the nearest part point (m), 0 when a part point is
    /// behind the surface (within [`MEASURE_QUERY_M`]) or within [`CONTACT_TOUCH_M`], capped at
    /// [`CONTACT_RANGE_M`].
    pub contact: f32,
}

impl Measures {
    /// Not measured (both fields −1).
    pub const UNMEASURED: Self = Self { penetration: -1.0, contact: -1.0 };
}

/// One thread's refinement memory, sized for a hand and a point capacity.
pub struct RefineWorkspace {
    kin: Kinematics,
    verts: Vec<[f32; 3]>,
    normals: Vec<[f64; 3]>,
    hand_grid: RadiusGrid,
    part_pts: Vec<[f32; 3]>,
    part_grid: RadiusGrid,
    /// Held vertices and their nearest part point (index into `part_pts`) before refinement.
    held: Vec<(u32, u32)>,
    /// Hand segment of every vertex: 0 the palm, 1..=5 the fingers (index, middle, pinky, ring,
    /// thumb: joints 1–3, 4–6, 7–9, 10–12, 13–15).
    segment: Vec<u8>,
    pen_n: Vec<u32>,
    pen_sum: Vec<f64>,
    pen_sq: Vec<f64>,
    /// The closing term: on or off, the fingertip vertices `(finger segment, vertex)`, the
    /// object subsample and its grid, and the closing fingers with their first nearest pair.
    close_on: bool,
    tips: Vec<(u8, u32)>,
    obj_pts: Vec<[f32; 3]>,
    obj_grid: RadiusGrid,
    closing: Vec<(u8, u32, u32)>,
    /// +1 when the hand's faces wind outward (positive signed volume of the template), else −1.
    orientation: f64,
    jac: VertexJacobian,
    q0: [f64; N_Q],
    /// The equations at the current point and at the trial point; taken out (not reallocated)
    /// while [`RefineWorkspace::refine`] runs, so that `self` stays borrowable.
    cur: Option<Box<Normal>>,
    trial: Option<Box<Normal>>,
}

impl std::fmt::Debug for RefineWorkspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RefineWorkspace").field("verts", &self.verts.len()).finish()
    }
}

impl RefineWorkspace {
    /// Buffers for `hand` and requests of up to `max_points` points.
    pub fn new(hand: &HandLbs, max_points: usize) -> Self {
        let nv = hand.hand.n_verts;
        Self {
            kin: Kinematics::new(hand),
            verts: vec![[0.0; 3]; nv],
            normals: vec![[0.0; 3]; nv],
            hand_grid: RadiusGrid::with_capacity(nv),
            part_pts: Vec::with_capacity(max_points.min(REFINE_POINTS)),
            part_grid: RadiusGrid::with_capacity(max_points.min(REFINE_POINTS)),
            held: Vec::with_capacity(nv),
            segment: segments(hand),
            pen_n: vec![0; nv],
            pen_sum: vec![0.0; nv],
            pen_sq: vec![0.0; nv],
            close_on: false,
            tips: fingertips(hand),
            obj_pts: Vec::with_capacity(CLOSE_POINTS),
            obj_grid: RadiusGrid::with_capacity(CLOSE_POINTS),
            closing: Vec::with_capacity(N_SEGMENTS),
            orientation: orientation(hand),
            jac: [[0.0; N_Q]; 3],
            q0: [0.0; N_Q],
            cur: Some(Box::new(Normal::new())),
            trial: Some(Box::new(Normal::new())),
        }
    }

    /// Turn the closing term on or off for the next [`RefineWorkspace::refine`] calls.
    pub fn set_closing(&mut self, on: bool) {
        self.close_on = on;
    }

    /// Refine `grasp` (θ 48 | β 10 | τ 3, denormalised) in place against `target` for `iters`
    /// iterations. Returns the iterations whose step was taken. Non-finite trial steps are
    /// never taken, so a finite grasp stays finite.
    pub fn refine(
        &mut self,
        hand: &HandLbs,
        grasp: &mut [f32],
        target: &Target<'_>,
        iters: usize,
    ) -> usize {
        self.kin.set_shape(hand, &grasp[48..58]);
        self.q0 = std::array::from_fn(|i| grasp[if i < 48 { i } else { i + 10 }] as f64);
        let mut q = self.q0;
        self.load_part(target);
        self.kin.pose(hand, &q);
        self.update_surface(hand);
        self.choose_held();
        self.choose_closing(target);
        // both are put back below; only a panic in between (caught by the pool) loses them,
        // and then they are made anew
        let mut cur = self.cur.take().unwrap_or_else(|| Box::new(Normal::new()));
        let mut trial = self.trial.take().unwrap_or_else(|| Box::new(Normal::new()));
        self.linearise(hand, &q, target, &mut cur);
        let (mut mu, mut taken) = (MU0, 0);
        for _ in 0..iters {
            let Some(step) = cur.step(mu) else {
                mu *= 10.0;
                continue;
            };
            let mut q1: [f64; N_Q] = std::array::from_fn(|i| q[i] + step[i]);
            project(hand, &q, &mut q1);
            if q1.iter().any(|v| !v.is_finite()) {
                mu *= 10.0;
                continue;
            }
            self.kin.pose(hand, &q1);
            self.update_surface(hand);
            self.linearise(hand, &q1, target, &mut trial);
            if trial.cost < cur.cost {
                q = q1;
                std::mem::swap(&mut cur, &mut trial);
                mu = (mu / MU_DOWN).max(1e-9);
                taken += 1;
            } else {
                mu *= MU_UP;
            }
        }
        (self.cur, self.trial) = (Some(cur), Some(trial));
        for (i, v) in q.iter().enumerate() {
            grasp[if i < 48 { i } else { i + 10 }] = *v as f32;
        }
        taken
    }

    /// The part's points (stride subsample) into the part grid.
    fn load_part(&mut self, target: &Target<'_>) {
        self.part_pts.clear();
        let stride = target.part.len().div_ceil(REFINE_POINTS).max(1);
        for &i in target.part.iter().step_by(stride) {
            self.part_pts.push(target.points[i as usize]);
        }
        self.part_grid.build(&self.part_pts, CONTACT_RANGE_M);
    }

    /// f32 copies of the posed vertices, their outward normals and the hand grid.
    fn update_surface(&mut self, hand: &HandLbs) {
        for (o, v) in self.verts.iter_mut().zip(&self.kin.verts) {
            *o = v.map(|c| c as f32);
        }
        vertex_normals(&self.kin.verts, &hand.hand.faces, &mut self.normals);
        self.hand_grid.build(&self.verts, HAND_QUERY_M);
    }

    /// The held vertices: within [`CONTACT_ATTRACT_M`] of the part now.
    fn choose_held(&mut self) {
        self.held.clear();
        let r2 = CONTACT_ATTRACT_M * CONTACT_ATTRACT_M;
        for (v, p) in self.verts.iter().enumerate() {
            if let Some((pi, d2)) = self.part_grid.nearest_within(p) {
                if d2 < r2 {
                    self.held.push((v as u32, pi));
                }
            }
        }
    }

    /// The closing fingers (with the term on): those holding no vertex whose fingertip comes
    /// within [`CLOSE_REACH_M`] of the object's subsample, each with its nearest pair now.
    fn choose_closing(&mut self, target: &Target<'_>) {
        self.closing.clear();
        if !self.close_on {
            return;
        }
        self.obj_pts.clear();
        let stride = target.points.len().div_ceil(CLOSE_POINTS).max(1);
        self.obj_pts.extend(target.points.iter().step_by(stride).take(CLOSE_POINTS));
        if !self.obj_grid.build(&self.obj_pts, CLOSE_REACH_M) {
            return;
        }
        let mut held = [false; N_SEGMENTS];
        for &(v, _) in &self.held {
            held[self.segment[v as usize] as usize] = true;
        }
        for f in 1..N_SEGMENTS as u8 {
            if !held[f as usize] {
                if let Some((v, p, _)) = self.nearest_tip(f) {
                    self.closing.push((f, v, p));
                }
            }
        }
    }

    /// Finger `f`'s fingertip vertex nearest to an object subsample point within the grid's
    /// radius: (vertex, point, squared distance).
    fn nearest_tip(&self, f: u8) -> Option<(u32, u32, f32)> {
        let mut best: Option<(u32, u32, f32)> = None;
        for &(_, v) in self.tips.iter().filter(|(s, _)| *s == f) {
            if let Some((p, d2)) = self.obj_grid.nearest_within(&self.verts[v as usize]) {
                if best.is_none_or(|(_, _, b)| d2 < b) {
                    best = Some((v, p, d2));
                }
            }
        }
        best
    }

    /// Closing residuals: per closing finger, its fingertip vertex nearest to the object.
    fn closing_rows(&mut self, hand: &HandLbs, out: &mut Normal) {
        for k in 0..self.closing.len() {
            let (f, v0, p0) = self.closing[k];
            // out of the grid's reach: the first pair, so that the pull never vanishes
            let (v, pi, d2) = self.nearest_tip(f).unwrap_or_else(|| {
                let (x, p) = (self.verts[v0 as usize], self.obj_pts[p0 as usize]);
                let d: [f32; 3] = std::array::from_fn(|c| x[c] - p[c]);
                (v0, p0, (d[0] * d[0] + d[1] * d[1]) + d[2] * d[2])
            });
            let d = (d2 as f64).sqrt();
            if d <= CONTACT_TOUCH_M {
                continue;
            }
            let (x, p) = (self.kin.verts[v as usize], self.obj_pts[pi as usize]);
            let u: [f64; 3] = std::array::from_fn(|c| (x[c] - p[c] as f64) / d);
            self.kin.jacobian(hand, v as usize, &mut self.jac);
            let g: [f64; N_Q] = std::array::from_fn(|i| {
                W_CLOSE * (u[0] * self.jac[0][i] + u[1] * self.jac[1][i] + u[2] * self.jac[2][i])
            });
            let r = W_CLOSE * (d - CONTACT_TOUCH_M);
            out.add_rows(&g, 1.0, r, r * r);
        }
    }

    /// Cost, JᵀJ and Jᵀr of every residual at `q` (the hand already posed there) into `out`.
    fn linearise(&mut self, hand: &HandLbs, q: &[f64; N_Q], target: &Target<'_>, out: &mut Normal) {
        out.clear();
        self.penetration_rows(hand, target, out);
        self.contact_rows(hand, out);
        self.closing_rows(hand, out);
        for (i, (qi, q0)) in q.iter().zip(&self.q0).enumerate() {
            let w = match i {
                0..3 => W_PRIOR_ROOT,
                3..48 => W_PRIOR_FINGER,
                _ => W_PRIOR_TAU,
            };
            out.add_axis(i, w, w * (qi - q0));
        }
        for k in 1..N_JOINTS {
            for a in 0..3 {
                let i = 3 * k + a;
                let [lo, hi] = hand.hand.pose_limits[k - 1][a].map(f64::from);
                if q[i] > hi {
                    out.add_axis(i, W_LIMIT, W_LIMIT * (q[i] - hi));
                } else if q[i] < lo {
                    out.add_axis(i, W_LIMIT, W_LIMIT * (q[i] - lo));
                }
            }
        }
    }

    /// Penetration residuals, one rank-1 term per hand vertex that has object points behind it.
    fn penetration_rows(&mut self, hand: &HandLbs, target: &Target<'_>, out: &mut Normal) {
        self.pen_n.fill(0);
        self.pen_sum.fill(0.0);
        self.pen_sq.fill(0.0);
        let stride = target.points.len().div_ceil(REFINE_POINTS).max(1);
        let (lo, hi) = self.reach(HAND_QUERY_M);
        let near = |p: &&[f32; 3]| (0..3).all(|c| p[c] >= lo[c] && p[c] <= hi[c]);
        for p in target.points.iter().step_by(stride).filter(near) {
            if let Some((h, s)) = self.behind(p) {
                self.pen_n[h] += 1;
                self.pen_sum[h] += s;
                self.pen_sq[h] += s * s;
            }
        }
        for h in 0..self.pen_n.len() {
            let n = self.pen_n[h];
            if n == 0 {
                continue;
            }
            self.kin.jacobian(hand, h, &mut self.jac);
            let nh = self.normals[h].map(|c| c * self.orientation);
            let g: [f64; N_Q] = std::array::from_fn(|i| {
                -W_PENETRATION
                    * (nh[0] * self.jac[0][i] + nh[1] * self.jac[1][i] + nh[2] * self.jac[2][i])
            });
            // n residuals W·s_i sharing the gradient row g
            let w2 = W_PENETRATION * W_PENETRATION;
            out.add_rows(&g, n as f64, W_PENETRATION * self.pen_sum[h], w2 * self.pen_sq[h]);
        }
    }

    /// The box within which an object point can have a hand vertex within `radius`: the posed
    /// vertices' bounding box grown by it.
    fn reach(&self, radius: f32) -> ([f32; 3], [f32; 3]) {
        let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        for v in &self.verts {
            for c in 0..3 {
                lo[c] = lo[c].min(v[c]);
                hi[c] = hi[c].max(v[c]);
            }
        }
        (lo.map(|x| x - radius), hi.map(|x| x + radius))
    }

    /// The hand vertex `p` lies behind and its signed distance `s < 0` (m), if any.
    fn behind(&self, p: &[f32; 3]) -> Option<(usize, f64)> {
        let (h, _) = self.hand_grid.nearest_within(p)?;
        let (h, v, n) = (h as usize, self.kin.verts[h as usize], self.normals[h as usize]);
        let s = self.orientation * (0..3).map(|c| n[c] * (p[c] as f64 - v[c])).sum::<f64>();
        (s < 0.0).then_some((h, s))
    }

    /// Contact residuals: per segment, its held vertex nearest to the part.
    fn contact_rows(&mut self, hand: &HandLbs, out: &mut Normal) {
        // (vertex, part point, squared distance) of each segment's nearest held vertex
        let mut best: [Option<(usize, u32, f32)>; N_SEGMENTS] = [None; N_SEGMENTS];
        for &(v, p0) in &self.held {
            let v = v as usize;
            // beyond the grid's reach the held vertex is pulled to its first nearest point, so
            // that drifting far from the part never makes the residual vanish
            let (pi, d2) = self.part_grid.nearest_within(&self.verts[v]).unwrap_or_else(|| {
                let (x, p) = (self.verts[v], self.part_pts[p0 as usize]);
                let d: [f32; 3] = std::array::from_fn(|c| x[c] - p[c]);
                (p0, (d[0] * d[0] + d[1] * d[1]) + d[2] * d[2])
            });
            let b = &mut best[self.segment[v] as usize];
            if b.is_none_or(|(_, _, bd)| d2 < bd) {
                *b = Some((v, pi, d2));
            }
        }
        for (v, pi, d2) in best.into_iter().flatten() {
            let d = (d2 as f64).sqrt();
            if d <= CONTACT_TOUCH_M {
                continue;
            }
            let (x, p) = (self.kin.verts[v], self.part_pts[pi as usize]);
            let u: [f64; 3] = std::array::from_fn(|c| (x[c] - p[c] as f64) / d);
            self.kin.jacobian(hand, v, &mut self.jac);
            let g: [f64; N_Q] = std::array::from_fn(|i| {
                W_CONTACT * (u[0] * self.jac[0][i] + u[1] * self.jac[1][i] + u[2] * self.jac[2][i])
            });
            let r = W_CONTACT * (d - CONTACT_TOUCH_M);
            out.add_rows(&g, 1.0, r, r * r);
        }
    }

    /// Measure the hand `verts` (posed f32, e.g. by [`HandLbs::forward`]) against `target`:
    /// penetration over every object point, contact over every part point.
    pub fn measure(&mut self, hand: &HandLbs, verts: &[[f32; 3]], target: &Target<'_>) -> Measures {
        for (o, v) in self.kin.verts.iter_mut().zip(verts) {
            *o = v.map(f64::from);
        }
        self.verts.copy_from_slice(verts);
        vertex_normals(&self.kin.verts, &hand.hand.faces, &mut self.normals);
        self.hand_grid.build(&self.verts, MEASURE_QUERY_M);
        let mut pen = 0f64;
        let (lo, hi) = self.reach(MEASURE_QUERY_M);
        let near = |p: &&[f32; 3]| (0..3).all(|c| p[c] >= lo[c] && p[c] <= hi[c]);
        for p in target.points.iter().filter(near) {
            if let Some((_, s)) = self.behind(p) {
                pen = pen.max(-s);
            }
        }
        let inside = target.part.iter().any(|&i| self.behind(&target.points[i as usize]).is_some());
        let mut contact = if inside { 0.0 } else { CONTACT_RANGE_M as f64 };
        if !inside {
            self.hand_grid.build(&self.verts, CONTACT_RANGE_M);
            for &i in target.part {
                if let Some((_, d2)) = self.hand_grid.nearest_within(&target.points[i as usize]) {
                    contact = contact.min((d2 as f64).sqrt());
                }
            }
        }
        if contact <= CONTACT_TOUCH_M {
            contact = 0.0;
        }
        Measures { penetration: pen as f32, contact: contact as f32 }
    }
}

/// Keep the finger components of the step `q → q1` inside the hand's joint limits: a component
/// that `q` has inside its limits is clamped to them; one that `q` has outside may not move
/// farther out (the limit residuals pull it in).
fn project(hand: &HandLbs, q: &[f64; N_Q], q1: &mut [f64; N_Q]) {
    for k in 1..N_JOINTS {
        for a in 0..3 {
            let i = 3 * k + a;
            let [lo, hi] = hand.hand.pose_limits[k - 1][a].map(f64::from);
            let (lo, hi) = (lo.min(q[i]), hi.max(q[i]));
            q1[i] = q1[i].clamp(lo, hi);
        }
    }
}

/// Segments of the hand: the palm and five fingers.
const N_SEGMENTS: usize = 6;

/// The segment of every vertex of `hand`: 0 for the palm (joint 0 skins it most), else
/// `1 + (j − 1) / 3` for the finger of the joint j that skins it most.
fn segments(hand: &HandLbs) -> Vec<u8> {
    hand.hand.dominant_joints().map(|j| if j == 0 { 0 } else { (1 + (j - 1) / 3) as u8 }).collect()
}

/// The fingertip vertices of `hand`: those its fingers' last joints (3, 6, 9, 12, 15) skin
/// most, with their finger segment (as [`segments`]).
fn fingertips(hand: &HandLbs) -> Vec<(u8, u32)> {
    let tip = |(v, j): (usize, usize)| (j > 0 && j % 3 == 0).then(|| ((1 + (j - 1) / 3) as u8, v as u32));
    hand.hand.dominant_joints().enumerate().filter_map(tip).collect()
}

/// +1 when `hand`'s faces wind outward (the template's signed volume about the wrist opening's
/// centroid is positive), else −1.
pub(crate) fn orientation(hand: &HandLbs) -> f64 {
    let v = &hand.hand.v_template;
    // about the wrist opening's centroid, the missing cap adds (almost) nothing: its fan
    // triangles' tetrahedra are flat
    let wrist = &hand.hand.wrist_boundary;
    let o: [f64; 3] = std::array::from_fn(|c| {
        wrist.iter().map(|&i| v[3 * i as usize + c] as f64).sum::<f64>() / wrist.len() as f64
    });
    let p = |i: u32| [0, 1, 2].map(|c| v[3 * i as usize + c] as f64 - o[c]);
    let vol: f64 = hand
        .hand
        .faces
        .iter()
        .map(|f| {
            let (a, b, c) = (p(f[0]), p(f[1]), p(f[2]));
            a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                + a[2] * (b[0] * c[1] - b[1] * c[0])
        })
        .sum();
    if vol >= 0.0 {
        1.0
    } else {
        -1.0
    }
}

/// Area-weighted vertex normals of the mesh `faces` over `verts` (unit; zero for a
/// vertex without faces), pointing to the side the faces wind counter-clockwise from.
pub fn vertex_normals(verts: &[[f64; 3]], faces: &[[u32; 3]], out: &mut [[f64; 3]]) {
    out.fill([0.0; 3]);
    for f in faces {
        let [a, b, c] = f.map(|i| verts[i as usize]);
        let (u, v) =
            ([b[0] - a[0], b[1] - a[1], b[2] - a[2]], [c[0] - a[0], c[1] - a[1], c[2] - a[2]]);
        let n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
        for &i in f {
            for k in 0..3 {
                out[i as usize][k] += n[k];
            }
        }
    }
    for n in out.iter_mut() {
        let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        if l > 0.0 {
            *n = n.map(|c| c / l);
        }
    }
}
