//! PointNet++ single-scale-grouping encoder (`obj_encoder` / `part_encoder`, docs/MODEL.md, "Point encoders").
//!
//! Each set-abstraction layer: FPS → ball query → group `[p − c, features]` → shared MLP
//! (1×1 conv with BatchNorm folded in, ReLU after every layer) → max over neighbours. Centres are
//! processed in tiles of at most [`TILE_ROWS`] grouped rows so the MLP's activations stay in cache.

use partdex_kernels::ball_query::ball_query;
use partdex_kernels::cpu::Isa;
use partdex_kernels::fps::fps;
use partdex_kernels::gemm::{Epilogue, PackedLinear, Storage};
use partdex_kernels::group::{group, max_pool};

use super::{Loader, ModelError};
use crate::config::ModelConfig;

/// Grouped rows per MLP tile.
pub const TILE_ROWS: usize = 512;

/// One set-abstraction layer.
#[derive(Debug)]
pub struct SaLayer {
    /// Centres chosen by FPS.
    pub npoint: usize,
    /// Neighbours per centre.
    pub nsample: usize,
    /// Ball-query bound `r·r` (f32).
    pub r2: f32,
    /// Input feature width (0 for the first layer).
    pub c_in: usize,
    /// Shared MLP, BatchNorm folded (ReLU after each).
    pub mlp: Vec<PackedLinear>,
}

impl SaLayer {
    /// Output feature width.
    pub fn c_out(&self) -> usize {
        self.mlp.last().map_or(self.c_in, PackedLinear::n)
    }
}

/// An encoder: its SA layers in order.
#[derive(Debug)]
pub struct PointEncoder {
    /// Layers.
    pub layers: Vec<SaLayer>,
    /// Points expected at the input (`n_points`).
    pub n_points: usize,
}

/// Scratch and outputs of one encoder run (one per worker thread).
#[derive(Debug)]
pub struct EncoderWorkspace {
    /// Per layer: centre coordinates as x, y, z arrays (`npoint` each).
    pub xyz: Vec<[Vec<f32>; 3]>,
    /// Per layer: output features `npoint × c_out`.
    pub feats: Vec<Vec<f32>>,
    input: [Vec<f32>; 3],
    fps_idx: Vec<u32>,
    dist: Vec<f32>,
    nbr: Vec<u32>,
    tile_a: Vec<f32>,
    tile_b: Vec<f32>,
}

impl PointEncoder {
    pub(super) fn load(
        l: &Loader<'_>,
        prefix: &str,
        c: &ModelConfig,
        radii: &[f64],
    ) -> Result<Self, ModelError> {
        let mut layers = Vec::new();
        let mut c_prev = 0;
        for (k, widths) in c.sa_mlps.iter().enumerate() {
            let mut mlp = Vec::new();
            let mut c_in = 3 + c_prev;
            for (j, &c_out) in widths.iter().enumerate() {
                let base = format!("{prefix}.sa.{k}.mlp.{j}");
                let wname = format!("{base}.conv.weight");
                let w = l.f32(&wname)?;
                let (g, b) =
                    (l.f32(&format!("{base}.bn.weight"))?, l.f32(&format!("{base}.bn.bias"))?);
                let (mean, var) = (
                    l.f32(&format!("{base}.bn.running_mean"))?,
                    l.f32(&format!("{base}.bn.running_var"))?,
                );
                // fold BatchNorm (eps 1e-5) into the conv, in f64
                let mut wf = vec![0f32; c_out * c_in];
                let mut bf = vec![0f32; c_out];
                for o in 0..c_out {
                    let s = g[o] as f64 / (var[o] as f64 + 1e-5).sqrt();
                    for i in 0..c_in {
                        wf[o * c_in + i] = (w[o * c_in + i] as f64 * s) as f32;
                    }
                    bf[o] = (b[o] as f64 - mean[o] as f64 * s) as f32;
                }
                // encoders are compute-bound: f32 unless a storage is asked for explicitly
                let storage = if l.storage == super::WeightStorage::AsStored {
                    Storage::F32
                } else {
                    l.storage_of(&wname)
                };
                mlp.push(PackedLinear::new(&wf, c_out, c_in, Some(&bf), storage));
                c_in = c_out;
            }
            let r = radii[k] as f32;
            layers.push(SaLayer {
                npoint: c.sa_npoint[k],
                nsample: c.sa_nsample[k],
                r2: r * r,
                c_in: c_prev,
                mlp,
            });
            c_prev = widths[widths.len() - 1];
        }
        Ok(Self { layers, n_points: c.n_points })
    }

    /// Output tokens and width of the last layer.
    pub fn out_shape(&self) -> (usize, usize) {
        let last = &self.layers[self.layers.len() - 1];
        (last.npoint, last.c_out())
    }

    /// Allocate a workspace for this encoder.
    pub fn workspace(&self) -> EncoderWorkspace {
        let max_w = self
            .layers
            .iter()
            .flat_map(|l| std::iter::once(3 + l.c_in).chain(l.mlp.iter().map(PackedLinear::n)))
            .max()
            .unwrap_or(3);
        let max_nbr = self.layers.iter().map(|l| l.npoint * l.nsample).max().unwrap_or(0);
        EncoderWorkspace {
            xyz: self
                .layers
                .iter()
                .map(|l| [vec![0.0; l.npoint], vec![0.0; l.npoint], vec![0.0; l.npoint]])
                .collect(),
            feats: self.layers.iter().map(|l| vec![0.0; l.npoint * l.c_out()]).collect(),
            input: [vec![0.0; self.n_points], vec![0.0; self.n_points], vec![0.0; self.n_points]],
            fps_idx: vec![0; self.layers.first().map_or(0, |l| l.npoint)],
            dist: vec![0.0; self.n_points],
            nbr: vec![0; max_nbr],
            tile_a: vec![0.0; TILE_ROWS * max_w],
            tile_b: vec![0.0; TILE_ROWS * max_w],
        }
    }

    /// Encode `n_points` points (`points[i]`, metres). The tokens of the last layer are
    /// `ws.feats.last()` (`npoint × c_out`, in FPS order); every layer's output stays in `ws`.
    ///
    /// # Panics
    /// If `points.len() != n_points` (the engine resamples to exactly that).
    pub fn encode(&self, v: Isa, points: &[[f32; 3]], ws: &mut EncoderWorkspace) {
        assert_eq!(points.len(), self.n_points, "encoder input size");
        for (i, p) in points.iter().enumerate() {
            ws.input[0][i] = p[0];
            ws.input[1][i] = p[1];
            ws.input[2][i] = p[2];
        }
        for (k, layer) in self.layers.iter().enumerate() {
            let (prev, rest) = ws.xyz.split_at_mut(k);
            let (src_xyz, dst_xyz) = match prev.last() {
                Some(p) => (p, &mut rest[0]),
                None => (&ws.input, &mut rest[0]),
            };
            let (fprev, frest) = ws.feats.split_at_mut(k);
            let src_feats: &[f32] = fprev.last().map_or(&[], |f| f.as_slice());
            let out_feats = &mut frest[0];
            let n = src_xyz[0].len();
            let idx = &mut ws.fps_idx[..layer.npoint];
            fps(v, &src_xyz[0], &src_xyz[1], &src_xyz[2], &mut ws.dist[..n], idx);
            for (c, &i) in idx.iter().enumerate() {
                for a in 0..3 {
                    dst_xyz[a][c] = src_xyz[a][i as usize];
                }
            }
            let nbr = &mut ws.nbr[..layer.npoint * layer.nsample];
            ball_query(
                v,
                &src_xyz[0],
                &src_xyz[1],
                &src_xyz[2],
                &dst_xyz[0],
                &dst_xyz[1],
                &dst_xyz[2],
                layer.r2,
                layer.nsample,
                nbr,
            );
            let centres_per_tile = (TILE_ROWS / layer.nsample).max(1);
            let w_in = 3 + layer.c_in;
            let c_out = layer.c_out();
            let mut c0 = 0;
            while c0 < layer.npoint {
                let nc = centres_per_tile.min(layer.npoint - c0);
                let rows = nc * layer.nsample;
                group(
                    v,
                    &src_xyz[0],
                    &src_xyz[1],
                    &src_xyz[2],
                    src_feats,
                    layer.c_in,
                    &dst_xyz[0][c0..c0 + nc],
                    &dst_xyz[1][c0..c0 + nc],
                    &dst_xyz[2][c0..c0 + nc],
                    &nbr[c0 * layer.nsample..(c0 + nc) * layer.nsample],
                    layer.nsample,
                    &mut ws.tile_a[..rows * w_in],
                );
                let mut width = w_in;
                let (mut a, mut b) = (&mut ws.tile_a, &mut ws.tile_b);
                for lin in &layer.mlp {
                    lin.forward(
                        v,
                        &a[..rows * width],
                        width,
                        rows,
                        &mut b[..rows * lin.n()],
                        lin.n(),
                        Epilogue::Relu,
                    );
                    width = lin.n();
                    std::mem::swap(&mut a, &mut b);
                }
                max_pool(
                    v,
                    &a[..rows * c_out],
                    nc,
                    layer.nsample,
                    c_out,
                    &mut out_feats[c0 * c_out..(c0 + nc) * c_out],
                );
                c0 += nc;
            }
        }
    }
}
