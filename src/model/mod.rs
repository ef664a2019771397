//! The PartDexTOG network, mirroring the reference module tree (`tools/partdex_ref/model.py`):
//! [`encoder::PointEncoder`] (`obj_encoder`, `part_encoder`), [`text::TextCrossAttention`]
//! (`text_xattn`) with `cond_proj`, and the denoiser [`denoiser::EpsModel`] (`eps_model`).
//!
//! Built once from [`ModelWeights`] by name, with weights packed for the kernels, BatchNorm
//! folded into the encoders' convolutions, `attn1` collapsed to one matrix (`to_out ∘ to_v`,
//! exact for one token) and the time-embedding path tabulated for every step. A `Model` is
//! immutable and shared (`Arc`) by every worker; all scratch lives in the caller's workspaces.

pub mod denoiser;
pub mod encoder;
pub mod text;

use partdex_kernels::cpu::Isa;
use partdex_kernels::gemm::{PackedLinear, Storage};

use crate::config::ModelConfig;
use crate::diffusion::Schedule;
use crate::weights::ModelWeights;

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
    /// The diffusion schedule is unusable.
    #[error("diffusion schedule: {0}")]
    Schedule(String),
}

/// The network, ready to run.
#[derive(Debug)]
pub struct Model {
    /// Sizes.
    pub config: ModelConfig,
    /// Kernel instruction set every call uses (detected at start-up).
    pub isa: Isa,
    /// Object encoder.
    pub obj_encoder: encoder::PointEncoder,
    /// Part encoder (`None` when `share_encoders`: the object encoder with part radii is used).
    pub part_encoder: Option<encoder::PointEncoder>,
    /// Category–part text cross-attention and `cond_proj`.
    pub text: text::TextCrossAttention,
    /// Denoiser.
    pub eps_model: denoiser::EpsModel,
    /// Schedule coefficients.
    pub schedule: Schedule,
    /// `normalizer.offset` (d_x).
    pub offset: Vec<f32>,
    /// `normalizer.scale` (d_x).
    pub scale: Vec<f32>,
    /// Model identifier (from the weights' metadata).
    pub model_id: String,
    /// What the weights were trained on (the metadata's `trained_on`).
    pub trained_on: String,
}

pub(crate) struct Loader<'a> {
    pub w: &'a ModelWeights,
    pub storage: WeightStorage,
}

impl Loader<'_> {
    pub fn f32(&self, name: &str) -> Result<&[f32], ModelError> {
        self.w
            .get(name)
            .map(|t| t.data.as_slice())
            .ok_or_else(|| ModelError::Missing(name.to_string()))
    }

    pub fn storage_of(&self, name: &str) -> Storage {
        use crate::tensor_file::StoredDtype;
        match self.storage {
            WeightStorage::F32 => Storage::F32,
            WeightStorage::F16 => Storage::F16,
            WeightStorage::BF16 => Storage::BF16,
            WeightStorage::AsStored => match self.w.get(name).map(|t| t.stored) {
                Some(StoredDtype::F16) => Storage::F16,
                Some(StoredDtype::BF16) => Storage::BF16,
                _ => Storage::F32,
            },
        }
    }

    /// `{prefix}.weight` (`[n, k, …]`) and `{prefix}.bias` (if `bias`) as a packed linear.
    pub fn linear(&self, prefix: &str, bias: bool) -> Result<PackedLinear, ModelError> {
        let wname = format!("{prefix}.weight");
        let t = self.w.get(&wname).ok_or_else(|| ModelError::Missing(wname.clone()))?;
        let (n, k) = (t.shape[0], t.shape[1..].iter().product());
        let b = if bias { Some(self.f32(&format!("{prefix}.bias"))?) } else { None };
        Ok(PackedLinear::new(&t.data, n, k, b, self.storage_of(&wname)))
    }
}

impl Model {
    /// Build the network from validated weights.
    pub fn new(w: &ModelWeights, storage: WeightStorage, isa: Isa) -> Result<Self, ModelError> {
        let l = Loader { w, storage };
        let c = &w.config;
        let obj_encoder = encoder::PointEncoder::load(&l, "obj_encoder", c, &c.sa_radius)?;
        let part_encoder = if c.share_encoders {
            None
        } else {
            Some(encoder::PointEncoder::load(&l, "part_encoder", c, &c.sa_radius_part)?)
        };
        let schedule = Schedule::new(&w.schedule).map_err(ModelError::Schedule)?;
        let text = text::TextCrossAttention::load(&l, c)?;
        let eps_model = denoiser::EpsModel::load(&l, c, schedule.t, isa)?;
        Ok(Self {
            config: c.clone(),
            isa,
            obj_encoder,
            part_encoder,
            text,
            eps_model,
            schedule,
            offset: l.f32("normalizer.offset")?.to_vec(),
            scale: l.f32("normalizer.scale")?.to_vec(),
            model_id: w.meta.model_id.clone(),
            trained_on: w.meta.trained_on.clone(),
        })
    }

    /// The encoder used for parts, with its radii.
    pub fn part_encoder(&self) -> &encoder::PointEncoder {
        self.part_encoder.as_ref().unwrap_or(&self.obj_encoder)
    }

    /// Radii the part encoder runs with.
    pub fn part_radii(&self) -> &[f64] {
        &self.config.sa_radius_part
    }

    /// Bytes of packed weights the denoiser streams per step (live weights only).
    pub fn denoiser_step_bytes(&self) -> usize {
        self.eps_model.step_weight_bytes()
    }
}

impl Model {
    /// Context tokens of one part (docs/MODEL.md, "Condition") into `ctx` (`m × context_dim`): the object's
    /// geometry tokens, the part's, then `cond_proj(F_cat_part)` for the category rows that are
    /// not masked. Returns `m` (= `2·tokens + rows`). `f_cat`/`f_part`: real tokens only.
    #[allow(clippy::too_many_arguments)]
    pub fn context(
        &self,
        obj_geo: &[f32],
        part_geo: &[f32],
        f_cat: &[f32],
        cat_tokens: usize,
        f_part: &[f32],
        part_tokens: usize,
        ws: &mut text::TextWorkspace,
        ctx: &mut [f32],
    ) -> usize {
        let c = self.config.context_dim;
        let (g, _) = self.obj_encoder.out_shape();
        ctx[..g * c].copy_from_slice(&obj_geo[..g * c]);
        ctx[g * c..2 * g * c].copy_from_slice(&part_geo[..g * c]);
        let rows = self.text.forward(
            self.isa,
            f_cat,
            cat_tokens,
            f_part,
            part_tokens,
            ws,
            &mut ctx[2 * g * c..],
            c,
        );
        2 * g + rows
    }

    /// Largest context this model produces (`2·tokens + text_len`).
    pub fn max_context(&self) -> usize {
        2 * self.obj_encoder.out_shape().0 + self.config.text_len
    }
}
