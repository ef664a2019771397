//! Property test of IPC request decoding: arbitrary `GraspRequest` contents (counts, strings,
//! points, masks, parameters, refinement and sampler options — valid ones mutated field by field, and
//! wholly random ones) go
//! through `convert::with_request` and the engine exactly as the daemon does. Nothing may panic;
//! every request is either refused with a status and a non-empty error text, or answered, and
//! an answered one borrowed exactly what the counts say and the refinement options the request's
//! fields say (a bad option is refused `BadParameter` before the engine).

mod common;

use partdex::engine::Engine;
use partdex::ipc::convert;
use partdex::ipc::types::{GraspRequest, GraspResponse, Status, MAX_PARTS, MAX_POINTS};
use partdex::ipc::Client;
use proptest::prelude::*;

use common::zeroed;

fn valid(req: &common::model::OwnedRequest) -> Box<GraspRequest> {
    let mut r = zeroed::<GraspRequest>();
    r.schema_version = partdex::ipc::types::SCHEMA_VERSION;
    assert!(Client::fill_cloud(&mut r, "mug", "use", &req.labels, &req.points, &req.mask));
    r.seed = 1;
    r.samples_per_part = 1;
    r
}

#[derive(Debug, Clone)]
enum Edit {
    Schema(u32),
    NPoints(u32),
    NParts(u32),
    Samples(u32),
    Lambda(f32),
    MinPoints(u32),
    Refine { mode: u8, score: u8, iters: u16, top: u16, part: u8 },
    Sampler { code: u8, steps: u16, eta: f32 },
    Byte { field: u8, index: usize, value: u8 },
    Point { index: usize, axis: usize, value: f32 },
    Mask { index: usize, value: u16 },
}

fn edit() -> impl Strategy<Value = Edit> {
    let f32s = prop_oneof![
        any::<f32>(),
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(0.0f32),
        -20.0f32..20.0,
        Just(1e30f32)
    ];
    prop_oneof![
        any::<u32>().prop_map(Edit::Schema),
        prop_oneof![any::<u32>(), 0u32..9000].prop_map(Edit::NPoints),
        prop_oneof![any::<u32>(), 0u32..20].prop_map(Edit::NParts),
        prop_oneof![any::<u32>(), 0u32..12].prop_map(Edit::Samples),
        f32s.clone().prop_map(Edit::Lambda),
        any::<u32>().prop_map(Edit::MinPoints),
        (
            prop_oneof![0u8..4, any::<u8>()],
            prop_oneof![0u8..3, any::<u8>()],
            prop_oneof![0u16..3, 60u16..70, any::<u16>()],
            prop_oneof![0u16..3, any::<u16>()],
            prop_oneof![0u8..3, any::<u8>()],
        )
            .prop_map(|(mode, score, iters, top, part)| Edit::Refine {
                mode,
                score,
                iters,
                top,
                part,
            }),
        (
            prop_oneof![0u8..2, any::<u8>()],
            prop_oneof![0u16..12, 99u16..102, any::<u16>()],
            prop_oneof![Just(0.0f32), 0.0f32..1.0, f32s.clone()],
        )
            .prop_map(|(code, steps, eta)| Edit::Sampler { code, steps, eta }),
        (0u8..18, 0usize..32, any::<u8>()).prop_map(|(field, index, value)| Edit::Byte {
            field,
            index,
            value
        }),
        (0usize..MAX_POINTS, 0usize..3, f32s).prop_map(|(index, axis, value)| Edit::Point {
            index,
            axis,
            value
        }),
        (0usize..MAX_POINTS, any::<u16>()).prop_map(|(index, value)| Edit::Mask { index, value }),
    ]
}

fn apply(r: &mut GraspRequest, e: &Edit) {
    match *e {
        Edit::Schema(v) => r.schema_version = v,
        Edit::NPoints(v) => r.n_points = v,
        Edit::NParts(v) => r.n_parts = v,
        Edit::Samples(v) => r.samples_per_part = v,
        Edit::Lambda(v) => r.lambda = v,
        Edit::MinPoints(v) => r.min_part_points = v,
        Edit::Refine { mode, score, iters, top, part } => {
            (r.refine, r.score, r.refine_iters, r.refine_top) = (mode, score, iters, top);
            r.part_rule = part;
        }
        Edit::Sampler { code, steps, eta } => (r.sampler, r.steps, r.eta) = (code, steps, eta),
        Edit::Byte { field, index, value } => match field {
            0 => r.category[index] = value,
            1 => r.task[index] = value,
            n => r.part_labels[(n as usize - 2) % MAX_PARTS][index] = value,
        },
        Edit::Point { index, axis, value } => r.points[index][axis] = value,
        Edit::Mask { index, value } => r.part_mask[index] = value,
    }
}

/// Decode and answer `r` as the daemon does; check the outcome's consistency.
fn answer(engine: &mut Engine, r: &GraspRequest) {
    let mut resp = engine.response();
    let mut out = zeroed::<GraspResponse>();
    convert::begin(&mut out, r.client_id, r.request_id, "fuzz");
    let decoded = convert::with_request(r, |q| {
        assert_eq!(q.points.len(), r.n_points as usize);
        assert_eq!(q.part_mask.len(), r.n_points as usize);
        assert_eq!(q.part_labels.len(), r.n_parts as usize);
        assert!(q.points.len() <= MAX_POINTS && q.part_labels.len() <= MAX_PARTS);
        assert_eq!(Ok(q.refine), convert::refine_options(r));
        (q.refine, engine.infer(q, &mut resp))
    });
    match decoded {
        Ok((refine, Ok(()))) => {
            convert::succeed(&mut out, &refine, &resp);
            assert_eq!(Status::from_code(out.status), Status::Ok);
            assert!(out.n_candidates >= 1);
            assert!(out.best_grasp.iter().all(|x| x.is_finite()));
            assert_eq!(out.refine_in_force(), Some(refine));
            let n = out.n_candidates as usize;
            assert!(out.candidates[..n].iter().all(|c| c.refined as usize <= refine.iters));
            // the sampler that ran: the request's, steps resolved within the model's T
            assert_eq!(out.sampler, r.sampler);
            assert!(out.steps >= 1 && out.steps <= 100 && (r.steps == 0 || out.steps == r.steps));
        }
        Ok((_, Err(e))) => {
            convert::fail(&mut out, &e, &resp);
            assert_ne!(Status::from_code(out.status), Status::Ok);
        }
        Err(refusal) => {
            convert::refuse(&mut out, &refusal);
            assert_ne!(Status::from_code(out.status), Status::Ok);
            if let Err(bad) = convert::refine_options(r) {
                // a bad option is refused as such (unless an earlier field already was)
                assert!(refusal == bad || refusal.status != Status::BadParameter, "{refusal}");
                assert_eq!(bad.status, Status::BadParameter);
            }
        }
    }
    if out.status != Status::Ok.code() {
        let text =
            partdex::ipc::types::read_str(&out.error).expect("error text is NUL-terminated UTF-8");
        assert!(!text.is_empty());
    }
    assert_eq!((out.client_id, out.request_id), (r.client_id, r.request_id));
}

thread_local! {
    static ENGINE: std::cell::RefCell<Engine> = std::cell::RefCell::new(common::model::engine("tiny", 1));
    static TINY: common::model::OwnedRequest = common::model::OwnedRequest::from_fixture("tiny");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1500, ..ProptestConfig::default() })]

    #[test]
    fn mutated_valid_requests_are_refused_or_answered(edits in prop::collection::vec(edit(), 1..6)) {
        let mut r = TINY.with(valid);
        for e in &edits {
            apply(&mut r, e);
        }
        ENGINE.with(|eng| answer(&mut eng.borrow_mut(), &r));
    }

    #[test]
    fn random_headers_are_refused_or_answered(
        schema in prop_oneof![Just(partdex::ipc::types::SCHEMA_VERSION), any::<u32>()],
        n_points in any::<u32>(),
        n_parts in any::<u32>(),
        samples in any::<u32>(),
        lambda in any::<f32>(),
        min_points in any::<u32>(),
        refine in any::<(u8, u8, u16, u16)>(),
        part_rule in any::<u8>(),
        labels in prop::collection::vec(any::<u8>(), 32 * 18),
    ) {
        let mut r = zeroed::<GraspRequest>();
        r.schema_version = schema;
        r.n_points = n_points;
        r.n_parts = n_parts;
        r.samples_per_part = samples;
        r.lambda = lambda;
        r.min_part_points = min_points;
        (r.refine, r.score, r.refine_iters, r.refine_top) = refine;
        r.part_rule = part_rule;
        r.category.copy_from_slice(&labels[..32]);
        r.task.copy_from_slice(&labels[32..64]);
        for (i, l) in r.part_labels.iter_mut().enumerate() {
            l.copy_from_slice(&labels[64 + 32 * i..96 + 32 * i]);
        }
        ENGINE.with(|eng| answer(&mut eng.borrow_mut(), &r));
    }
}
