//! Geometric consistency and selection (docs/MODEL.md, "Consistency and selection").
//!
//! `E[n,k] = |{p ∈ part n : min_h ‖p − h‖ < λ}| / |part n|` over the request's points of part n
//! and the hand surface `H` (vertices + face centroids), with squared distances
//! `(dx² + dy²) + dz² < λ²` in f32. The answer is the highest E, ties to the lowest candidate
//! index (candidates ordered by part, then sample).

use partdex_kernels::neighbors::RadiusGrid;

/// E of one candidate: the share of `part_points` within `lambda` of some `surface` point.
/// Uses `grid` (capacity ≥ surface.len()). Returns 0 for an empty part.
pub fn consistency(
    grid: &mut RadiusGrid,
    surface: &[[f32; 3]],
    part_points: impl ExactSizeIterator<Item = [f32; 3]>,
    lambda: f32,
) -> f32 {
    let n = part_points.len();
    if n == 0 || !grid.build(surface, lambda) {
        return 0.0;
    }
    let hits = part_points.filter(|p| grid.any_within(p)).count();
    (hits as f64 / n as f64) as f32
}

/// Index of the best E (first maximum). `None` for an empty list or if any E is NaN.
pub fn select(e: &[f32]) -> Option<usize> {
    if e.iter().any(|v| v.is_nan()) {
        return None;
    }
    let mut best = None::<usize>;
    for (i, v) in e.iter().enumerate() {
        if best.is_none_or(|b| *v > e[b]) {
            best = Some(i);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn e_and_ties() {
        let mut g = RadiusGrid::with_capacity(4);
        let surface = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]];
        let pts = [[0.001, 0.0, 0.0], [0.5, 0.0, 0.0], [1.004, 0.0, 0.0], [2.0, 0.0, 0.0]];
        assert_eq!(consistency(&mut g, &surface, pts.iter().copied(), 0.005), 0.5);
        assert_eq!(select(&[0.1, 0.5, 0.5, 0.2]), Some(1));
        assert_eq!(select(&[]), None);
        assert_eq!(select(&[0.1, f32::NAN]), None);
    }
}
