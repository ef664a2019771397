//! The hand-file reader on the shipped stand-in, the fixture hand and corrupted copies.

mod common;

use std::path::Path;

use common::{scratch_dir, Parts};
use partdex::hand::HandModel;
use partdex::LoadError;

fn standin() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("weights").join("hand-standin-right.safetensors")
}

#[test]
fn shipped_standin_loads_with_mano_shapes() {
    let h = HandModel::load(&standin()).unwrap();
    assert_eq!(h.n_verts, 778);
    assert_eq!(h.faces.len(), 1538);
    assert_eq!(h.side, "right");
    assert!(h.name.contains("stand-in") && h.license.contains("no MANO data"));
    assert_eq!(h.wrist_boundary, core::array::from_fn(|i| i as u32));
    let j = h.rest_joints();
    // the designed wrist joint (tools/make_hand.py)
    assert!(
        (j[0][0] - 0.09).abs() < 1e-6 && j[0][1].abs() < 1e-6 && j[0][2].abs() < 1e-6,
        "{:?}",
        j[0]
    );
    // fingers point along −x: every fingertip lies beyond its MCP
    for (tip, mcp) in h.tip_vertex_ids.iter().zip([13usize, 1, 4, 10, 7]) {
        assert!(h.v_template[3 * *tip as usize] < j[mcp][0]);
    }
    HandModel::load(&common::fixture("hand-test.safetensors")).unwrap();
}

fn edited(test: &str, edit: impl FnOnce(&mut Parts)) -> LoadError {
    let mut p = Parts::read(&standin());
    edit(&mut p);
    let path = scratch_dir(test).join("hand.safetensors");
    p.write(&path);
    HandModel::load(&path).unwrap_err()
}

fn set_f32(p: &mut Parts, name: &str, index: usize, v: f32) {
    let i = p.find(name);
    p.tensors[i].3[4 * index..4 * index + 4].copy_from_slice(&v.to_le_bytes());
}

fn set_i32(p: &mut Parts, name: &str, index: usize, v: i32) {
    let i = p.find(name);
    p.tensors[i].3[4 * index..4 * index + 4].copy_from_slice(&v.to_le_bytes());
}

#[test]
fn corrupted_hands_are_refused_naming_the_tensor() {
    let e = edited("hand-missing", |p| {
        let i = p.find("posedirs");
        p.tensors.remove(i);
    });
    assert!(matches!(&e, LoadError::MissingTensor { name, .. } if name == "posedirs"), "{e}");
    let e = edited("hand-weights", |p| set_f32(p, "weights", 16 * 5 + 3, 0.5));
    assert!(
        matches!(&e, LoadError::BadValues { name, .. } if name == "weights")
            && e.to_string().contains("row 5"),
        "{e}"
    );
    let e = edited("hand-jreg", |p| set_f32(p, "J_regressor", 0, 0.5));
    assert!(matches!(&e, LoadError::BadValues { name, .. } if name == "J_regressor"), "{e}");
    let e = edited("hand-nan", |p| set_f32(p, "v_template", 7, f32::NAN));
    assert!(matches!(&e, LoadError::BadValues { name, .. } if name == "v_template"), "{e}");
    let e = edited("hand-face", |p| set_i32(p, "faces", 10, 778));
    assert!(
        matches!(&e, LoadError::BadValues { name, .. } if name == "faces")
            && e.to_string().contains("778"),
        "{e}"
    );
    let e = edited("hand-tip", |p| set_i32(p, "tip_vertex_ids", 2, -1));
    assert!(matches!(&e, LoadError::BadValues { name, .. } if name == "tip_vertex_ids"), "{e}");
    let e = edited("hand-parents", |p| set_i32(p, "parents", 9, 2));
    assert!(matches!(&e, LoadError::BadValues { name, .. } if name == "parents"), "{e}");
    let e = edited("hand-shape", |p| {
        let i = p.find("shapedirs");
        p.tensors[i].2 = vec![778, 30];
    });
    assert!(matches!(&e, LoadError::Shape { name, .. } if name == "shapedirs"), "{e}");
    let e = edited("hand-side", |p| {
        p.meta.insert("side".into(), "both".into());
    });
    assert!(matches!(&e, LoadError::Metadata { key, .. } if key == "side"), "{e}");
    let e = edited("hand-dtype", |p| {
        let i = p.find("faces");
        p.tensors[i].1 = "F32".into();
    });
    assert!(matches!(&e, LoadError::Dtype { name, .. } if name == "faces"), "{e}");
    let path = scratch_dir("hand-truncated").join("hand.safetensors");
    let bytes = std::fs::read(standin()).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    assert!(matches!(HandModel::load(&path), Err(LoadError::Container { .. })));
}
