//! Matrix products against weights packed once at load: `out[m×n] = x[m×k] · Wᵀ + b`, with
//! `W` in PyTorch's `[n, k]` (`[out, in]`) layout.
//!
//! Packing ([`PackedLinear::new`]) transposes `W` into column panels of [`PANEL`] = 16 outputs:
//! `panel p, row k` holds `W[16p .. 16p+16][k]` contiguously, padded with zeros, stored as f32,
//! f16 or bf16 ([`Storage`]) and converted to f32 inside the kernel. The micro-kernels keep up to
//! 8 rows × 2 panels of accumulators in registers and stream the panels once per row block, which
//! suits both the denoiser's small batches (m ≤ 64) and the encoders' tall tiles.
//!
//! **Arithmetic contract** (identical in every variant, so results are bit-identical across
//! scalar/AVX2/AVX-512, thread counts and batch composition): each output element is
//! `acc = 0; for k in 0..K { acc = fma(x[r][k], w[k][c], acc) }; out = acc + b[c]`, then the
//! epilogue. Work is split only over column panels and row blocks, never inside the k loop.

use crate::cpu::Isa;
use half::{bf16, f16};

/// Output columns per packed panel.
pub const PANEL: usize = 16;
const ROWS: usize = 8;

/// How packed weights are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Storage {
    /// IEEE f32.
    F32,
    /// IEEE f16 (converted to f32 in the kernel).
    F16,
    /// bfloat16 (converted to f32 in the kernel).
    BF16,
}

/// What to apply to each output after the bias.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Epilogue {
    /// Nothing.
    None,
    /// `max(0, v)`.
    Relu,
    /// Residual accumulation: `out = out + v` (the previous contents of `out` are the residual).
    Accumulate,
}

#[derive(Debug, Clone)]
enum Data {
    F32(Vec<f32>),
    F16(Vec<u16>),
    BF16(Vec<u16>),
}

/// A linear layer's weight and bias, packed for [`PackedLinear::forward`].
#[derive(Debug, Clone)]
pub struct PackedLinear {
    k: usize,
    n: usize,
    panels: usize,
    data: Data,
    bias: Vec<f32>,
}

impl PackedLinear {
    /// Pack `w` (`[n, k]` row-major, PyTorch layout) and an optional bias (`[n]`; zeros if `None`).
    ///
    /// # Panics
    /// If `w.len() != n·k` or the bias length is not `n` (load-time programming errors; the
    /// model loader checks shapes first).
    pub fn new(w: &[f32], n: usize, k: usize, bias: Option<&[f32]>, storage: Storage) -> Self {
        assert_eq!(w.len(), n * k, "PackedLinear: weight size");
        let panels = n.div_ceil(PANEL);
        let mut packed = vec![0f32; panels * k * PANEL];
        for c in 0..n {
            let (p, j) = (c / PANEL, c % PANEL);
            for kk in 0..k {
                packed[(p * k + kk) * PANEL + j] = w[c * k + kk];
            }
        }
        let data = match storage {
            Storage::F32 => Data::F32(packed),
            Storage::F16 => Data::F16(packed.iter().map(|v| f16::from_f32(*v).to_bits()).collect()),
            Storage::BF16 => {
                Data::BF16(packed.iter().map(|v| bf16::from_f32(*v).to_bits()).collect())
            }
        };
        let bias = match bias {
            Some(b) => {
                assert_eq!(b.len(), n, "PackedLinear: bias size");
                b.to_vec()
            }
            None => vec![0.0; n],
        };
        Self { k, n, panels, data, bias }
    }

    /// Input width k.
    pub fn k(&self) -> usize {
        self.k
    }

    /// Output width n.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Number of 16-column panels (the unit of work splitting).
    pub fn panels(&self) -> usize {
        self.panels
    }

    /// Bytes of packed weights (what one pass streams).
    pub fn weight_bytes(&self) -> usize {
        match &self.data {
            Data::F32(v) => v.len() * 4,
            Data::F16(v) | Data::BF16(v) => v.len() * 2,
        }
    }

    /// Storage of the packed weights.
    pub fn storage(&self) -> Storage {
        match self.data {
            Data::F32(_) => Storage::F32,
            Data::F16(_) => Storage::F16,
            Data::BF16(_) => Storage::BF16,
        }
    }

    /// `out[r][c] = epi(x[r]·W[c] + b[c])` for all `m` rows and all columns.
    /// `x` has row stride `ldx ≥ k`, `out` row stride `ldo ≥ n`.
    ///
    /// # Panics
    /// If a buffer is too short for `m` rows (a programming error).
    pub fn forward(
        &self,
        v: Isa,
        x: &[f32],
        ldx: usize,
        m: usize,
        out: &mut [f32],
        ldo: usize,
        epi: Epilogue,
    ) {
        self.forward_panels(v, x, ldx, m, out, ldo, epi, 0, self.panels);
    }

    /// Like [`PackedLinear::forward`], for columns of panels `p0..p1` only (a thread's share).
    /// Writing disjoint panel ranges of the same `out` from several threads is done through
    /// [`PackedLinear::forward_panels_raw`].
    #[allow(clippy::too_many_arguments)]
    pub fn forward_panels(
        &self,
        v: Isa,
        x: &[f32],
        ldx: usize,
        m: usize,
        out: &mut [f32],
        ldo: usize,
        epi: Epilogue,
        p0: usize,
        p1: usize,
    ) {
        if m == 0 {
            return;
        }
        assert!(ldx >= self.k && x.len() >= (m - 1) * ldx + self.k, "forward: x too short");
        assert!(ldo >= self.n && out.len() >= (m - 1) * ldo + self.n, "forward: out too short");
        assert!(p0 <= p1 && p1 <= self.panels, "forward: panel range");
        // SAFETY: the asserts above bound every access the kernels make: rows < m with strides
        // ldx/ldo, columns < n, panels < self.panels.
        unsafe {
            self.forward_panels_raw(v, x.as_ptr(), ldx, m, out.as_mut_ptr(), ldo, epi, p0, p1)
        }
    }

    /// Raw form of [`PackedLinear::forward_panels`] for disjoint writers.
    ///
    /// # Safety
    /// `x` must be valid for reads of `m` rows of stride `ldx ≥ k`; `out` valid for writes of the
    /// columns of panels `p0..p1` (< n) in `m` rows of stride `ldo ≥ n`, and no other thread may
    /// access those elements concurrently. `p0 ≤ p1 ≤ panels()`.
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn forward_panels_raw(
        &self,
        v: Isa,
        x: *const f32,
        ldx: usize,
        m: usize,
        out: *mut f32,
        ldo: usize,
        epi: Epilogue,
        p0: usize,
        p1: usize,
    ) {
        let a = Args {
            x,
            ldx,
            m,
            k: self.k,
            n: self.n,
            bias: self.bias.as_ptr(),
            out,
            ldo,
            epi,
            p0,
            p1,
        };
        // SAFETY: forwarded contract of this function; the variant was detected on this CPU.
        unsafe {
            match (&self.data, v) {
                #[cfg(target_arch = "x86_64")]
                (Data::F32(w), Isa::Avx512) => x86::avx512::<F32W>(&a, w.as_ptr() as *const u8),
                #[cfg(target_arch = "x86_64")]
                (Data::F16(w), Isa::Avx512) => x86::avx512::<F16W>(&a, w.as_ptr() as *const u8),
                #[cfg(target_arch = "x86_64")]
                (Data::BF16(w), Isa::Avx512) => x86::avx512::<Bf16W>(&a, w.as_ptr() as *const u8),
                #[cfg(target_arch = "x86_64")]
                (Data::F32(w), Isa::Avx2Fma) => x86::avx2::<F32W>(&a, w.as_ptr() as *const u8),
                #[cfg(target_arch = "x86_64")]
                (Data::F16(w), Isa::Avx2Fma) => x86::avx2::<F16W>(&a, w.as_ptr() as *const u8),
                #[cfg(target_arch = "x86_64")]
                (Data::BF16(w), Isa::Avx2Fma) => x86::avx2::<Bf16W>(&a, w.as_ptr() as *const u8),
                (Data::F32(w), _) => scalar(&a, |i| *w.get_unchecked(i)),
                (Data::F16(w), _) => scalar(&a, |i| f16::from_bits(*w.get_unchecked(i)).to_f32()),
                (Data::BF16(w), _) => {
                    scalar(&a, |i| f32::from_bits((*w.get_unchecked(i) as u32) << 16))
                }
            }
        }
    }
}

struct Args {
    x: *const f32,
    ldx: usize,
    m: usize,
    k: usize,
    n: usize,
    bias: *const f32,
    out: *mut f32,
    ldo: usize,
    epi: Epilogue,
    p0: usize,
    p1: usize,
}

#[inline(always)]
fn apply(epi: Epilogue, old: f32, v: f32) -> f32 {
    match epi {
        Epilogue::None => v,
        Epilogue::Relu => v.max(0.0),
        Epilogue::Accumulate => old + v,
    }
}

/// Scalar reference (the arithmetic contract written out).
unsafe fn scalar(a: &Args, w: impl Fn(usize) -> f32) {
    for p in a.p0..a.p1 {
        for j in 0..PANEL {
            let c = p * PANEL + j;
            if c >= a.n {
                break;
            }
            for r in 0..a.m {
                let mut acc = 0f32;
                for kk in 0..a.k {
                    // SAFETY: r < m, kk < k within the caller's bounds.
                    acc = unsafe { *a.x.add(r * a.ldx + kk) }
                        .mul_add(w((p * a.k + kk) * PANEL + j), acc);
                }
                // SAFETY: c < n, r < m.
                unsafe {
                    let o = a.out.add(r * a.ldo + c);
                    *o = apply(a.epi, *o, acc + *a.bias.add(c));
                }
            }
        }
    }
}

/// How a stored weight element type is widened to f32 in SIMD registers.
trait WeightKind {
    const SIZE: usize;
}
struct F32W;
struct F16W;
struct Bf16W;
impl WeightKind for F32W {
    const SIZE: usize = 4;
}
impl WeightKind for F16W {
    const SIZE: usize = 2;
}
impl WeightKind for Bf16W {
    const SIZE: usize = 2;
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::*;
    use std::arch::x86_64::*;

    pub(super) trait Load512: WeightKind {
        /// Load 16 weights at `p` (bytes) as f32.
        unsafe fn load16(p: *const u8) -> __m512;
    }
    impl Load512 for F32W {
        #[inline(always)]
        unsafe fn load16(p: *const u8) -> __m512 {
            // SAFETY: caller guarantees 64 readable bytes at p.
            unsafe { _mm512_loadu_ps(p as *const f32) }
        }
    }
    impl Load512 for F16W {
        #[inline(always)]
        unsafe fn load16(p: *const u8) -> __m512 {
            // SAFETY: caller guarantees 32 readable bytes at p.
            unsafe { _mm512_cvtph_ps(_mm256_loadu_si256(p as *const __m256i)) }
        }
    }
    impl Load512 for Bf16W {
        #[inline(always)]
        unsafe fn load16(p: *const u8) -> __m512 {
            // SAFETY: caller guarantees 32 readable bytes at p.
            unsafe {
                let h = _mm256_loadu_si256(p as *const __m256i);
                _mm512_castsi512_ps(_mm512_slli_epi32(_mm512_cvtepu16_epi32(h), 16))
            }
        }
    }

    pub(super) trait Load256: WeightKind {
        /// Load 8 weights at `p` (bytes) as f32.
        unsafe fn load8(p: *const u8) -> __m256;
    }
    impl Load256 for F32W {
        #[inline(always)]
        unsafe fn load8(p: *const u8) -> __m256 {
            // SAFETY: caller guarantees 32 readable bytes at p.
            unsafe { _mm256_loadu_ps(p as *const f32) }
        }
    }
    impl Load256 for F16W {
        #[inline(always)]
        unsafe fn load8(p: *const u8) -> __m256 {
            // SAFETY: caller guarantees 16 readable bytes at p.
            unsafe { _mm256_cvtph_ps(_mm_loadu_si128(p as *const __m128i)) }
        }
    }
    impl Load256 for Bf16W {
        #[inline(always)]
        unsafe fn load8(p: *const u8) -> __m256 {
            // SAFETY: caller guarantees 16 readable bytes at p.
            unsafe {
                let h = _mm_loadu_si128(p as *const __m128i);
                _mm256_castsi256_ps(_mm256_slli_epi32(_mm256_cvtepu16_epi32(h), 16))
            }
        }
    }

    #[target_feature(enable = "avx512f,avx512bw,avx2,fma,f16c")]
    pub(super) unsafe fn avx512<W: Load512>(a: &Args, w: *const u8) {
        let mut p = a.p0;
        while p < a.p1 {
            let two = p + 1 < a.p1;
            let next = p + if two { 2 } else { 1 };
            let mut r = 0;
            while r < a.m {
                let rows = (a.m - r).min(ROWS);
                // While a later row block reruns this panel from L2, pull the next panels toward
                // L2 so the next first block does not wait for memory.
                let pf = if r > 0 && next < a.p1 {
                    // SAFETY: panel `next` < p1 ≤ panels lies inside the packed buffer.
                    unsafe { w.add(next * a.k * PANEL * W::SIZE) }
                } else {
                    std::ptr::null()
                };
                // SAFETY: forwarded from forward_panels_raw; r + rows ≤ m, panels p(, p+1) < p1.
                unsafe {
                    match (rows, two) {
                        (8, true) => block512::<W, 8, 2>(a, w, p, r, pf),
                        (8, false) => block512::<W, 8, 1>(a, w, p, r, pf),
                        (7, true) => block512::<W, 7, 2>(a, w, p, r, pf),
                        (7, false) => block512::<W, 7, 1>(a, w, p, r, pf),
                        (6, true) => block512::<W, 6, 2>(a, w, p, r, pf),
                        (6, false) => block512::<W, 6, 1>(a, w, p, r, pf),
                        (5, true) => block512::<W, 5, 2>(a, w, p, r, pf),
                        (5, false) => block512::<W, 5, 1>(a, w, p, r, pf),
                        (4, true) => block512::<W, 4, 2>(a, w, p, r, pf),
                        (4, false) => block512::<W, 4, 1>(a, w, p, r, pf),
                        (3, true) => block512::<W, 3, 2>(a, w, p, r, pf),
                        (3, false) => block512::<W, 3, 1>(a, w, p, r, pf),
                        (2, true) => block512::<W, 2, 2>(a, w, p, r, pf),
                        (2, false) => block512::<W, 2, 1>(a, w, p, r, pf),
                        (_, true) => block512::<W, 1, 2>(a, w, p, r, pf),
                        (_, false) => block512::<W, 1, 1>(a, w, p, r, pf),
                    }
                }
                r += rows;
            }
            p += if two { 2 } else { 1 };
        }
    }

    #[inline(always)]
    unsafe fn block512<W: Load512, const R: usize, const P: usize>(
        a: &Args,
        w: *const u8,
        p: usize,
        r0: usize,
        pf: *const u8,
    ) {
        // SAFETY (whole body): rows r0..r0+R < m, panels p..p+P < panels; packed panel p holds
        // k·16 elements; out columns beyond n are masked off.
        unsafe {
            let mut acc = [[_mm512_setzero_ps(); P]; R];
            let stride = a.k * PANEL * W::SIZE;
            let base = w.add(p * stride);
            let mut xr = [a.x; R];
            for (i, x) in xr.iter_mut().enumerate() {
                *x = a.x.add((r0 + i) * a.ldx);
            }
            let line = PANEL * W::SIZE; // bytes of one k row of a panel (≤ one cache line)
            for kk in 0..a.k {
                if !pf.is_null() && (kk * line).is_multiple_of(64) {
                    for q in 0..P {
                        // prefetch is a hint: it never faults; the address is inside the buffer
                        _mm_prefetch::<_MM_HINT_T1>(pf.add(q * stride + kk * line) as *const i8);
                    }
                }
                let mut wv = [_mm512_setzero_ps(); P];
                for (q, v) in wv.iter_mut().enumerate() {
                    *v = W::load16(base.add(q * stride + kk * line));
                }
                for i in 0..R {
                    let xb = _mm512_set1_ps(*xr[i].add(kk));
                    for q in 0..P {
                        acc[i][q] = _mm512_fmadd_ps(xb, wv[q], acc[i][q]);
                    }
                }
            }
            for q in 0..P {
                let c0 = (p + q) * PANEL;
                let valid = (a.n - c0).min(PANEL);
                let mask: __mmask16 =
                    if valid == PANEL { 0xFFFF } else { ((1u32 << valid) - 1) as u16 };
                let b = _mm512_maskz_loadu_ps(mask, a.bias.add(c0));
                for i in 0..R {
                    let o = a.out.add((r0 + i) * a.ldo + c0);
                    let mut v = _mm512_add_ps(acc[i][q], b);
                    match a.epi {
                        Epilogue::None => {}
                        Epilogue::Relu => v = _mm512_max_ps(v, _mm512_setzero_ps()),
                        Epilogue::Accumulate => {
                            v = _mm512_add_ps(_mm512_maskz_loadu_ps(mask, o), v)
                        }
                    }
                    _mm512_mask_storeu_ps(o, mask, v);
                }
            }
        }
    }

    #[target_feature(enable = "avx2,fma,f16c")]
    pub(super) unsafe fn avx2<W: Load256>(a: &Args, w: *const u8) {
        for p in a.p0..a.p1 {
            let mut r = 0;
            while r < a.m {
                let rows = (a.m - r).min(6);
                // SAFETY: forwarded; r + rows ≤ m, p < p1.
                unsafe {
                    match rows {
                        6 => block256::<W, 6>(a, w, p, r),
                        5 => block256::<W, 5>(a, w, p, r),
                        4 => block256::<W, 4>(a, w, p, r),
                        3 => block256::<W, 3>(a, w, p, r),
                        2 => block256::<W, 2>(a, w, p, r),
                        _ => block256::<W, 1>(a, w, p, r),
                    }
                }
                r += rows;
            }
        }
    }

    #[inline(always)]
    unsafe fn block256<W: Load256, const R: usize>(a: &Args, w: *const u8, p: usize, r0: usize) {
        // SAFETY (whole body): as block512, one panel as two 8-lane halves.
        unsafe {
            let mut acc = [[_mm256_setzero_ps(); 2]; R];
            let base = w.add(p * a.k * PANEL * W::SIZE);
            for kk in 0..a.k {
                let w0 = W::load8(base.add(kk * PANEL * W::SIZE));
                let w1 = W::load8(base.add((kk * PANEL + 8) * W::SIZE));
                for (i, acc_i) in acc.iter_mut().enumerate() {
                    let xb = _mm256_set1_ps(*a.x.add((r0 + i) * a.ldx + kk));
                    acc_i[0] = _mm256_fmadd_ps(xb, w0, acc_i[0]);
                    acc_i[1] = _mm256_fmadd_ps(xb, w1, acc_i[1]);
                }
            }
            let c0 = p * PANEL;
            let valid = (a.n - c0).min(PANEL);
            let mut tmp = [0f32; PANEL];
            for (i, acc_i) in acc.iter().enumerate() {
                _mm256_storeu_ps(tmp.as_mut_ptr(), acc_i[0]);
                _mm256_storeu_ps(tmp.as_mut_ptr().add(8), acc_i[1]);
                let o = a.out.add((r0 + i) * a.ldo + c0);
                for (j, t) in tmp.iter().enumerate().take(valid) {
                    *o.add(j) = apply(a.epi, *o.add(j), *t + *a.bias.add(c0 + j));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cpu::supported;
    use proptest::prelude::*;

    fn naive(x: &[f32], w: &[f32], b: &[f32], m: usize, n: usize, k: usize) -> Vec<f32> {
        let mut out = vec![0f32; m * n];
        for r in 0..m {
            for c in 0..n {
                let mut acc = 0f32;
                for kk in 0..k {
                    acc = x[r * k + kk].mul_add(w[c * k + kk], acc);
                }
                out[r * n + c] = acc + b[c];
            }
        }
        out
    }

    fn vals(len: usize, seed: u32) -> Vec<f32> {
        (0..len)
            .map(|i| {
                ((i as u32).wrapping_mul(2654435761).wrapping_add(seed) >> 8) as f32 / 8388608.0
                    - 1.0
            })
            .collect()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn every_variant_equals_the_contract(m in 1usize..20, n in 1usize..70, k in 1usize..40, seed in 0u32..1000) {
            let (x, w, b) = (vals(m * k, seed), vals(n * k, seed + 1), vals(n, seed + 2));
            for storage in [Storage::F32, Storage::F16, Storage::BF16] {
                let wq: Vec<f32> = match storage {
                    Storage::F32 => w.clone(),
                    Storage::F16 => w.iter().map(|v| f16::from_f32(*v).to_f32()).collect(),
                    Storage::BF16 => w.iter().map(|v| bf16::from_f32(*v).to_f32()).collect(),
                };
                let want = naive(&x, &wq, &b, m, n, k);
                let lin = PackedLinear::new(&w, n, k, Some(&b), storage);
                for v in supported() {
                    let mut out = vec![f32::NAN; m * n];
                    lin.forward(v, &x, k, m, &mut out, n, Epilogue::None);
                    prop_assert!(out.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()), "{:?} {:?}", v, storage);
                    let mut relu = vec![0f32; m * n];
                    lin.forward(v, &x, k, m, &mut relu, n, Epilogue::Relu);
                    prop_assert!(relu.iter().zip(&want).all(|(a, b)| *a == b.max(0.0)));
                    let mut acc: Vec<f32> = (0..m * n).map(|i| i as f32 * 0.5).collect();
                    lin.forward(v, &x, k, m, &mut acc, n, Epilogue::Accumulate);
                    prop_assert!(acc.iter().zip(&want).enumerate().all(|(i, (a, b))| a.to_bits() == (i as f32 * 0.5 + b).to_bits()));
                }
            }
        }

        #[test]
        fn panel_split_and_row_subsets_give_identical_bits(m in 1usize..12, seed in 0u32..100) {
            let (n, k) = (80, 33);
            let (x, w, b) = (vals(m * k, seed), vals(n * k, seed + 7), vals(n, seed + 9));
            let lin = PackedLinear::new(&w, n, k, Some(&b), Storage::F32);
            for v in supported() {
                let mut full = vec![0f32; m * n];
                lin.forward(v, &x, k, m, &mut full, n, Epilogue::None);
                let mut split = vec![0f32; m * n];
                lin.forward_panels(v, &x, k, m, &mut split, n, Epilogue::None, 0, 2);
                lin.forward_panels(v, &x, k, m, &mut split, n, Epilogue::None, 2, lin.panels());
                prop_assert_eq!(&full, &split);
                // a single row computed alone equals that row inside the batch
                let r = m - 1;
                let mut one = vec![0f32; n];
                lin.forward(v, &x[r * k..], k, 1, &mut one, n, Epilogue::None);
                prop_assert_eq!(&one[..], &full[r * n..]);
            }
        }
    }
}
