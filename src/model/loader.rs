//! Tensors by prefixed name: a [`Loader`] is scoped to one module of the reference tree
//! (`obj_encoder.sa.0.mlp.1`), [`Loader::pp`] descends into a submodule, and every name read is
//! logged so that [`ReadLog::check_against`] can compare the names the modules read with the
//! format's tensor list.

use std::cell::RefCell;
use std::collections::BTreeSet;
use std::fmt::Display;

use partdex_kernels::gemm::{PackedLinear, Storage};

use crate::config::TensorSpec;
use crate::tensor_file::StoredDtype;
use crate::weights::{ModelWeights, Tensor};

/// How packed weights are stored in memory.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WeightStorage {
    /// The file's dtype: f16/bf16 files stay half-size and are widened in the kernels.
    #[default]
    AsStored,
    /// Always f32.
    F32,
    /// Always f16.
    F16,
    /// Always bf16.
    BF16,
}

/// Why a model could not be built (inconsistent weights; the loader normally catches these).
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A tensor the builder needs is absent.
    #[error("model weights lack tensor `{0}`")]
    Missing(String),
    /// A tensor of the configuration's tensor list was never read by the builder (the loaders
    /// and [`crate::config::ModelConfig::tensor_specs`] disagree: a defect of this crate, not of the file).
    #[error("tensor `{0}` of the format is not used by the model")]
    Unread(String),
    /// The builder read a tensor the configuration's tensor list does not name.
    #[error("the model reads tensor `{0}`, which the format does not list")]
    Unlisted(String),
    /// The diffusion schedule is unusable.
    #[error("diffusion schedule: {0}")]
    Schedule(String),
}

/// The names read while building one model.
#[derive(Debug, Default)]
pub(crate) struct ReadLog(RefCell<BTreeSet<String>>);

impl ReadLog {
    /// The names read must be exactly those of `specs`: a listed tensor nobody reads is
    /// [`ModelError::Unread`], a read tensor the list lacks is [`ModelError::Unlisted`].
    pub fn check_against(&self, specs: &[TensorSpec]) -> Result<(), ModelError> {
        let read = self.0.borrow();
        let listed: BTreeSet<&str> = specs.iter().map(|s| s.name.as_str()).collect();
        if let Some(name) = listed.iter().find(|n| !read.contains(**n)) {
            return Err(ModelError::Unread(name.to_string()));
        }
        if let Some(name) = read.iter().find(|n| !listed.contains(n.as_str())) {
            return Err(ModelError::Unlisted(name.clone()));
        }
        Ok(())
    }
}

/// Weights seen from one module: names are relative to `prefix`.
pub(crate) struct Loader<'a> {
    w: &'a ModelWeights,
    storage: WeightStorage,
    prefix: String,
    log: &'a ReadLog,
}

impl<'a> Loader<'a> {
    /// The root of the module tree.
    pub fn root(w: &'a ModelWeights, storage: WeightStorage, log: &'a ReadLog) -> Self {
        Self { w, storage, prefix: String::new(), log }
    }

    /// The submodule `name` of this one (`name` may be a path like `in_layers.0` or an index).
    pub fn pp(&self, name: impl Display) -> Loader<'a> {
        let prefix = if self.prefix.is_empty() {
            name.to_string()
        } else {
            format!("{}.{name}", self.prefix)
        };
        Loader { w: self.w, storage: self.storage, prefix, log: self.log }
    }

    /// The storage asked for by the caller of [`super::Model::new`].
    pub fn storage(&self) -> WeightStorage {
        self.storage
    }

    fn full(&self, leaf: &str) -> String {
        if self.prefix.is_empty() {
            leaf.to_string()
        } else {
            format!("{}.{leaf}", self.prefix)
        }
    }

    /// Tensor `{prefix}.{leaf}`.
    pub fn tensor(&self, leaf: &str) -> Result<&'a Tensor, ModelError> {
        let name = self.full(leaf);
        let t = self.w.get(&name).ok_or_else(|| ModelError::Missing(name.clone()))?;
        self.log.0.borrow_mut().insert(name);
        Ok(t)
    }

    /// Values of tensor `{prefix}.{leaf}` (f32, row-major).
    pub fn f32(&self, leaf: &str) -> Result<&'a [f32], ModelError> {
        Ok(self.tensor(leaf)?.data.as_slice())
    }

    /// How tensor `{prefix}.{leaf}` is to be packed: the asked storage, or its stored dtype.
    pub fn storage_of(&self, leaf: &str) -> Storage {
        match self.storage {
            WeightStorage::F32 => Storage::F32,
            WeightStorage::F16 => Storage::F16,
            WeightStorage::BF16 => Storage::BF16,
            WeightStorage::AsStored => match self.w.get(&self.full(leaf)).map(|t| t.stored) {
                Some(StoredDtype::F16) => Storage::F16,
                Some(StoredDtype::BF16) => Storage::BF16,
                _ => Storage::F32,
            },
        }
    }

    /// This module as a linear layer: `weight` (`[n, k, …]`) and, if `bias`, `bias`, packed.
    pub fn linear(&self, bias: bool) -> Result<PackedLinear, ModelError> {
        let t = self.tensor("weight")?;
        let (n, k) = (t.shape[0], t.shape[1..].iter().product());
        let b = if bias { Some(self.f32("bias")?) } else { None };
        Ok(PackedLinear::new(&t.data, n, k, b, self.storage_of("weight")))
    }
}
