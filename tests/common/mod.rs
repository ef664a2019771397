//! Helpers shared by the integration tests: fixture paths and scratch copies of files.
#![allow(dead_code)]

pub mod daemon;
pub mod model;
pub mod mutate;

use std::path::{Path, PathBuf};

/// A zeroed value on the heap (the IPC layouts are 27–115 KiB: not through the stack). For the
/// plain-old-data IPC layouts only (integers, floats and arrays of them).
pub fn zeroed<T>() -> Box<T> {
    let layout = std::alloc::Layout::new::<T>();
    assert!(layout.size() > 0);
    // SAFETY: the layout is T's and not zero-sized; T is one of the plain-old-data IPC layouts,
    // for which the all-zero bit pattern is a valid value; the pointer comes from the global
    // allocator with T's layout, as Box requires.
    unsafe {
        let p = std::alloc::alloc_zeroed(layout).cast::<T>();
        assert!(!p.is_null(), "out of memory");
        Box::from_raw(p)
    }
}

/// Path of a file in `tests/fixtures/`.
pub fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests").join("fixtures").join(name)
}

/// A fresh scratch directory under the target dir, unique to this test.
pub fn scratch_dir(test: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create scratch dir");
    d
}

/// The cloud with only the first `keep` points of part `part` left (points of that part beyond
/// them are dropped, every other point stays): a part turned away from the camera.
pub fn occlude(
    points: &[[f32; 3]],
    mask: &[u16],
    part: usize,
    keep: usize,
) -> (Vec<[f32; 3]>, Vec<u16>) {
    let (mut pts, mut out, mut kept) = (Vec::new(), Vec::new(), 0);
    for (p, &m) in points.iter().zip(mask) {
        if m >> part & 1 == 1 {
            if kept == keep {
                continue;
            }
            kept += 1;
        }
        pts.push(*p);
        out.push(m);
    }
    (pts, out)
}

/// Lowercase hex sha256 of little-endian f32 values.
pub fn sha256_f32(v: &[f32]) -> String {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    for x in v {
        h.update(x.to_le_bytes());
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// Parse a safetensors header: (header JSON, data bytes) of a file's raw bytes.
pub fn split_safetensors(bytes: &[u8]) -> (serde_json::Value, Vec<u8>) {
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    (header, bytes[8 + n..].to_vec())
}

/// Serialise a header JSON and data bytes back into safetensors bytes.
pub fn join_safetensors(header: &serde_json::Value, data: &[u8]) -> Vec<u8> {
    let mut text = serde_json::to_vec(header).unwrap();
    while !text.len().is_multiple_of(8) {
        text.push(b' ');
    }
    let mut out = (text.len() as u64).to_le_bytes().to_vec();
    out.extend_from_slice(&text);
    out.extend_from_slice(data);
    out
}

/// A safetensors file taken apart for editing: metadata and (name, dtype, shape, bytes) rows.
pub struct Parts {
    /// `__metadata__` pairs.
    pub meta: serde_json::Map<String, serde_json::Value>,
    /// Tensors in file order.
    pub tensors: Vec<(String, String, Vec<usize>, Vec<u8>)>,
}

impl Parts {
    /// Read and split a safetensors file.
    pub fn read(path: &Path) -> Self {
        let bytes = std::fs::read(path).unwrap();
        let (header, data) = split_safetensors(&bytes);
        let mut meta = serde_json::Map::new();
        let mut tensors = Vec::new();
        for (k, v) in header.as_object().unwrap() {
            if k == "__metadata__" {
                meta = v.as_object().unwrap().clone();
                continue;
            }
            let off = v["data_offsets"].as_array().unwrap();
            let (s, e) = (off[0].as_u64().unwrap() as usize, off[1].as_u64().unwrap() as usize);
            let shape = v["shape"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_u64().unwrap() as usize)
                .collect();
            tensors.push((
                k.clone(),
                v["dtype"].as_str().unwrap().to_string(),
                shape,
                data[s..e].to_vec(),
            ));
        }
        tensors.sort_by_key(|t| header[&t.0]["data_offsets"][0].as_u64().unwrap());
        Self { meta, tensors }
    }

    /// Index of tensor `name`.
    pub fn find(&self, name: &str) -> usize {
        self.tensors.iter().position(|t| t.0 == name).unwrap()
    }

    /// Write the (edited) file to `path`.
    pub fn write(&self, path: &Path) {
        let mut header = serde_json::Map::new();
        let mut data = Vec::new();
        for (name, dtype, shape, bytes) in &self.tensors {
            let start = data.len();
            data.extend_from_slice(bytes);
            header.insert(
                name.clone(),
                serde_json::json!({"dtype": dtype, "shape": shape, "data_offsets": [start, data.len()]}),
            );
        }
        header.insert("__metadata__".into(), serde_json::Value::Object(self.meta.clone()));
        std::fs::write(path, join_safetensors(&serde_json::Value::Object(header), &data)).unwrap();
    }
}
