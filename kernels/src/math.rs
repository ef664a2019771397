//! Portable, vectorisable f32 transcendentals with a fixed operation order, so that every kernel
//! variant (and every platform) computes the same bits. No libm calls.

/// `exp(x)` in f32: range reduction `x = n·ln2 + r` (Cody–Waite, two-part ln2), degree-6
/// polynomial for `exp(r)`, scaling by `2ⁿ` through the exponent bits. Max error ≈ 2 ulp on
/// [−87, 88]; saturates to 0 below −87.3 and to +inf above 88.7; NaN stays NaN.
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    let xc = x.clamp(-87.3, 88.7);
    let n = (xc * LOG2E + 0.5).floor();
    let r = (xc - n * LN2_HI) - n * LN2_LO;
    // exp(r) on |r| ≤ ln2/2: Taylor/minimax coefficients
    let p = 1.0 / 720.0;
    let p = p * r + 1.0 / 120.0;
    let p = p * r + 1.0 / 24.0;
    let p = p * r + 1.0 / 6.0;
    let p = p * r + 0.5;
    let p = p * r + 1.0;
    let p = p * r + 1.0;
    let scaled = p * f32::from_bits(((n as i32 + 127) << 23) as u32);
    // selects, not branches, so loops over `exp` vectorise
    let r = if x > 88.7 { f32::INFINITY } else { scaled };
    let r = if x < -87.3 { 0.0 } else { r };
    if x.is_nan() {
        x
    } else {
        r
    }
}

/// `erf(x)` in f32: Maclaurin series (12 terms, Horner in x²) for |x| < 1, Abramowitz–Stegun
/// 7.1.26 beyond; |error| ≤ 3e-7 absolute.
#[inline(always)]
pub fn erf(x: f32) -> f32 {
    let a = x.abs();
    let x2 = x * x;
    let s = -1.2290555e-09_f32;
    let s = s * x2 + 1.4807193e-08;
    let s = s * x2 - 1.6365844e-07;
    let s = s * x2 + 1.6462114e-06;
    let s = s * x2 - 1.492565e-05;
    let s = s * x2 + 1.20553326e-04;
    let s = s * x2 - 8.548327e-04;
    let s = s * x2 + 0.005223978;
    let s = s * x2 - 0.026866172;
    let s = s * x2 + 0.11283792;
    let s = s * x2 - 0.37612638;
    let s = s * x2 + std::f32::consts::FRAC_2_SQRT_PI;
    let series = x * s;
    let t = 1.0 / (1.0 + 0.327_591_1 * a);
    let y = 1.061_405_4;
    let y = y * t - 1.453_152;
    let y = y * t + 1.421_413_8;
    let y = y * t - 0.284_496_74;
    let y = y * t + 0.254_829_6;
    let r = 1.0 - y * t * exp(-a * a);
    let tail = if x < 0.0 { -r } else { r };
    if a < 1.0 {
        series
    } else {
        tail
    }
}

/// SiLU `x·σ(x) = x / (1 + exp(−x))`.
#[inline(always)]
pub fn silu(x: f32) -> f32 {
    x / (1.0 + exp(-x))
}

/// GELU with the error function: `0.5·x·(1 + erf(x/√2))`.
#[inline(always)]
pub fn gelu(x: f32) -> f32 {
    0.5 * x * (1.0 + erf(x * std::f32::consts::FRAC_1_SQRT_2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_is_accurate() {
        let mut worst = 0f64;
        let mut x = -87.0f32;
        while x < 88.0 {
            let e = exp(x) as f64;
            let want = (x as f64).exp();
            worst = worst.max(((e - want) / want).abs());
            x += 0.0137;
        }
        assert!(worst < 3e-7, "worst relative error {worst}");
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-200.0), 0.0);
        assert_eq!(exp(200.0), f32::INFINITY);
        assert!(exp(f32::NAN).is_nan());
    }

    #[test]
    fn erf_gelu_silu_are_accurate() {
        for i in -600..600 {
            let x = i as f32 * 0.01;
            let want = libm_erf(x as f64);
            assert!((erf(x) as f64 - want).abs() < 3e-7, "erf({x}): {} vs {want}", erf(x));
            let g = 0.5 * x as f64 * (1.0 + libm_erf(x as f64 / 2f64.sqrt()));
            assert!((gelu(x) as f64 - g).abs() < 1e-6 * (1.0 + x.abs() as f64));
            let s = x as f64 / (1.0 + (-x as f64).exp());
            assert!((silu(x) as f64 - s).abs() < 1e-6 * (1.0 + x.abs() as f64));
        }
    }

    /// erf in f64 by its Maclaurin/continued-fraction forms (test-only reference).
    fn libm_erf(x: f64) -> f64 {
        let a = x.abs();
        let r = if a < 3.0 {
            // series: 2/√π Σ (−1)ⁿ x^(2n+1) / (n! (2n+1))
            let (mut term, mut sum, mut n) = (a, a, 0.0);
            loop {
                n += 1.0;
                term *= -a * a / n;
                let add = term / (2.0 * n + 1.0);
                sum += add;
                if add.abs() < 1e-17 {
                    break;
                }
            }
            sum * 2.0 / std::f64::consts::PI.sqrt()
        } else {
            // continued fraction for erfc
            let mut f = 0.0;
            for k in (1..60).rev() {
                f = k as f64 / 2.0 / (a + f);
            }
            1.0 - (-a * a).exp() / std::f64::consts::PI.sqrt() / (a + f)
        };
        if x < 0.0 {
            -r
        } else {
            r
        }
    }
}
