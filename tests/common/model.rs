//! Loading the fixture models and requests for parity tests.
#![allow(dead_code)]

use partdex::bank::Bank;
use partdex::config::ModelConfig;
use partdex::model::{Model, WeightStorage};
use partdex::tensor_file::TensorFile;
use partdex::{LoadOptions, ModelWeights};

/// The fixture model of `config` (tiny: the committed file; paper: re-synthesised).
pub fn weights(config: &str) -> ModelWeights {
    match config {
        "tiny" => {
            ModelWeights::load(&super::fixture("tiny-f32.safetensors"), LoadOptions::default())
                .unwrap()
        }
        _ => {
            let text =
                std::fs::read_to_string(super::fixture(&format!("{config}-weights.json"))).unwrap();
            let seed =
                serde_json::from_str::<serde_json::Value>(&text).unwrap()["seed"].as_u64().unwrap();
            ModelWeights::synthesize(&ModelConfig::named(config).unwrap(), seed, config).unwrap()
        }
    }
}

/// Model for `config` with the detected kernel instruction set.
pub fn model(config: &str) -> Model {
    Model::new(&weights(config), WeightStorage::F32, partdex_kernels::cpu::detect()).unwrap()
}

/// The fixture request file, its `request` metadata and the fixture bank.
pub fn request(config: &str) -> (TensorFile, serde_json::Value, Bank) {
    let f = TensorFile::open(&super::fixture(&format!("{config}-request.safetensors"))).unwrap();
    let req: serde_json::Value = serde_json::from_str(&f.metadata["request"]).unwrap();
    let bank = Bank::load(&super::fixture(&format!("{config}-bank.safetensors"))).unwrap();
    (f, req, bank)
}

/// Points of the request as `[x, y, z]`.
pub fn points(f: &TensorFile) -> Vec<[f32; 3]> {
    f.f32("input.points", None).unwrap().chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

/// Max |a − b| and max |b| over two equal-length slices.
pub fn max_err(a: &[f32], b: &[f32]) -> (f32, f32) {
    assert_eq!(a.len(), b.len(), "length mismatch");
    let e = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0f32, f32::max);
    let m = b.iter().map(|y| y.abs()).fold(0f32, f32::max);
    (e, m)
}

/// An engine over the fixture model, bank and test hand.
pub fn engine(config: &str, threads: usize) -> partdex::engine::Engine {
    use std::sync::Arc;
    let m = Arc::new(model(config));
    let bank =
        Arc::new(Bank::load(&super::fixture(&format!("{config}-bank.safetensors"))).unwrap());
    let hand = partdex::hand::HandModel::load(&super::fixture("hand-test.safetensors")).unwrap();
    let caps = partdex::engine::Capacities { threads, ..Default::default() };
    partdex::engine::Engine::new(m, bank, Arc::new(partdex::hand::lbs::HandLbs::new(hand)), caps)
        .unwrap()
}

/// The fixture request as owned parts: (points, mask, labels, seed, samples, lambda, min points).
pub struct OwnedRequest {
    pub points: Vec<[f32; 3]>,
    pub mask: Vec<u16>,
    pub labels: Vec<&'static str>,
    pub seed: u64,
    pub samples: usize,
    pub lambda: f32,
    pub min_part_points: usize,
    /// [`partdex::engine::RefineOptions::OFF`] (the reference pipeline) unless a test sets it.
    pub refine: partdex::engine::RefineOptions,
    pub sampler: partdex::engine::SamplerOptions,
}

impl OwnedRequest {
    pub fn from_fixture(config: &str) -> Self {
        let (f, req, _) = request(config);
        Self {
            points: points(&f),
            mask: f.int("input.part_mask", None).unwrap().iter().map(|&m| m as u16).collect(),
            // leaked (test-only) so that requests can borrow labels for any lifetime
            labels: req["part_labels"]
                .as_array()
                .unwrap()
                .iter()
                .map(|s| &*Box::leak(s.as_str().unwrap().to_string().into_boxed_str()))
                .collect(),
            seed: req["seed"].as_u64().unwrap(),
            samples: req["samples"].as_u64().unwrap() as usize,
            lambda: req["lambda"].as_f64().unwrap() as f32,
            min_part_points: req["min_part_points"].as_u64().unwrap() as usize,
            refine: partdex::engine::RefineOptions::OFF,
            sampler: partdex::engine::SamplerOptions::PAPER,
        }
    }

    pub fn request(&self) -> partdex::engine::Request<'_> {
        partdex::engine::Request {
            seed: self.seed,
            samples_per_part: self.samples,
            lambda: self.lambda,
            min_part_points: self.min_part_points,
            category: "mug",
            task: "use",
            part_labels: &self.labels,
            points: &self.points,
            part_mask: &self.mask,
            refine: self.refine,
            sampler: self.sampler,
        }
    }

    pub fn with<R>(&self, f: impl FnOnce(&partdex::engine::Request<'_>) -> R) -> R {
        f(&self.request())
    }
}
