//! `partdex-infer inspect` on real files written by tools/export.py and tools/make_fixtures.py.

mod common;

use std::process::Command;

fn inspect(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_partdex-infer"))
        .arg("inspect")
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

#[test]
fn inspect_model_prints_metadata_and_tensor_table() {
    let p = common::fixture("tiny-bf16.safetensors");
    let (ok, out, _) = inspect(&[p.to_str().unwrap()]);
    assert!(ok);
    assert!(out.contains("kind        model"));
    assert!(out.contains("validation  ok: 218 tensors"));
    assert!(out.contains("format           partdex/1"));
    assert!(out.contains("trained_on       untrained, seeded init"));
    let row =
        out.lines().find(|l| l.trim_start().starts_with("eps_model.time_embed.0.weight")).unwrap();
    assert!(row.contains("bf16") && row.contains("[256, 128]"), "{row}");
    assert!(out.contains("218 tensors"));
}

#[test]
fn inspect_json_and_other_kinds() {
    let p = common::fixture("tiny-f32.safetensors");
    let (ok, out, _) = inspect(&[p.to_str().unwrap(), "--json"]);
    assert!(ok);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["kind"], "model");
    assert_eq!(v["metadata"]["model_id"], "tiny-synth-s1");
    assert_eq!(v["tensors"].as_array().unwrap().len(), 218);

    let (ok, out, _) = inspect(&[common::fixture("hand-test.safetensors").to_str().unwrap()]);
    assert!(ok && out.contains("kind        hand") && out.contains("v_template"));
    let (ok, out, _) = inspect(&[common::fixture("tiny-bank.safetensors").to_str().unwrap()]);
    assert!(ok && out.contains("kind        bank") && out.contains("cat/mug/use/0"));
}

#[test]
fn inspect_reports_invalid_model_and_refuses_non_safetensors() {
    let mut parts = common::Parts::read(&common::fixture("tiny-f32.safetensors"));
    let i = parts.find("cond_proj.bias");
    parts.tensors.remove(i);
    let p = common::scratch_dir("inspect-invalid").join("broken.safetensors");
    parts.write(&p);
    let (ok, out, _) = inspect(&[p.to_str().unwrap()]);
    assert!(ok);
    assert!(out.contains("INVALID") && out.contains("cond_proj.bias"), "{out}");

    let q = p.with_file_name("garbage.safetensors");
    std::fs::write(&q, b"garbage").unwrap();
    let (ok, _, err) = inspect(&[q.to_str().unwrap()]);
    assert!(!ok && err.contains("not a valid safetensors file"), "{err}");
}
