//! The deterministic weight synthesiser (docs/FORMATS.md, "The weight synthesiser"), bit-identical to
//! `tools/partdex_ref/synth.py`: paper-size weights never need committing.
//!
//! Element i of tensor `name` under seed `seed`: `h = mix64(mix64(seed ^ fnv1a64(name)) ^ i)`,
//! `v = 2·((h >> 11)·2⁻⁵³) − 1` in f64, then by role: weight/bias `f32(v / √fan_in)`, norm γ
//! `f32(1 + 0.1v)`, norm β `f32(0.1v)`, BatchNorm mean 0 / var 1, normalizer offset 0 and scale
//! 0.3 (pose), 0.5 (shape), 0.05 (translation).

use crate::config::{TensorKind, TensorSpec};
use crate::rng::mix64;

/// FNV-1a 64-bit hash of a string's UTF-8 bytes.
pub fn fnv1a64(s: &str) -> u64 {
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    for b in s.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    h
}

/// `v_i ∈ [-1, 1)` of element `i` of tensor `name`.
#[inline]
pub fn uniform_pm1(key: u64, i: u64) -> f64 {
    let h = mix64(key ^ i);
    (h >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0) * 2.0 - 1.0
}

/// The synthesiser's value of the normaliser scale for grasp dimension `i`.
pub fn normalizer_scale(i: usize) -> f32 {
    match i {
        0..=47 => 0.3,
        48..=57 => 0.5,
        _ => 0.05,
    }
}

/// Fill `out` (len = `spec.numel()`) with the synthesised values of `spec` under `seed`.
///
/// # Panics
/// If `out.len() != spec.numel()` (a programming error).
pub fn synth_tensor(seed: u64, spec: &TensorSpec, out: &mut [f32]) {
    assert_eq!(out.len(), spec.numel(), "synth_tensor: buffer size for {}", spec.name);
    let key = mix64(seed ^ fnv1a64(&spec.name));
    match spec.kind {
        TensorKind::Weight | TensorKind::Bias => {
            let bound = 1.0 / (spec.fan_in as f64).sqrt();
            for (i, v) in out.iter_mut().enumerate() {
                *v = (uniform_pm1(key, i as u64) * bound) as f32;
            }
        }
        TensorKind::NormWeight => {
            for (i, v) in out.iter_mut().enumerate() {
                *v = (1.0 + 0.1 * uniform_pm1(key, i as u64)) as f32;
            }
        }
        TensorKind::NormBias => {
            for (i, v) in out.iter_mut().enumerate() {
                *v = (0.1 * uniform_pm1(key, i as u64)) as f32;
            }
        }
        TensorKind::BnMean | TensorKind::Offset => out.fill(0.0),
        TensorKind::BnVar => out.fill(1.0),
        TensorKind::Scale => {
            for (i, v) in out.iter_mut().enumerate() {
                *v = normalizer_scale(i);
            }
        }
    }
}
