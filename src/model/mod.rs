//! The PartDexTOG network, mirroring the reference module tree (`tools/partdex_ref/model.py`):
//! [`encoder::PointEncoder`] (`obj_encoder`, `part_encoder`), [`text::TextCrossAttention`]
//! (`text_xattn`) with `cond_proj`, and the denoiser [`denoiser::EpsModel`] (`eps_model`).
//!
//! Every module has a `load` from a `Loader` scoped to its prefix (the reference module's
//! attribute path, e.g. `eps_model.layers.3.transformer_blocks.0`) and a forward pass; building
//! a model checks that the tensors read are exactly the configuration's tensor list
//! ([`ModelConfig::tensor_specs`]), so the loaders and the file format cannot drift apart.
//!
//! Built once from [`ModelWeights`] by name, with weights packed for the kernels, BatchNorm
//! folded into the encoders' convolutions, `attn1` collapsed to one matrix (`to_out ∘ to_v`,
//! exact for one token) and the time-embedding path tabulated for every step. A `Model` is
//! immutable and shared (`Arc`) by every worker; all scratch lives in the caller's workspaces.

pub mod denoiser;
pub mod encoder;
mod loader;
pub mod normalizer;
pub mod text;

use partdex_kernels::cpu::Isa;

use crate::bank::Embedding;
use crate::config::ModelConfig;
use crate::diffusion::{PlanStep, Schedule};
use crate::par::Parallel;
use crate::rng::NormalStream;
use crate::weights::ModelWeights;
use denoiser::{DenoiserWorkspace, KvCache, KvSlot};
use encoder::EncoderWorkspace;
pub(crate) use loader::Loader;
pub use loader::{ModelError, WeightStorage};
use text::TextWorkspace;

/// The network, ready to run. The submodules mirror the reference module tree and are public
/// for tests and benchmarks; the engine uses only the methods below.
#[derive(Debug)]
pub struct Model {
    /// Sizes.
    pub config: ModelConfig,
    /// Kernel instruction set every call uses (detected at start-up).
    pub isa: Isa,
    /// `obj_encoder`.
    pub obj_encoder: encoder::PointEncoder,
    /// `part_encoder` (`None` when `share_encoders`: the object encoder runs on parts, with the
    /// part radii).
    pub part_encoder: Option<encoder::PointEncoder>,
    /// `text_xattn` and `cond_proj`.
    pub text: text::TextCrossAttention,
    /// `eps_model`.
    pub eps_model: denoiser::EpsModel,
    /// Schedule coefficients.
    pub schedule: Schedule,
    /// `normalizer`.
    pub normalizer: normalizer::Normalizer,
    /// Model identifier (from the weights' metadata).
    pub model_id: String,
    /// What the weights were trained on (the metadata's `trained_on`).
    pub trained_on: String,
}

/// Scratch of one part's condition ([`Model::part_condition`]): the text cross-attention's, the
/// context tokens and the key/value projection's (one per worker thread).
#[derive(Debug)]
pub struct ConditionWorkspace {
    text: TextWorkspace,
    ctx: Vec<f32>,
    kv: Vec<f32>,
}

impl Model {
    /// Build the network from validated weights. Fails if a tensor is missing, or if the
    /// tensors read differ from the configuration's tensor list.
    pub fn new(w: &ModelWeights, storage: WeightStorage, isa: Isa) -> Result<Self, ModelError> {
        let c = &w.config;
        let read = loader::ReadLog::default();
        let root = Loader::root(w, storage, &read);
        let obj_encoder = encoder::PointEncoder::load(&root.pp("obj_encoder"), c)?;
        let part_encoder = if c.share_encoders {
            None
        } else {
            Some(encoder::PointEncoder::load(&root.pp("part_encoder"), c)?)
        };
        let schedule = Schedule::new(&w.schedule).map_err(ModelError::Schedule)?;
        let text = text::TextCrossAttention::load(&root, c)?;
        let eps_model = denoiser::EpsModel::load(&root.pp("eps_model"), c, schedule.t, isa)?;
        let normalizer = normalizer::Normalizer::load(&root.pp("normalizer"))?;
        read.check_against(&c.tensor_specs())?;
        Ok(Self {
            config: c.clone(),
            isa,
            obj_encoder,
            part_encoder,
            text,
            eps_model,
            schedule,
            normalizer,
            model_id: w.meta.model_id.clone(),
            trained_on: w.meta.trained_on.clone(),
        })
    }

    /// The encoder used for parts (the object encoder when `share_encoders`).
    pub fn part_encoder(&self) -> &encoder::PointEncoder {
        self.part_encoder.as_ref().unwrap_or(&self.obj_encoder)
    }

    /// Radii (m) the part encoder runs with, one per layer.
    pub fn part_radii(&self) -> &[f64] {
        &self.config.sa_radius_part
    }

    /// A workspace for either encoder (both have the same layer sizes).
    pub fn encoder_workspace(&self) -> EncoderWorkspace {
        self.obj_encoder.workspace()
    }

    /// Encode the object's `n_points` points (m) with `obj_encoder` and the object radii;
    /// returns the geometry tokens (`tokens × context_dim`, in `ws`).
    pub fn encode_object<'w>(
        &self,
        points: &[[f32; 3]],
        ws: &'w mut EncoderWorkspace,
    ) -> &'w [f32] {
        self.obj_encoder.encode(self.isa, points, &self.config.sa_radius, ws);
        ws.tokens()
    }

    /// Encode one part's `n_points` points (m) with the part encoder and the part radii (also
    /// when `share_encoders` makes it the object encoder); returns the geometry tokens.
    pub fn encode_part<'w>(&self, points: &[[f32; 3]], ws: &'w mut EncoderWorkspace) -> &'w [f32] {
        self.part_encoder().encode(self.isa, points, self.part_radii(), ws);
        ws.tokens()
    }

    /// A workspace for [`Model::part_condition`].
    pub fn condition_workspace(&self) -> ConditionWorkspace {
        let mc = self.max_context();
        ConditionWorkspace {
            text: self.text.workspace(),
            ctx: vec![0.0; mc * self.config.context_dim],
            kv: vec![0.0; self.eps_model.kv_scratch_len(mc)],
        }
    }

    /// Geometry tokens per encoded cloud and their width (`context_dim`).
    pub fn token_shape(&self) -> (usize, usize) {
        self.obj_encoder.out_shape()
    }

    /// Scratch of [`Model::denoise_step`] for up to `max_batch` candidates on `threads` threads.
    pub fn denoiser_workspace(&self, max_batch: usize, threads: usize) -> DenoiserWorkspace {
        self.eps_model.workspace(max_batch, self.max_context(), threads)
    }

    /// A key/value cache for up to `parts` part conditions.
    pub fn kv_cache(&self, parts: usize) -> KvCache {
        self.eps_model.kv_cache(parts, self.max_context())
    }

    /// One part's condition, ready for the denoiser: its context tokens
    /// ([`Model::context`]) projected to every block's `attn2` keys and values in `slot`.
    /// `category` / `part`: the category–task and part description embeddings.
    pub fn part_condition(
        &self,
        obj_geo: &[f32],
        part_geo: &[f32],
        category: &Embedding<'_>,
        part: &Embedding<'_>,
        ws: &mut ConditionWorkspace,
        slot: &mut KvSlot,
    ) {
        let ConditionWorkspace { text, ctx, kv } = ws;
        let (c, p) = (category, part);
        let m = self.context(obj_geo, part_geo, c.data, c.tokens, p.data, p.tokens, text, ctx);
        self.eps_model.fill_kv_slot(self.isa, ctx, m, slot, kv);
    }

    /// Steps T of the sampler.
    pub fn steps(&self) -> usize {
        self.schedule.t
    }

    /// Width of the grasp vector (61).
    pub fn d_x(&self) -> usize {
        self.eps_model.d_x()
    }

    /// One sampler step for `b` candidates (docs/MODEL.md, "Samplers"): ε̂ at the step's
    /// timestep of the normalised grasps `x` (`b × d_x`; candidate c conditioned on `kv` slot
    /// `slot_of[c]`) into `eps`, then every candidate's update in place with its next noise
    /// vector from `noise[c]` (none on the last step), drawn through `z` (`d_x`).
    #[allow(clippy::too_many_arguments)]
    pub fn denoise_step(
        &self,
        par: &dyn Parallel,
        step: &PlanStep,
        b: usize,
        x: &mut [f32],
        slot_of: &[usize],
        kv: &KvCache,
        ws: &mut DenoiserWorkspace,
        eps: &mut [f32],
        noise: &mut [NormalStream],
        z: &mut [f32],
    ) {
        let d_x = self.d_x();
        self.eps_model.forward(
            self.isa,
            par,
            &x[..b * d_x],
            b,
            step.t,
            slot_of,
            kv,
            ws,
            &mut eps[..b * d_x],
        );
        for c in 0..b {
            if step.draws {
                noise[c].fill(&mut z[..d_x]);
            }
            step.apply(&mut x[c * d_x..(c + 1) * d_x], &eps[c * d_x..(c + 1) * d_x], &z[..d_x]);
        }
    }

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
