//! The model-file loader accepts the exported files and refuses corrupted or mismatched copies
//! with an error that names the file and the offending tensor or metadata key.

mod common;

use common::{fixture, scratch_dir, Parts};
use partdex::{LoadError, LoadOptions, ModelWeights};

fn load(p: &std::path::Path) -> Result<ModelWeights, LoadError> {
    ModelWeights::load(p, LoadOptions::default())
}

fn edited(test: &str, edit: impl FnOnce(&mut Parts)) -> std::path::PathBuf {
    let mut parts = Parts::read(&fixture("tiny-f32.safetensors"));
    edit(&mut parts);
    let p = scratch_dir(test).join("model.safetensors");
    parts.write(&p);
    p
}

#[test]
fn exported_files_load_in_every_dtype() {
    for dt in ["f32", "f16", "bf16"] {
        let w = load(&fixture(&format!("tiny-{dt}.safetensors"))).unwrap();
        assert_eq!(w.meta.model_id, "tiny-synth-s1");
        assert_eq!(w.meta.trained_on, "untrained, seeded init");
        assert_eq!(w.schedule.t, 100);
        assert_eq!(w.len(), w.config.tensor_specs().len());
        assert_eq!(w.get("eps_model.in_layers.0.weight").unwrap().shape, vec![128, 61, 1]);
    }
}

#[test]
fn rewritten_copy_still_loads() {
    // the editing helper itself must round-trip, or the refusals below would prove nothing
    let p = edited("roundtrip", |_| {});
    load(&p).unwrap();
}

#[test]
fn missing_tensor_is_named() {
    let p = edited("missing", |f| {
        let i = f.find("eps_model.layers.1.transformer_blocks.0.attn2.to_k.weight");
        f.tensors.remove(i);
    });
    match load(&p) {
        Err(LoadError::MissingTensor { name, .. }) => {
            assert_eq!(name, "eps_model.layers.1.transformer_blocks.0.attn2.to_k.weight")
        }
        other => panic!("expected MissingTensor, got {other:?}"),
    }
}

#[test]
fn wrong_shape_is_named() {
    let p = edited("shape", |f| {
        let i = f.find("cond_proj.weight");
        f.tensors[i].2 = vec![16, 64]; // transposed: same byte count
    });
    let e = load(&p).unwrap_err();
    assert!(matches!(&e, LoadError::Shape { name, .. } if name == "cond_proj.weight"), "{e}");
    assert!(e.to_string().contains("cond_proj.weight") && e.to_string().contains("[64, 16]"));
}

#[test]
fn wrong_dtype_is_named() {
    let p = edited("dtype", |f| {
        let i = f.find("text_xattn.mlp_q.0.bias");
        f.tensors[i].1 = "I32".into();
    });
    let e = load(&p).unwrap_err();
    assert!(
        matches!(&e, LoadError::Dtype { name, .. } if name == "text_xattn.mlp_q.0.bias"),
        "{e}"
    );
}

#[test]
fn unknown_tensor_refused_unless_allowed_and_bn_counter_ignored() {
    let p = edited("unknown", |f| {
        f.tensors.push(("extra.head.weight".into(), "F32".into(), vec![2], vec![0; 8]));
    });
    let e = load(&p).unwrap_err();
    assert!(
        matches!(&e, LoadError::UnexpectedTensor { name, .. } if name == "extra.head.weight"),
        "{e}"
    );
    ModelWeights::load(&p, LoadOptions { allow_unknown: true }).unwrap();

    let p = edited("bn-counter", |f| {
        f.tensors.push((
            "obj_encoder.sa.0.mlp.0.bn.num_batches_tracked".into(),
            "I64".into(),
            vec![],
            vec![0; 8],
        ));
    });
    load(&p).unwrap();
}

#[test]
fn non_finite_value_is_named() {
    let p = edited("nan", |f| {
        let i = f.find("eps_model.out_layers.2.bias");
        f.tensors[i].3[4..8].copy_from_slice(&f32::NAN.to_le_bytes());
    });
    let e = load(&p).unwrap_err();
    assert!(
        matches!(&e, LoadError::BadValues { name, .. } if name == "eps_model.out_layers.2.bias"),
        "{e}"
    );
    assert!(e.to_string().contains("element 1"));
}

#[test]
fn bad_metadata_is_named() {
    type Edit = Box<dyn Fn(&mut Parts)>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        (
            "format",
            Box::new(|f| {
                f.meta.insert("format".into(), "partdex/0".into());
            }),
            "format",
        ),
        (
            "no-config",
            Box::new(|f| {
                f.meta.remove("config");
            }),
            "config",
        ),
        (
            "config-json",
            Box::new(|f| {
                f.meta.insert("config".into(), "{\"n_points\": 2".into());
            }),
            "config",
        ),
        (
            "schedule",
            Box::new(|f| {
                f.meta.insert(
                    "schedule".into(),
                    r#"{"T":100,"beta_start":0.5,"beta_end":0.01,"kind":"linear"}"#.into(),
                );
            }),
            "schedule",
        ),
        (
            "no-trained-on",
            Box::new(|f| {
                f.meta.remove("trained_on");
            }),
            "trained_on",
        ),
    ];
    for (test, edit, key) in cases {
        let p = edited(test, |f| edit(f));
        match load(&p) {
            Err(LoadError::Metadata { key: k, .. }) => assert_eq!(k, key, "{test}"),
            other => panic!("{test}: expected a metadata error on {key}, got {other:?}"),
        }
    }
}

#[test]
fn inconsistent_config_is_refused() {
    let p = edited("config-inconsistent", |f| {
        let cfg =
            f.meta["config"].as_str().unwrap().replace("\"context_dim\":64", "\"context_dim\":32");
        f.meta.insert("config".into(), cfg.into());
    });
    let e = load(&p).unwrap_err();
    assert!(matches!(e, LoadError::Config { .. }), "{e}");
}

#[test]
fn mismatched_config_names_first_wrong_tensor() {
    // a file whose config says d_model 160 but whose tensors are the tiny model's
    let p = edited("config-mismatch", |f| {
        let cfg = f.meta["config"].as_str().unwrap().replace("\"d_model\":128", "\"d_model\":160");
        f.meta.insert("config".into(), cfg.into());
    });
    let e = load(&p).unwrap_err();
    assert!(matches!(&e, LoadError::Shape { name, .. } if name.starts_with("eps_model")), "{e}");
}

#[test]
fn truncated_garbage_and_absent_files_are_refused() {
    let dir = scratch_dir("truncated");
    let bytes = std::fs::read(fixture("tiny-f32.safetensors")).unwrap();
    for (name, content) in [
        ("truncated.safetensors", bytes[..bytes.len() - 1].to_vec()),
        ("header-only.safetensors", bytes[..100].to_vec()),
        ("empty.safetensors", Vec::new()),
        ("garbage.safetensors", b"this is not a safetensors file at all".to_vec()),
        ("trailing.safetensors", [bytes.as_slice(), &[0u8]].concat()),
    ] {
        let p = dir.join(name);
        std::fs::write(&p, content).unwrap();
        let e = load(&p).unwrap_err();
        assert!(matches!(e, LoadError::Container { .. }), "{name}: {e}");
        assert!(e.to_string().contains(name));
    }
    assert!(matches!(load(&dir.join("absent.safetensors")), Err(LoadError::Io { .. })));
}
