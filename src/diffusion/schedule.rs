//! The DDPM schedule (docs/MODEL.md, "Diffusion"): its parameters' check, the coefficients in
//! f64 rounded to f32, and the ancestral update. Below the samplers, which read it.

use crate::config::ScheduleConfig;

/// Smallest ᾱ_{T−1} a schedule may reach: x̂₀'s coefficient √(1/ᾱ) stays ≤ 10⁶, so the f32
/// update keeps meaningful digits (docs/FORMATS.md, "Config bounds").
pub const MIN_ALPHA_BAR: f64 = 1e-12;

/// Check a schedule's parameters (docs/MODEL.md, "Diffusion"): kind `linear`, 2 ≤ T ≤
/// [`crate::config::bounds::MAX_STEPS`], finite betas with 0 < β_start ≤ β_end < 1 (the linear
/// schedule is non-decreasing), and ᾱ_t = ∏(1 − β_i) strictly decreasing in
/// [[`MIN_ALPHA_BAR`], 1). The message names the offending value.
pub fn validate_schedule(s: &ScheduleConfig) -> Result<(), String> {
    let max_t = crate::config::bounds::MAX_STEPS;
    if s.kind != "linear" {
        return Err(format!("kind {:?} is not supported (only \"linear\")", s.kind));
    }
    if !(2..=max_t).contains(&s.t) {
        return Err(format!("T = {} is outside 2..={max_t}", s.t));
    }
    let ok = |b: f64| b.is_finite() && b > 0.0 && b < 1.0;
    if !ok(s.beta_start) || !ok(s.beta_end) || s.beta_start > s.beta_end {
        return Err(format!(
            "betas {}..{} must be finite and satisfy 0 < start <= end < 1",
            s.beta_start, s.beta_end
        ));
    }
    let mut abar = 1.0f64;
    for i in 0..s.t {
        let b = s.beta_start + (s.beta_end - s.beta_start) * i as f64 / (s.t - 1) as f64;
        let next = abar * (1.0 - b);
        if !(b > 0.0 && b < 1.0 && next < abar && next >= MIN_ALPHA_BAR) {
            return Err(format!(
                "alpha_bar of step {i} is {next:e}: must decrease strictly and stay >= {MIN_ALPHA_BAR:e} \
                 (too many steps or too large betas)"
            ));
        }
        abar = next;
    }
    Ok(())
}

/// Per-step coefficients (f32, index t = 0..T−1).
#[derive(Debug, Clone)]
pub struct Schedule {
    /// Number of steps T.
    pub t: usize,
    /// √(1/ᾱ_t).
    pub sqrt_recip: Vec<f32>,
    /// √(1/ᾱ_t − 1).
    pub sqrt_recipm1: Vec<f32>,
    /// Posterior mean coefficient of x̂₀.
    pub coef1: Vec<f32>,
    /// Posterior mean coefficient of x_t.
    pub coef2: Vec<f32>,
    /// Posterior standard deviation σ_t.
    pub sigma: Vec<f32>,
    /// ᾱ_t in f64 (for reports and tests).
    pub alphas_cumprod: Vec<f64>,
}

impl Schedule {
    /// Compute and validate the coefficients: finite, ᾱ strictly decreasing in (0, 1),
    /// coefficients in [0, ∞) with c1 + c2·… sane, σ ≥ 0.
    pub fn new(c: &ScheduleConfig) -> Result<Self, String> {
        validate_schedule(c)?;
        let n = c.t;
        let betas: Vec<f64> = (0..n)
            .map(|i| c.beta_start + (c.beta_end - c.beta_start) * i as f64 / (n - 1) as f64)
            .collect();
        let mut abar = Vec::with_capacity(n);
        let mut acc = 1.0f64;
        for b in &betas {
            acc *= 1.0 - b;
            abar.push(acc);
        }
        let mut s = Self {
            t: n,
            sqrt_recip: Vec::with_capacity(n),
            sqrt_recipm1: Vec::with_capacity(n),
            coef1: Vec::with_capacity(n),
            coef2: Vec::with_capacity(n),
            sigma: Vec::with_capacity(n),
            alphas_cumprod: abar.clone(),
        };
        for i in 0..n {
            let (b, a, ab) = (betas[i], 1.0 - betas[i], abar[i]);
            let prev = if i == 0 { 1.0 } else { abar[i - 1] };
            let post_var = b * (1.0 - prev) / (1.0 - ab);
            let vals = [
                (1.0 / ab).sqrt(),
                (1.0 / ab - 1.0).sqrt(),
                b * prev.sqrt() / (1.0 - ab),
                (1.0 - prev) * a.sqrt() / (1.0 - ab),
                (0.5 * post_var.max(1e-20).ln()).exp(),
            ];
            if vals.iter().any(|v| !v.is_finite() || *v < 0.0)
                || !(ab > 0.0 && ab < 1.0)
                || (i > 0 && ab >= abar[i - 1])
            {
                return Err(format!("coefficients of step {i} are out of range"));
            }
            s.sqrt_recip.push(vals[0] as f32);
            s.sqrt_recipm1.push(vals[1] as f32);
            s.coef1.push(vals[2] as f32);
            s.coef2.push(vals[3] as f32);
            s.sigma.push(vals[4] as f32);
        }
        Ok(s)
    }

    /// One ancestral update of `x` in place at step `t` with ε̂ `eps` and noise `z` (ignored at t = 0).
    pub fn step(&self, t: usize, x: &mut [f32], eps: &[f32], z: &[f32]) {
        let (a, b, c1, c2, s) =
            (self.sqrt_recip[t], self.sqrt_recipm1[t], self.coef1[t], self.coef2[t], self.sigma[t]);
        for i in 0..x.len() {
            let x0 = a * x[i] - b * eps[i];
            let mu = c1 * x0 + c2 * x[i];
            x[i] = if t > 0 { mu + s * z[i] } else { mu };
        }
    }
}
