//! The ε-prediction network `eps_model` (docs/MODEL.md, "Denoiser"): one grasp token through
//! `n_blocks × [ResBlock, SpatialTransformer]`, batched over candidates.
//!
//! Exact shortcuts taken (docs/MODEL.md, "Denoiser"): `attn1` of a single token is `to_out(to_v(x))`, stored as
//! one fused matrix; the keys/values of `attn2` over a part's context are computed once per
//! request ([`KvCache`]); `time_embed` and every ResBlock's `emb_layers` depend only on the step,
//! so their outputs are tabulated for all T steps at load. Linear layers split their column
//! panels over the pool's threads; `attn2`'s query and attention run as one phase split by heads,
//! `ff1` and GEGLU as one phase split by value/gate panels (docs/ENGINE.md, "Stages and the
//! split over threads"); shapes those do not cover fall back to one phase per operation.

use partdex_kernels::act::{geglu, geglu_split};
use partdex_kernels::attention::attend;
use partdex_kernels::cpu::Isa;
use partdex_kernels::gemm::{Epilogue, PackedLinear, Storage, PANEL};
use partdex_kernels::norm::{group_norm, layer_norm};

use super::loader::{Loader, ModelError};
use crate::config::{ModelConfig, GN_GROUPS};
use crate::par::{for_each_chunk, share, Parallel, SyncPtr};

#[derive(Debug)]
struct Norm {
    gamma: Vec<f32>,
    beta: Vec<f32>,
}

impl Norm {
    fn load(l: &Loader<'_>) -> Result<Self, ModelError> {
        Ok(Self { gamma: l.f32("weight")?.to_vec(), beta: l.f32("bias")?.to_vec() })
    }
}

impl ResBlock {
    /// `eps_model.layers.{2i}` (its `emb_layers` are tabulated by [`EpsModel::time_table`]).
    fn load(l: &Loader<'_>) -> Result<Self, ModelError> {
        Ok(Self {
            gn1: Norm::load(&l.pp("in_layers.0"))?,
            lin1: l.pp("in_layers.2").linear(true)?,
            gn2: Norm::load(&l.pp("out_layers.0"))?,
            lin2: l.pp("out_layers.3").linear(true)?,
        })
    }
}

impl Transformer {
    /// `eps_model.layers.{2i+1}`: a SpatialTransformer with one `transformer_blocks.0`.
    fn load(l: &Loader<'_>, c: &ModelConfig, isa: Isa) -> Result<Self, ModelError> {
        let b = l.pp("transformer_blocks.0");
        let attn2 = b.pp("attn2");
        // context k/v are computed once per request: keep them f32
        let f32_linear = |m: &Loader<'_>| -> Result<PackedLinear, ModelError> {
            Ok(PackedLinear::new(m.f32("weight")?, c.inner(), c.context_dim, None, Storage::F32))
        };
        Ok(Self {
            gn: Norm::load(&l.pp("norm"))?,
            proj_in: l.pp("proj_in").linear(true)?,
            ln1: Norm::load(&b.pp("norm1"))?,
            attn1: fused_self_attention(&b.pp("attn1"), c.inner(), isa)?,
            ln2: Norm::load(&b.pp("norm2"))?,
            to_q: attn2.pp("to_q").linear(false)?,
            to_k: f32_linear(&attn2.pp("to_k"))?,
            to_v: f32_linear(&attn2.pp("to_v"))?,
            to_out: attn2.pp("to_out.0").linear(true)?,
            ln3: Norm::load(&b.pp("norm3"))?,
            ff1: b.pp("ff.net.0.proj").linear(true)?,
            ff2: b.pp("ff.net.2").linear(true)?,
            proj_out: l.pp("proj_out").linear(true)?,
        })
    }
}

/// `attn1` over one token is `to_out(to_v(x))` = `(W_out·W_v) x + b_out`: fused once at load
/// with the GEMM kernel, `fused[o][i] = Σ_j W_out[o][j]·W_v[j][i]`. `to_q`/`to_k` are read (they
/// belong to the format) but cancel out for a single token.
fn fused_self_attention(
    l: &Loader<'_>,
    inner: usize,
    isa: Isa,
) -> Result<PackedLinear, ModelError> {
    let (to_v, to_out) = (l.pp("to_v"), l.pp("to_out.0"));
    let wv = to_v.f32("weight")?;
    let wo = to_out.f32("weight")?;
    l.pp("to_q").tensor("weight")?;
    l.pp("to_k").tensor("weight")?;
    let mut wv_t = vec![0f32; inner * inner];
    for j in 0..inner {
        for i2 in 0..inner {
            wv_t[i2 * inner + j] = wv[j * inner + i2];
        }
    }
    let mut fused = vec![0f32; inner * inner];
    PackedLinear::new(&wv_t, inner, inner, None, Storage::F32).forward(
        isa,
        wo,
        inner,
        inner,
        &mut fused,
        inner,
        Epilogue::None,
    );
    Ok(PackedLinear::new(
        &fused,
        inner,
        inner,
        Some(to_out.f32("bias")?),
        to_v.storage_of("weight"),
    ))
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
#[derive(Debug)]
pub struct KvCache {
    slots: Vec<KvSlot>,
}

/// One part's keys and values for every block. Layouts per block: keys transposed
/// `[heads][dim_head][ld]`, values `[heads][ld][dim_head]`, `ld` = the context capacity; the
/// first `m` keys are valid.
#[derive(Debug)]
pub struct KvSlot {
    kt: Vec<f32>,
    vv: Vec<f32>,
    m: usize,
    ld: usize,
    per: usize,
}

impl KvCache {
    /// Slots in this cache.
    pub fn slots(&self) -> usize {
        self.slots.len()
    }

    /// The slots, for writers that fill disjoint slots on different threads.
    pub fn slots_mut(&mut self) -> &mut [KvSlot] {
        &mut self.slots
    }
}

impl KvSlot {
    /// Valid keys (context tokens) in this slot.
    pub fn len(&self) -> usize {
        self.m
    }

    /// Whether no context has been filled in.
    pub fn is_empty(&self) -> bool {
        self.m == 0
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
    scores: Vec<Vec<f32>>,
    max_batch: usize,
}

fn par_linear(
    par: &dyn Parallel,
    isa: Isa,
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
        unsafe { lin.forward_panels_raw(isa, xp.get(), k, m, op.get(), n, epi, p0, p1) };
    });
}

/// `out = GEGLU(lin(x))` in one phase (docs/ENGINE.md, "Stages and the split over threads"):
/// `lin` has `2·ff` outputs (value, then gate); thread t takes a share of the value panels and
/// the matching gate panels, writes both into `f` (`m × 2ff`) and applies GEGLU to its columns
/// of `out` (`m × ff`). Each element is the same arithmetic as the two-phase form (the product,
/// then [`geglu`]), so the bits do not change. Falls back to two phases when `ff` is not a
/// whole number of panels.
#[allow(clippy::too_many_arguments)]
fn par_linear_geglu(
    par: &dyn Parallel,
    isa: Isa,
    lin: &PackedLinear,
    x: &[f32],
    m: usize,
    f: &mut [f32],
    out: &mut [f32],
    ff: usize,
) {
    let (k, n) = (lin.k(), lin.n());
    assert!(n == 2 * ff && x.len() >= m * k && f.len() >= m * n && out.len() >= m * ff, "geglu");
    if !ff.is_multiple_of(PANEL) {
        par_linear(par, isa, lin, x, m, f, Epilogue::None);
        return par_rows(par, m, ff, out, &|r0, r1, o| {
            geglu(isa, &f[r0 * n..r1 * n], o, r1 - r0, ff)
        });
    }
    let half = ff / PANEL;
    let xp = SyncPtr(x.as_ptr() as *mut f32);
    let fp = SyncPtr(f.as_mut_ptr());
    let op = SyncPtr(out.as_mut_ptr());
    let threads = par.threads().min(half).max(1);
    par.run(&|t| {
        if t >= threads {
            return;
        }
        let (p0, p1) = share(half, t, threads);
        let (c0, c1) = (p0 * PANEL, p1 * PANEL);
        // SAFETY: buffers checked above; thread t alone writes value panels p0..p1 and gate
        // panels half+p0..half+p1 of `f`, then reads exactly those and writes columns c0..c1
        // of each row of `out`: the threads' regions are disjoint.
        unsafe {
            lin.forward_panels_raw(isa, xp.get(), k, m, fp.get(), n, Epilogue::None, p0, p1);
            let (g0, g1) = (half + p0, half + p1);
            lin.forward_panels_raw(isa, xp.get(), k, m, fp.get(), n, Epilogue::None, g0, g1);
            for r in 0..m {
                let row = fp.get().add(r * n) as *const f32;
                let value = std::slice::from_raw_parts(row.add(c0), c1 - c0);
                let gate = std::slice::from_raw_parts(row.add(ff + c0), c1 - c0);
                let o = std::slice::from_raw_parts_mut(op.get().add(r * ff + c0), c1 - c0);
                geglu_split(isa, value, gate, o);
            }
        }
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
    let max_threads = if b < 4 { 1 } else { b };
    for_each_chunk(par, max_threads, &mut out[..b * w], w, &|r0, rows| {
        f(r0, r0 + rows.len() / w, rows)
    });
}

impl EpsModel {
    /// `eps_model` (the loader is scoped to it), with the time path tabulated for `steps` steps.
    pub(super) fn load(
        l: &Loader<'_>,
        c: &ModelConfig,
        steps: usize,
        isa: Isa,
    ) -> Result<Self, ModelError> {
        let mut res = Vec::new();
        let mut transformers = Vec::new();
        for i in 0..c.n_blocks {
            res.push(ResBlock::load(&l.pp("layers").pp(2 * i))?);
            transformers.push(Transformer::load(&l.pp("layers").pp(2 * i + 1), c, isa)?);
        }
        let mut m = Self {
            d: c.d_model,
            d_x: c.d_x,
            inner: c.inner(),
            heads: c.heads,
            dim_head: c.dim_head,
            ff: c.inner() * c.ff_mult,
            context_dim: c.context_dim,
            in_layer: l.pp("in_layers.0").linear(true)?,
            res,
            transformers,
            out_gn: Norm::load(&l.pp("out_layers.0"))?,
            out_layer: l.pp("out_layers.2").linear(true)?,
            emb: Vec::new(),
            steps,
        };
        m.emb = m.time_table(l, c, steps, isa)?;
        Ok(m)
    }

    /// `emb_layers_b(SiLU(time_embed(sinusoid(t))))` for every step t and block b.
    fn time_table(
        &self,
        l: &Loader<'_>,
        c: &ModelConfig,
        steps: usize,
        isa: Isa,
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
        let te0 = l.pp("time_embed.0").linear(true)?;
        let te2 = l.pp("time_embed.2").linear(true)?;
        let mut h = vec![0f32; steps * te];
        te0.forward(isa, &sin, d, steps, &mut h, te, Epilogue::None);
        for x in &mut h {
            *x = partdex_kernels::math::silu(*x);
        }
        let mut e = vec![0f32; steps * te];
        te2.forward(isa, &h, te, steps, &mut e, te, Epilogue::None);
        for x in &mut e {
            *x = partdex_kernels::math::silu(*x); // emb_layers = SiLU → Linear
        }
        let mut table = vec![0f32; steps * c.n_blocks * d];
        let mut tmp = vec![0f32; steps * d];
        for b in 0..c.n_blocks {
            let lin = l.pp("layers").pp(2 * b).pp("emb_layers.1").linear(true)?;
            lin.forward(isa, &e, te, steps, &mut tmp, d, Epilogue::None);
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
        let slot = || KvSlot {
            kt: vec![0.0; blocks * per],
            vv: vec![0.0; blocks * per],
            m: 0,
            ld: max_context,
            per,
        };
        KvCache { slots: (0..parts).map(|_| slot()).collect() }
    }

    /// Scratch [`EpsModel::fill_kv`] needs (`2 · max_context · inner` floats).
    pub fn kv_scratch_len(&self, max_context: usize) -> usize {
        2 * max_context * self.inner
    }

    /// Fill `kv`'s slot `slot` from a context of `m` tokens (`m × context_dim`, row-major).
    pub fn fill_kv(
        &self,
        isa: Isa,
        ctx: &[f32],
        m: usize,
        slot: usize,
        kv: &mut KvCache,
        scratch: &mut [f32],
    ) {
        self.fill_kv_slot(isa, ctx, m, &mut kv.slots[slot], scratch);
    }

    /// Fill one slot from a context of `m` tokens (`m × context_dim`, row-major): every block's
    /// `attn2` keys and values, in the slot's layouts.
    ///
    /// # Panics
    /// If `m` exceeds the slot's context capacity (the model never produces more).
    pub fn fill_kv_slot(
        &self,
        isa: Isa,
        ctx: &[f32],
        m: usize,
        slot: &mut KvSlot,
        scratch: &mut [f32],
    ) {
        let (inner, h, dh) = (self.inner, self.heads, self.dim_head);
        let (ld, per) = (slot.ld, slot.per);
        assert!(m <= ld, "context longer than the cache");
        slot.m = m;
        for (b, s) in self.transformers.iter().enumerate() {
            let (ks, vs) = scratch[..2 * ld * inner].split_at_mut(ld * inner);
            s.to_k.forward(isa, ctx, self.context_dim, m, ks, inner, Epilogue::None);
            s.to_v.forward(isa, ctx, self.context_dim, m, vs, inner, Epilogue::None);
            let kt = &mut slot.kt[b * per..(b + 1) * per];
            let vv = &mut slot.vv[b * per..(b + 1) * per];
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
            scores: (0..threads.max(1)).map(|_| vec![0.0; max_context]).collect(),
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
        isa: Isa,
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
        let gn = |src: &[f32], dst: &mut [f32], n: &Norm, epsilon: f32, silu: bool| {
            par_rows(par, b, d, dst, &|r0, r1, o| {
                group_norm(
                    isa,
                    &src[r0 * d..r1 * d],
                    o,
                    r1 - r0,
                    d,
                    GN_GROUPS,
                    &n.gamma,
                    &n.beta,
                    epsilon,
                    silu,
                )
            })
        };
        let ln = |src: &[f32], dst: &mut [f32], n: &Norm| {
            par_rows(par, b, inner, dst, &|r0, r1, o| {
                layer_norm(
                    isa,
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
        par_linear(par, isa, &self.in_layer, x, b, h, Epilogue::None);
        for i in 0..nb {
            let r = &self.res[i];
            gn(&*h, &mut *t1, &r.gn1, 1e-5, true);
            let emb = &self.emb[(t * nb + i) * d..(t * nb + i + 1) * d];
            for row in t2[..b * d].chunks_exact_mut(d) {
                row.copy_from_slice(emb);
            }
            par_linear(par, isa, &r.lin1, t1, b, t2, Epilogue::Accumulate);
            gn(&*t2, &mut *t1, &r.gn2, 1e-5, true);
            par_linear(par, isa, &r.lin2, t1, b, h, Epilogue::Accumulate);

            let s = &self.transformers[i];
            gn(&*h, &mut *t1, &s.gn, 1e-6, false);
            par_linear(par, isa, &s.proj_in, t1, b, z, Epilogue::None);
            ln(&*z, &mut *u, &s.ln1);
            par_linear(par, isa, &s.attn1, u, b, z, Epilogue::Accumulate);
            ln(&*z, &mut *u, &s.ln2);
            self.query_attend(isa, par, &s.to_q, u, b, i, slot_of, kv, q, scores, a);
            par_linear(par, isa, &s.to_out, a, b, z, Epilogue::Accumulate);
            ln(&*z, &mut *u, &s.ln3);
            par_linear_geglu(par, isa, &s.ff1, u, b, f, g, ff);
            par_linear(par, isa, &s.ff2, g, b, z, Epilogue::Accumulate);
            par_linear(par, isa, &s.proj_out, z, b, h, Epilogue::Accumulate);
        }
        gn(&*h, &mut *t1, &self.out_gn, 1e-5, true);
        par_linear(par, isa, &self.out_layer, t1, b, eps, Epilogue::None);
    }

    /// `attn2`'s query projection and attention of block `block`, split by heads: thread t
    /// attends with its share of the heads for every candidate (candidate c to slot
    /// `slot_of[c]`) and writes those heads' columns of `out`. When a head is a whole number of
    /// 16-column panels, the thread first computes its heads' query columns itself (`to_q`'s
    /// panels of those heads), so projection and attention are one phase; otherwise the whole
    /// projection runs first, as a phase of its own. Per (candidate, head) the arithmetic is
    /// the same either way, and the same as attending whole candidates, so the bits do not
    /// depend on the split.
    #[allow(clippy::too_many_arguments)]
    fn query_attend(
        &self,
        isa: Isa,
        par: &dyn Parallel,
        to_q: &PackedLinear,
        u: &[f32],
        b: usize,
        block: usize,
        slot_of: &[usize],
        kv: &KvCache,
        q: &mut [f32],
        scores: &mut [Vec<f32>],
        out: &mut [f32],
    ) {
        let (inner, heads, dh) = (self.inner, self.heads, self.dim_head);
        let fused = dh.is_multiple_of(PANEL) && to_q.n() == inner;
        if !fused {
            par_linear(par, isa, to_q, u, b, q, Epilogue::None);
        }
        assert!(
            u.len() >= b * to_q.k() && q.len() >= b * inner && out.len() >= b * inner,
            "query_attend buffers"
        );
        assert!(slot_of[..b].iter().all(|s| *s < kv.slots.len()), "query_attend slots");
        assert!(!scores.is_empty(), "query_attend: no scores scratch");
        let scale = 1.0 / (dh as f32).sqrt();
        // ≥ 1: threads, heads and (asserted) scores each are
        let threads = par.threads().min(heads).min(scores.len());
        let up = SyncPtr(u.as_ptr() as *mut f32);
        let qp = SyncPtr(q.as_mut_ptr());
        let sp = SyncPtr(scores.as_mut_ptr());
        let op = SyncPtr(out.as_mut_ptr());
        par.run(&|t| {
            if t >= threads {
                return;
            }
            let (h0, h1) = share(heads, t, threads);
            let (c0, c1) = (h0 * dh, h1 * dh);
            // SAFETY: buffers and slots checked above; thread t < threads ≤ scores.len() alone
            // uses scores[t], reads q's columns c0..c1 (written before this phase, or by this
            // thread alone: to_q's panels of heads h0..h1) and writes out's columns c0..c1 of
            // each row: disjoint across threads.
            unsafe {
                if fused {
                    let (p0, p1) = (c0 / PANEL, c1 / PANEL);
                    let (k, e) = (to_q.k(), Epilogue::None);
                    to_q.forward_panels_raw(isa, up.get(), k, b, qp.get(), inner, e, p0, p1);
                }
                let sc = &mut *sp.get().add(t);
                for c in 0..b {
                    let slot = &kv.slots[slot_of[c]];
                    let off = block * slot.per;
                    let (k0, k1) = (off + h0 * dh * slot.ld, off + h1 * dh * slot.ld);
                    let qc = std::slice::from_raw_parts(qp.get().add(c * inner + c0), c1 - c0);
                    let oc = std::slice::from_raw_parts_mut(op.get().add(c * inner + c0), c1 - c0);
                    attend(
                        isa,
                        qc,
                        &slot.kt[k0..k1],
                        &slot.vv[k0..k1],
                        h1 - h0,
                        dh,
                        slot.m,
                        slot.ld,
                        scale,
                        sc,
                        oc,
                    );
                }
            }
        });
    }
}
