//! Few-step sampling over a sub-sequence of the schedule's timesteps (docs/MODEL.md,
//! "Samplers"): strided ancestral DDPM and DDIM with the same ε-model, no retraining.
//!
//! A request asks for `steps` S ≤ T and a [`SamplerKind`]. The timesteps visited are
//! `τ_i = round(i·(T−1)/(S−1))`, i = S−1 … 0 (S = 1: only T−1), so the first is always T−1 and
//! the last 0; the denoiser sees the original `τ_i` (its time-embedding row). Each step goes
//! from `t = τ_i` to `s = τ_{i−1}` (after the last, ᾱ_s = 1) and is, in f32,
//! `x̂₀ = a·x − b·ε̂` with `a = √(1/ᾱ_t)`, `b = √(1/ᾱ_t − 1)`, then
//! - DDPM: `x ← c1·x̂₀ + c2·x (+ σ·z)`, the posterior of the two-step jump (β' = 1 − ᾱ_t/ᾱ_s):
//!   `c1 = β'·√ᾱ_s/(1−ᾱ_t)`, `c2 = (1−ᾱ_s)·√(1−β')/(1−ᾱ_t)`, `σ = √(β'·(1−ᾱ_s)/(1−ᾱ_t))`.
//!   For a step to the adjacent timestep (s = t − 1, or t = 0 as the last step) the schedule's
//!   own coefficients are used, so S = T is the paper's sampler bit for bit.
//! - DDIM: `x ← c1·x̂₀ + c3·ε̂ (+ σ·z)` with `c1 = √ᾱ_s`, `σ = η·√((1−ᾱ_s)/(1−ᾱ_t))·√(1−ᾱ_t/ᾱ_s)`,
//!   `c3 = √max(0, 1 − ᾱ_s − σ²)`; η = 0 is deterministic given x_T.
//!
//! Noise: one z vector per step except the last, from the candidate's stream, whatever the
//! sampler and η (η = 0 draws and ignores it), so the stream layout is one rule
//! (docs/DETERMINISM.md). Coefficients are computed in f64 and rounded to f32.

use super::schedule::Schedule;

/// The update rule of a sampler step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SamplerKind {
    /// Ancestral DDPM (the paper's sampler at S = T; strided below).
    #[default]
    Ddpm,
    /// DDIM with stochasticity η ([`SamplerOptions::eta`]).
    Ddim,
}

impl SamplerKind {
    /// The name used by the CLI, JSON and logs: `ddpm` or `ddim`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Ddpm => "ddpm",
            Self::Ddim => "ddim",
        }
    }

    /// Parse [`Self::name`].
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "ddpm" => Some(Self::Ddpm),
            "ddim" => Some(Self::Ddim),
            _ => None,
        }
    }
}

/// Largest DDIM η a request may ask for (η = 1 has the DDPM posterior's variance).
pub const MAX_ETA: f32 = 1.0;

/// The sampler of one request.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SamplerOptions {
    /// Update rule.
    pub kind: SamplerKind,
    /// Denoiser evaluations S, 1..=T; 0 means T (the model's schedule length, the paper's
    /// sampler with [`SamplerKind::Ddpm`]).
    pub steps: usize,
    /// DDIM stochasticity η in [0, `MAX_ETA`]; must be 0 for DDPM.
    pub eta: f32,
}

impl SamplerOptions {
    /// The paper's sampler: ancestral DDPM over every timestep.
    pub const PAPER: Self = Self { kind: SamplerKind::Ddpm, steps: 0, eta: 0.0 };
}

impl Default for SamplerOptions {
    fn default() -> Self {
        Self::PAPER
    }
}

/// Why [`StepPlan::build`] refused a sampler.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// `steps` exceeds the schedule's T.
    #[error("sampler steps {steps} exceed the model's {max} diffusion steps")]
    Steps {
        /// Steps asked for.
        steps: usize,
        /// The schedule's T.
        max: usize,
    },
    /// η is not finite, negative, above [`MAX_ETA`], or non-zero for DDPM.
    #[error("sampler eta {eta} is invalid (ddim: 0..=1, ddpm: 0)")]
    Eta {
        /// η asked for.
        eta: f32,
    },
}

/// One sampler step: the timestep the denoiser sees and the f32 coefficients of the update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanStep {
    /// Original timestep t (indexes the time embedding).
    pub t: usize,
    /// Update rule.
    pub kind: SamplerKind,
    /// √(1/ᾱ_t).
    pub a: f32,
    /// √(1/ᾱ_t − 1).
    pub b: f32,
    /// Coefficient of x̂₀.
    pub c1: f32,
    /// DDPM: coefficient of x_t; DDIM: coefficient of ε̂.
    pub c2: f32,
    /// Standard deviation of the added noise (0 on the last step).
    pub sigma: f32,
    /// Whether this step draws a z vector (every step but the last).
    pub draws: bool,
}

impl PlanStep {
    /// Apply the step to one candidate's `x` in place with ε̂ `eps` and noise `z` (read only
    /// when [`Self::draws`]); all three of length d_x.
    pub fn apply(&self, x: &mut [f32], eps: &[f32], z: &[f32]) {
        let (a, b, c1, c2, s) = (self.a, self.b, self.c1, self.c2, self.sigma);
        match (self.kind, self.draws) {
            // the order of the paper's sampler (`Schedule::step`), kept for bit-exactness
            (SamplerKind::Ddpm, true) => {
                for i in 0..x.len() {
                    let mu = c1 * (a * x[i] - b * eps[i]) + c2 * x[i];
                    x[i] = mu + s * z[i];
                }
            }
            (SamplerKind::Ddpm, false) => {
                for i in 0..x.len() {
                    x[i] = c1 * (a * x[i] - b * eps[i]) + c2 * x[i];
                }
            }
            (SamplerKind::Ddim, true) => {
                for i in 0..x.len() {
                    let mean = c1 * (a * x[i] - b * eps[i]) + c2 * eps[i];
                    x[i] = mean + s * z[i];
                }
            }
            (SamplerKind::Ddim, false) => {
                for i in 0..x.len() {
                    x[i] = c1 * (a * x[i] - b * eps[i]) + c2 * eps[i];
                }
            }
        }
    }
}

/// The steps of one request's sampler, highest timestep first. Built per request into
/// memory allocated once (capacity T).
#[derive(Debug, Clone)]
pub struct StepPlan {
    steps: Vec<PlanStep>,
}

impl StepPlan {
    /// An empty plan with room for `t` steps (the schedule's T).
    pub fn with_capacity(t: usize) -> Self {
        Self { steps: Vec::with_capacity(t) }
    }

    /// The steps, in the order they run.
    pub fn steps(&self) -> &[PlanStep] {
        &self.steps
    }

    /// Fill the plan for `opts` over `sched` (module docs). No allocation when the capacity is
    /// the schedule's T.
    pub fn build(&mut self, sched: &Schedule, opts: &SamplerOptions) -> Result<(), PlanError> {
        let big_t = sched.t;
        let s = if opts.steps == 0 { big_t } else { opts.steps };
        if s > big_t {
            return Err(PlanError::Steps { steps: opts.steps, max: big_t });
        }
        let eta_ok = match opts.kind {
            SamplerKind::Ddpm => opts.eta == 0.0,
            SamplerKind::Ddim => opts.eta.is_finite() && (0.0..=MAX_ETA).contains(&opts.eta),
        };
        if !eta_ok {
            return Err(PlanError::Eta { eta: opts.eta });
        }
        self.steps.clear();
        for i in (0..s).rev() {
            let t = timestep(i, s, big_t);
            let prev = if i == 0 { None } else { Some(timestep(i - 1, s, big_t)) };
            self.steps.push(step(sched, opts, t, prev));
        }
        Ok(())
    }
}

/// τ_i = round(i·(T−1)/(S−1)) (half up), integer arithmetic; S = 1 gives T − 1.
pub fn timestep(i: usize, s: usize, big_t: usize) -> usize {
    if s <= 1 {
        return big_t - 1;
    }
    let (num, den) = (i * (big_t - 1), s - 1);
    (2 * num + den) / (2 * den)
}

/// The coefficients of the step from `t` to `prev` (None: to x₀).
fn step(sched: &Schedule, opts: &SamplerOptions, t: usize, prev: Option<usize>) -> PlanStep {
    let ab_t = sched.alphas_cumprod[t];
    let ab_s = prev.map_or(1.0, |p| sched.alphas_cumprod[p]);
    let draws = prev.is_some();
    let adjacent = match prev {
        Some(p) => p + 1 == t,
        None => t == 0,
    };
    let (a, b) = (sched.sqrt_recip[t], sched.sqrt_recipm1[t]);
    match opts.kind {
        SamplerKind::Ddpm if adjacent => PlanStep {
            t,
            kind: SamplerKind::Ddpm,
            a,
            b,
            c1: sched.coef1[t],
            c2: sched.coef2[t],
            sigma: if draws { sched.sigma[t] } else { 0.0 },
            draws,
        },
        SamplerKind::Ddpm => {
            let alpha = ab_t / ab_s;
            let beta = 1.0 - alpha;
            let c1 = beta * ab_s.sqrt() / (1.0 - ab_t);
            let c2 = (1.0 - ab_s) * alpha.sqrt() / (1.0 - ab_t);
            let var = beta * (1.0 - ab_s) / (1.0 - ab_t);
            let sigma = if draws { var.max(0.0).sqrt() } else { 0.0 };
            PlanStep {
                t,
                kind: SamplerKind::Ddpm,
                a,
                b,
                c1: c1 as f32,
                c2: c2 as f32,
                sigma: sigma as f32,
                draws,
            }
        }
        SamplerKind::Ddim => {
            let eta = f64::from(opts.eta);
            let sigma = if draws {
                eta * ((1.0 - ab_s) / (1.0 - ab_t)).sqrt() * (1.0 - ab_t / ab_s).max(0.0).sqrt()
            } else {
                0.0
            };
            let c3 = (1.0 - ab_s - sigma * sigma).max(0.0).sqrt();
            PlanStep {
                t,
                kind: SamplerKind::Ddim,
                a,
                b,
                c1: ab_s.sqrt() as f32,
                c2: c3 as f32,
                sigma: sigma as f32,
                draws,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ScheduleConfig;

    fn sched() -> Schedule {
        Schedule::new(&ScheduleConfig::default()).unwrap()
    }

    #[test]
    fn sub_sequence_spans_the_schedule() {
        for s in 1..=100 {
            let ts: Vec<usize> = (0..s).map(|i| timestep(i, s, 100)).collect();
            assert_eq!(*ts.last().unwrap(), 99, "S = {s}");
            if s > 1 {
                assert_eq!(ts[0], 0, "S = {s}");
            }
            assert!(ts.windows(2).all(|w| w[0] < w[1]), "S = {s}: {ts:?}");
        }
        assert_eq!(
            (0..100).map(|i| timestep(i, 100, 100)).collect::<Vec<_>>(),
            (0..100).collect::<Vec<_>>()
        );
        assert_eq!(
            (0..5).map(|i| timestep(i, 5, 100)).collect::<Vec<_>>(),
            vec![0, 25, 50, 74, 99]
        );
    }

    #[test]
    fn full_ddpm_plan_is_the_schedule() {
        let sc = sched();
        let mut p = StepPlan::with_capacity(sc.t);
        p.build(&sc, &SamplerOptions::PAPER).unwrap();
        assert_eq!(p.steps().len(), 100);
        let (mut x1, mut x2) = (vec![0.3f32, -1.2, 2.0], vec![0.3f32, -1.2, 2.0]);
        let (eps, z) = ([0.1f32, 0.5, -0.7], [1.0f32, -0.2, 0.4]);
        for st in p.steps() {
            sc.step(st.t, &mut x1, &eps, &z);
            st.apply(&mut x2, &eps, &z);
            assert_eq!(x1, x2, "t = {}", st.t);
        }
    }

    #[test]
    fn every_ddpm_step_keeps_the_posterior_mean_adjacent_or_strided() {
        // with x_t = √ᾱ_t·x0 (ε = 0) the posterior mean of x_s is √ᾱ_s·x0: c1 + c2·√ᾱ_t = √ᾱ_s
        // for every step of plans that mix adjacent steps (the schedule's coefficients) and
        // jumps (the strided formula): S = T − 1 has one jump of 2, S = 60 many of 1 and 2
        let sc = sched();
        let mut p = StepPlan::with_capacity(sc.t);
        for s in [99, 60, 2] {
            p.build(&sc, &SamplerOptions { kind: SamplerKind::Ddpm, steps: s, eta: 0.0 }).unwrap();
            let steps = p.steps();
            assert_eq!(steps.len(), s);
            for (k, st) in steps.iter().enumerate() {
                let ab_s = steps.get(k + 1).map_or(1.0, |n| sc.alphas_cumprod[n.t]);
                let ab_t = sc.alphas_cumprod[st.t];
                let mean = f64::from(st.c1) + f64::from(st.c2) * ab_t.sqrt();
                assert!((mean - ab_s.sqrt()).abs() < 2e-6, "S = {s}, t = {}: {mean}", st.t);
                assert_eq!(st.draws, k + 1 < s);
            }
        }
    }

    #[test]
    fn rejects_bad_options() {
        let sc = sched();
        let mut p = StepPlan::with_capacity(sc.t);
        let o = SamplerOptions { steps: 101, ..SamplerOptions::PAPER };
        assert_eq!(p.build(&sc, &o), Err(PlanError::Steps { steps: 101, max: 100 }));
        let o = SamplerOptions { eta: 0.5, ..SamplerOptions::PAPER };
        assert_eq!(p.build(&sc, &o), Err(PlanError::Eta { eta: 0.5 }));
        for eta in [f32::NAN, -0.1, 1.5] {
            let o = SamplerOptions { kind: SamplerKind::Ddim, steps: 10, eta };
            assert!(p.build(&sc, &o).is_err(), "eta {eta}");
        }
    }

    #[test]
    fn ddim_recovers_x0_from_its_own_noise() {
        // x_t = √ᾱ_t·x0 + √(1−ᾱ_t)·ε with the true ε at every step: DDIM (η = 0) is exact.
        let sc = sched();
        let mut p = StepPlan::with_capacity(sc.t);
        let x0 = [0.25f32, -0.5, 1.0];
        let eps = [0.7f32, -1.1, 0.2];
        for s in [1, 5, 10, 50] {
            p.build(&sc, &SamplerOptions { kind: SamplerKind::Ddim, steps: s, eta: 0.0 }).unwrap();
            let t0 = p.steps()[0].t;
            let ab = sc.alphas_cumprod[t0];
            let mut x: Vec<f32> = (0..3)
                .map(|i| {
                    (ab.sqrt() * f64::from(x0[i]) + (1.0 - ab).sqrt() * f64::from(eps[i])) as f32
                })
                .collect();
            for st in p.steps() {
                st.apply(&mut x, &eps, &[0.0; 3]);
            }
            for i in 0..3 {
                assert!((x[i] - x0[i]).abs() < 1e-5, "S = {s}: {x:?}");
            }
        }
    }

    #[test]
    fn strided_ddpm_matches_the_posterior_of_the_jump() {
        // with x_t = √ᾱ_t·x0 (ε = 0), x̂₀ = x0 and the posterior mean of x_s is √ᾱ_s·x0:
        // c1 + c2·√ᾱ_t = √ᾱ_s for the jump 99 → 74 of S = 5
        let sc = sched();
        let mut p = StepPlan::with_capacity(sc.t);
        p.build(&sc, &SamplerOptions { kind: SamplerKind::Ddpm, steps: 5, eta: 0.0 }).unwrap();
        let st = p.steps()[0];
        assert_eq!((st.t, st.draws), (99, true));
        let (ab_t, ab_s) = (sc.alphas_cumprod[99], sc.alphas_cumprod[74]);
        // posterior mean of x_s must equal √ᾱ_s·x0 when x_t = √ᾱ_t·x0 exactly (ε = 0)
        let mean_coeff = f64::from(st.c1) + f64::from(st.c2) * ab_t.sqrt();
        assert!((mean_coeff - ab_s.sqrt()).abs() < 1e-6, "{mean_coeff} vs {}", ab_s.sqrt());
        let last = *p.steps().last().unwrap();
        assert_eq!((last.t, last.draws, last.sigma), (0, false, 0.0));
    }
}
