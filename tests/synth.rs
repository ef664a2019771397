//! The Rust weight synthesiser equals the Python reference's bit for bit (per-tensor sha256
//! manifests written by tools/make_fixtures.py), and the committed tiny model file holds exactly
//! the synthesised values.

mod common;

use partdex::config::ModelConfig;
use partdex::{LoadOptions, ModelWeights};

fn check_manifest(config: &str) {
    let text = std::fs::read_to_string(common::fixture(&format!("{config}-weights.json"))).unwrap();
    let manifest: serde_json::Value = serde_json::from_str(&text).unwrap();
    let seed = manifest["seed"].as_u64().unwrap();
    let cfg = ModelConfig::named(config).unwrap();
    let w = ModelWeights::synthesize(&cfg, seed, config).unwrap();
    let tensors = manifest["tensors"].as_object().unwrap();
    assert_eq!(tensors.len(), w.len(), "tensor count of {config}");
    let specs = cfg.tensor_specs();
    assert_eq!(specs.len(), tensors.len());
    for spec in &specs {
        let entry = &tensors[&spec.name];
        let shape: Vec<usize> = entry["shape"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as usize)
            .collect();
        assert_eq!(shape, spec.shape, "shape of {}", spec.name);
        let t = w.get(&spec.name).unwrap();
        assert_eq!(
            common::sha256_f32(&t.data),
            entry["sha256"].as_str().unwrap(),
            "bits of {}",
            spec.name
        );
    }
}

#[test]
fn paper_weights_equal_reference_bit_for_bit() {
    check_manifest("paper");
}

#[test]
fn tiny_weights_equal_reference_bit_for_bit() {
    check_manifest("tiny");
}

#[test]
fn committed_tiny_file_equals_synthesis() {
    let cfg = ModelConfig::tiny();
    let synth = ModelWeights::synthesize(&cfg, 1, "tiny").unwrap();
    let f32w = ModelWeights::load(&common::fixture("tiny-f32.safetensors"), LoadOptions::default())
        .unwrap();
    assert_eq!(f32w.config, cfg);
    for (name, t) in synth.iter() {
        let l = f32w.get(name).unwrap();
        assert!(t.data.iter().zip(&l.data).all(|(a, b)| a.to_bits() == b.to_bits()), "{name}");
    }
    // f16/bf16 files hold the synthesised values rounded to that precision (statistics stay f32)
    for (file, tol) in [("tiny-f16.safetensors", 1e-3f32), ("tiny-bf16.safetensors", 8e-3)] {
        let w = ModelWeights::load(&common::fixture(file), LoadOptions::default()).unwrap();
        for (name, t) in synth.iter() {
            let l = w.get(name).unwrap();
            for (a, b) in t.data.iter().zip(&l.data) {
                assert!((a - b).abs() <= tol * a.abs().max(1e-2), "{file} {name}: {a} vs {b}");
            }
        }
        assert_eq!(w.get("normalizer.scale").unwrap().stored.name(), "f32");
        assert_ne!(w.get("cond_proj.weight").unwrap().stored.name(), "f32");
    }
}

#[test]
fn rust_presets_equal_python_registry() {
    let text = std::fs::read_to_string(common::fixture("configs.json")).unwrap();
    let all: serde_json::Value = serde_json::from_str(&text).unwrap();
    for name in ["paper", "paper-minilm", "tiny", "compact"] {
        let py: ModelConfig = serde_json::from_value(all[name].clone()).unwrap();
        assert_eq!(py, ModelConfig::named(name).unwrap(), "{name}");
    }
}
