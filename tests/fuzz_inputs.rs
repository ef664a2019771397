//! Property tests: random and mutated bytes fed to the safetensors container reader (`TensorFile`
//! and `inspect`), the description-bank reader, the hand reader and the model loader. No input
//! may panic or abort; every input is either refused with a typed [`LoadError`] or accepted, and
//! an accepted file is consistent (its index covers its bytes, a model's config is within the
//! documented bounds and builds a `Model`, a hand is within its bounds). Seeds are the small
//! fixtures in tests/fixtures/ (the shipped model is large; its format is the fixture's).

mod common;

use std::path::{Path, PathBuf};

use common::mutate::{apply, Mutation};
use common::{fixture, join_safetensors, scratch_dir, split_safetensors};
use partdex::bank::Bank;
use partdex::hand::{HandModel, MAX_HAND_COORD_M, MAX_HAND_VERTS};
use partdex::tensor_file::TensorFile;
use partdex::{LoadOptions, ModelWeights};
use proptest::prelude::*;
use serde_json::{json, Value};

fn seed(name: &str) -> &'static [u8] {
    use std::collections::BTreeMap;
    use std::sync::{Mutex, OnceLock};
    static SEEDS: OnceLock<Mutex<BTreeMap<String, &'static [u8]>>> = OnceLock::new();
    let map = SEEDS.get_or_init(|| Mutex::new(BTreeMap::new()));
    let mut m = map.lock().unwrap();
    m.entry(name.to_string()).or_insert_with(|| Vec::leak(std::fs::read(fixture(name)).unwrap()))
}

/// Length of the 8-byte length prefix plus the JSON header of a pristine seed.
fn header_end(bytes: &[u8]) -> usize {
    8 + u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize
}

/// One scratch file per test thread, rewritten for every case.
fn case_file(test: &str) -> PathBuf {
    thread_local! {
        static DIRS: std::cell::RefCell<std::collections::BTreeMap<String, PathBuf>> = Default::default();
    }
    DIRS.with(|d| {
        d.borrow_mut()
            .entry(test.to_string())
            .or_insert_with(|| scratch_dir(&format!("fuzz-{test}")))
            .join("case.safetensors")
    })
}

fn write(test: &str, bytes: &[u8]) -> PathBuf {
    let p = case_file(test);
    std::fs::write(&p, bytes).unwrap();
    p
}

// --- byte-level mutations, half of them aimed at the JSON header

/// Bytes that matter to a safetensors header (JSON punctuation, digits, exponents).
const JSON_BYTES: &[u8] = b"{}[]\",:0-9eE.\\ ";

fn mutation() -> impl Strategy<Value = Mutation> {
    common::mutate::mutation(JSON_BYTES)
}

fn mutated(seed_bytes: &[u8], muts: &[Mutation]) -> Vec<u8> {
    let mut b = seed_bytes.to_vec();
    let focus = header_end(seed_bytes);
    for m in muts {
        apply(&mut b, m, focus);
    }
    b
}

// --- structured mutations of the header JSON

fn interesting_int() -> impl Strategy<Value = Value> {
    prop_oneof![
        (0u64..5).prop_map(Value::from),
        (0u64..5000).prop_map(Value::from),
        prop::sample::select(vec![
            16u64,
            24,
            61,
            64,
            778,
            1 << 16,
            1 << 20,
            1 << 31,
            1 << 32,
            1_000_000_000,
            1_000_000_000_000,
            u64::MAX / 2,
            u64::MAX - 1,
            u64::MAX,
        ])
        .prop_map(Value::from),
        any::<u64>().prop_map(Value::from),
        Just(json!(-1)),
        Just(json!(1.5)),
        Just(json!(1e300)),
    ]
}

fn interesting_value() -> impl Strategy<Value = Value> {
    prop_oneof![
        4 => interesting_int(),
        2 => prop::collection::vec(interesting_int(), 0..6).prop_map(Value::Array),
        1 => prop::collection::vec(prop::collection::vec(interesting_int(), 0..4).prop_map(Value::Array), 0..6)
            .prop_map(Value::Array),
        1 => any::<bool>().prop_map(Value::Bool),
        1 => "[a-z/0-9_]{0,12}".prop_map(Value::String),
        1 => Just(Value::Null),
        1 => (0.0f64..1.0).prop_map(Value::from),
    ]
}

#[derive(Debug, Clone)]
enum HeaderEdit {
    Shape(usize, Value),
    Dtype(usize, String),
    Offsets(usize, Value, Value),
    Rename(usize, String),
    Meta(usize, Value),
    DropMeta(usize),
    DropTensor(usize),
}

fn header_edit() -> impl Strategy<Value = HeaderEdit> {
    let names = prop::sample::select(vec![
        "cat/mug/use/0",
        "cat/mug/use/5",
        "part/mug/body/1",
        "part/MUG/body/0",
        "cat//use/0",
        "cat/mug/use/x",
        "cat/a/b/c/d",
        "v_template",
        "faces",
        "normalizer.scale",
        "",
    ]);
    let dtypes = prop::sample::select(vec![
        "F32", "F16", "BF16", "F64", "I32", "I64", "U8", "U16", "BOOL", "F8_E4M3", "Q4",
    ]);
    prop_oneof![
        (any::<usize>(), prop::collection::vec(interesting_int(), 0..4).prop_map(Value::Array))
            .prop_map(|(i, v)| HeaderEdit::Shape(i, v)),
        (any::<usize>(), dtypes).prop_map(|(i, d)| HeaderEdit::Dtype(i, d.to_string())),
        (any::<usize>(), interesting_int(), interesting_int())
            .prop_map(|(i, a, b)| HeaderEdit::Offsets(i, a, b)),
        (any::<usize>(), names).prop_map(|(i, n)| HeaderEdit::Rename(i, n.to_string())),
        (any::<usize>(), interesting_value()).prop_map(|(i, v)| HeaderEdit::Meta(i, v)),
        any::<usize>().prop_map(HeaderEdit::DropMeta),
        any::<usize>().prop_map(HeaderEdit::DropTensor),
    ]
}

fn edit_header(seed_bytes: &[u8], edits: &[HeaderEdit]) -> Vec<u8> {
    let (mut header, data) = split_safetensors(seed_bytes);
    let obj = header.as_object_mut().unwrap();
    for e in edits {
        let names: Vec<String> = obj.keys().filter(|k| *k != "__metadata__").cloned().collect();
        let meta_keys: Vec<String> = obj
            .get("__metadata__")
            .and_then(Value::as_object)
            .map(|m| m.keys().cloned().collect())
            .unwrap_or_default();
        let pick = |i: usize, v: &[String]| v.get(i % v.len().max(1)).cloned();
        match e {
            HeaderEdit::Shape(i, v) => {
                if let Some(n) = pick(*i, &names) {
                    obj[&n]["shape"] = v.clone();
                }
            }
            HeaderEdit::Dtype(i, d) => {
                if let Some(n) = pick(*i, &names) {
                    obj[&n]["dtype"] = json!(d);
                }
            }
            HeaderEdit::Offsets(i, a, b) => {
                if let Some(n) = pick(*i, &names) {
                    obj[&n]["data_offsets"] = json!([a, b]);
                }
            }
            HeaderEdit::Rename(i, new) => {
                if let Some(n) = pick(*i, &names) {
                    if let Some(v) = obj.remove(&n) {
                        obj.insert(new.clone(), v);
                    }
                }
            }
            HeaderEdit::Meta(i, v) => {
                if let Some(k) = pick(*i, &meta_keys) {
                    // metadata values are strings: store the value's JSON text, or a string as is
                    let text = match v {
                        Value::String(s) => s.clone(),
                        other => other.to_string(),
                    };
                    obj["__metadata__"][&k] = json!(text);
                }
            }
            HeaderEdit::DropMeta(i) => {
                if let Some(k) = pick(*i, &meta_keys) {
                    if let Some(m) = obj.get_mut("__metadata__").and_then(Value::as_object_mut) {
                        m.remove(&k);
                    }
                }
            }
            HeaderEdit::DropTensor(i) => {
                if let Some(n) = pick(*i, &names) {
                    obj.remove(&n);
                }
            }
        }
    }
    join_safetensors(&header, &data)
}

// --- what accepted files must satisfy

fn check_container(p: &Path) -> Result<(), TestCaseError> {
    if let Ok(f) = TensorFile::open(p) {
        for (name, e) in &f.tensors {
            if e.dtype.size() > 0 {
                prop_assert_eq!(
                    f.bytes(e).len(),
                    e.numel() * e.dtype.size(),
                    "tensor {} byte range",
                    name
                );
            }
        }
    }
    // inspect reads every kind; it may refuse but not panic
    if let Ok(r) = partdex::inspect::report(p, false) {
        prop_assert_eq!(r.valid, !r.text.contains("validation  INVALID"));
    }
    Ok(())
}

fn check_bank(p: &Path) -> Result<(), TestCaseError> {
    if let Ok(b) = Bank::load(p) {
        prop_assert!(b.text_dim >= 1 && b.text_dim <= partdex::config::bounds::MAX_TEXT_DIM);
        let cats: Vec<String> = b.categories().map(str::to_string).collect();
        for c in &cats {
            let tasks: Vec<String> = b.tasks(c).map(str::to_string).collect();
            for t in &tasks {
                let e = b.category(c, t, 7).map_err(|e| TestCaseError::fail(e.to_string()))?;
                prop_assert!(e.tokens >= 1 && e.data.len() == e.tokens * b.text_dim);
                prop_assert!(e.data.iter().all(|v| v.is_finite()));
            }
            let labels: Vec<String> = b.part_labels(c).map(str::to_string).collect();
            for l in &labels {
                prop_assert!(b
                    .find_part(c, l, 3)
                    .is_some_and(|e| e.data.len() == e.tokens * b.text_dim));
            }
        }
    }
    Ok(())
}

fn check_hand(p: &Path) -> Result<(), TestCaseError> {
    if let Ok(h) = HandModel::load(p) {
        prop_assert!(h.n_verts >= 1 && h.n_verts <= MAX_HAND_VERTS);
        prop_assert_eq!(h.v_template.len(), 3 * h.n_verts);
        prop_assert!(h
            .v_template
            .iter()
            .chain(&h.shapedirs)
            .chain(&h.posedirs)
            .all(|v| v.abs() <= MAX_HAND_COORD_M));
        prop_assert!(h.faces.iter().flatten().all(|&i| (i as usize) < h.n_verts));
        prop_assert!(h.rest_joints().iter().flatten().all(|v| v.is_finite()));
        let _lbs = partdex::hand::lbs::HandLbs::new(h);
    }
    Ok(())
}

fn check_model(p: &Path) -> Result<(), TestCaseError> {
    if let Ok(w) = ModelWeights::load(p, LoadOptions::default()) {
        prop_assert!(w.config.validate().is_ok());
        prop_assert!(partdex::weights::validate_schedule(&w.schedule).is_ok());
        let specs = w.config.tensor_specs();
        prop_assert_eq!(w.len(), specs.len());
        for s in &specs {
            let t = w.get(&s.name).ok_or_else(|| TestCaseError::fail(format!("no {}", s.name)))?;
            prop_assert_eq!(t.data.len(), s.numel());
        }
        // whatever the loader accepts can be instantiated (or is refused with a typed error)
        let m = partdex::model::Model::new(
            &w,
            partdex::model::WeightStorage::F32,
            partdex_kernels::cpu::detect(),
        );
        match m {
            // and its per-engine buffers allocated (what aborted on huge sizes)
            Ok(m) => {
                let mc = m.max_context();
                let _ =
                    (m.obj_encoder.workspace(), m.text.workspace(), m.eps_model.kv_cache(2, mc));
                let _ = m.eps_model.workspace(4, mc, 2);
            }
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
    }
    Ok(())
}

const CONFIG_KEYS: [&str; 19] = [
    "n_points",
    "sa_npoint",
    "sa_radius",
    "sa_radius_part",
    "sa_nsample",
    "sa_mlps",
    "text_dim",
    "text_len",
    "xattn_dim",
    "text_mask",
    "d_x",
    "d_model",
    "time_embed_mult",
    "n_blocks",
    "heads",
    "dim_head",
    "ff_mult",
    "context_dim",
    "share_encoders",
];

fn with_config_edits(seed_bytes: &[u8], edits: &[(usize, Value)]) -> Vec<u8> {
    let (mut header, data) = split_safetensors(seed_bytes);
    let text = header["__metadata__"]["config"].as_str().unwrap().to_string();
    let mut cfg: Value = serde_json::from_str(&text).unwrap();
    for (k, v) in edits {
        cfg[CONFIG_KEYS[k % CONFIG_KEYS.len()]] = v.clone();
    }
    header["__metadata__"]["config"] = json!(cfg.to_string());
    join_safetensors(&header, &data)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_are_refused_without_panic(
        bytes in prop::collection::vec(any::<u8>(), 0..256),
        header_len in prop::option::of(0u64..300),
    ) {
        let mut b = bytes;
        if let Some(n) = header_len {
            // a plausible length prefix so the JSON parser is reached
            b.splice(0..b.len().min(8), n.to_le_bytes());
        }
        let p = write("random", &b);
        check_container(&p)?;
        check_bank(&p)?;
        check_hand(&p)?;
        check_model(&p)?;
    }

    #[test]
    fn mutated_banks_never_panic(muts in prop::collection::vec(mutation(), 1..4)) {
        let p = write("bank-bytes", &mutated(seed("tiny-bank.safetensors"), &muts));
        check_container(&p)?;
        check_bank(&p)?;
    }

    #[test]
    fn structurally_edited_banks_never_panic(edits in prop::collection::vec(header_edit(), 1..4)) {
        let p = write("bank-header", &edit_header(seed("tiny-bank.safetensors"), &edits));
        check_container(&p)?;
        check_bank(&p)?;
    }
}

proptest! {
    // each case rewrites and loads a ~1 MB file: fewer cases
    #![proptest_config(ProptestConfig { cases: 250, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn mutated_models_never_panic(muts in prop::collection::vec(mutation(), 1..4)) {
        let p = write("model-bytes", &mutated(seed("tiny-f16.safetensors"), &muts));
        check_container(&p)?;
        check_model(&p)?;
    }

    #[test]
    fn structurally_edited_models_never_panic(edits in prop::collection::vec(header_edit(), 1..3)) {
        let p = write("model-header", &edit_header(seed("tiny-f16.safetensors"), &edits));
        check_model(&p)?;
    }

    #[test]
    fn models_with_edited_config_sizes_never_panic_or_abort(
        edits in prop::collection::vec((any::<usize>(), interesting_value()), 1..4),
    ) {
        let p = write("model-config", &with_config_edits(seed("tiny-f16.safetensors"), &edits));
        check_container(&p)?;
        check_model(&p)?;
    }

    #[test]
    fn mutated_hands_never_panic(
        muts in prop::collection::vec(mutation(), 1..3),
        edits in prop::collection::vec(header_edit(), 0..2),
    ) {
        let base = edit_header(seed("hand-test.safetensors"), &edits);
        let mut b = base.clone();
        let focus = header_end(&base);
        for m in &muts {
            apply(&mut b, m, focus);
        }
        let p = write("hand", &b);
        check_container(&p)?;
        check_hand(&p)?;
    }
}
