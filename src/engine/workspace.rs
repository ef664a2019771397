//! Everything one request writes, allocated once by [`Workspace::new`] from the engine's
//! capacities (docs/ENGINE.md, "Objects and their lifetimes"). Nothing here grows afterwards.

use partdex_kernels::neighbors::RadiusGrid;

use super::capacities::Capacities;
use crate::diffusion::StepPlan;
use crate::hand::lbs::{HandLbs, HandWorkspace};
use crate::model::denoiser::{DenoiserWorkspace, KvCache};
use crate::model::encoder::EncoderWorkspace;
use crate::model::{ConditionWorkspace, Model};
use crate::refine::{Measures, RefineWorkspace};
use crate::rng::NormalStream;

/// One worker thread's scratch, reused by every stage.
pub(super) struct ThreadScratch {
    pub enc: EncoderWorkspace,
    pub cond: ConditionWorkspace,
    pub hand: HandWorkspace,
    pub grid: RadiusGrid,
    pub surface: Vec<[f32; 3]>,
    pub refine: RefineWorkspace,
}

/// One candidate of the refinement stage: its index, its grasp and hand as refined, their E,
/// the iterations whose step was taken, whether the candidate keeps its raw hand instead
/// (refinement took it off its part), and the measures of the hand it keeps.
pub(super) struct RefineJob {
    pub c: usize,
    pub grasp: [f32; 61],
    pub hand: PosedHand,
    pub measures: Measures,
    pub taken: usize,
    pub keep_raw: bool,
}

/// One encoder job: the resampled points (`n_points`, m) and the geometry tokens they give.
pub(super) struct EncoderJob {
    pub points: Vec<[f32; 3]>,
    pub tokens: Vec<f32>,
}

/// One candidate's posed hand and its consistency E.
pub(super) struct PosedHand {
    pub verts: Vec<[f32; 3]>,
    pub joints: [[f32; 3]; 21],
    pub e: f32,
}

/// A candidate: which part (index into the request's labels) and which sample of it.
#[derive(Debug, Clone, Copy)]
pub(super) struct CandidateId {
    pub part: usize,
    pub sample: usize,
}

/// The request's working memory.
pub(super) struct Workspace {
    pub per_thread: Vec<ThreadScratch>,
    /// Per listed part: indices of its points in the request.
    pub part_idx: Vec<Vec<u32>>,
    pub resample_scratch: Vec<u32>,
    pub sel: Vec<u32>,
    /// `[0]` = the object, `[1 + slot]` = the used part in KV slot `slot`.
    pub jobs: Vec<EncoderJob>,
    pub kv: KvCache,
    pub den: DenoiserWorkspace,
    /// Normalised grasps `x` and ε̂, `max_candidates × d_x`; `z` one noise vector.
    pub x: Vec<f32>,
    pub eps: Vec<f32>,
    pub z: Vec<f32>,
    /// The request's sampler steps (capacity T).
    pub plan: StepPlan,
    pub streams: Vec<NormalStream>,
    pub cand: Vec<CandidateId>,
    /// The KV slot of candidate c's part (the denoiser's view).
    pub slot_of: Vec<usize>,
    /// Denormalised grasps, `max_candidates × d_x`.
    pub grasp: Vec<f32>,
    pub hands: Vec<PosedHand>,
    /// `hands[c].e`, contiguous for the selection.
    pub e: Vec<f32>,
    /// Candidate indices by raw E (best first), for the refinement's choice.
    pub order: Vec<usize>,
    /// The refinement's candidates (the first `k` of `order`).
    pub refine_jobs: Vec<RefineJob>,
    /// Per candidate: refinement iterations taken, and measures (−1: not measured).
    pub refined: Vec<u8>,
    pub measures: Vec<Measures>,
}

impl Workspace {
    /// Allocate for `caps` (already checked).
    pub fn new(model: &Model, hand: &HandLbs, caps: &Capacities) -> Self {
        let n_points = model.config.n_points;
        let (gt, gc) = model.token_shape();
        let (nb, d_x, nv) = (caps.max_candidates, model.d_x(), hand.hand.n_verts);
        let per_thread = (0..caps.threads)
            .map(|_| ThreadScratch {
                enc: model.encoder_workspace(),
                cond: model.condition_workspace(),
                hand: hand.workspace(),
                grid: RadiusGrid::with_capacity(hand.surface_len()),
                surface: vec![[0.0; 3]; hand.surface_len()],
                refine: RefineWorkspace::new(hand, caps.max_points),
            })
            .collect();
        let job = || EncoderJob { points: vec![[0.0; 3]; n_points], tokens: vec![0.0; gt * gc] };
        let posed = || PosedHand { verts: vec![[0.0; 3]; nv], joints: [[0.0; 3]; 21], e: 0.0 };
        Self {
            per_thread,
            part_idx: (0..caps.max_parts).map(|_| Vec::with_capacity(caps.max_points)).collect(),
            resample_scratch: vec![0; caps.max_points.max(n_points)],
            sel: vec![0; n_points],
            jobs: (0..=caps.max_parts).map(|_| job()).collect(),
            kv: model.kv_cache(caps.max_parts),
            den: model.denoiser_workspace(nb, caps.threads),
            x: vec![0.0; nb * d_x],
            eps: vec![0.0; nb * d_x],
            z: vec![0.0; d_x],
            plan: StepPlan::with_capacity(model.steps()),
            streams: Vec::with_capacity(nb),
            cand: Vec::with_capacity(nb),
            slot_of: Vec::with_capacity(nb),
            grasp: vec![0.0; nb * d_x],
            hands: (0..nb).map(|_| posed()).collect(),
            e: vec![0.0; nb],
            order: Vec::with_capacity(nb),
            refine_jobs: (0..nb)
                .map(|_| RefineJob {
                    c: 0,
                    grasp: [0.0; 61],
                    hand: posed(),
                    measures: Measures::UNMEASURED,
                    taken: 0,
                    keep_raw: false,
                })
                .collect(),
            refined: vec![0; nb],
            measures: vec![Measures::UNMEASURED; nb],
        }
    }
}
