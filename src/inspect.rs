//! `partdex-infer inspect`: the metadata and tensor table of a model, bank, hand or any other
//! safetensors file, plus the result of validating it as what it claims to be.

use std::fmt::Write as _;
use std::path::Path;

use serde_json::json;

use crate::error::LoadError;
use crate::tensor_file::TensorFile;
use crate::weights::{LoadOptions, ModelWeights, MODEL_FORMAT};

/// What kind of file the metadata says this is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum FileKind {
    /// A `partdex/1` model file.
    Model,
    /// A `partdex-bank/1` description bank.
    Bank,
    /// A MANO-format hand file (has `v_template` and `J_regressor`).
    Hand,
    /// Any other safetensors file.
    Other,
}

impl FileKind {
    /// Lower-case name.
    pub(crate) fn name(self) -> &'static str {
        match self {
            FileKind::Model => "model",
            FileKind::Bank => "bank",
            FileKind::Hand => "hand",
            FileKind::Other => "safetensors",
        }
    }
}

/// Classify an opened file by its metadata and tensor names.
pub(crate) fn kind_of(f: &TensorFile) -> FileKind {
    match f.metadata.get("format").map(String::as_str) {
        Some(MODEL_FORMAT) => FileKind::Model,
        Some("partdex-bank/1") => FileKind::Bank,
        _ if f.tensors.contains_key("v_template") && f.tensors.contains_key("J_regressor") => {
            FileKind::Hand
        }
        _ => FileKind::Other,
    }
}

/// The rendered report of one file and whether it passed validation.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// The report, as text or JSON.
    pub text: String,
    /// `false` when the file claims to be a model, bank or hand and fails that loader's checks
    /// (the report then says `INVALID: …`); `true` otherwise, including files of no partdex kind.
    pub valid: bool,
}

/// Exit status of `partdex-infer inspect` for a file that was read but is INVALID.
pub const EXIT_INVALID: u8 = 2;

/// Render the report of `path` as text (`json = false`) or JSON. Errors only when the file cannot
/// be read as safetensors at all; a readable file that fails validation is a report with
/// `valid = false`.
pub fn report(path: &Path, json_out: bool) -> Result<Report, LoadError> {
    let f = TensorFile::open(path)?;
    let kind = kind_of(&f);
    let validation = match kind {
        FileKind::Model => ModelWeights::load(path, LoadOptions::default()).map(|w| {
            let params: usize = w.iter().map(|(_, t)| t.data.len()).sum();
            format!("ok: {} tensors, {} values, config and schedule valid", w.len(), params)
        }),
        FileKind::Bank => crate::bank::Bank::load(path).map(|b| {
            let cats: Vec<&str> = b.categories().collect();
            format!("ok: {} categories ({}), text_dim {}", cats.len(), cats.join(", "), b.text_dim)
        }),
        FileKind::Hand => crate::hand::HandModel::load(path).map(|h| {
            format!("ok: {} vertices, {} faces, side {}", h.n_verts, h.faces.len(), h.side)
        }),
        FileKind::Other => Ok("not validated (not a partdex model, bank or hand)".to_string()),
    };
    let valid = validation.is_ok();
    let validation = match validation {
        Ok(s) => s,
        Err(e) => format!("INVALID: {e}"),
    };
    let total_bytes: usize = f
        .tensors
        .values()
        .map(|e| e.numel().saturating_mul(e.dtype.size()))
        .fold(0, usize::saturating_add);
    if json_out {
        let tensors: Vec<_> = f
            .tensors
            .iter()
            .map(|(n, e)| json!({"name": n, "dtype": e.dtype.name(), "shape": e.shape}))
            .collect();
        let v = json!({
            "path": path.display().to_string(),
            "kind": kind.name(),
            "metadata": f.metadata,
            "tensors": tensors,
            "tensor_bytes": total_bytes,
            "validation": validation,
        });
        return Ok(Report { text: serde_json::to_string_pretty(&v).unwrap_or_default(), valid });
    }
    let mut s = String::new();
    let _ = writeln!(s, "file        {}", path.display());
    let _ = writeln!(s, "kind        {}", kind.name());
    let _ = writeln!(s, "validation  {validation}");
    let _ = writeln!(s, "\nmetadata");
    for (k, v) in &f.metadata {
        let shown = if v.len() > 240 {
            format!("{}… ({} bytes)", &v[..floor_char(v, 240)], v.len())
        } else {
            v.clone()
        };
        let _ = writeln!(s, "  {k:<16} {shown}");
    }
    let width = f.tensors.keys().map(String::len).max().unwrap_or(6).max(6);
    let _ = writeln!(s, "\n  {:<width$}  {:<5}  shape", "tensor", "dtype");
    for (n, e) in &f.tensors {
        let _ = writeln!(s, "  {n:<width$}  {:<5}  {:?}", e.dtype.name(), e.shape);
    }
    let _ = writeln!(s, "\n{} tensors, {} bytes of tensor data", f.tensors.len(), total_bytes);
    Ok(Report { text: s, valid })
}

fn floor_char(s: &str, mut i: usize) -> usize {
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}
