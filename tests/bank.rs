//! The description-bank reader on the shipped bank, the fixture banks and corrupted copies.

mod common;

use std::path::Path;

use common::{scratch_dir, Parts};
use partdex::bank::{variant_for_seed, Bank, BankError};
use partdex::LoadError;

fn shipped() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("weights").join("descriptions-minilm.safetensors")
}

#[test]
fn shipped_bank_has_every_sample_category() {
    let b = Bank::load(&shipped()).unwrap();
    assert_eq!(b.text_encoder, "all-MiniLM-L6-v2");
    assert_eq!(b.text_dim, 384);
    let cats: Vec<&str> = b.categories().collect();
    // the six of the six-category model and the twelve of the wider world (docs/DATASET.md)
    assert_eq!(
        cats,
        [
            "bottle",
            "cup",
            "flashlight",
            "hammer",
            "jar",
            "kettle",
            "knife",
            "marker",
            "mug",
            "pan",
            "pen",
            "pliers",
            "scissors",
            "screwdriver",
            "spatula",
            "teapot",
            "toothbrush",
            "trigger_sprayer"
        ]
    );
    for cat in &cats {
        for task in ["hold", "liftup", "use"] {
            assert!(b.n_category_variants(cat, task) >= 3, "{cat}/{task}");
            let e = b.category(cat, task, 0).unwrap();
            assert!(e.tokens >= 5 && e.data.len() == e.tokens * 384);
            assert!(e.data.iter().all(|v| v.is_finite()));
        }
        assert!(b.part_labels(cat).count() >= 3);
        for label in b.part_labels(cat) {
            assert!(b.n_part_variants(cat, label) >= 3);
        }
    }
    assert_eq!(b.n_category_variants("bottle", "open"), 3);
    assert!(b.part_labels("bottle").any(|l| l == "body surface"));
    assert!(b.text("cat/mug/use/0").unwrap().contains("handle"));
    // variants differ and wrap around
    let (v0, v1) = (b.category("mug", "use", 0).unwrap(), b.category("mug", "use", 1).unwrap());
    assert_ne!(v0.data, v1.data);
    assert_eq!(b.category("mug", "use", 3).unwrap(), v0);
}

#[test]
fn lookups_name_what_is_missing() {
    let b = Bank::load(&shipped()).unwrap();
    assert_eq!(
        b.category("zeppelin", "use", 0).unwrap_err(),
        BankError::UnknownCategory("zeppelin".into())
    );
    assert!(
        matches!(b.category("mug", "juggle", 0), Err(BankError::UnknownTask { task, .. }) if task == "juggle")
    );
    assert!(
        matches!(b.part("mug", "spout", 0), Err(BankError::UnknownPart { label, .. }) if label == "spout")
    );
    assert!(b.find_part("mug", "spout", 0).is_none());
    assert!(b.find_part("mug", "handle", 2).is_some());
    assert!(b.part("MUG", "handle", 0).is_err(), "keys are lower-case");
}

#[test]
fn shipped_bank_names_each_task_s_part() {
    let b = Bank::load(&shipped()).unwrap();
    assert_eq!(b.task_targets("mug", "use"), ["handle"]);
    assert_eq!(b.task_targets("mug", "hold"), ["body"]);
    assert_eq!(b.task_targets("bottle", "liftup"), ["body surface"]);
    assert_eq!(b.task_targets("scissors", "use"), ["finger loop"]);
    for cat in b.categories() {
        for task in b.tasks(cat) {
            let t = b.task_targets(cat, task);
            assert!(!t.is_empty(), "{cat}/{task} names no part");
            assert!(t.iter().all(|l| b.find_part(cat, l, 0).is_some()), "{cat}/{task}: {t:?}");
        }
    }
    assert!(b.task_targets("mug", "juggle").is_empty());
    assert!(b.task_targets("zeppelin", "use").is_empty());
}

#[test]
fn bank_targets_must_name_described_tasks_and_parts() {
    let ok = edited("bank-targets", |p| {
        p.meta.insert("targets".into(), r#"{"mug": {"use": ["logo"]}}"#.into());
    })
    .unwrap();
    assert_eq!(ok.task_targets("mug", "use"), ["logo"]);
    assert!(edited("bank-no-targets", |_| {}).unwrap().task_targets("mug", "use").is_empty());
    for (name, targets, says) in [
        ("bank-target-part", r#"{"mug": {"use": ["spout"]}}"#, "part `spout`"),
        ("bank-target-task", r#"{"mug": {"juggle": ["logo"]}}"#, "task `juggle`"),
        ("bank-target-cat", r#"{"zeppelin": {"use": ["logo"]}}"#, "`zeppelin`"),
        ("bank-target-empty", r#"{"mug": {"use": []}}"#, "lists no part"),
        ("bank-target-json", r#"{"mug": {"use": "logo"}}"#, "invalid type"),
    ] {
        let e = edited(name, |p| {
            p.meta.insert("targets".into(), targets.into());
        })
        .unwrap_err();
        assert!(matches!(&e, LoadError::Metadata { key, .. } if key == "targets"), "{name}: {e}");
        assert!(e.to_string().contains(says), "{name}: {e}");
    }
}

#[test]
fn variant_from_seed() {
    assert_eq!(variant_for_seed(0, 3), 0);
    assert_eq!(variant_for_seed(7, 2), 1);
    assert_eq!(variant_for_seed(u64::MAX, 3), (u64::MAX % 3) as usize);
    assert_eq!(variant_for_seed(5, 0), 0);
}

#[test]
fn fixture_bank_matches_fixture_request_embeddings() {
    let b = Bank::load(&common::fixture("tiny-bank.safetensors")).unwrap();
    assert_eq!(b.text_dim, 24);
    assert_eq!(b.category("mug", "use", 1).unwrap().tokens, 21);
    assert_eq!(b.part("mug", "logo", 0).unwrap().tokens, 6);
}

fn edited(test: &str, edit: impl FnOnce(&mut Parts)) -> Result<Bank, LoadError> {
    let mut p = Parts::read(&common::fixture("tiny-bank.safetensors"));
    edit(&mut p);
    let path = scratch_dir(test).join("bank.safetensors");
    p.write(&path);
    Bank::load(&path)
}

#[test]
fn corrupted_banks_are_refused() {
    edited("bank-roundtrip", |_| {}).unwrap();
    let e = edited("bank-format", |p| {
        p.meta.insert("format".into(), "partdex/1".into());
    })
    .unwrap_err();
    assert!(matches!(&e, LoadError::Metadata { key, .. } if key == "format"), "{e}");
    let e = edited("bank-upper", |p| {
        let i = p.find("part/mug/rim/0");
        p.tensors[i].0 = "part/Mug/rim/0".into();
    })
    .unwrap_err();
    assert!(
        e.to_string().contains("part/Mug/rim/0") && e.to_string().contains("lower-case"),
        "{e}"
    );
    let e = edited("bank-key", |p| {
        let i = p.find("part/mug/rim/0");
        p.tensors[i].0 = "mug/rim".into();
    })
    .unwrap_err();
    assert!(e.to_string().contains("mug/rim"), "{e}");
    let e = edited("bank-gap", |p| {
        let i = p.find("part/mug/rim/1");
        p.tensors[i].0 = "part/mug/rim/5".into();
    })
    .unwrap_err();
    assert!(e.to_string().contains("part/mug/rim") && e.to_string().contains("variants"), "{e}");
    let e = edited("bank-dim", |p| {
        p.meta.insert("text_dim".into(), "32".into());
    })
    .unwrap_err();
    assert!(matches!(e, LoadError::Shape { .. }), "{e}");
    let e = edited("bank-nan", |p| {
        let i = p.find("cat/mug/use/0");
        p.tensors[i].3[0..2].copy_from_slice(&half::f16::NAN.to_le_bytes());
    })
    .unwrap_err();
    assert!(matches!(&e, LoadError::BadValues { name, .. } if name == "cat/mug/use/0"), "{e}");
    let e = edited("bank-dtype", |p| {
        let i = p.find("cat/mug/use/0");
        p.tensors[i].1 = "I16".into();
    })
    .unwrap_err();
    assert!(matches!(e, LoadError::Dtype { .. }), "{e}");
}
