//! Category–part text cross-attention `text_xattn` and `cond_proj` (docs/MODEL.md, "Text cross-attention" and "Condition").
//!
//! `F_cat_part = softmax(Q Kᵀ/√d) V` with `Q = mlp_q(F_cat)`, `K = mlp_k(F_part)`,
//! `V = mlp_v(F_part)`, each MLP `Linear → ReLU → Linear`. With `text_mask`, padded part tokens
//! are masked as keys and padded category rows are masked later as context keys — so neither is
//! computed at all here: only the real tokens (truncated to `text_len`) take part. Without the
//! mask, descriptions are zero-padded to `text_len` and every row is computed.

use partdex_kernels::attention::{axpy_fma, dot_rows_fma, masked_softmax};
use partdex_kernels::cpu::Isa;
use partdex_kernels::gemm::{Epilogue, PackedLinear};

use super::loader::{Loader, ModelError};
use crate::config::ModelConfig;

/// The text cross-attention and the projection of its output to context tokens.
#[derive(Debug)]
pub struct TextCrossAttention {
    mlp_q: [PackedLinear; 2],
    mlp_k: [PackedLinear; 2],
    mlp_v: [PackedLinear; 2],
    cond_proj: PackedLinear,
    /// Embedding width T_d.
    pub text_dim: usize,
    /// Attention width.
    pub dim: usize,
    /// Padding/truncation length.
    pub text_len: usize,
    /// Masking of padded tokens.
    pub masked: bool,
}

/// Scratch for one text cross-attention (one per worker).
#[derive(Debug)]
pub struct TextWorkspace {
    cat: Vec<f32>,
    part: Vec<f32>,
    hidden: Vec<f32>,
    q: Vec<f32>,
    k: Vec<f32>,
    vv: Vec<f32>,
    scores: Vec<f32>,
    valid: Vec<bool>,
    /// The last `F_cat_part` (`rows × dim`), rows = the category rows computed.
    pub f_cat_part: Vec<f32>,
}

impl TextCrossAttention {
    /// `text_xattn` and its sibling `cond_proj` (the loader is at the model's root).
    pub(super) fn load(l: &Loader<'_>, c: &ModelConfig) -> Result<Self, ModelError> {
        let xattn = l.pp("text_xattn");
        // each MLP is `Linear → ReLU → Linear`: modules 0 and 2
        let two = |m: &str| -> Result<[PackedLinear; 2], ModelError> {
            Ok([xattn.pp(m).pp(0).linear(true)?, xattn.pp(m).pp(2).linear(true)?])
        };
        Ok(Self {
            mlp_q: two("mlp_q")?,
            mlp_k: two("mlp_k")?,
            mlp_v: two("mlp_v")?,
            cond_proj: l.pp("cond_proj").linear(true)?,
            text_dim: c.text_dim,
            dim: c.xattn_dim,
            text_len: c.text_len,
            masked: c.text_mask,
        })
    }

    /// Scratch for this module.
    pub fn workspace(&self) -> TextWorkspace {
        let (l, d) = (self.text_len, self.dim);
        TextWorkspace {
            cat: vec![0.0; l * self.text_dim],
            part: vec![0.0; l * self.text_dim],
            hidden: vec![0.0; l * d],
            q: vec![0.0; l * d],
            k: vec![0.0; l * d],
            vv: vec![0.0; l * d],
            scores: vec![0.0; l * l],
            valid: vec![true; l],
            f_cat_part: vec![0.0; l * d],
        }
    }

    /// Context rows contributed by a category description of `cat_tokens` tokens.
    pub fn rows(&self, cat_tokens: usize) -> usize {
        if self.masked {
            cat_tokens.min(self.text_len)
        } else {
            self.text_len
        }
    }

    fn mlp(
        &self,
        isa: Isa,
        m: &[PackedLinear; 2],
        x: &[f32],
        rows: usize,
        hidden: &mut [f32],
        out: &mut [f32],
    ) {
        let (d, td) = (self.dim, self.text_dim);
        m[0].forward(isa, &x[..rows * td], td, rows, &mut hidden[..rows * d], d, Epilogue::Relu);
        m[1].forward(isa, &hidden[..rows * d], d, rows, &mut out[..rows * d], d, Epilogue::None);
    }

    /// Compute `F_cat_part` into `ws.f_cat_part` and its `cond_proj` into `ctx_rows`
    /// (`rows(cat_tokens) × context_dim`, row stride `ld`). `f_cat`: `cat_tokens × text_dim`,
    /// `f_part`: `part_tokens × text_dim` (real tokens only; both ≥ 1). Returns the row count.
    #[allow(clippy::too_many_arguments)]
    pub fn forward(
        &self,
        isa: Isa,
        f_cat: &[f32],
        cat_tokens: usize,
        f_part: &[f32],
        part_tokens: usize,
        ws: &mut TextWorkspace,
        ctx_rows: &mut [f32],
        ld: usize,
    ) -> usize {
        let (l, d, td) = (self.text_len, self.dim, self.text_dim);
        let (tc, tp) = (cat_tokens.min(l), part_tokens.min(l));
        let (rows_q, rows_k) = if self.masked { (tc, tp) } else { (l, l) };
        ws.cat[..rows_q * td].fill(0.0);
        ws.cat[..tc * td].copy_from_slice(&f_cat[..tc * td]);
        ws.part[..rows_k * td].fill(0.0);
        ws.part[..tp * td].copy_from_slice(&f_part[..tp * td]);
        let TextWorkspace { cat, part, hidden, q, k, vv, scores, valid, f_cat_part } = ws;
        self.mlp(isa, &self.mlp_q, cat, rows_q, hidden, q);
        self.mlp(isa, &self.mlp_k, part, rows_k, hidden, k);
        self.mlp(isa, &self.mlp_v, part, rows_k, hidden, vv);
        // scores = Q Kᵀ / √d: one linear-like product per query row, k-order fixed
        let scale = 1.0 / (d as f32).sqrt();
        valid[..rows_k].fill(true);
        for r in 0..rows_q {
            let qr = &q[r * d..(r + 1) * d];
            let sr = &mut scores[r * rows_k..(r + 1) * rows_k];
            dot_rows_fma(isa, qr, &k[..rows_k * d], d, sr);
            for s in sr.iter_mut() {
                *s *= scale;
            }
            masked_softmax(isa, sr, &valid[..rows_k]);
            let o = &mut f_cat_part[r * d..(r + 1) * d];
            o.fill(0.0);
            for (j, p) in sr.iter().enumerate() {
                axpy_fma(isa, *p, &vv[j * d..(j + 1) * d], o);
            }
        }
        self.cond_proj.forward(
            isa,
            &f_cat_part[..rows_q * d],
            d,
            rows_q,
            ctx_rows,
            ld,
            Epilogue::None,
        );
        rows_q
    }
}
