//! Geometric consistency and selection (docs/MODEL.md, "Consistency and selection").
//!
//! `E[n,k] = |{p ∈ part n : min_h ‖p − h‖ < λ}| / |part n|` over the request's points of part n
//! and the hand surface `H` (vertices + face centroids), with squared distances
//! `(dx² + dy²) + dz² < λ²` in f32. The paper's answer is the highest E, ties to the lowest
//! candidate index (candidates ordered by part, then sample); the part rules choose a part from
//! all of its samples first ([`select_part_votes`], the engine's default; [`select_part_mean`],
//! measured beside it in docs/results/record.md, "Part rules").

pub mod closure;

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

/// Index of the answer under the *part-mean* rule: candidates come in groups of `samples`
/// (one group per usable part, in part order, as the engine orders them); the part whose
/// group has the highest mean E wins (first maximum), and within it the candidate with the
/// highest E (first maximum). A part's mean E estimates how much of it the model's hands for
/// that part cover on average, so one lucky sample on a small part does not outweigh a part
/// whose every sample holds it (docs/results/record.md, "Part rules", where it is measured; the engine
/// does not offer it). `None` for an empty list, `samples == 0`, a length that is not a whole
/// number of groups, or any NaN.
pub fn select_part_mean(e: &[f32], samples: usize) -> Option<usize> {
    select_part_by(e, samples, |group| (mean(group), 0.0))
}

/// Index of the answer under the *part-vote* rule: as [`select_part_mean`], but a part's score
/// is how many of its samples touch it at all (E > 0), ties broken by the mean E.
pub fn select_part_votes(e: &[f32], samples: usize) -> Option<usize> {
    select_part_by(e, samples, |group| {
        (group.iter().filter(|&&v| v > 0.0).count() as f64, mean(group))
    })
}

/// Mean of a non-empty group of E, summed in f64 in order.
fn mean(group: &[f32]) -> f64 {
    group.iter().map(|&v| f64::from(v)).sum::<f64>() / group.len() as f64
}

/// The part group with the highest `score` (compared lexicographically, first maximum), then
/// its first maximum of E.
fn select_part_by(
    e: &[f32],
    samples: usize,
    score: impl Fn(&[f32]) -> (f64, f64),
) -> Option<usize> {
    if samples == 0
        || e.is_empty()
        || !e.len().is_multiple_of(samples)
        || e.iter().any(|v| v.is_nan())
    {
        return None;
    }
    let mut best: Option<(usize, (f64, f64))> = None;
    for (g, group) in e.chunks_exact(samples).enumerate() {
        let s = score(group);
        if best.is_none_or(|(_, b)| s > b) {
            best = Some((g, s));
        }
    }
    let (g, _) = best?;
    select(&e[g * samples..(g + 1) * samples]).map(|i| g * samples + i)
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

    #[test]
    fn part_rules_weigh_every_sample_of_a_part() {
        // part 0: one lucky sample; part 1: every sample holds it a little
        let e = [0.0, 0.9, 0.0, 0.0, 0.3, 0.4, 0.2, 0.3];
        assert_eq!(select(&e), Some(1));
        assert_eq!(select_part_mean(&e, 4), Some(5));
        assert_eq!(select_part_votes(&e, 4), Some(5));
        // equal votes: the higher mean wins; equal means: the first part
        let tie = [0.1, 0.0, 0.5, 0.0];
        assert_eq!(select_part_votes(&tie, 2), Some(2));
        assert_eq!(select_part_mean(&[0.2, 0.0, 0.0, 0.2], 2), Some(0));
        // one vote carrying a large share loses to two small ones under votes, not under mean
        let few = [0.8, 0.0, 0.1, 0.1];
        assert_eq!(select_part_mean(&few, 2), Some(0));
        assert_eq!(select_part_votes(&few, 2), Some(2));
        for bad in [&[][..], &[0.1, 0.2, 0.3][..], &[0.1, f32::NAN][..]] {
            assert_eq!(select_part_mean(bad, 2), None);
            assert_eq!(select_part_votes(bad, 2), None);
        }
        assert_eq!(select_part_mean(&e, 0), None);
    }
}
