//! `share_encoders`: one encoder for the object and the parts, which then runs with the part
//! radii (docs/MODEL.md, "Point encoders"), as the reference does. A model that shares is
//! checked against a model with two encoders holding the same weights: every output of a
//! request must be bit-identical.

mod common;

use std::sync::Arc;

use common::model::OwnedRequest;
use partdex::bank::Bank;
use partdex::engine::{Capacities, Engine, Response};
use partdex::hand::lbs::HandLbs;
use partdex::hand::HandModel;
use partdex::model::{Model, WeightStorage};
use partdex::ModelWeights;

/// The tiny configuration with `share_encoders` on, and the same weights as a two-encoder
/// model whose part encoder is a copy of the object encoder.
fn twins() -> (ModelWeights, ModelWeights) {
    let separate_cfg = partdex::config::ModelConfig::tiny();
    assert_ne!(separate_cfg.sa_radius, separate_cfg.sa_radius_part, "the radii must differ");
    let shared_cfg = partdex::config::ModelConfig { share_encoders: true, ..separate_cfg.clone() };
    let shared = ModelWeights::synthesize(&shared_cfg, 7, "shared").unwrap();
    let mut separate = ModelWeights::synthesize(&separate_cfg, 7, "separate").unwrap();
    let names: Vec<String> = separate.iter().map(|(n, _)| n.to_string()).collect();
    for name in names {
        let source = name.replacen("part_encoder.", "obj_encoder.", 1);
        let data = shared.get(&source).unwrap().data.clone();
        separate.tensor_mut_unchecked(&name).unwrap().data = data;
    }
    assert!(shared.get("part_encoder.sa.0.mlp.0.conv.weight").is_none());
    (shared, separate)
}

fn run(w: &ModelWeights, req: &OwnedRequest) -> Response {
    let model =
        Arc::new(Model::new(w, WeightStorage::F32, partdex_kernels::cpu::detect()).unwrap());
    let bank = Arc::new(Bank::load(&common::fixture("tiny-bank.safetensors")).unwrap());
    let hand = HandModel::load(&common::fixture("hand-test.safetensors")).unwrap();
    let caps = Capacities { threads: 2, ..Default::default() };
    let mut engine = Engine::new(model, bank, Arc::new(HandLbs::new(hand)), caps).unwrap();
    let mut resp = engine.response();
    req.with(|r| engine.infer(r, &mut resp)).unwrap();
    resp
}

#[test]
fn a_shared_encoder_runs_on_parts_with_the_part_radii() {
    let (shared, separate) = twins();
    let m = Model::new(&shared, WeightStorage::F32, partdex_kernels::cpu::detect()).unwrap();
    assert!(m.part_encoder.is_none());
    let req = OwnedRequest::from_fixture("tiny");
    let points = &req.points[..m.config.n_points];
    let mut ws = m.encoder_workspace();
    let as_part = m.encode_part(points, &mut ws).to_vec();
    m.obj_encoder.encode(m.isa, points, &m.config.sa_radius_part, &mut ws);
    assert_eq!(as_part, ws.tokens(), "parts are encoded with sa_radius_part");
    m.obj_encoder.encode(m.isa, points, &m.config.sa_radius, &mut ws);
    assert_ne!(as_part, ws.tokens(), "the object radii give other tokens (the test can fail)");

    let (a, b) = (run(&shared, &req), run(&separate, &req));
    assert_eq!(a.candidates.len(), b.candidates.len());
    for (x, y) in a.candidates.iter().zip(&b.candidates) {
        assert_eq!((x.part, x.sample), (y.part, y.sample));
        assert_eq!(x.e.to_bits(), y.e.to_bits());
        assert!(x.grasp.iter().zip(&y.grasp).all(|(p, q)| p.to_bits() == q.to_bits()));
    }
    assert_eq!(a.best, b.best);
    assert_eq!(a.best_vertices, b.best_vertices);
}
