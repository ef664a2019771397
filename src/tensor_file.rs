//! A memory-mapped safetensors file with an owned tensor index (shared by every reader).

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};

use half::{bf16, f16};
use safetensors::{Dtype, SafeTensors};

use crate::error::LoadError;

/// Element type of a stored tensor, as this project reads them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StoredDtype {
    /// IEEE f32.
    F32,
    /// IEEE f16.
    F16,
    /// bfloat16.
    BF16,
    /// f64.
    F64,
    /// i32.
    I32,
    /// i64.
    I64,
    /// u16.
    U16,
    /// u8.
    U8,
    /// Anything else the container allows (kept only to report it).
    Other,
}

impl StoredDtype {
    fn from_st(d: Dtype) -> Self {
        match d {
            Dtype::F32 => Self::F32,
            Dtype::F16 => Self::F16,
            Dtype::BF16 => Self::BF16,
            Dtype::F64 => Self::F64,
            Dtype::I32 => Self::I32,
            Dtype::I64 => Self::I64,
            Dtype::U16 => Self::U16,
            Dtype::U8 => Self::U8,
            _ => Self::Other,
        }
    }

    /// Lower-case short name (`f32`, `f16`, `bf16`, …).
    pub fn name(self) -> &'static str {
        match self {
            Self::F32 => "f32",
            Self::F16 => "f16",
            Self::BF16 => "bf16",
            Self::F64 => "f64",
            Self::I32 => "i32",
            Self::I64 => "i64",
            Self::U16 => "u16",
            Self::U8 => "u8",
            Self::Other => "other",
        }
    }

    /// Bytes per element (0 for `Other`).
    pub fn size(self) -> usize {
        match self {
            Self::F64 | Self::I64 => 8,
            Self::F32 | Self::I32 => 4,
            Self::F16 | Self::BF16 | Self::U16 => 2,
            Self::U8 => 1,
            Self::Other => 0,
        }
    }
}

/// Index entry of one tensor: dtype, shape and byte range inside the mapped file.
#[derive(Debug, Clone)]
pub struct TensorEntry {
    /// Stored element type.
    pub dtype: StoredDtype,
    /// Shape, outermost first.
    pub shape: Vec<usize>,
    start: usize,
    end: usize,
}

impl TensorEntry {
    /// Number of elements (saturating at `usize::MAX`; the container check guarantees a stored
    /// tensor's count fits its byte range).
    pub fn numel(&self) -> usize {
        self.shape.iter().fold(1usize, |a, &d| a.saturating_mul(d))
    }
}

/// An opened safetensors file: the mapping, the `__metadata__` and a name-sorted tensor index.
///
/// The file must not be truncated by another process while it is open (the mapping would fault);
/// readers copy what they keep, so the file can be dropped right after loading.
pub struct TensorFile {
    path: PathBuf,
    map: memmap2::Mmap,
    /// `__metadata__` string pairs (empty if absent).
    pub metadata: BTreeMap<String, String>,
    /// Every tensor, sorted by name.
    pub tensors: BTreeMap<String, TensorEntry>,
}

impl TensorFile {
    /// Open, map and validate `path` (header, offsets, full coverage of the data).
    pub fn open(path: &Path) -> Result<Self, LoadError> {
        let io = |source| LoadError::Io { path: path.to_path_buf(), source };
        if let Some(kind) = crate::error::not_a_regular_file(path).map_err(io)? {
            return Err(LoadError::NotAFile { path: path.to_path_buf(), kind });
        }
        let file = File::open(path).map_err(io)?;
        // SAFETY: the mapping is read-only and private to this process; the contract above
        // forbids truncating the file while it is open, and every access goes through ranges
        // validated against the mapping's length below.
        let map = unsafe { memmap2::Mmap::map(&file) }.map_err(io)?;
        let container = |e: safetensors::SafeTensorError| LoadError::Container {
            path: path.to_path_buf(),
            reason: e.to_string(),
        };
        SafeTensors::deserialize(&map).map_err(container)?;
        let (header_len, meta) = SafeTensors::read_metadata(&map).map_err(container)?;
        let base = 8 + header_len;
        let mut tensors = BTreeMap::new();
        for (name, info) in meta.tensors() {
            let (s, e) = info.data_offsets;
            let entry = TensorEntry {
                dtype: StoredDtype::from_st(info.dtype),
                shape: info.shape.clone(),
                start: base + s,
                end: base + e,
            };
            if entry.end > map.len() || entry.start > entry.end {
                return Err(LoadError::Container {
                    path: path.to_path_buf(),
                    reason: format!("tensor `{name}` lies outside the file"),
                });
            }
            tensors.insert(name, entry);
        }
        let metadata = meta.metadata().clone().unwrap_or_default().into_iter().collect();
        Ok(Self { path: path.to_path_buf(), map, metadata, tensors })
    }

    /// The path this file was opened from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Raw little-endian bytes of a tensor.
    pub fn bytes(&self, e: &TensorEntry) -> &[u8] {
        &self.map[e.start..e.end]
    }

    /// A metadata value, or an error naming the missing key.
    pub fn meta(&self, key: &str) -> Result<&str, LoadError> {
        self.metadata.get(key).map(String::as_str).ok_or_else(|| LoadError::Metadata {
            path: self.path.clone(),
            key: key.to_string(),
            reason: "missing".to_string(),
        })
    }

    /// The index entry of `name`, or an error naming it.
    pub fn entry(&self, name: &str) -> Result<&TensorEntry, LoadError> {
        self.tensors.get(name).ok_or_else(|| LoadError::MissingTensor {
            path: self.path.clone(),
            name: name.to_string(),
        })
    }

    /// Tensor `name` converted to f32 (from f32, f16, bf16 or f64), with its shape checked if
    /// `shape` is given.
    pub fn f32(&self, name: &str, shape: Option<&[usize]>) -> Result<Vec<f32>, LoadError> {
        let e = self.entry(name)?;
        self.check_shape(name, e, shape)?;
        let b = self.bytes(e);
        Ok(match e.dtype {
            StoredDtype::F32 => {
                b.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
            }
            StoredDtype::F16 => {
                let h: Vec<f16> = b
                    .chunks_exact(2)
                    .map(|c| f16::from_bits(u16::from_le_bytes([c[0], c[1]])))
                    .collect();
                let mut out = vec![0.0; h.len()];
                partdex_kernels::convert::f16_to_f32(&h, &mut out);
                out
            }
            StoredDtype::BF16 => {
                let h: Vec<bf16> = b
                    .chunks_exact(2)
                    .map(|c| bf16::from_bits(u16::from_le_bytes([c[0], c[1]])))
                    .collect();
                let mut out = vec![0.0; h.len()];
                partdex_kernels::convert::bf16_to_f32(&h, &mut out);
                out
            }
            StoredDtype::F64 => b
                .chunks_exact(8)
                .map(|c| {
                    f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]) as f32
                })
                .collect(),
            other => return Err(self.dtype_err(name, other, "f32, f16, bf16 or f64")),
        })
    }

    /// Tensor `name` as f64 (from f64 or f32).
    pub fn f64(&self, name: &str, shape: Option<&[usize]>) -> Result<Vec<f64>, LoadError> {
        let e = self.entry(name)?;
        self.check_shape(name, e, shape)?;
        let b = self.bytes(e);
        Ok(match e.dtype {
            StoredDtype::F64 => b
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
                .collect(),
            StoredDtype::F32 => b
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f64)
                .collect(),
            other => return Err(self.dtype_err(name, other, "f64 or f32")),
        })
    }

    /// Tensor `name` as i64 (from i32, i64, u16 or u8).
    pub fn int(&self, name: &str, shape: Option<&[usize]>) -> Result<Vec<i64>, LoadError> {
        let e = self.entry(name)?;
        self.check_shape(name, e, shape)?;
        let b = self.bytes(e);
        Ok(match e.dtype {
            StoredDtype::I32 => b
                .chunks_exact(4)
                .map(|c| i32::from_le_bytes([c[0], c[1], c[2], c[3]]) as i64)
                .collect(),
            StoredDtype::I64 => b
                .chunks_exact(8)
                .map(|c| i64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
                .collect(),
            StoredDtype::U16 => {
                b.chunks_exact(2).map(|c| u16::from_le_bytes([c[0], c[1]]) as i64).collect()
            }
            StoredDtype::U8 => b.iter().map(|&v| v as i64).collect(),
            other => return Err(self.dtype_err(name, other, "i32, i64, u16 or u8")),
        })
    }

    fn check_shape(
        &self,
        name: &str,
        e: &TensorEntry,
        shape: Option<&[usize]>,
    ) -> Result<(), LoadError> {
        match shape {
            Some(s) if s != e.shape.as_slice() => Err(LoadError::Shape {
                path: self.path.clone(),
                name: name.to_string(),
                found: e.shape.clone(),
                expected: s.to_vec(),
            }),
            _ => Ok(()),
        }
    }

    fn dtype_err(&self, name: &str, found: StoredDtype, expected: &str) -> LoadError {
        LoadError::Dtype {
            path: self.path.clone(),
            name: name.to_string(),
            found: found.name().to_string(),
            expected: expected.to_string(),
        }
    }
}
