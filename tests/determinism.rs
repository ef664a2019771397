//! Bit-identical responses whatever the thread count, across repeated runs, and for a candidate
//! computed alone or inside a larger batch (docs/DETERMINISM.md).

mod common;

use common::model::{engine, OwnedRequest};
use partdex::engine::{Engine, RefineOptions, Response, SamplerOptions};

/// Every result byte of a response (timings excluded).
fn bytes(r: &Response) -> Vec<u8> {
    let mut out = Vec::new();
    out.extend_from_slice(&(r.best as u64).to_le_bytes());
    out.extend_from_slice(&(r.variant as u64).to_le_bytes());
    for c in &r.candidates {
        out.extend_from_slice(&c.part.to_le_bytes());
        out.extend_from_slice(&c.sample.to_le_bytes());
        out.extend_from_slice(&c.e.to_le_bytes());
        out.push(c.refined);
        out.extend_from_slice(&c.penetration.to_le_bytes());
        out.extend_from_slice(&c.contact.to_le_bytes());
        c.grasp.iter().for_each(|v| out.extend_from_slice(&v.to_le_bytes()));
    }
    r.best_joints.iter().flatten().for_each(|v| out.extend_from_slice(&v.to_le_bytes()));
    r.best_vertices.iter().flatten().for_each(|v| out.extend_from_slice(&v.to_le_bytes()));
    out.extend_from_slice(format!("{:?}", r.parts).as_bytes());
    out
}

fn run(eng: &mut Engine, req: &OwnedRequest) -> Response {
    let mut resp = eng.response();
    req.with(|r| eng.infer(r, &mut resp)).unwrap();
    resp
}

fn threads_and_repeats(config: &str, refine: RefineOptions) {
    threads_and_repeats_with(config, refine, SamplerOptions::PAPER);
}

fn threads_and_repeats_with(config: &str, refine: RefineOptions, sampler: SamplerOptions) {
    let req = OwnedRequest { refine, sampler, ..OwnedRequest::from_fixture(config) };
    let mut one = engine(config, 1);
    let mut two = engine(config, 2);
    let mut three = engine(config, 3);
    let a = bytes(&run(&mut one, &req));
    assert_eq!(a, bytes(&run(&mut two, &req)), "{config}: 1 vs 2 threads");
    assert_eq!(a, bytes(&run(&mut three, &req)), "{config}: 1 vs 3 threads");
    assert_eq!(a, bytes(&run(&mut two, &req)), "{config}: repeated run");
}

#[test]
fn tiny_threads_and_repeats() {
    threads_and_repeats("tiny", RefineOptions::OFF);
}

#[test]
fn paper_threads_and_repeats() {
    threads_and_repeats("paper", RefineOptions::OFF);
}

/// The refinement stage (docs/ENGINE.md, "Refinement") splits whole candidates over the
/// threads: its results do not depend on the thread count either, with the default options and
/// with every candidate refined under the penetration-aware score.
#[test]
fn refined_threads_and_repeats() {
    for config in ["tiny", "paper"] {
        threads_and_repeats(config, RefineOptions::DEFAULT);
        let all = RefineOptions { iters: 4, top: 0, ..RefineOptions::DEFAULT };
        threads_and_repeats(config, all);
    }
}

/// Few-step samplers (docs/MODEL.md, "Samplers"), deterministic and stochastic, are
/// bit-reproducible across thread counts too, with and without refinement.
#[test]
fn few_step_threads_and_repeats() {
    use partdex::engine::SamplerKind;
    for config in ["tiny", "paper"] {
        for sampler in [
            SamplerOptions { kind: SamplerKind::Ddim, steps: 10, eta: 0.0 },
            SamplerOptions { kind: SamplerKind::Ddim, steps: 5, eta: 0.5 },
            SamplerOptions { kind: SamplerKind::Ddpm, steps: 20, eta: 0.0 },
        ] {
            threads_and_repeats_with(config, RefineOptions::OFF, sampler);
        }
        let ddim = SamplerOptions { kind: SamplerKind::Ddim, steps: 10, eta: 0.0 };
        threads_and_repeats_with(config, RefineOptions::DEFAULT, ddim);
    }
}

#[test]
fn candidate_alone_equals_candidate_in_batch() {
    let full = OwnedRequest::from_fixture("tiny");
    let mut eng = engine("tiny", 2);
    let batch = run(&mut eng, &full);
    assert!(batch.candidates.len() >= 6);
    // the same object with only part 1's mask bit kept and one sample: a batch of one
    let mut alone = OwnedRequest::from_fixture("tiny");
    alone.mask.iter_mut().for_each(|m| *m &= 0b10);
    alone.samples = 1;
    let single = run(&mut eng, &alone);
    assert_eq!(single.candidates.len(), 1);
    let inside = batch.candidates.iter().find(|c| c.part == 1 && c.sample == 0).unwrap();
    let c = &single.candidates[0];
    assert_eq!((c.part, c.sample), (1, 0));
    assert!(
        c.grasp.iter().zip(&inside.grasp).all(|(a, b)| a.to_bits() == b.to_bits()),
        "grasp bits differ"
    );
    assert_eq!(c.e.to_bits(), inside.e.to_bits());
    // and a different seed changes the answer
    let mut other = OwnedRequest::from_fixture("tiny");
    other.seed += 1;
    assert_ne!(bytes(&run(&mut eng, &other)), bytes(&batch));
}

#[test]
fn answers_do_not_depend_on_earlier_requests() {
    let mut fresh = engine("tiny", 2);
    let mut used = engine("tiny", 2);
    let mut req = OwnedRequest::from_fixture("tiny");
    req.samples = 1;
    for s in [1100u64, 3, 1101, 2000] {
        req.seed = s;
        let _ = run(&mut used, &req);
    }
    for s in [1100u64, 5] {
        req.seed = s;
        let a = bytes(&run(&mut fresh, &req));
        let b = bytes(&run(&mut used, &req));
        assert_eq!(a, b, "seed {s}: history-dependent answer");
    }
}

/// Shapes the fused denoiser phases do not cover — a head of 5 or 8 channels (not a whole
/// 16-column panel), a feed-forward width of 20 — take the two-phase paths, which must give the
/// same bits for every thread count and for a candidate alone or in a batch.
#[test]
fn denoiser_shapes_outside_the_fused_phases_stay_deterministic() {
    use partdex::config::ModelConfig;
    use partdex::model::{Model, WeightStorage};
    use partdex::par::{Pool, Serial};
    use partdex::ModelWeights;
    let isa = partdex_kernels::cpu::detect();
    // (heads, dim_head): 2 × 5 → inner 10, ff 20 (both phases fall back); 2 × 8 → inner 16,
    // ff 32 (attention falls back, GEGLU stays fused)
    for (heads, dim_head) in [(2usize, 5usize), (2, 8)] {
        let cfg = ModelConfig { heads, dim_head, ..ModelConfig::tiny() };
        let w = ModelWeights::synthesize(&cfg, 3, "odd-shapes").unwrap();
        let m = Model::new(&w, WeightStorage::F32, isa).unwrap();
        let (parts, tokens, b) = (3, 20, 5);
        let mut kv = m.eps_model.kv_cache(parts, m.max_context());
        let mut scratch = vec![0f32; m.eps_model.kv_scratch_len(m.max_context())];
        for slot in 0..parts {
            let ctx: Vec<f32> = (0..tokens * cfg.context_dim)
                .map(|i| ((i * 7 + slot * 13) as f32 * 0.011).sin())
                .collect();
            m.eps_model.fill_kv(isa, &ctx, tokens, slot, &mut kv, &mut scratch);
        }
        let d_x = m.d_x();
        let x: Vec<f32> = (0..b * d_x).map(|i| (i as f32 * 0.37).cos()).collect();
        let slots = [0usize, 1, 2, 1, 0];
        let run = |par: &dyn partdex::par::Parallel, rows: usize, first: usize| {
            let mut ws = m.eps_model.workspace(b, m.max_context(), 3);
            let mut eps = vec![0f32; rows * d_x];
            let xs = &x[first * d_x..(first + rows) * d_x];
            let sl = &slots[first..first + rows];
            m.eps_model.forward(isa, par, xs, rows, 7, sl, &kv, &mut ws, &mut eps);
            eps
        };
        let serial = run(&Serial, b, 0);
        assert!(serial.iter().all(|v| v.is_finite()), "{heads}x{dim_head}");
        for threads in [2, 3] {
            let pool = Pool::new(threads, std::time::Duration::from_micros(100)).unwrap();
            assert_eq!(run(&pool, b, 0), serial, "{heads}x{dim_head}, {threads} threads");
        }
        // candidate 3 alone equals candidate 3 in the batch
        assert_eq!(run(&Serial, 1, 3), serial[3 * d_x..4 * d_x].to_vec(), "{heads}x{dim_head}");
    }
}
