//! Loading the fixture models and requests for parity tests.
#![allow(dead_code)]

use partdex::bank::Bank;
use partdex::config::ModelConfig;
use partdex::model::{Model, WeightStorage};
use partdex::st::StFile;
use partdex::{LoadOptions, ModelWeights};

/// The fixture model of `config` (tiny: the committed file; paper: re-synthesised).
pub fn weights(config: &str) -> ModelWeights {
    match config {
        "tiny" => ModelWeights::load(&super::fixture("tiny-f32.safetensors"), LoadOptions::default()).unwrap(),
        _ => {
            let text = std::fs::read_to_string(super::fixture(&format!("{config}-weights.json"))).unwrap();
            let seed = serde_json::from_str::<serde_json::Value>(&text).unwrap()["seed"].as_u64().unwrap();
            ModelWeights::synthesize(&ModelConfig::named(config).unwrap(), seed, config).unwrap()
        }
    }
}

/// Model for `config` with the detected kernel variant.
pub fn model(config: &str) -> Model {
    Model::new(&weights(config), WeightStorage::F32, partdex_kernels::cpu::detect()).unwrap()
}

/// The fixture request file, its `request` metadata and the fixture bank.
pub fn request(config: &str) -> (StFile, serde_json::Value, Bank) {
    let f = StFile::open(&super::fixture(&format!("{config}-request.safetensors"))).unwrap();
    let req: serde_json::Value = serde_json::from_str(&f.metadata["request"]).unwrap();
    let bank = Bank::load(&super::fixture(&format!("{config}-bank.safetensors"))).unwrap();
    (f, req, bank)
}

/// Points of the request as `[x, y, z]`.
pub fn points(f: &StFile) -> Vec<[f32; 3]> {
    f.f32("input.points", None).unwrap().chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

/// Max |a − b| and max |b| over two equal-length slices.
pub fn max_err(a: &[f32], b: &[f32]) -> (f32, f32) {
    assert_eq!(a.len(), b.len(), "length mismatch");
    let e = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0f32, f32::max);
    let m = b.iter().map(|y| y.abs()).fold(0f32, f32::max);
    (e, m)
}
