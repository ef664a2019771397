//! Conversion of stored weights (f16, bf16 bit patterns) to f32.
//!
//! bf16 → f32 is exact (the bf16 bits are the top half of the f32). f16 → f32 is exact too; the
//! scalar path uses `half`, the SIMD path (`half`'s slice API) uses F16C when present.

use half::slice::HalfFloatSliceExt;
use half::{bf16, f16};

/// Convert IEEE half-precision values to f32. `src.len()` must equal `dst.len()`.
///
/// # Panics
/// If the lengths differ (a programming error, never reachable from a request).
pub fn f16_to_f32(src: &[f16], dst: &mut [f32]) {
    assert_eq!(src.len(), dst.len(), "f16_to_f32: length mismatch");
    src.convert_to_f32_slice(dst);
}

/// Scalar reference of [`f16_to_f32`].
pub fn f16_to_f32_scalar(src: &[f16], dst: &mut [f32]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = s.to_f32();
    }
}

/// Convert bfloat16 values to f32 (exact: the 16 bits become the f32's top half).
///
/// # Panics
/// If the lengths differ.
pub fn bf16_to_f32(src: &[bf16], dst: &mut [f32]) {
    assert_eq!(src.len(), dst.len(), "bf16_to_f32: length mismatch");
    for (d, s) in dst.iter_mut().zip(src) {
        *d = f32::from_bits((s.to_bits() as u32) << 16);
    }
}

/// Scalar reference of [`bf16_to_f32`] (through `half`).
pub fn bf16_to_f32_scalar(src: &[bf16], dst: &mut [f32]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = s.to_f32();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn same_bits(a: &[f32], b: &[f32]) -> bool {
        a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
    }

    proptest! {
        #[test]
        fn f16_matches_scalar(bits in proptest::collection::vec(any::<u16>(), 0..300)) {
            let src: Vec<f16> = bits.iter().map(|b| f16::from_bits(*b)).collect();
            let (mut a, mut b) = (vec![0.0; src.len()], vec![0.0; src.len()]);
            f16_to_f32(&src, &mut a);
            f16_to_f32_scalar(&src, &mut b);
            prop_assert!(same_bits(&a, &b));
        }

        #[test]
        fn bf16_matches_scalar(bits in proptest::collection::vec(any::<u16>(), 0..300)) {
            let src: Vec<bf16> = bits.iter().map(|b| bf16::from_bits(*b)).collect();
            let (mut a, mut b) = (vec![0.0; src.len()], vec![0.0; src.len()]);
            bf16_to_f32(&src, &mut a);
            bf16_to_f32_scalar(&src, &mut b);
            prop_assert!(same_bits(&a, &b));
        }
    }
}
