//! Model configuration (docs/MODEL.md, "Configuration"), its presets, and the list of tensors it implies (docs/FORMATS.md, "Model weights").
//!
//! The weights file stores the configuration as JSON in `__metadata__["config"]`; the runtime
//! reads every size from there. The presets mirror `tools/partdex_ref/config.py`.

use serde::{Deserialize, Serialize};

/// GroupNorm groups in the denoiser (fixed by docs/MODEL.md, "Denoiser").
pub const GN_GROUPS: usize = 32;

/// Upper bounds of the sizes in a model file's config and schedule, checked at load before
/// anything is allocated (table with reasons: docs/FORMATS.md, "Config bounds"). Lower bounds are
/// 1 unless stated.
pub mod bounds {
    /// Points per cloud fed to each encoder (8× the paper's 2048).
    pub const MAX_N_POINTS: usize = 16_384;
    /// Set-abstraction layers (the paper has 4).
    pub const MAX_SA_LAYERS: usize = 8;
    /// FPS centroids per layer (4× the paper's 1024).
    pub const MAX_SA_NPOINT: usize = 4096;
    /// Neighbours per centroid (4× the paper's 32).
    pub const MAX_SA_NSAMPLE: usize = 128;
    /// Ball-query radius (m); sample objects fit in a 40 cm box.
    pub const MAX_RADIUS_M: f64 = 1.0;
    /// Widths per shared MLP (the paper has 3).
    pub const MAX_MLP_DEPTH: usize = 8;
    /// Any layer width: SA widths, `xattn_dim`, `d_model`, `context_dim` (4× the paper's 512).
    pub const MAX_WIDTH: usize = 2048;
    /// Token width of the descriptions (the widest common encoders: 4096).
    pub const MAX_TEXT_DIM: usize = 4096;
    /// Tokens per description (BERT's 512 positions).
    pub const MAX_TEXT_LEN: usize = 512;
    /// `time_embed_mult`, `ff_mult` (the paper: 2).
    pub const MAX_MULT: usize = 8;
    /// Denoiser blocks (4× the paper's 4).
    pub const MAX_BLOCKS: usize = 16;
    /// Attention heads.
    pub const MAX_HEADS: usize = 64;
    /// Width per head.
    pub const MAX_DIM_HEAD: usize = 256;
    /// Attention inner width heads × dim_head (8× the paper's 512).
    pub const MAX_INNER: usize = 4096;
    /// Diffusion steps T (DDPM's 1000; the shipped schedule has 100).
    pub const MAX_STEPS: usize = 1000;
    /// Values of all tensors together (2²⁸ ≈ 268 M, 11× the paper's 23.8 M; 1 GiB as f32).
    pub const MAX_PARAMETERS: usize = 1 << 28;
    /// f32 values of [`super::ModelConfig::buffer_floats`] at T = [`MAX_STEPS`] (2²⁶, 256 MiB;
    /// the paper needs about 8.1 M).
    pub const MAX_BUFFER_FLOATS: usize = 1 << 26;
    /// [`super::ModelConfig::encoder_macs`] (2³², 11× the paper's 374 M).
    pub const MAX_ENCODER_MACS: usize = 1 << 32;
}

/// Sizes of the network. Field meanings as in docs/MODEL.md, "Configuration"; lengths in metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// Points per cloud fed to each encoder.
    pub n_points: usize,
    /// FPS centroids per set-abstraction layer.
    pub sa_npoint: Vec<usize>,
    /// Ball-query radius per layer, object encoder (m).
    pub sa_radius: Vec<f64>,
    /// Ball-query radius per layer, part encoder (m).
    pub sa_radius_part: Vec<f64>,
    /// Neighbours per centroid.
    pub sa_nsample: Vec<usize>,
    /// Shared-MLP widths per layer.
    pub sa_mlps: Vec<Vec<usize>>,
    /// Token width of the description embeddings (T_d).
    pub text_dim: usize,
    /// Maximum tokens per description (padding/truncation length).
    pub text_len: usize,
    /// Width of the category–part cross-attention.
    pub xattn_dim: usize,
    /// Whether padded text tokens are masked.
    pub text_mask: bool,
    /// Grasp vector width (61).
    pub d_x: usize,
    /// Denoiser width.
    pub d_model: usize,
    /// Time embedding width = d_model × this.
    pub time_embed_mult: usize,
    /// [ResBlock, SpatialTransformer] pairs.
    pub n_blocks: usize,
    /// Attention heads.
    pub heads: usize,
    /// Width per head.
    pub dim_head: usize,
    /// GEGLU inner width = heads × dim_head × this.
    pub ff_mult: usize,
    /// Condition token width.
    pub context_dim: usize,
    /// Object and part encoders share the `obj_encoder.*` weights.
    pub share_encoders: bool,
}

/// The diffusion schedule stored in `__metadata__["schedule"]` (docs/MODEL.md, "Diffusion").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduleConfig {
    /// Number of steps.
    #[serde(rename = "T")]
    pub t: usize,
    /// β of step 0.
    pub beta_start: f64,
    /// β of step T−1.
    pub beta_end: f64,
    /// Schedule kind; only `linear` exists.
    pub kind: String,
}

impl Default for ScheduleConfig {
    fn default() -> Self {
        Self { t: 100, beta_start: 1e-4, beta_end: 1e-2, kind: "linear".to_string() }
    }
}

/// Role of a tensor, which fixes how the synthesiser fills it (docs/FORMATS.md, "The weight synthesiser").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TensorKind {
    /// Linear/Conv weight.
    Weight,
    /// Linear/Conv bias.
    Bias,
    /// GroupNorm/LayerNorm/BatchNorm γ.
    NormWeight,
    /// GroupNorm/LayerNorm/BatchNorm β.
    NormBias,
    /// BatchNorm running mean.
    BnMean,
    /// BatchNorm running variance.
    BnVar,
    /// `normalizer.offset`.
    Offset,
    /// `normalizer.scale`.
    Scale,
}

/// One tensor the configuration requires.
#[derive(Debug, Clone, PartialEq)]
pub struct TensorSpec {
    /// PyTorch state-dict name.
    pub name: String,
    /// PyTorch shape.
    pub shape: Vec<usize>,
    /// Role.
    pub kind: TensorKind,
    /// Fan-in (in × kernel) for weights and biases, else 0.
    pub fan_in: usize,
}

impl TensorSpec {
    /// Number of elements.
    pub fn numel(&self) -> usize {
        self.shape.iter().product()
    }
}

impl ModelConfig {
    /// The paper's sizes (docs/MODEL.md, "Configuration").
    pub fn paper() -> Self {
        Self {
            n_points: 2048,
            sa_npoint: vec![1024, 256, 64, 16],
            sa_radius: vec![0.02, 0.04, 0.06, 0.08],
            sa_radius_part: vec![0.02, 0.04, 0.06, 0.08],
            sa_nsample: vec![32, 32, 16, 16],
            sa_mlps: vec![
                vec![32, 32, 64],
                vec![64, 64, 128],
                vec![128, 128, 256],
                vec![256, 256, 512],
            ],
            text_dim: 768,
            text_len: 200,
            xattn_dim: 128,
            text_mask: true,
            d_x: 61,
            d_model: 512,
            time_embed_mult: 2,
            n_blocks: 4,
            heads: 8,
            dim_head: 64,
            ff_mult: 2,
            context_dim: 512,
            share_encoders: false,
        }
    }

    /// Toy widths that exercise every code path (tests).
    pub fn tiny() -> Self {
        Self {
            n_points: 256,
            sa_npoint: vec![64, 32, 16, 8],
            sa_radius: vec![0.03, 0.05, 0.08, 0.12],
            sa_radius_part: vec![0.02, 0.04, 0.06, 0.1],
            sa_nsample: vec![8, 8, 8, 4],
            sa_mlps: vec![vec![8, 8, 16], vec![16, 16, 32], vec![32, 32, 48], vec![48, 48, 64]],
            text_dim: 24,
            text_len: 16,
            xattn_dim: 16,
            text_mask: true,
            d_x: 61,
            d_model: 128,
            time_embed_mult: 2,
            n_blocks: 2,
            heads: 2,
            dim_head: 32,
            ff_mult: 2,
            context_dim: 64,
            share_encoders: false,
        }
    }

    /// A CPU-trainable size reading MiniLM (384-wide) banks.
    pub fn compact() -> Self {
        Self {
            n_points: 1024,
            sa_npoint: vec![512, 128, 32, 16],
            sa_radius: vec![0.02, 0.04, 0.06, 0.08],
            sa_radius_part: vec![0.015, 0.03, 0.05, 0.08],
            sa_nsample: vec![32, 32, 16, 16],
            sa_mlps: vec![
                vec![16, 16, 32],
                vec![32, 32, 64],
                vec![64, 64, 128],
                vec![128, 128, 256],
            ],
            text_dim: 384,
            text_len: 64,
            xattn_dim: 128,
            text_mask: true,
            d_x: 61,
            d_model: 256,
            time_embed_mult: 2,
            n_blocks: 4,
            heads: 4,
            dim_head: 64,
            ff_mult: 2,
            context_dim: 256,
            share_encoders: false,
        }
    }

    /// The paper's sizes with a MiniLM (384-wide) bank, like the shipped one.
    pub fn paper_minilm() -> Self {
        Self { text_dim: 384, ..Self::paper() }
    }

    /// A preset by name (`paper`, `paper-minilm`, `tiny`, `compact`).
    pub fn named(name: &str) -> Option<Self> {
        match name {
            "paper" => Some(Self::paper()),
            "paper-minilm" => Some(Self::paper_minilm()),
            "tiny" => Some(Self::tiny()),
            "compact" => Some(Self::compact()),
            _ => None,
        }
    }

    /// Check internal consistency and the size bounds of [`bounds`] (docs/FORMATS.md, "Config
    /// bounds"); the message names the offending field and value. Runs before anything the
    /// sizes imply is allocated: every bound is checked before any product of sizes is formed,
    /// then the derived totals ([`ModelConfig::parameter_count`],
    /// [`ModelConfig::buffer_floats`], [`ModelConfig::encoder_macs`]) against their budgets.
    pub fn validate(&self) -> Result<(), String> {
        self.validate_encoder_sizes()?;
        self.validate_widths()?;
        self.validate_consistency()?;
        // derived totals (every factor is bounded above, so none of these overflow)
        for (what, v, hi) in [
            ("parameter count", self.parameter_count(), bounds::MAX_PARAMETERS),
            (
                "buffer size (f32 values)",
                self.buffer_floats(bounds::MAX_STEPS),
                bounds::MAX_BUFFER_FLOATS,
            ),
            ("encoder multiply-adds per cloud", self.encoder_macs(), bounds::MAX_ENCODER_MACS),
        ] {
            if v > hi {
                return Err(format!("{what} {v} exceeds the budget {hi}"));
            }
        }
        Ok(())
    }

    /// The set-abstraction lists: one entry per layer in each, every size and radius bounded.
    fn validate_encoder_sizes(&self) -> Result<(), String> {
        use bounds::*;
        let n = self.sa_npoint.len();
        if n == 0 || n > MAX_SA_LAYERS {
            return Err(format!("sa_npoint has {n} layers, allowed 1..={MAX_SA_LAYERS}"));
        }
        for (k, len) in [
            ("sa_radius", self.sa_radius.len()),
            ("sa_radius_part", self.sa_radius_part.len()),
            ("sa_nsample", self.sa_nsample.len()),
            ("sa_mlps", self.sa_mlps.len()),
        ] {
            if len != n {
                return Err(format!("{k} has {len} layers, sa_npoint has {n}"));
            }
        }
        in_range("n_points", self.n_points, 1, MAX_N_POINTS)?;
        for (i, &v) in self.sa_npoint.iter().enumerate() {
            in_range(&format!("sa_npoint[{i}]"), v, 1, MAX_SA_NPOINT)?;
        }
        for (i, &v) in self.sa_nsample.iter().enumerate() {
            in_range(&format!("sa_nsample[{i}]"), v, 1, MAX_SA_NSAMPLE)?;
        }
        for (i, m) in self.sa_mlps.iter().enumerate() {
            in_range(&format!("sa_mlps[{i}] (number of widths)"), m.len(), 1, MAX_MLP_DEPTH)?;
            for (j, &w) in m.iter().enumerate() {
                in_range(&format!("sa_mlps[{i}][{j}]"), w, 1, MAX_WIDTH)?;
            }
        }
        for (k, radii) in [("sa_radius", &self.sa_radius), ("sa_radius_part", &self.sa_radius_part)]
        {
            if let Some((i, r)) = radii
                .iter()
                .enumerate()
                .find(|(_, r)| !(r.is_finite() && **r > 0.0 && **r <= MAX_RADIUS_M))
            {
                return Err(format!("{k}[{i}] = {r} m is outside (0, {MAX_RADIUS_M}] m"));
            }
        }
        Ok(())
    }

    /// The text, attention and denoiser widths.
    fn validate_widths(&self) -> Result<(), String> {
        use bounds::*;
        for (k, v, hi) in [
            ("text_dim", self.text_dim, MAX_TEXT_DIM),
            ("text_len", self.text_len, MAX_TEXT_LEN),
            ("xattn_dim", self.xattn_dim, MAX_WIDTH),
            ("d_model", self.d_model, MAX_WIDTH),
            ("time_embed_mult", self.time_embed_mult, MAX_MULT),
            ("n_blocks", self.n_blocks, MAX_BLOCKS),
            ("heads", self.heads, MAX_HEADS),
            ("dim_head", self.dim_head, MAX_DIM_HEAD),
            ("ff_mult", self.ff_mult, MAX_MULT),
            ("context_dim", self.context_dim, MAX_WIDTH),
        ] {
            in_range(k, v, 1, hi)?;
        }
        in_range("heads × dim_head", self.heads * self.dim_head, 1, MAX_INNER)
    }

    /// How the sizes must fit together (called after the bounds, so indexing is safe).
    fn validate_consistency(&self) -> Result<(), String> {
        let n = self.sa_npoint.len();
        if self.sa_npoint[0] > self.n_points {
            return Err(format!(
                "sa_npoint[0] = {} exceeds n_points = {}",
                self.sa_npoint[0], self.n_points
            ));
        }
        if self.sa_npoint.windows(2).any(|w| w[1] > w[0]) {
            return Err(format!("sa_npoint {:?} must be non-increasing", self.sa_npoint));
        }
        if self.sa_mlps[n - 1].last() != Some(&self.context_dim) {
            return Err("last SA width must equal context_dim".into());
        }
        if !self.d_model.is_multiple_of(GN_GROUPS) {
            return Err(format!("d_model = {} must be a multiple of {GN_GROUPS}", self.d_model));
        }
        if self.d_x != 61 {
            return Err(format!("d_x is {}, the MANO grasp vector has 61", self.d_x));
        }
        Ok(())
    }

    /// Number of values of every tensor the configuration implies (weights and statistics).
    /// Call on a config whose fields are within [`bounds`] (validation does).
    pub fn parameter_count(&self) -> usize {
        self.tensor_specs().iter().map(TensorSpec::numel).sum()
    }

    /// f32 values of the model-side buffers that do not scale with engine capacities, for a
    /// schedule of `steps` steps: the time-embedding table, one encoder workspace, one text
    /// workspace, one key/value slot and its fill scratch (the engine allocates these per part or
    /// per thread). An upper estimate; fields must be within [`bounds`].
    pub fn buffer_floats(&self, steps: usize) -> usize {
        let (d, te, inner) = (self.d_model, self.time_dim(), self.inner());
        let time_table = steps * (2 * d + 2 * te + self.n_blocks * d);
        let mut enc = 4 * self.n_points + self.sa_npoint[0];
        let mut c_prev = 0;
        for (k, widths) in self.sa_mlps.iter().enumerate() {
            let c_out = widths.last().copied().unwrap_or(0);
            let max_w = widths.iter().copied().max().unwrap_or(0).max(3 + c_prev);
            enc += self.sa_npoint[k] * (3 + c_out + self.sa_nsample[k])
                + 2 * crate::limits::TILE_ROWS * max_w;
            c_prev = c_out;
        }
        let l = self.text_len;
        let text = 2 * l * self.text_dim + 5 * l * self.xattn_dim + l * l + l;
        let mc = self.context_len();
        let kv = 2 * self.n_blocks * inner * mc + 2 * mc * inner + mc * self.context_dim;
        time_table + enc + text + kv
    }

    /// Multiply-adds of the shared MLPs of one encoder pass over one cloud
    /// (Σ_k npoint_k · nsample_k · Σ_j c_in·c_out), the bulk of the per-part encoding work.
    pub fn encoder_macs(&self) -> usize {
        let mut total = 0usize;
        let mut c_prev = 0;
        for (k, widths) in self.sa_mlps.iter().enumerate() {
            let mut c_in = 3 + c_prev;
            let mut per = 0usize;
            for &c_out in widths {
                per += c_in * c_out;
                c_in = c_out;
            }
            total += self.sa_npoint[k] * self.sa_nsample[k] * per;
            c_prev = c_in;
        }
        total
    }

    /// Attention inner width (heads × dim_head).
    pub fn inner(&self) -> usize {
        self.heads * self.dim_head
    }

    /// Time-embedding width.
    pub fn time_dim(&self) -> usize {
        self.d_model * self.time_embed_mult
    }

    /// Context tokens: two geometry token sets plus text_len text tokens.
    pub fn context_len(&self) -> usize {
        2 * self.sa_npoint[self.sa_npoint.len() - 1] + self.text_len
    }

    /// Every tensor of a model file for this configuration, in module order.
    pub fn tensor_specs(&self) -> Vec<TensorSpec> {
        let mut s = Vec::new();
        self.encoder_specs("obj_encoder", &mut s);
        if !self.share_encoders {
            self.encoder_specs("part_encoder", &mut s);
        }
        let (d, te, inner, ctx) = (self.d_model, self.time_dim(), self.inner(), self.context_dim);
        let ff = inner * self.ff_mult;
        for m in ["mlp_q", "mlp_k", "mlp_v"] {
            linear(&mut s, &format!("text_xattn.{m}.0"), self.xattn_dim, self.text_dim, 0, true);
            linear(&mut s, &format!("text_xattn.{m}.2"), self.xattn_dim, self.xattn_dim, 0, true);
        }
        linear(&mut s, "cond_proj", ctx, self.xattn_dim, 0, true);
        let e = "eps_model";
        linear(&mut s, &format!("{e}.time_embed.0"), te, d, 0, true);
        linear(&mut s, &format!("{e}.time_embed.2"), te, te, 0, true);
        linear(&mut s, &format!("{e}.in_layers.0"), d, self.d_x, 1, true);
        for i in 0..self.n_blocks {
            let r = format!("{e}.layers.{}", 2 * i);
            norm(&mut s, &format!("{r}.in_layers.0"), d);
            linear(&mut s, &format!("{r}.in_layers.2"), d, d, 1, true);
            linear(&mut s, &format!("{r}.emb_layers.1"), d, te, 0, true);
            norm(&mut s, &format!("{r}.out_layers.0"), d);
            linear(&mut s, &format!("{r}.out_layers.3"), d, d, 1, true);
            let st = format!("{e}.layers.{}", 2 * i + 1);
            norm(&mut s, &format!("{st}.norm"), d);
            linear(&mut s, &format!("{st}.proj_in"), inner, d, 1, true);
            let b = format!("{st}.transformer_blocks.0");
            for (a, kv) in [("attn1", inner), ("attn2", ctx)] {
                linear(&mut s, &format!("{b}.{a}.to_q"), inner, inner, 0, false);
                linear(&mut s, &format!("{b}.{a}.to_k"), inner, kv, 0, false);
                linear(&mut s, &format!("{b}.{a}.to_v"), inner, kv, 0, false);
                linear(&mut s, &format!("{b}.{a}.to_out.0"), inner, inner, 0, true);
            }
            linear(&mut s, &format!("{b}.ff.net.0.proj"), 2 * ff, inner, 0, true);
            linear(&mut s, &format!("{b}.ff.net.2"), inner, ff, 0, true);
            for n in ["norm1", "norm2", "norm3"] {
                norm(&mut s, &format!("{b}.{n}"), inner);
            }
            linear(&mut s, &format!("{st}.proj_out"), d, inner, 1, true);
        }
        norm(&mut s, &format!("{e}.out_layers.0"), d);
        linear(&mut s, &format!("{e}.out_layers.2"), self.d_x, d, 1, true);
        for (name, kind) in
            [("normalizer.offset", TensorKind::Offset), ("normalizer.scale", TensorKind::Scale)]
        {
            s.push(TensorSpec { name: name.into(), shape: vec![self.d_x], kind, fan_in: 0 });
        }
        s
    }

    fn encoder_specs(&self, prefix: &str, s: &mut Vec<TensorSpec>) {
        let mut c_prev = 0;
        for (k, widths) in self.sa_mlps.iter().enumerate() {
            let mut c_in = 3 + c_prev;
            for (j, &c_out) in widths.iter().enumerate() {
                let base = format!("{prefix}.sa.{k}.mlp.{j}");
                linear(s, &format!("{base}.conv"), c_out, c_in, 2, false);
                norm(s, &format!("{base}.bn"), c_out);
                for (suffix, kind) in
                    [("running_mean", TensorKind::BnMean), ("running_var", TensorKind::BnVar)]
                {
                    s.push(TensorSpec {
                        name: format!("{base}.bn.{suffix}"),
                        shape: vec![c_out],
                        kind,
                        fan_in: 0,
                    });
                }
                c_in = c_out;
            }
            c_prev = widths[widths.len() - 1];
        }
    }
}

fn linear(
    s: &mut Vec<TensorSpec>,
    name: &str,
    out: usize,
    inp: usize,
    conv_dims: usize,
    bias: bool,
) {
    let mut shape = vec![out, inp];
    shape.extend(std::iter::repeat_n(1, conv_dims));
    s.push(TensorSpec {
        name: format!("{name}.weight"),
        shape,
        kind: TensorKind::Weight,
        fan_in: inp,
    });
    if bias {
        s.push(TensorSpec {
            name: format!("{name}.bias"),
            shape: vec![out],
            kind: TensorKind::Bias,
            fan_in: inp,
        });
    }
}

fn norm(s: &mut Vec<TensorSpec>, name: &str, c: usize) {
    s.push(TensorSpec {
        name: format!("{name}.weight"),
        shape: vec![c],
        kind: TensorKind::NormWeight,
        fan_in: 0,
    });
    s.push(TensorSpec {
        name: format!("{name}.bias"),
        shape: vec![c],
        kind: TensorKind::NormBias,
        fan_in: 0,
    });
}

/// `Ok` if `lo ≤ v ≤ hi`, else a message naming `k` and the range.
fn in_range(k: &str, v: usize, lo: usize, hi: usize) -> Result<(), String> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(format!("{k} = {v} is outside {lo}..={hi}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid_and_paper_count_matches_reference() {
        for name in ["paper", "tiny", "compact"] {
            ModelConfig::named(name).unwrap().validate().unwrap();
        }
        let learned: usize = ModelConfig::paper()
            .tensor_specs()
            .iter()
            .filter(|s| {
                !matches!(
                    s.kind,
                    TensorKind::BnMean | TensorKind::BnVar | TensorKind::Offset | TensorKind::Scale
                )
            })
            .map(TensorSpec::numel)
            .sum();
        assert_eq!(learned, 23_775_357);
        assert_eq!(ModelConfig::paper().context_len(), 232);
    }

    #[test]
    fn presets_fit_the_budgets_with_room() {
        let p = ModelConfig::paper();
        assert!(p.parameter_count() < bounds::MAX_PARAMETERS / 8);
        // 5 120 000 (time table) + 1 161 456 (encoder) + 475 400 (text) + 1 306 624 (KV slot)
        assert_eq!(p.buffer_floats(bounds::MAX_STEPS), 8_063_480);
        // 1024·32·3168 + 256·32·16576 + 64·16·65920 + 16·16·262912
        assert_eq!(p.encoder_macs(), 374_407_168);
    }

    #[test]
    fn every_size_has_an_upper_bound_checked_before_products() {
        type Edit = fn(&mut ModelConfig);
        let cases: [(&str, Edit); 12] = [
            ("n_points", |c| c.n_points = usize::MAX),
            ("sa_npoint[0]", |c| c.sa_npoint[0] = 1 << 40),
            ("sa_nsample[1]", |c| c.sa_nsample[1] = 1_000_000_000),
            ("text_len", |c| c.text_len = 1_000_000),
            ("text_dim", |c| c.text_dim = usize::MAX),
            ("d_model", |c| c.d_model = usize::MAX - 31),
            ("heads", |c| c.heads = usize::MAX),
            ("dim_head", |c| c.dim_head = 1 << 62),
            ("ff_mult", |c| c.ff_mult = usize::MAX),
            ("n_blocks", |c| c.n_blocks = 1 << 30),
            ("sa_mlps[0][1]", |c| c.sa_mlps[0][1] = usize::MAX),
            ("sa_radius[2]", |c| c.sa_radius[2] = 1e30),
        ];
        for (field, edit) in cases {
            let mut c = ModelConfig::tiny();
            edit(&mut c);
            let e = c.validate().unwrap_err();
            assert!(e.contains(field), "{field}: {e}");
        }
        // within every per-field bound, but too large in total
        let mut c = ModelConfig::tiny();
        c.d_model = 2048;
        c.n_blocks = 16;
        c.heads = 16;
        c.dim_head = 256;
        c.ff_mult = 8;
        assert!(c.validate().unwrap_err().contains("parameter count"));
        let mut c = ModelConfig::tiny();
        c.n_points = 4096;
        c.sa_npoint = vec![4096, 4096, 4096, 4096];
        c.sa_nsample = vec![128; 4];
        assert!(c.validate().unwrap_err().contains("budget"));
    }

    #[test]
    fn validation_names_the_field() {
        let mut c = ModelConfig::tiny();
        c.sa_nsample.pop();
        assert!(c.validate().unwrap_err().contains("sa_nsample"));
        let mut c = ModelConfig::tiny();
        c.d_model = 48;
        assert!(c.validate().unwrap_err().contains("d_model"));
    }
}
