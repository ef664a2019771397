//! Activations: SiLU (in place) and GEGLU (value ⊙ GELU_erf(gate)).

use crate::math::{gelu, silu};
use crate::multiversion;

multiversion! {
    /// `out[i] = silu(x[i])` for `i < x.len()` (`out` at least as long).
    pub fn silu_into(x: &[f32], out: &mut [f32]) {
        for (o, v) in out.iter_mut().zip(x) {
            *o = silu(*v);
        }
    }
}

multiversion! {
    /// GEGLU: for each of `rows` rows of `h` (`rows × 2f`: value = first `f`, gate = second `f`),
    /// `out[r][j] = value[j] · gelu(gate[j])` (`rows × f`).
    pub fn geglu(h: &[f32], out: &mut [f32], rows: usize, f: usize) {
        for r in 0..rows {
            let hr = &h[r * 2 * f..(r + 1) * 2 * f];
            let (value, gate) = hr.split_at(f);
            for ((o, a), g) in out[r * f..(r + 1) * f].iter_mut().zip(value).zip(gate) {
                *o = *a * gelu(*g);
            }
        }
    }
}

multiversion! {
    /// GEGLU of one row's column range given as separate slices:
    /// `out[j] = value[j] · gelu(gate[j])` for `j < out.len()` (the same arithmetic as
    /// [`geglu`], element by element).
    pub fn geglu_split(value: &[f32], gate: &[f32], out: &mut [f32]) {
        for ((o, a), g) in out.iter_mut().zip(value).zip(gate) {
            *o = *a * gelu(*g);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cpu::{supported, Isa};

    #[test]
    fn variants_agree() {
        let h: Vec<f32> = (0..3 * 2 * 37).map(|i| (i as f32 * 0.37).sin() * 6.0).collect();
        let mut want = vec![0f32; 3 * 37];
        geglu(Isa::Scalar, &h, &mut want, 3, 37);
        let mut s0 = vec![0f32; h.len()];
        silu_into(Isa::Scalar, &h, &mut s0);
        for v in supported() {
            let mut out = vec![0f32; 3 * 37];
            geglu(v, &h, &mut out, 3, 37);
            assert_eq!(out, want, "{v}");
            let mut s = vec![0f32; h.len()];
            silu_into(v, &h, &mut s);
            assert_eq!(s, s0, "{v}");
        }
        // the split form is the same arithmetic, element by element
        for v in supported() {
            let mut out = vec![0f32; 3 * 37];
            for r in 0..3 {
                let row = &h[r * 74..(r + 1) * 74];
                geglu_split(v, &row[..37], &row[37..], &mut out[r * 37..(r + 1) * 37]);
            }
            assert_eq!(out, want, "{v} split");
        }
        // value first, gate second
        assert_eq!(want[0], h[0] * crate::math::gelu(h[37]));
    }
}
