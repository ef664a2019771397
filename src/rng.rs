//! The random streams of docs/DETERMINISM.md, bit-identical to `tools/partdex_ref/rng.py`.
//!
//! Full definitions: `docs/DETERMINISM.md`. In short: every random choice of a request draws
//! from its own xoshiro256++ stream, seeded (through SplitMix64) from `stream_seed(seed, tag, a, b)`;
//! normals come from Box–Muller in f64 on pairs, rounded to f32. Nothing here allocates.

/// SplitMix64's increment (the golden gamma).
pub const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;
/// Stream tag of a candidate's diffusion noise (a = part index n, b = sample index k).
pub const TAG_NOISE: u64 = 0x006E_6F69_7365;
/// Stream tag of the object's resampling to `n_points`.
pub const TAG_RESAMPLE_OBJECT: u64 = 0x006F_626A;
/// Stream tag of part n's resampling to `n_points` (a = n).
pub const TAG_RESAMPLE_PART: u64 = 0x7061_7274;

/// One SplitMix64 step from state `z`, returning only the output (a 64-bit mixing hash).
#[inline]
pub fn mix64(z: u64) -> u64 {
    let mut z = z.wrapping_add(GOLDEN);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Seed of the stream `(tag, a, b)` under request seed `seed`:
/// `mix64(mix64(mix64(seed ^ tag) ^ a) ^ b)`.
#[inline]
pub fn stream_seed(seed: u64, tag: u64, a: u64, b: u64) -> u64 {
    mix64(mix64(mix64(seed ^ tag) ^ a) ^ b)
}

/// xoshiro256++, state = four consecutive SplitMix64 outputs of the seed.
#[derive(Debug, Clone)]
pub struct Xoshiro256pp {
    s: [u64; 4],
}

impl Xoshiro256pp {
    /// Seed a generator (SplitMix64 expansion of `seed`).
    pub fn new(seed: u64) -> Self {
        let mut z = seed;
        let mut s = [0u64; 4];
        for v in &mut s {
            *v = mix64(z);
            z = z.wrapping_add(GOLDEN);
        }
        Self { s }
    }

    /// Next 64-bit output.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform f64 in [0, 1): the top 53 bits times 2⁻⁵³.
    #[inline]
    pub fn u01(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }
}

/// Standard normals from a xoshiro256++ stream: Box–Muller in f64 on pairs
/// (u1 = 1 − u01 ∈ (0, 1], u2 = u01; z0 = r·cos 2πu2 first, then z1 = r·sin 2πu2), each rounded to f32.
#[derive(Debug, Clone)]
pub struct NormalStream {
    rng: Xoshiro256pp,
    spare: Option<f64>,
}

impl NormalStream {
    /// A stream seeded with `seed` (usually a [`stream_seed`]).
    pub fn new(seed: u64) -> Self {
        Self { rng: Xoshiro256pp::new(seed), spare: None }
    }

    /// The stream of candidate (part `n`, sample `k`) of a request with seed `seed`.
    pub fn candidate(seed: u64, n: u64, k: u64) -> Self {
        Self::new(stream_seed(seed, TAG_NOISE, n, k))
    }

    /// Next normal, in f64 before rounding.
    #[inline]
    pub fn next_f64(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let u1 = 1.0 - self.rng.u01();
        let u2 = self.rng.u01();
        let r = (-2.0 * u1.ln()).sqrt();
        let a = 2.0 * std::f64::consts::PI * u2;
        self.spare = Some(r * a.sin());
        r * a.cos()
    }

    /// Fill `out` with the next `out.len()` normals (f32).
    pub fn fill(&mut self, out: &mut [f32]) {
        for v in out {
            *v = self.next_f64() as f32;
        }
    }
}

/// Choose `out.len()` of `n_avail` indices into `out` (docs/DETERMINISM.md), using `scratch` (len ≥ `n_avail`
/// when `n_avail ≥ out.len()`; unused otherwise) and the stream seeded with `stream`.
///
/// `n_avail ≥ out.len()`: partial Fisher–Yates, `j = i + floor(u·(N − i))`, swap; the first
/// `out.len()` entries. `n_avail < out.len()`: `0..n_avail` in order, then draws `floor(u·N)`.
/// Returns `false` (and leaves `out` untouched) if `n_avail == 0` or the scratch is too short.
pub fn resample_indices(stream: u64, n_avail: usize, out: &mut [u32], scratch: &mut [u32]) -> bool {
    if n_avail == 0 || n_avail > u32::MAX as usize {
        return false;
    }
    let mut rng = Xoshiro256pp::new(stream);
    let n_out = out.len();
    if n_avail >= n_out {
        if scratch.len() < n_avail {
            return false;
        }
        let idx = &mut scratch[..n_avail];
        for (i, v) in idx.iter_mut().enumerate() {
            *v = i as u32;
        }
        for i in 0..n_out {
            let j = i + (rng.u01() * (n_avail - i) as f64).floor() as usize;
            idx.swap(i, j.min(n_avail - 1));
        }
        out.copy_from_slice(&idx[..n_out]);
    } else {
        for (i, v) in out[..n_avail].iter_mut().enumerate() {
            *v = i as u32;
        }
        for v in &mut out[n_avail..] {
            *v = ((rng.u01() * n_avail as f64).floor() as usize).min(n_avail - 1) as u32;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix_matches_published_vector() {
        // SplitMix64 from state 0: first output 0xE220A8397B1DCDAF (Vigna's reference code).
        assert_eq!(mix64(0), 0xE220_A839_7B1D_CDAF);
    }

    #[test]
    fn resample_without_and_with_replacement() {
        let mut scratch = vec![0u32; 10];
        let mut out = [0u32; 4];
        assert!(resample_indices(3, 10, &mut out, &mut scratch));
        let mut sorted = out;
        sorted.sort_unstable();
        assert!(sorted.windows(2).all(|w| w[0] < w[1]) && sorted[3] < 10);
        let mut out = [0u32; 7];
        assert!(resample_indices(3, 3, &mut out, &mut scratch));
        assert_eq!(&out[..3], &[0, 1, 2]);
        assert!(out.iter().all(|&v| v < 3));
        assert!(!resample_indices(3, 0, &mut out, &mut scratch));
    }
}
