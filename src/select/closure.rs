//! Force closure of a posed hand on its object (docs/MODEL.md, "Closure").
//!
//! Contacts: per joint segment of the hand (the vertices a joint skins most; 16 segments), the
//! vertex nearest to an object point, when that point is within [`CLOSURE_CONTACT_M`]. Each
//! contact pushes the object along the hand's outward vertex normal `c_i` at its vertex `x_i`.
//! With `o` the centroid of the object's points and `L` = [`CLOSURE_TORQUE_SCALE_M`], the
//! residual wrench of equal unit pushes is
//!
//! `w = Σ_i [c_i ; (x_i − o) × c_i / L]`, and the closure residual is `‖w‖ / k` for `k`
//! contacts.
//!
//! It is 0 when the pushes cancel, in force and in torque: two opposed fingers on a box. Pushes
//! all from one side through the centroid give 1; a push whose line misses the centroid adds
//! its torque, so one push can give more than 1 (`sqrt(1 + (d / L)²)` at lever arm `d`). It is
//! the force-closure energy `‖G c‖`
//! of DexGraspNet-style optimisers, divided by the number of contacts. No contact: the
//! residual is undefined ([`Closure::residual`] is `None`).

use partdex_kernels::neighbors::RadiusGrid;

use crate::hand::lbs::HandLbs;
use crate::hand::N_JOINTS;
use crate::refine::{orientation, vertex_normals};

/// A hand vertex within this distance (m) of an object point is in contact.
pub const CLOSURE_CONTACT_M: f32 = 0.005;
/// Length (m) that turns a contact's torque about the object's centroid into the units of its
/// force: 5 cm, about the size of a grasped part.
pub const CLOSURE_TORQUE_SCALE_M: f64 = 0.05;

/// The closure of one posed hand.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closure {
    /// Joint segments in contact (0..=16).
    pub contacts: u8,
    /// `‖w‖ / k`: 0 for balanced pushes, 1 for pushes from one side through the centroid, more
    /// when their lines miss it; `None` without contact.
    pub residual: Option<f32>,
}

/// Memory of the closure measure for one hand and an object of up to a point capacity.
pub struct ClosureWorkspace {
    segment: Vec<u8>,
    verts64: Vec<[f64; 3]>,
    normals: Vec<[f64; 3]>,
    grid: RadiusGrid,
    /// +1 when the hand's faces wind outward, else −1 (as the refinement reads it).
    sign: f64,
}

impl std::fmt::Debug for ClosureWorkspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClosureWorkspace").field("verts", &self.verts64.len()).finish()
    }
}

impl ClosureWorkspace {
    /// Allocate for `hand` and objects of at most `max_points` points.
    pub fn new(hand: &HandLbs, max_points: usize) -> Self {
        let segment = hand.hand.dominant_joints().map(|j| j as u8).collect();
        let n = hand.hand.n_verts;
        Self {
            segment,
            verts64: vec![[0.0; 3]; n],
            normals: vec![[0.0; 3]; n],
            grid: RadiusGrid::with_capacity(max_points),
            sign: orientation(hand),
        }
    }

    /// The closure of the hand posed as `verts` (`V × 3`, m) on the object `points` (m; at
    /// most the capacity: more are a programming error and give no contact).
    pub fn measure(&mut self, hand: &HandLbs, verts: &[[f32; 3]], points: &[[f32; 3]]) -> Closure {
        let none = Closure { contacts: 0, residual: None };
        if points.is_empty() || verts.len() != self.verts64.len() {
            return none;
        }
        if !self.grid.build(points, CLOSURE_CONTACT_M) {
            return none;
        }
        for (o, v) in self.verts64.iter_mut().zip(verts) {
            *o = v.map(f64::from);
        }
        vertex_normals(&self.verts64, &hand.hand.faces, &mut self.normals);
        let sign = self.sign;
        // per segment: (squared distance, vertex) of its nearest contact
        let mut best = [(f32::INFINITY, u32::MAX); N_JOINTS];
        for (i, v) in verts.iter().enumerate() {
            if let Some((_, d2)) = self.grid.nearest_within(v) {
                let s = self.segment[i] as usize;
                if d2 < best[s].0 {
                    best[s] = (d2, i as u32);
                }
            }
        }
        let n = points.len() as f64;
        let o: [f64; 3] =
            std::array::from_fn(|c| points.iter().map(|p| p[c] as f64).sum::<f64>() / n);
        let (verts64, normals) = (&self.verts64, &self.normals);
        let contacts = best
            .iter()
            .filter(|(_, i)| *i != u32::MAX)
            .map(|&(_, i)| (verts64[i as usize], normals[i as usize].map(|v| sign * v)));
        residual(contacts, o)
    }
}

/// The closure of unit pushes `(x_i, c_i)` (position m, unit direction) on an object whose
/// centroid is `o`: `‖Σ_i [c_i ; (x_i − o) × c_i / L]‖ / k` with `k` the number of pushes
/// (at most 255 are counted).
pub fn residual(contacts: impl Iterator<Item = ([f64; 3], [f64; 3])>, o: [f64; 3]) -> Closure {
    let (mut w, mut k) = ([0f64; 6], 0u8);
    for (x, c) in contacts.take(255) {
        let r = [x[0] - o[0], x[1] - o[1], x[2] - o[2]];
        let t = [r[1] * c[2] - r[2] * c[1], r[2] * c[0] - r[0] * c[2], r[0] * c[1] - r[1] * c[0]];
        for a in 0..3 {
            w[a] += c[a];
            w[3 + a] += t[a] / CLOSURE_TORQUE_SCALE_M;
        }
        k += 1;
    }
    if k == 0 {
        return Closure { contacts: 0, residual: None };
    }
    let norm = w.iter().map(|v| v * v).sum::<f64>().sqrt();
    Closure { contacts: k, residual: Some((norm / k as f64) as f32) }
}

#[cfg(test)]
mod tests {
    use super::*;

    const O: [f64; 3] = [0.0; 3];

    #[test]
    fn two_opposed_fingers_on_a_box_close_it() {
        // fingers on the ±x faces of a 4 cm box, pushing toward its centre
        let c = residual([([0.02, 0.0, 0.0], [-1.0, 0.0, 0.0]), ([-0.02, 0.0, 0.0], [1.0, 0.0, 0.0])].into_iter(), O);
        assert_eq!(c, Closure { contacts: 2, residual: Some(0.0) });
    }

    #[test]
    fn one_side_only_has_no_closure() {
        let one = residual([([0.02, 0.0, 0.0], [-1.0, 0.0, 0.0])].into_iter(), O);
        assert_eq!(one, Closure { contacts: 1, residual: Some(1.0) });
        // three fingers on the same face: the forces add up, nothing opposes them
        let side = residual(
            (0..3).map(|i| ([0.02, -0.01 + 0.01 * i as f64, 0.0], [-1.0, 0.0, 0.0])),
            O,
        );
        assert_eq!(side.contacts, 3);
        assert!((side.residual.unwrap_or(0.0) - 1.0).abs() < 1e-6);
        assert_eq!(residual(std::iter::empty(), O).residual, None);
    }

    #[test]
    fn opposed_but_offset_pushes_leave_a_torque() {
        // opposed forces on parallel lines 2 cm apart: no net force, a couple of 0.02 N·m
        let c = residual([([0.02, 0.01, 0.0], [-1.0, 0.0, 0.0]), ([-0.02, -0.01, 0.0], [1.0, 0.0, 0.0])].into_iter(), O);
        let want = (2.0 * 0.01 / CLOSURE_TORQUE_SCALE_M) / 2.0;
        assert!((c.residual.unwrap_or(0.0) as f64 - want).abs() < 1e-6, "{c:?}");
    }
}
