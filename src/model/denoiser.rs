//! The ε-prediction network `eps_model` (docs/MODEL.md, "Denoiser"): one grasp token through
//! `n_blocks × [ResBlock, SpatialTransformer]`, batched over candidates.
//!
//! Exact shortcuts taken (docs/MODEL.md, "Denoiser"): `attn1` of a single token is `to_out(to_v(x))`, stored as
//! one fused matrix; the keys/values of `attn2` over a part's context are computed once per
//! request ([`KvCache`]); `time_embed` and every ResBlock's `emb_layers` depend only on the step,
//! so their outputs are tabulated for all T steps at load. Linear layers split their column
//! panels over the pool's threads; attention splits candidates.

use partdex_kernels::act::geglu;
use partdex_kernels::attention::attend;
use partdex_kernels::cpu::Isa;
use partdex_kernels::gemm::{Epilogue, PackedLinear, Storage};
use partdex_kernels::norm::{group_norm, layer_norm};

use super::{Loader, ModelError};
use crate::config::{ModelConfig, GN_GROUPS};
use crate::par::{share, Parallel, SyncPtr};

#[derive(Debug)]
struct Norm {
    gamma: Vec<f32>,
    beta: Vec<f32>,
}

impl Norm {
    fn load(l: &Loader<'_>, p: &str) -> Result<Self, ModelError> {
        Ok(Self {
            gamma: l.f32(&format!("{p}.weight"))?.to_vec(),
            beta: l.f32(&format!("{p}.bias"))?.to_vec(),
        })
    }
}

#[derive(Debug)]
struct ResBlock {
    gn1: Norm,
    lin1: PackedLinear,
    gn2: Norm,
    lin2: PackedLinear,
}

#[derive(Debug)]
struct Transformer {
    gn: Norm,
    proj_in: PackedLinear,
    ln1: Norm,
    attn1: PackedLinear,
    ln2: Norm,
    to_q: PackedLinear,
    to_k: PackedLinear,
    to_v: PackedLinear,
    to_out: PackedLinear,
    ln3: Norm,
    ff1: PackedLinear,
    ff2: PackedLinear,
    proj_out: PackedLinear,
}

/// The denoiser.
#[derive(Debug)]
pub struct EpsModel {
    d: usize,
    d_x: usize,
    inner: usize,
    heads: usize,
    dim_head: usize,
    ff: usize,
    context_dim: usize,
    in_layer: PackedLinear,
    res: Vec<ResBlock>,
    transformers: Vec<Transformer>,
    out_gn: Norm,
    out_layer: PackedLinear,
    /// `emb[t][block][d]`: every ResBlock's time-embedding contribution, per step.
    emb: Vec<f32>,
    steps: usize,
}

/// Keys/values of `attn2` over each part's context, for every block (computed once per request).
///
/// Layouts per (part, block): keys transposed `[heads][dim_head][ld]`, values `[heads][ld][dim_head]`,
/// `ld` = the context capacity; `m[part]` keys are valid.
#[derive(Debug)]
pub struct KvCache {
    kt: Vec<f32>,
    vv: Vec<f32>,
    m: Vec<usize>,
    ld: usize,
    per: usize,
    blocks: usize,
}

impl KvCache {
    /// Floats of one slot's keys (and of its values).
    pub fn slot_len(&self) -> usize {
        self.blocks * self.per
    }

    /// Context capacity (row stride of the cached keys).
    pub fn ld(&self) -> usize {
        self.ld
    }

    /// Raw pointers to the keys, values and valid-key counts, for disjoint per-slot writers.
    pub fn raw_parts(&mut self) -> (*mut f32, *mut f32, *mut usize) {
        (self.kt.as_mut_ptr(), self.vv.as_mut_ptr(), self.m.as_mut_ptr())
    }

    /// Slots in this cache.
    pub fn slots(&self) -> usize {
        self.m.len()
    }
}

/// Per-batch scratch of the denoiser (sized for `max_batch` candidates).
#[derive(Debug)]
pub struct DenoiserWorkspace {
    h: Vec<f32>,
    t1: Vec<f32>,
    t2: Vec<f32>,
    z: Vec<f32>,
    u: Vec<f32>,
    q: Vec<f32>,
    a: Vec<f32>,
    f: Vec<f32>,
    g: Vec<f32>,
    scores: Vec<f32>,
    max_batch: usize,
}

fn par_linear(
    par: &dyn Parallel,
    v: Isa,
    lin: &PackedLinear,
    x: &[f32],
    m: usize,
    out: &mut [f32],
    epi: Epilogue,
) {
    let (k, n) = (lin.k(), lin.n());
    assert!(x.len() >= m * k && out.len() >= m * n, "par_linear buffers");
    let xp = SyncPtr(x.as_ptr() as *mut f32);
    let op = SyncPtr(out.as_mut_ptr());
    let panels = lin.panels();
    let threads = par.threads().min(panels).max(1);
    par.run(&|t| {
        if t >= threads {
            return;
        }
        let (p0, p1) = share(panels, t, threads);
        // SAFETY: buffers checked above; threads write disjoint panel ranges of `out`.
        unsafe { lin.forward_panels_raw(v, xp.get(), k, m, op.get(), n, epi, p0, p1) };
    });
}

/// Run `f(r0, r1, out_rows)` over disjoint row ranges of `out` (`b` rows of `w` floats) on the
/// pool's threads (one range per thread; serial below 4 rows, where a phase costs more).
fn par_rows(
    par: &dyn Parallel,
    b: usize,
    w: usize,
    out: &mut [f32],
    f: &(dyn Fn(usize, usize, &mut [f32]) + Sync),
) {
    let threads = if b < 4 { 1 } else { par.threads().min(b) };
    if threads == 1 {
        return f(0, b, &mut out[..b * w]);
    }
    assert!(out.len() >= b * w);
    let op = SyncPtr(out.as_mut_ptr());
    par.run(&|t| {
        if t >= threads {
            return;
        }
        let (r0, r1) = share(b, t, threads);
        // SAFETY: rows r0..r1 of `out` belong to thread t alone.
        let rows = unsafe { std::slice::from_raw_parts_mut(op.get().add(r0 * w), (r1 - r0) * w) };
        f(r0, r1, rows);
    });
}

impl EpsModel {
    pub(super) fn load(
        l: &Loader<'_>,
        c: &ModelConfig,
        steps: usize,
        v: Isa,
    ) -> Result<Self, ModelError> {
        let e = "eps_model";
        let mut res = Vec::new();
        let mut transformers = Vec::new();
        for i in 0..c.n_blocks {
            let r = format!("{e}.layers.{}", 2 * i);
            res.push(ResBlock {
                gn1: Norm::load(l, &format!("{r}.in_layers.0"))?,
                lin1: l.linear(&format!("{r}.in_layers.2"), true)?,
                gn2: Norm::load(l, &format!("{r}.out_layers.0"))?,
                lin2: l.linear(&format!("{r}.out_layers.3"), true)?,
            });
            let s = format!("{e}.layers.{}", 2 * i + 1);
            let b = format!("{s}.transformer_blocks.0");
            // attn1 of one token: to_out(to_v(x)) = (W_out·W_v) x + b_out, fused once at load
            // with the GEMM kernel: fused[o][i] = Σ_j W_out[o][j]·W_v[j][i]
            let wv = l.f32(&format!("{b}.attn1.to_v.weight"))?;
            let wo = l.f32(&format!("{b}.attn1.to_out.0.weight"))?;
            let inner = c.inner();
            let mut wv_t = vec![0f32; inner * inner];
            for j in 0..inner {
                for i2 in 0..inner {
                    wv_t[i2 * inner + j] = wv[j * inner + i2];
                }
            }
            let mut fused = vec![0f32; inner * inner];
            PackedLinear::new(&wv_t, inner, inner, None, Storage::F32).forward(
                v,
                wo,
                inner,
                inner,
                &mut fused,
                inner,
                Epilogue::None,
            );
            let storage = l.storage_of(&format!("{b}.attn1.to_v.weight"));
            let attn1 = PackedLinear::new(
                &fused,
                inner,
                inner,
                Some(l.f32(&format!("{b}.attn1.to_out.0.bias"))?),
                storage,
            );
            transformers.push(Transformer {
                gn: Norm::load(l, &format!("{s}.norm"))?,
                proj_in: l.linear(&format!("{s}.proj_in"), true)?,
                ln1: Norm::load(l, &format!("{b}.norm1"))?,
                attn1,
                ln2: Norm::load(l, &format!("{b}.norm2"))?,
                to_q: l.linear(&format!("{b}.attn2.to_q"), false)?,
                // context k/v are computed once per request: keep them f32
                to_k: PackedLinear::new(
                    l.f32(&format!("{b}.attn2.to_k.weight"))?,
                    inner,
                    c.context_dim,
                    None,
                    Storage::F32,
                ),
                to_v: PackedLinear::new(
                    l.f32(&format!("{b}.attn2.to_v.weight"))?,
                    inner,
                    c.context_dim,
                    None,
                    Storage::F32,
                ),
                to_out: l.linear(&format!("{b}.attn2.to_out.0"), true)?,
                ln3: Norm::load(l, &format!("{b}.norm3"))?,
                ff1: l.linear(&format!("{b}.ff.net.0.proj"), true)?,
                ff2: l.linear(&format!("{b}.ff.net.2"), true)?,
                proj_out: l.linear(&format!("{s}.proj_out"), true)?,
            });
        }
        let mut m = Self {
            d: c.d_model,
            d_x: c.d_x,
            inner: c.inner(),
            heads: c.heads,
            dim_head: c.dim_head,
            ff: c.inner() * c.ff_mult,
            context_dim: c.context_dim,
            in_layer: l.linear(&format!("{e}.in_layers.0"), true)?,
            res,
            transformers,
            out_gn: Norm::load(l, &format!("{e}.out_layers.0"))?,
            out_layer: l.linear(&format!("{e}.out_layers.2"), true)?,
            emb: Vec::new(),
            steps,
        };
        m.emb = m.time_table(l, c, steps, v)?;
        Ok(m)
    }

    /// `emb_layers_b(SiLU(time_embed(sinusoid(t))))` for every step t and block b.
    fn time_table(
        &self,
        l: &Loader<'_>,
        c: &ModelConfig,
        steps: usize,
        v: Isa,
    ) -> Result<Vec<f32>, ModelError> {
        let (d, te) = (c.d_model, c.time_dim());
        let half = d / 2;
        let mut sin = vec![0f32; steps * d];
        for t in 0..steps {
            for i in 0..half {
                let freq = (-(10000f32.ln()) * i as f32 / half as f32).exp();
                let arg = t as f32 * freq;
                sin[t * d + i] = arg.cos();
                sin[t * d + half + i] = arg.sin();
            }
        }
        let te0 = l.linear("eps_model.time_embed.0", true)?;
        let te2 = l.linear("eps_model.time_embed.2", true)?;
        let mut h = vec![0f32; steps * te];
        te0.forward(v, &sin, d, steps, &mut h, te, Epilogue::None);
        for x in &mut h {
            *x = partdex_kernels::math::silu(*x);
        }
        let mut e = vec![0f32; steps * te];
        te2.forward(v, &h, te, steps, &mut e, te, Epilogue::None);
        for x in &mut e {
            *x = partdex_kernels::math::silu(*x); // emb_layers = SiLU → Linear
        }
        let mut table = vec![0f32; steps * c.n_blocks * d];
        let mut tmp = vec![0f32; steps * d];
        for b in 0..c.n_blocks {
            let lin = l.linear(&format!("eps_model.layers.{}.emb_layers.1", 2 * b), true)?;
            lin.forward(v, &e, te, steps, &mut tmp, d, Epilogue::None);
            for t in 0..steps {
                table[(t * c.n_blocks + b) * d..(t * c.n_blocks + b + 1) * d]
                    .copy_from_slice(&tmp[t * d..(t + 1) * d]);
            }
        }
        Ok(table)
    }

    /// Grasp width d_x.
    pub fn d_x(&self) -> usize {
        self.d_x
    }

    /// Bytes of packed weights one step streams (live weights; context k/v excluded).
    pub fn step_weight_bytes(&self) -> usize {
        let mut b = self.in_layer.weight_bytes() + self.out_layer.weight_bytes();
        for r in &self.res {
            b += r.lin1.weight_bytes() + r.lin2.weight_bytes();
        }
        for s in &self.transformers {
            b += [&s.proj_in, &s.attn1, &s.to_q, &s.to_out, &s.ff1, &s.ff2, &s.proj_out]
                .iter()
                .map(|l| l.weight_bytes())
                .sum::<usize>();
        }
        b
    }

    /// Multiply–adds of one step for one candidate (linear layers) — for FLOP reports.
    pub fn step_macs(&self) -> usize {
        let lin = |l: &PackedLinear| l.k() * l.n();
        let mut m = lin(&self.in_layer) + lin(&self.out_layer);
        for r in &self.res {
            m += lin(&r.lin1) + lin(&r.lin2);
        }
        for s in &self.transformers {
            m += [&s.proj_in, &s.attn1, &s.to_q, &s.to_out, &s.ff1, &s.ff2, &s.proj_out]
                .iter()
                .map(|l| lin(l))
                .sum::<usize>();
        }
        m
    }

    /// A key/value cache for `parts` parts with up to `max_context` tokens each.
    pub fn kv_cache(&self, parts: usize, max_context: usize) -> KvCache {
        let per = self.inner * max_context;
        let blocks = self.transformers.len();
        KvCache {
            kt: vec![0.0; parts * blocks * per],
            vv: vec![0.0; parts * blocks * per],
            m: vec![0; parts],
            ld: max_context,
            per,
            blocks,
        }
    }

    /// Scratch [`EpsModel::fill_kv`] needs (`2 · max_context · inner` floats).
    pub fn kv_scratch_len(&self, max_context: usize) -> usize {
        2 * max_context * self.inner
    }

    /// Fill `kv`'s slot `slot` from a context of `m` tokens (`m × context_dim`, row-major).
    pub fn fill_kv(
        &self,
        v: Isa,
        ctx: &[f32],
        m: usize,
        slot: usize,
        kv: &mut KvCache,
        scratch: &mut [f32],
    ) {
        let (per, blocks) = (kv.per, kv.blocks);
        let off = slot * blocks * per;
        kv.m[slot] = m;
        let ld = kv.ld;
        let (kt, vv) = (&mut kv.kt[off..off + blocks * per], &mut kv.vv[off..off + blocks * per]);
        self.fill_kv_slot(v, ctx, m, ld, kt, vv, scratch);
    }

    /// [`EpsModel::fill_kv`] on one slot's storage (`kv.slot_len()` floats each), for callers that
    /// hand disjoint slots to different threads.
    #[allow(clippy::too_many_arguments)]
    pub fn fill_kv_slot(
        &self,
        v: Isa,
        ctx: &[f32],
        m: usize,
        ld: usize,
        kt: &mut [f32],
        vv: &mut [f32],
        scratch: &mut [f32],
    ) {
        let (inner, h, dh) = (self.inner, self.heads, self.dim_head);
        assert!(m <= ld, "context longer than the cache");
        let per = inner * ld;
        for (b, s) in self.transformers.iter().enumerate() {
            let (ks, vs) = scratch[..2 * ld * inner].split_at_mut(ld * inner);
            s.to_k.forward(v, ctx, self.context_dim, m, ks, inner, Epilogue::None);
            s.to_v.forward(v, ctx, self.context_dim, m, vs, inner, Epilogue::None);
            let (kt, vv) = (&mut kt[b * per..(b + 1) * per], &mut vv[b * per..(b + 1) * per]);
            for j in 0..m {
                for hh in 0..h {
                    for e in 0..dh {
                        kt[(hh * dh + e) * ld + j] = ks[j * inner + hh * dh + e];
                        vv[(hh * ld + j) * dh + e] = vs[j * inner + hh * dh + e];
                    }
                }
            }
        }
    }

    /// Scratch for up to `max_batch` candidates and `threads` attention threads.
    pub fn workspace(
        &self,
        max_batch: usize,
        max_context: usize,
        threads: usize,
    ) -> DenoiserWorkspace {
        let b = max_batch.max(1);
        let w = self.d.max(self.inner);
        DenoiserWorkspace {
            h: vec![0.0; b * self.d],
            t1: vec![0.0; b * w],
            t2: vec![0.0; b * w],
            z: vec![0.0; b * self.inner],
            u: vec![0.0; b * self.inner],
            q: vec![0.0; b * self.inner],
            a: vec![0.0; b * self.inner],
            f: vec![0.0; b * 2 * self.ff],
            g: vec![0.0; b * self.ff],
            scores: vec![0.0; threads.max(1) * max_context],
            max_batch: b,
        }
    }

    /// ε̂ for a batch: `x` (`b × d_x`, normalised grasps) at step `t`; candidate i attends to
    /// the context in `kv` slot `slot_of[i]`. Writes `eps` (`b × d_x`).
    ///
    /// # Panics
    /// If `b` exceeds the workspace's batch or `t ≥ T` (the engine never does that).
    #[allow(clippy::too_many_arguments)]
    pub fn forward(
        &self,
        v: Isa,
        par: &dyn Parallel,
        x: &[f32],
        b: usize,
        t: usize,
        slot_of: &[usize],
        kv: &KvCache,
        ws: &mut DenoiserWorkspace,
        eps: &mut [f32],
    ) {
        assert!(b <= ws.max_batch && t < self.steps, "denoiser batch/step");
        let (d, inner, ff) = (self.d, self.inner, self.ff);
        let nb = self.res.len();
        let DenoiserWorkspace { h, t1, t2, z, u, q, a, f, g, scores, .. } = ws;
        // per-row norms, split over the threads by rows
        let gn = |src: &[f32], dst: &mut [f32], n: &Norm, eps: f32, act: bool| {
            par_rows(par, b, d, dst, &|r0, r1, o| {
                group_norm(
                    v,
                    &src[r0 * d..r1 * d],
                    o,
                    r1 - r0,
                    d,
                    GN_GROUPS,
                    &n.gamma,
                    &n.beta,
                    eps,
                    act,
                )
            })
        };
        let ln = |src: &[f32], dst: &mut [f32], n: &Norm| {
            par_rows(par, b, inner, dst, &|r0, r1, o| {
                layer_norm(
                    v,
                    &src[r0 * inner..r1 * inner],
                    o,
                    r1 - r0,
                    inner,
                    &n.gamma,
                    &n.beta,
                    1e-5,
                )
            })
        };
        par_linear(par, v, &self.in_layer, x, b, h, Epilogue::None);
        for i in 0..nb {
            let r = &self.res[i];
            gn(&*h, &mut *t1, &r.gn1, 1e-5, true);
            let emb = &self.emb[(t * nb + i) * d..(t * nb + i + 1) * d];
            for row in t2[..b * d].chunks_exact_mut(d) {
                row.copy_from_slice(emb);
            }
            par_linear(par, v, &r.lin1, t1, b, t2, Epilogue::Accumulate);
            gn(&*t2, &mut *t1, &r.gn2, 1e-5, true);
            par_linear(par, v, &r.lin2, t1, b, h, Epilogue::Accumulate);

            let s = &self.transformers[i];
            gn(&*h, &mut *t1, &s.gn, 1e-6, false);
            par_linear(par, v, &s.proj_in, t1, b, z, Epilogue::None);
            ln(&*z, &mut *u, &s.ln1);
            par_linear(par, v, &s.attn1, u, b, z, Epilogue::Accumulate);
            ln(&*z, &mut *u, &s.ln2);
            par_linear(par, v, &s.to_q, u, b, q, Epilogue::None);
            self.attend_all(v, par, q, b, i, slot_of, kv, scores, a);
            par_linear(par, v, &s.to_out, a, b, z, Epilogue::Accumulate);
            ln(&*z, &mut *u, &s.ln3);
            par_linear(par, v, &s.ff1, u, b, f, Epilogue::None);
            par_rows(par, b, ff, g, &|r0, r1, o| {
                geglu(v, &f[r0 * 2 * ff..r1 * 2 * ff], o, r1 - r0, ff)
            });
            par_linear(par, v, &s.ff2, g, b, z, Epilogue::Accumulate);
            par_linear(par, v, &s.proj_out, z, b, h, Epilogue::Accumulate);
        }
        gn(&*h, &mut *t1, &self.out_gn, 1e-5, true);
        par_linear(par, v, &self.out_layer, t1, b, eps, Epilogue::None);
    }

    #[allow(clippy::too_many_arguments)]
    fn attend_all(
        &self,
        v: Isa,
        par: &dyn Parallel,
        q: &[f32],
        b: usize,
        block: usize,
        slot_of: &[usize],
        kv: &KvCache,
        scores: &mut [f32],
        out: &mut [f32],
    ) {
        let (inner, ld) = (self.inner, kv.ld);
        let scale = 1.0 / (self.dim_head as f32).sqrt();
        let threads = par.threads().min(b).max(1);
        let op = SyncPtr(out.as_mut_ptr());
        let sp = SyncPtr(scores.as_mut_ptr());
        assert!(out.len() >= b * inner && scores.len() >= threads * ld);
        par.run(&|t| {
            if t >= threads {
                return;
            }
            let (c0, c1) = share(b, t, threads);
            // SAFETY: thread t owns candidate rows c0..c1 of `out` and scores[t·ld..(t+1)·ld].
            let sc = unsafe { std::slice::from_raw_parts_mut(sp.get().add(t * ld), ld) };
            for c in c0..c1 {
                let slot = slot_of[c];
                let off = (slot * kv.blocks + block) * kv.per;
                // SAFETY: row c is owned by this thread (see above).
                let o = unsafe { std::slice::from_raw_parts_mut(op.get().add(c * inner), inner) };
                attend(
                    v,
                    &q[c * inner..(c + 1) * inner],
                    &kv.kt[off..off + kv.per],
                    &kv.vv[off..off + kv.per],
                    self.heads,
                    self.dim_head,
                    kv.m[slot],
                    ld,
                    scale,
                    sc,
                    o,
                );
            }
        });
    }
}
