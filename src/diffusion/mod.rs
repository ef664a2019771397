//! DDPM schedule and ancestral sampler (docs/MODEL.md, "Diffusion"); few-step samplers over a
//! sub-sequence of its timesteps in [`sampler`].
//!
//! β_i = β_start + (β_end − β_start)·i/(T−1) in f64; α = 1 − β; ᾱ = ∏α; coefficients computed in
//! f64 and rounded to f32; the update runs in f32 in the order
//! `x̂₀ = √(1/ᾱ_t)·x − √(1/ᾱ_t − 1)·ε̂`, `μ = c1·x̂₀ + c2·x`, `x ← μ + σ_t·z` (z = 0 at t = 0),
//! `σ_t = exp(½·ln max(β̃_t, 1e-20))`. The noise comes from [`crate::rng::NormalStream`], one
//! stream per candidate (x_T first, then one vector per step t = T−1 … 1).

mod schedule;
pub mod sampler;
pub use sampler::{PlanError, PlanStep, SamplerKind, SamplerOptions, StepPlan};
pub use schedule::{validate_schedule, Schedule, MIN_ALPHA_BAR};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ScheduleConfig;

    #[test]
    fn reference_values() {
        let s = Schedule::new(&ScheduleConfig::default()).unwrap();
        assert!((s.alphas_cumprod[99] - 0.60248).abs() < 1e-5);
        assert_eq!(s.coef1[0], 1.0);
        assert_eq!(s.coef2[0], 0.0);
        assert!((s.sigma[0] - 1e-10).abs() < 1e-15);
        let bad = ScheduleConfig { beta_end: 2.0, ..ScheduleConfig::default() };
        assert!(Schedule::new(&bad).is_err());
    }
}
