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

use super::loader::{Loader, ModelError};
use crate::config::ModelConfig;
use crate::limits::TILE_ROWS;

/// One set-abstraction layer.
#[derive(Debug)]
pub struct SaLayer {
    /// Centres chosen by FPS.
    pub npoint: usize,
    /// Neighbours per centre.
    pub nsample: usize,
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
    scratch: SaScratch,
}

/// Scratch of one set-abstraction layer (reused by every layer).
#[derive(Debug)]
struct SaScratch {
    fps_idx: Vec<u32>,
    dist: Vec<f32>,
    nbr: Vec<u32>,
    tile_a: Vec<f32>,
    tile_b: Vec<f32>,
}

impl EncoderWorkspace {
    /// The last layer's tokens (`npoint × c_out`, in FPS order) of the last [`PointEncoder::encode`].
    pub fn tokens(&self) -> &[f32] {
        self.feats.last().map_or(&[], |f| f.as_slice())
    }
}

impl SaLayer {
    /// `sa.{k}` of an encoder: the shared MLP `mlp.{j}` (`conv` with `bn` folded in).
    fn load(l: &Loader<'_>, c: &ModelConfig, k: usize, c_prev: usize) -> Result<Self, ModelError> {
        let mut mlp = Vec::new();
        let mut c_in = 3 + c_prev;
        for (j, &c_out) in c.sa_mlps[k].iter().enumerate() {
            mlp.push(folded_conv(&l.pp("mlp").pp(j), c_in, c_out)?);
            c_in = c_out;
        }
        Ok(SaLayer { npoint: c.sa_npoint[k], nsample: c.sa_nsample[k], c_in: c_prev, mlp })
    }
}

/// `conv` (1×1, no bias) followed by `bn` (eval mode, eps 1e-5), folded in f64 into one linear
/// layer with bias.
fn folded_conv(l: &Loader<'_>, c_in: usize, c_out: usize) -> Result<PackedLinear, ModelError> {
    let (conv, bn) = (l.pp("conv"), l.pp("bn"));
    let w = conv.f32("weight")?;
    let (g, b) = (bn.f32("weight")?, bn.f32("bias")?);
    let (mean, var) = (bn.f32("running_mean")?, bn.f32("running_var")?);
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
    let storage = if l.storage() == super::loader::WeightStorage::AsStored {
        Storage::F32
    } else {
        conv.storage_of("weight")
    };
    Ok(PackedLinear::new(&wf, c_out, c_in, Some(&bf), storage))
}

impl PointEncoder {
    /// `obj_encoder` or `part_encoder` (the loader is scoped to it): its `sa.{k}` layers.
    pub(super) fn load(l: &Loader<'_>, c: &ModelConfig) -> Result<Self, ModelError> {
        let mut layers = Vec::new();
        let mut c_prev = 0;
        for k in 0..c.sa_mlps.len() {
            let layer = SaLayer::load(&l.pp("sa").pp(k), c, k, c_prev)?;
            c_prev = layer.c_out();
            layers.push(layer);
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
            scratch: SaScratch {
                fps_idx: vec![0; self.layers.first().map_or(0, |l| l.npoint)],
                dist: vec![0.0; self.n_points],
                nbr: vec![0; max_nbr],
                tile_a: vec![0.0; TILE_ROWS * max_w],
                tile_b: vec![0.0; TILE_ROWS * max_w],
            },
        }
    }

    /// Encode `n_points` points (`points[i]`, metres) with ball-query radii `radii` (m, one per
    /// layer: the object's or the part's, as the caller decides). The tokens of the last layer
    /// are [`EncoderWorkspace::tokens`]; every layer's output stays in `ws`.
    ///
    /// # Panics
    /// If `points.len() != n_points` or `radii` has fewer entries than layers (the engine
    /// resamples to exactly `n_points`; the configuration has one radius per layer).
    pub fn encode(&self, isa: Isa, points: &[[f32; 3]], radii: &[f64], ws: &mut EncoderWorkspace) {
        assert_eq!(points.len(), self.n_points, "encoder input size");
        assert!(radii.len() >= self.layers.len(), "one radius per layer");
        for (i, p) in points.iter().enumerate() {
            ws.input[0][i] = p[0];
            ws.input[1][i] = p[1];
            ws.input[2][i] = p[2];
        }
        for (k, layer) in self.layers.iter().enumerate() {
            let (prev, rest) = ws.xyz.split_at_mut(k);
            let src_xyz = prev.last().unwrap_or(&ws.input);
            let (fprev, frest) = ws.feats.split_at_mut(k);
            let src_feats: &[f32] = fprev.last().map_or(&[], |f| f.as_slice());
            let r = radii[k] as f32;
            layer.forward(
                isa,
                r * r,
                src_xyz,
                src_feats,
                &mut rest[0],
                &mut frest[0],
                &mut ws.scratch,
            );
        }
    }
}

impl SaLayer {
    /// One set abstraction: FPS picks `npoint` centres of `src_xyz` into `dst_xyz`, the ball
    /// query (`r·r` = `r2`) their neighbours, and the MLP + max-pool their features into `out`.
    #[allow(clippy::too_many_arguments)]
    fn forward(
        &self,
        isa: Isa,
        r2: f32,
        src_xyz: &[Vec<f32>; 3],
        src_feats: &[f32],
        dst_xyz: &mut [Vec<f32>; 3],
        out: &mut [f32],
        ws: &mut SaScratch,
    ) {
        let n = src_xyz[0].len();
        let idx = &mut ws.fps_idx[..self.npoint];
        fps(isa, &src_xyz[0], &src_xyz[1], &src_xyz[2], &mut ws.dist[..n], idx);
        for (c, &i) in idx.iter().enumerate() {
            for a in 0..3 {
                dst_xyz[a][c] = src_xyz[a][i as usize];
            }
        }
        let nbr = &mut ws.nbr[..self.npoint * self.nsample];
        let [cx, cy, cz] = &*dst_xyz;
        ball_query(isa, &src_xyz[0], &src_xyz[1], &src_xyz[2], cx, cy, cz, r2, self.nsample, nbr);
        let centres_per_tile = (TILE_ROWS / self.nsample).max(1);
        let mut c0 = 0;
        while c0 < self.npoint {
            let nc = centres_per_tile.min(self.npoint - c0);
            let centres = [&cx[c0..c0 + nc], &cy[c0..c0 + nc], &cz[c0..c0 + nc]];
            let nbr_tile = &nbr[c0 * self.nsample..(c0 + nc) * self.nsample];
            let out_tile = &mut out[c0 * self.c_out()..(c0 + nc) * self.c_out()];
            self.tile(
                isa,
                src_xyz,
                src_feats,
                centres,
                nbr_tile,
                out_tile,
                &mut ws.tile_a,
                &mut ws.tile_b,
            );
            c0 += nc;
        }
    }

    /// Group the neighbours of `centres.len()` centres (`[p − c, features]` rows), run the
    /// shared MLP over them (ReLU after each layer) and max-pool each centre's rows into `out`.
    #[allow(clippy::too_many_arguments)]
    fn tile(
        &self,
        isa: Isa,
        src_xyz: &[Vec<f32>; 3],
        src_feats: &[f32],
        centres: [&[f32]; 3],
        nbr: &[u32],
        out: &mut [f32],
        tile_a: &mut Vec<f32>,
        tile_b: &mut Vec<f32>,
    ) {
        let nc = centres[0].len();
        let rows = nc * self.nsample;
        let w_in = 3 + self.c_in;
        group(
            isa,
            &src_xyz[0],
            &src_xyz[1],
            &src_xyz[2],
            src_feats,
            self.c_in,
            centres[0],
            centres[1],
            centres[2],
            nbr,
            self.nsample,
            &mut tile_a[..rows * w_in],
        );
        let mut width = w_in;
        let (mut a, mut b) = (tile_a, tile_b);
        for lin in &self.mlp {
            lin.forward(
                isa,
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
        max_pool(isa, &a[..rows * self.c_out()], nc, self.nsample, self.c_out(), out);
    }
}
