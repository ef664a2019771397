//! Regressions of the adversarial review (issue 12, items 6 and 7): sizes, schedules, normaliser
//! scales and hand geometry beyond documented bounds are refused at load (and by `inspect`, which
//! exits 2), engine capacity flags are bounded, and a model/bank text-encoder mismatch is refused
//! unless explicitly allowed. Bounds: docs/FORMATS.md ("Config bounds"), docs/DECISIONS.md.
//!
//! Only APIs that predate the fixes are used, so each test also runs (and fails) on the old code.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::{fixture, scratch_dir, Parts};
use partdex::hand::HandModel;
use partdex::{LoadError, LoadOptions, ModelWeights};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The tiny fixture model with one config key replaced by raw JSON `value`.
fn with_config(test: &str, key: &str, value: &str) -> PathBuf {
    let mut parts = Parts::read(&fixture("tiny-f32.safetensors"));
    let mut cfg: serde_json::Value =
        serde_json::from_str(parts.meta["config"].as_str().unwrap()).unwrap();
    cfg[key] = serde_json::from_str(value).unwrap();
    parts.meta.insert("config".into(), cfg.to_string().into());
    let p = scratch_dir(test).join("model.safetensors");
    parts.write(&p);
    p
}

fn with_meta(test: &str, key: &str, value: &str) -> PathBuf {
    let mut parts = Parts::read(&fixture("tiny-f32.safetensors"));
    parts.meta.insert(key.into(), value.into());
    let p = scratch_dir(test).join("model.safetensors");
    parts.write(&p);
    p
}

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_partdex-infer"))
        .current_dir(root())
        .args(args)
        .env("PARTDEX_LOG", "warn")
        .output()
        .unwrap()
}

/// `inspect FILE`: (exit code, stdout).
fn inspect(p: &Path) -> (Option<i32>, String) {
    let o = run(&["inspect", p.to_str().unwrap()]);
    (o.status.code(), String::from_utf8_lossy(&o.stdout).into_owned())
}

/// `once` on the mug with the tiny model, the given weights/bank and extra flags.
fn once_tiny(weights: &str, bank: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "once",
        "weights/objects/mug.ply",
        "--task",
        "use",
        "--weights",
        weights,
        "--bank",
        bank.to_str().unwrap(),
        "--hand",
        "tests/fixtures/hand-test.safetensors",
        "--samples",
        "1",
    ];
    args.extend_from_slice(extra);
    run(&args)
}

#[test]
fn unbounded_config_sizes_are_refused_at_load_and_by_inspect() {
    // each used to load ("config valid"); building an engine then aborted on allocation, panicked
    // on capacity overflow or ran for minutes
    let cases = [
        ("n-points-1e12", "n_points", "1000000000000", "n_points"),
        ("n-points-max", "n_points", "18446744073709551615", "n_points"),
        ("text-len", "text_len", "1000000", "text_len"),
        ("nsample", "sa_nsample", "[1000000000, 8, 8, 4]", "sa_nsample[0]"),
        ("nsample-max", "sa_nsample", "[18446744073709551615, 8, 8, 4]", "sa_nsample[0]"),
        ("npoint", "sa_npoint", "[64, 32, 16, 1000000000]", "sa_npoint"),
    ];
    for (test, key, value, field) in cases {
        let p = with_config(test, key, value);
        match ModelWeights::load(&p, LoadOptions::default()) {
            Err(LoadError::Config { reason, .. }) => {
                assert!(reason.contains(field), "{test}: {reason}")
            }
            other => panic!("{test}: expected a config error, got {:?}", other.map(|_| ())),
        }
        let (code, out) = inspect(&p);
        assert!(out.contains("INVALID") && out.contains(field), "{test}: {out}");
        assert_eq!(code, Some(2), "{test}: inspect must exit 2 on an INVALID file");
    }
    // a huge sa_npoint that satisfies sa_npoint[0] <= n_points (used to run for minutes)
    let mut parts = Parts::read(&fixture("tiny-f32.safetensors"));
    let mut cfg: serde_json::Value =
        serde_json::from_str(parts.meta["config"].as_str().unwrap()).unwrap();
    cfg["n_points"] = 2_000_000.into();
    cfg["sa_npoint"] = serde_json::json!([2_000_000, 32, 16, 8]);
    parts.meta.insert("config".into(), cfg.to_string().into());
    let p = scratch_dir("npoint-consistent").join("model.safetensors");
    parts.write(&p);
    assert!(matches!(
        ModelWeights::load(&p, LoadOptions::default()),
        Err(LoadError::Config { .. })
    ));
    // the engine path refuses it too, before allocating (the process survives to report it)
    let o = once_tiny(p.to_str().unwrap(), &fixture("tiny-bank.safetensors"), &[]);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("n_points"));
}

#[test]
fn long_or_degenerate_schedules_are_refused() {
    let cases = [
        (
            "t-10000",
            r#"{"T":10000,"beta_start":0.0001,"beta_end":0.01,"kind":"linear"}"#,
            "T = 10000",
        ),
        ("t-1001", r#"{"T":1001,"beta_start":0.0001,"beta_end":0.01,"kind":"linear"}"#, "T = 1001"),
        // ᾱ underflows far below 1e-12: the f32 update would be meaningless
        ("abar", r#"{"T":1000,"beta_start":0.5,"beta_end":0.9,"kind":"linear"}"#, "alpha_bar"),
        ("beta-one", r#"{"T":100,"beta_start":0.0001,"beta_end":1.0,"kind":"linear"}"#, "betas"),
        ("beta-zero", r#"{"T":100,"beta_start":0.0,"beta_end":0.01,"kind":"linear"}"#, "betas"),
    ];
    for (test, schedule, needle) in cases {
        let p = with_meta(test, "schedule", schedule);
        match ModelWeights::load(&p, LoadOptions::default()) {
            Err(LoadError::Metadata { key, reason, .. }) => {
                assert_eq!(key, "schedule", "{test}");
                assert!(reason.contains(needle), "{test}: {reason}");
            }
            other => panic!("{test}: expected a schedule error, got {:?}", other.map(|_| ())),
        }
        assert_eq!(inspect(&p).0, Some(2), "{test}");
    }
    // the longest allowed schedule with the shipped betas loads
    let p = with_meta(
        "t-1000",
        "schedule",
        r#"{"T":1000,"beta_start":0.0001,"beta_end":0.02,"kind":"linear"}"#,
    );
    assert_eq!(ModelWeights::load(&p, LoadOptions::default()).unwrap().schedule.t, 1000);
}

fn set_f32(parts: &mut Parts, name: &str, index: usize, v: f32) {
    let i = parts.find(name);
    parts.tensors[i].3[4 * index..4 * index + 4].copy_from_slice(&v.to_le_bytes());
}

#[test]
fn implausible_normaliser_is_refused() {
    for (test, name, v) in [
        ("scale-1e10", "normalizer.scale", 1e10f32),
        ("scale-tiny", "normalizer.scale", 1e-9),
        ("scale-zero", "normalizer.scale", 0.0),
        ("scale-inf", "normalizer.scale", f32::INFINITY),
        ("offset-1e6", "normalizer.offset", 1e6),
    ] {
        let mut parts = Parts::read(&fixture("tiny-f32.safetensors"));
        set_f32(&mut parts, name, 7, v);
        let p = scratch_dir(test).join("model.safetensors");
        parts.write(&p);
        let e = ModelWeights::load(&p, LoadOptions::default()).map(|_| ()).unwrap_err();
        assert!(matches!(&e, LoadError::BadValues { name: n, .. } if n == name), "{test}: {e}");
        assert_eq!(inspect(&p).0, Some(2), "{test}");
    }
}

#[test]
fn implausible_hand_is_refused() {
    let standin = root().join("weights").join("hand-standin-right.safetensors");
    for (test, name, index, v) in [
        ("template-1e30", "v_template", 5, 1e30f32),
        ("template-2m", "v_template", 0, 2.0),
        ("shapedirs-big", "shapedirs", 100, 50.0),
        ("posedirs-inf", "posedirs", 3, f32::INFINITY),
    ] {
        let mut parts = Parts::read(&standin);
        set_f32(&mut parts, name, index, v);
        let p = scratch_dir(test).join("hand.safetensors");
        parts.write(&p);
        let e = HandModel::load(&p).map(|_| ()).unwrap_err();
        assert!(matches!(&e, LoadError::BadValues { name: n, .. } if n == name), "{test}: {e}");
        assert_eq!(inspect(&p).0, Some(2), "{test}");
    }
}

#[test]
fn capacity_flags_are_bounded_with_a_clear_error() {
    // --max-candidates 100000000 used to abort the process on allocation
    for (flag, value, field) in [
        ("--max-candidates", "100000000", "max_candidates"),
        ("--max-samples", "65535", "max_samples"),
        ("--max-points", "16777216", "max_points"),
        ("--threads", "100000", "threads"),
        ("--max-candidates", "0", "max_candidates"),
    ] {
        let o = once_tiny(
            "tests/fixtures/tiny-f32.safetensors",
            &fixture("tiny-bank.safetensors"),
            &[flag, value],
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{flag} {value}: {err}");
        assert!(err.contains(field) && err.contains(value), "{flag} {value}: {err}");
    }
}

#[test]
fn text_encoder_mismatch_is_refused_unless_allowed() {
    let mut bank = Parts::read(&fixture("tiny-bank.safetensors"));
    bank.meta.insert("text_encoder".into(), "bert-base-uncased".into());
    let p = scratch_dir("encoder-mismatch").join("bank.safetensors");
    bank.write(&p);
    let weights = "tests/fixtures/tiny-f32.safetensors";
    let o = once_tiny(weights, &p, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("fixture-random") && err.contains("bert-base-uncased"), "{err}");
    // the explicit override runs, with a warning naming both
    let o = once_tiny(weights, &p, &["--allow-encoder-mismatch"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("WARN") && err.contains("bert-base-uncased"), "{err}");
    // the matching pair and a seeded init (no encoder) need no override
    assert!(once_tiny(weights, &fixture("tiny-bank.safetensors"), &[]).status.success());
    assert!(once_tiny("synth:tiny:0", &p, &[]).status.success());
}

#[test]
fn serve_refuses_capacities_the_response_layout_cannot_carry() {
    // a daemon with room for 65 candidates used to start and cut every answer to the 64 the
    // response layout holds, silently
    let o = run(&[
        "serve",
        "--prefix",
        &format!("partdex-layout-test-{}", std::process::id()),
        "--weights",
        "tests/fixtures/tiny-f32.safetensors",
        "--bank",
        fixture("tiny-bank.safetensors").to_str().unwrap(),
        "--hand",
        "tests/fixtures/hand-test.safetensors",
        "--max-candidates",
        "65",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("max_candidates") && err.contains("65") && err.contains("64"), "{err}");
}
