//! Typed errors of file loading (model, bank, hand, PLY and fixture files).

use std::path::PathBuf;

/// Why a file (weights, bank, hand, object) was refused. Every variant names the file and, where
/// there is one, the offending tensor, metadata key or field.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The file could not be opened or read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// File path.
        path: PathBuf,
        /// Underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The path is not a regular file (a directory, `/dev/null`, a FIFO).
    #[error("{path}: is not a regular file ({kind})")]
    NotAFile {
        /// File path.
        path: PathBuf,
        /// What it is instead.
        kind: &'static str,
    },
    /// The container is not a valid safetensors file (truncated, corrupt header, bad offsets).
    #[error("{path}: not a valid safetensors file: {reason}")]
    Container {
        /// File path.
        path: PathBuf,
        /// What the parser reported.
        reason: String,
    },
    /// A required `__metadata__` key is missing or has a bad value.
    #[error("{path}: metadata `{key}`: {reason}")]
    Metadata {
        /// File path.
        path: PathBuf,
        /// Metadata key.
        key: String,
        /// What is wrong with it.
        reason: String,
    },
    /// An expected tensor is absent.
    #[error("{path}: tensor `{name}` is missing")]
    MissingTensor {
        /// File path.
        path: PathBuf,
        /// Tensor name.
        name: String,
    },
    /// A tensor has the wrong shape.
    #[error("{path}: tensor `{name}` has shape {found:?}, expected {expected:?}")]
    Shape {
        /// File path.
        path: PathBuf,
        /// Tensor name.
        name: String,
        /// Shape in the file.
        found: Vec<usize>,
        /// Shape the configuration implies.
        expected: Vec<usize>,
    },
    /// A tensor has a dtype this reader does not accept.
    #[error("{path}: tensor `{name}` has dtype {found}, expected {expected}")]
    Dtype {
        /// File path.
        path: PathBuf,
        /// Tensor name.
        name: String,
        /// Dtype in the file.
        found: String,
        /// Accepted dtypes.
        expected: String,
    },
    /// A tensor that the configuration does not have (refused unless unknown tensors are allowed).
    #[error("{path}: unexpected tensor `{name}` (not part of this configuration)")]
    UnexpectedTensor {
        /// File path.
        path: PathBuf,
        /// Tensor name.
        name: String,
    },
    /// A tensor's values are unusable (non-finite, out of range, inconsistent).
    #[error("{path}: tensor `{name}`: {reason}")]
    BadValues {
        /// File path.
        path: PathBuf,
        /// Tensor name.
        name: String,
        /// What is wrong.
        reason: String,
    },
    /// The model configuration is inconsistent.
    #[error("{path}: config: {reason}")]
    Config {
        /// File path (or a preset name).
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

/// What a path that is not a regular file is, for errors ("a directory", …).
fn kind_of(meta: &std::fs::Metadata) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    let t = meta.file_type();
    if t.is_dir() {
        "a directory"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// What `path` is when it is not a regular file (`Some("a FIFO")`), read from its metadata
/// before anything opens it: opening a FIFO for reading would wait for a writer. `None` for a
/// regular file.
pub(crate) fn not_a_regular_file(path: &std::path::Path) -> std::io::Result<Option<&'static str>> {
    let meta = std::fs::metadata(path)?;
    Ok((!meta.is_file()).then(|| kind_of(&meta)))
}
