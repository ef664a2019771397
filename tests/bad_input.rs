//! Every docs/INPUTS.md case the engine can see gets its typed error, and the engine keeps serving
//! (the next valid request gives the same answer as a fresh engine). File-level refusals are in
//! tests/weights.rs, tests/bank.rs, tests/hand.rs and tests/ply.rs; one is repeated here.

mod common;

use common::model::{engine, OwnedRequest};
use partdex::engine::{InferError, LabelField, PartStatus, Request};

fn expect<'a>(
    req: &'a OwnedRequest,
    edit: impl FnOnce(&mut Request<'a>),
    check: impl FnOnce(&InferError) -> bool,
) {
    let mut eng = engine("tiny", 2);
    let mut resp = eng.response();
    let baseline = {
        let mut r = eng.response();
        req.with(|q| eng.infer(q, &mut r)).unwrap();
        r.candidates.clone()
    };
    let mut q = req.request();
    edit(&mut q);
    let err = eng.infer(&q, &mut resp).unwrap_err();
    assert!(check(&err), "unexpected error: {err}");
    assert!(!err.to_string().is_empty());
    // nothing is lost: the engine answers the next request exactly as before
    req.with(|q| eng.infer(q, &mut resp)).unwrap();
    assert_eq!(resp.candidates, baseline);
}

#[test]
fn bad_points() {
    let mut req = OwnedRequest::from_fixture("tiny");
    req.points[5][1] = f32::NAN;
    let r2 = {
        let mut r = OwnedRequest::from_fixture("tiny");
        r.points[7][2] = f32::INFINITY;
        r
    };
    let fine = OwnedRequest::from_fixture("tiny");
    let mut eng = engine("tiny", 1);
    let mut resp = eng.response();
    assert_eq!(req.with(|q| eng.infer(q, &mut resp)), Err(InferError::NonFinitePoint { index: 5 }));
    assert_eq!(r2.with(|q| eng.infer(q, &mut resp)), Err(InferError::NonFinitePoint { index: 7 }));
    expect(&fine, |q| q.points = &[], |e| *e == InferError::NoPoints);
    let far = {
        let mut r = OwnedRequest::from_fixture("tiny");
        r.points[3][0] = 12.0;
        r
    };
    assert!(matches!(
        far.with(|q| eng.infer(q, &mut resp)),
        Err(InferError::CoordinateOutOfRange { index: 3, .. })
    ));
    let many: Vec<[f32; 3]> = vec![[0.0; 3]; 9000];
    let many_mask = vec![1u16; 9000];
    expect(
        &fine,
        |q| {
            q.points = &many;
            q.part_mask = &many_mask;
        },
        |e| matches!(e, InferError::TooManyPoints { count: 9000, max: 8192 }),
    );
    expect(
        &fine,
        |q| q.part_mask = &q.part_mask[..10],
        |e| matches!(e, InferError::MaskLength { .. }),
    );
}

#[test]
fn bad_parts_and_samples() {
    let fine = OwnedRequest::from_fixture("tiny");
    let mut beyond = OwnedRequest::from_fixture("tiny");
    beyond.mask[11] |= 1 << 6;
    let mut eng = engine("tiny", 1);
    let mut resp = eng.response();
    assert_eq!(
        beyond.with(|q| eng.infer(q, &mut resp)),
        Err(InferError::MaskBeyondParts { index: 11, mask: beyond.mask[11], parts: 4 })
    );
    let seventeen: Vec<&str> = vec!["body"; 17];
    expect(
        &fine,
        |q| q.part_labels = &seventeen,
        |e| matches!(e, InferError::TooManyParts { count: 17, max: 16 }),
    );
    expect(&fine, |q| q.part_labels = &[], |e| *e == InferError::NoParts);
    expect(
        &fine,
        |q| q.samples_per_part = 0,
        |e| matches!(e, InferError::BadSamples { count: 0, .. }),
    );
    expect(
        &fine,
        |q| q.samples_per_part = 9,
        |e| matches!(e, InferError::BadSamples { count: 9, max: 8 }),
    );
    expect(&fine, |q| q.min_part_points = 0, |e| *e == InferError::BadMinPartPoints);
    expect(
        &fine,
        |q| q.min_part_points = 100_000,
        |e| matches!(e, InferError::NoUsablePart { min: 100_000 }),
    );
    // candidates: 3 usable parts × 8 samples = 24 ≤ 64 fine; with a smaller engine it is refused
    let m = std::sync::Arc::new(common::model::model("tiny"));
    let bank = std::sync::Arc::new(
        partdex::bank::Bank::load(&common::fixture("tiny-bank.safetensors")).unwrap(),
    );
    let hand = std::sync::Arc::new(partdex::hand::lbs::HandLbs::new(
        partdex::hand::HandModel::load(&common::fixture("hand-test.safetensors")).unwrap(),
    ));
    let caps = partdex::engine::Capacities { max_candidates: 4, ..Default::default() };
    let mut small = partdex::engine::Engine::new(m, bank, hand, caps).unwrap();
    let mut r = small.response();
    assert_eq!(
        fine.with(|q| small.infer(q, &mut r)),
        Err(InferError::TooManyCandidates { parts: 3, samples: 2, max: 4 })
    );
}

#[test]
fn bad_lambda_and_labels() {
    let fine = OwnedRequest::from_fixture("tiny");
    for bad in [0.0, -0.01, f32::NAN, f32::INFINITY, 2.0] {
        expect(&fine, |q| q.lambda = bad, |e| matches!(e, InferError::BadLambda { .. }));
    }
    expect(
        &fine,
        |q| q.category = "zeppelin",
        |e| matches!(e, InferError::UnknownCategory(c) if c == "zeppelin"),
    );
    expect(
        &fine,
        |q| q.task = "juggle",
        |e| matches!(e, InferError::UnknownTask { task, .. } if task == "juggle"),
    );
    expect(
        &fine,
        |q| q.category = "",
        |e| *e == InferError::BadLabel { field: LabelField::Category },
    );
    let long = "x".repeat(64);
    let long_ref: &str = &long;
    expect(
        &fine,
        |q| q.task = long_ref,
        |e| *e == InferError::BadLabel { field: LabelField::Task },
    );
    let labels = ["body", "", "rim", "logo"];
    expect(
        &fine,
        |q| q.part_labels = &labels,
        |e| *e == InferError::BadLabel { field: LabelField::Part(1) },
    );
    // unknown part labels are reported per part, not fatal while another part is usable
    let mut eng = engine("tiny", 1);
    let mut resp = eng.response();
    let labels = ["body", "spout", "rim", "logo"];
    fine.with(|q| eng.infer(&Request { part_labels: &labels, ..*q }, &mut resp)).unwrap();
    assert_eq!(resp.parts[1], PartStatus::UnknownLabel);
    assert!(matches!(resp.parts[3], PartStatus::TooFewPoints { points } if points < 64));
    assert!(resp.candidates.iter().all(|c| c.part != 1));
    let none = ["spout", "lid", "foot", "logo"];
    assert_eq!(
        fine.with(|q| eng.infer(&Request { part_labels: &none, ..*q }, &mut resp)),
        Err(InferError::NoUsablePart { min: 64 })
    );
}

#[test]
fn bad_sampler_options() {
    use partdex::diffusion::PlanError;
    use partdex::engine::{SamplerKind, SamplerOptions};
    let fine = OwnedRequest::from_fixture("tiny");
    let ddim = |steps, eta| SamplerOptions { kind: SamplerKind::Ddim, steps, eta };
    expect(
        &fine,
        |q| q.sampler = SamplerOptions { steps: 101, ..SamplerOptions::PAPER },
        |e| *e == InferError::BadSampler(PlanError::Steps { steps: 101, max: 100 }),
    );
    expect(
        &fine,
        |q| q.sampler = SamplerOptions { eta: 0.5, ..SamplerOptions::PAPER },
        |e| *e == InferError::BadSampler(PlanError::Eta { eta: 0.5 }),
    );
    for eta in [f32::NAN, -0.25, 1.5, f32::INFINITY] {
        expect(
            &fine,
            |q| q.sampler = ddim(10, eta),
            |e| matches!(e, InferError::BadSampler(PlanError::Eta { .. })),
        );
    }
    // the bounds themselves are accepted
    let mut eng = engine("tiny", 1);
    let mut resp = eng.response();
    for o in [ddim(1, 1.0), ddim(100, 0.0), SamplerOptions { steps: 1, ..SamplerOptions::PAPER }] {
        fine.with(|q| eng.infer(&Request { sampler: o, ..*q }, &mut resp)).unwrap();
        assert_eq!(resp.sampler.steps, o.steps);
    }
}

#[test]
fn non_finite_denoiser_output_is_a_status_not_a_grasp() {
    use common::Parts;
    let mut parts = Parts::read(&common::fixture("tiny-f32.safetensors"));
    let i = parts.find("normalizer.scale");
    for c in parts.tensors[i].3.chunks_exact_mut(4) {
        c.copy_from_slice(&3e38f32.to_le_bytes()); // finite, so the loader accepts it
    }
    let path = common::scratch_dir("nonfinite").join("model.safetensors");
    parts.write(&path);
    // the loader refuses such a scale (docs/FORMATS.md); the engine's own check is tested on
    // weights edited in memory
    assert!(partdex::ModelWeights::load(&path, partdex::LoadOptions::default()).is_err());
    let mut w = common::model::weights("tiny");
    let scale = w.tensor_mut_unchecked("normalizer.scale").unwrap();
    scale.data.iter_mut().for_each(|v| *v = 3e38);
    let m = std::sync::Arc::new(
        partdex::model::Model::new(
            &w,
            partdex::model::WeightStorage::F32,
            partdex_kernels::cpu::detect(),
        )
        .unwrap(),
    );
    let bank = std::sync::Arc::new(
        partdex::bank::Bank::load(&common::fixture("tiny-bank.safetensors")).unwrap(),
    );
    let hand = std::sync::Arc::new(partdex::hand::lbs::HandLbs::new(
        partdex::hand::HandModel::load(&common::fixture("hand-test.safetensors")).unwrap(),
    ));
    let mut eng = partdex::engine::Engine::new(m, bank, hand, Default::default()).unwrap();
    let mut resp = eng.response();
    let req = OwnedRequest::from_fixture("tiny");
    assert!(matches!(
        req.with(|q| eng.infer(q, &mut resp)),
        Err(InferError::NonFiniteOutput { part: 0, sample: 0 })
    ));
    assert!(resp.candidates.is_empty());
}

#[test]
fn mismatched_weights_file_is_refused_naming_the_tensor() {
    use common::Parts;
    let mut parts = Parts::read(&common::fixture("tiny-f32.safetensors"));
    let i = parts.find("eps_model.layers.3.proj_out.weight");
    parts.tensors[i].2 = vec![64, 128, 1];
    let path = common::scratch_dir("mismatch").join("model.safetensors");
    parts.write(&path);
    let e = partdex::ModelWeights::load(&path, partdex::LoadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("eps_model.layers.3.proj_out.weight"), "{e}");
    // and a bank of the wrong width is refused when the engine is built
    let m = std::sync::Arc::new(common::model::model("tiny"));
    let bank = std::sync::Arc::new(
        partdex::bank::Bank::load(&common::fixture("paper-bank.safetensors")).unwrap(),
    );
    let hand = std::sync::Arc::new(partdex::hand::lbs::HandLbs::new(
        partdex::hand::HandModel::load(&common::fixture("hand-test.safetensors")).unwrap(),
    ));
    let e = partdex::engine::Engine::new(m, bank, hand, Default::default()).unwrap_err();
    assert!(e.to_string().contains("text_dim 768"), "{e}");
}

#[test]
fn non_finite_hand_is_a_status_not_a_grasp() {
    // finite but absurd shape blend shapes: finite grasps, overflowing vertices
    use common::Parts;
    let mut parts = Parts::read(&common::fixture("hand-test.safetensors"));
    let i = parts.find("shapedirs");
    for c in parts.tensors[i].3.chunks_exact_mut(4) {
        c.copy_from_slice(&3.0e38f32.to_le_bytes());
    }
    let path = common::scratch_dir("nonfinite-hand").join("hand.safetensors");
    parts.write(&path);
    // the loader refuses such blend shapes (docs/FORMATS.md); the engine's own check is tested
    // on a hand edited in memory
    assert!(partdex::hand::HandModel::load(&path).is_err());
    let mut hand =
        partdex::hand::HandModel::load(&common::fixture("hand-test.safetensors")).unwrap();
    hand.shapedirs.iter_mut().for_each(|v| *v = 3.0e38);
    let m = std::sync::Arc::new(common::model::model("tiny"));
    let bank = std::sync::Arc::new(
        partdex::bank::Bank::load(&common::fixture("tiny-bank.safetensors")).unwrap(),
    );
    let mut eng = partdex::engine::Engine::new(
        m,
        bank,
        std::sync::Arc::new(partdex::hand::lbs::HandLbs::new(hand)),
        Default::default(),
    )
    .unwrap();
    let mut resp = eng.response();
    let req = OwnedRequest::from_fixture("tiny");
    assert!(matches!(
        req.with(|q| eng.infer(q, &mut resp)),
        Err(InferError::NonFiniteOutput { .. })
    ));
    assert!(resp.best_vertices.iter().flatten().all(|v| v.is_finite()));
}

fn panic_in_every_job(_seed: u64, job: usize) {
    panic!("injected fault in encoder job {job}");
}

#[test]
fn a_panicking_pool_job_reaches_the_caller_and_the_engine_serves_on_unchanged() {
    let r = OwnedRequest::from_fixture("tiny");
    let mut fresh = engine("tiny", 2);
    let mut want = fresh.response();
    r.with(|q| fresh.infer(q, &mut want)).unwrap();

    let mut e = engine("tiny", 2);
    let mut resp = e.response();
    e.inject_job_fault(Some(panic_in_every_job));
    let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        r.with(|q| e.infer(q, &mut resp))
    }));
    assert!(caught.is_err(), "the job's panic must reach the caller");
    e.inject_job_fault(None);
    r.with(|q| e.infer(q, &mut resp)).unwrap();
    assert_eq!(resp.best, want.best);
    for (a, b) in resp.candidates.iter().zip(&want.candidates) {
        assert_eq!(a.e.to_bits(), b.e.to_bits());
        assert!(a.grasp.iter().zip(&b.grasp).all(|(x, y)| x.to_bits() == y.to_bits()));
    }
}
