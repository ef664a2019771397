"""DDPM schedule, samplers and training loss (docs/MODEL.md, "Diffusion" and "Samplers").

Coefficients are computed in f64 and rounded to f32; the sampler update runs in f32 in the order
written there. β_i = beta_start + (beta_end − beta_start)·i/(T−1) in f64 (i = 0..T−1).
"""

from __future__ import annotations

import math

import numpy as np
import torch


class Schedule:
    """All per-step coefficients, f64 (``*_64``) and rounded to f32 torch tensors."""

    def __init__(self, T: int = 100, beta_start: float = 1e-4, beta_end: float = 1e-2,
                 kind: str = "linear"):
        if kind != "linear":
            raise ValueError(f"unsupported schedule kind {kind!r}")
        self.T = T
        betas = np.array([beta_start + (beta_end - beta_start) * i / (T - 1) for i in range(T)],
                         dtype=np.float64)
        alphas = 1.0 - betas
        abar = np.empty(T, dtype=np.float64)
        acc = 1.0
        for i in range(T):
            acc *= alphas[i]
            abar[i] = acc
        abar_prev = np.concatenate([[1.0], abar[:-1]])
        post_var = betas * (1.0 - abar_prev) / (1.0 - abar)
        self.betas_64, self.alphas_cumprod_64 = betas, abar
        self.sqrt_recip_64 = np.sqrt(1.0 / abar)
        self.sqrt_recipm1_64 = np.sqrt(1.0 / abar - 1.0)
        self.coef1_64 = betas * np.sqrt(abar_prev) / (1.0 - abar)
        self.coef2_64 = (1.0 - abar_prev) * np.sqrt(alphas) / (1.0 - abar)
        self.sigma_64 = np.exp(0.5 * np.log(np.maximum(post_var, 1e-20)))
        self.sqrt_abar_64 = np.sqrt(abar)
        self.sqrt_1m_abar_64 = np.sqrt(1.0 - abar)
        f = lambda a: torch.from_numpy(a.astype(np.float32))  # noqa: E731
        self.sqrt_recip, self.sqrt_recipm1 = f(self.sqrt_recip_64), f(self.sqrt_recipm1_64)
        self.coef1, self.coef2, self.sigma = f(self.coef1_64), f(self.coef2_64), f(self.sigma_64)
        self.sqrt_abar, self.sqrt_1m_abar = f(self.sqrt_abar_64), f(self.sqrt_1m_abar_64)

    @classmethod
    def from_dict(cls, d: dict) -> "Schedule":
        return cls(d["T"], d["beta_start"], d["beta_end"], d["kind"])

    def step(self, x, eps, t: int, z):
        """One ancestral update at step t (f32): returns x_{t-1}."""
        x0 = self.sqrt_recip[t] * x - self.sqrt_recipm1[t] * eps
        mu = self.coef1[t] * x0 + self.coef2[t] * x
        return mu + self.sigma[t] * z if t > 0 else mu


SAMPLERS = ("ddpm", "ddim")


def timestep(i: int, s: int, T: int) -> int:
    """τ_i = round(i·(T−1)/(S−1)), half up, in integers; S = 1 gives T − 1 (docs/MODEL.md, "Samplers")."""
    if s <= 1:
        return T - 1
    num, den = i * (T - 1), s - 1
    return (2 * num + den) // (2 * den)


def plan(schedule: Schedule, steps: int = 0, sampler: str = "ddpm", eta: float = 0.0) -> list:
    """The sampler's steps, highest timestep first (docs/MODEL.md, "Samplers").

    Each step is a dict: ``t`` (the original timestep the denoiser sees), ``kind``, f32 0-d
    tensors ``a`` = √(1/ᾱ_t), ``b`` = √(1/ᾱ_t − 1), ``c1``, ``c2`` (DDPM: coefficient of x_t;
    DDIM: of ε̂), ``sigma``, and ``draws`` (every step but the last takes one z vector). steps 0
    means T. A DDPM step to the adjacent timestep uses the schedule's own coefficients, so
    ``plan(schedule)`` is the paper's sampler exactly.
    """
    T = schedule.T
    S = T if steps == 0 else steps
    if not 1 <= S <= T:
        raise ValueError(f"sampler steps {steps} outside 1..={T}")
    if sampler not in SAMPLERS:
        raise ValueError(f"unknown sampler {sampler!r}")
    eta32 = float(np.float32(eta))
    if (sampler == "ddpm" and eta32 != 0.0) or not (0.0 <= eta32 <= 1.0):
        raise ValueError(f"sampler eta {eta} is invalid (ddim: 0..=1, ddpm: 0)")
    abar = schedule.alphas_cumprod_64
    f = lambda v: torch.tensor(np.float32(v))  # noqa: E731
    out = []
    for i in range(S - 1, -1, -1):
        t = timestep(i, S, T)
        prev = timestep(i - 1, S, T) if i > 0 else None
        ab_t, ab_s = abar[t], (abar[prev] if prev is not None else 1.0)
        draws = prev is not None
        adjacent = (prev == t - 1) if prev is not None else (t == 0)
        st = dict(t=t, kind=sampler, a=schedule.sqrt_recip[t], b=schedule.sqrt_recipm1[t], draws=draws)
        if sampler == "ddpm" and adjacent:
            st.update(c1=schedule.coef1[t], c2=schedule.coef2[t],
                      sigma=schedule.sigma[t] if draws else f(0.0))
        elif sampler == "ddpm":
            alpha = ab_t / ab_s
            beta = 1.0 - alpha
            var = beta * (1.0 - ab_s) / (1.0 - ab_t)
            st.update(c1=f(beta * math.sqrt(ab_s) / (1.0 - ab_t)),
                      c2=f((1.0 - ab_s) * math.sqrt(alpha) / (1.0 - ab_t)),
                      sigma=f(math.sqrt(max(var, 0.0)) if draws else 0.0))
        else:
            sigma = (eta32 * math.sqrt((1.0 - ab_s) / (1.0 - ab_t)) * math.sqrt(max(1.0 - ab_t / ab_s, 0.0))
                     if draws else 0.0)
            st.update(c1=f(math.sqrt(ab_s)), c2=f(math.sqrt(max(1.0 - ab_s - sigma * sigma, 0.0))),
                      sigma=f(sigma))
        out.append(st)
    return out


def apply_step(st: dict, x, eps, z):
    """One planned update (f32, the order of docs/MODEL.md, "Samplers"): returns the next x."""
    x0 = st["a"] * x - st["b"] * eps
    mean = st["c1"] * x0 + (st["c2"] * x if st["kind"] == "ddpm" else st["c2"] * eps)
    return mean + st["sigma"] * z if st["draws"] else mean


@torch.no_grad()
def sample(eps_model, schedule: Schedule, context, mask, noise: torch.Tensor, trace: dict = None,
           steps: int = 0, sampler: str = "ddpm", eta: float = 0.0):
    """Run a sampler for a batch (the paper's ancestral DDPM by default).

    noise [B, ≥S, d_x]: row 0 is x_T, row s is the z of the s-th step (docs/DETERMINISM.md stream
    layout; the first S rows of the candidate's stream). context [B, M, C], mask [B, M]. Returns
    the normalised x_0 [B, d_x]. ``trace`` (optional dict) receives ``eps_first`` and ``x_first``
    (ε̂ and x after the first step, t = T−1).
    """
    x = noise[:, 0].clone()
    for s, st in enumerate(plan(schedule, steps, sampler, eta)):
        tt = torch.full((x.shape[0],), st["t"], dtype=torch.long)
        eps = eps_model(x, tt, context, mask)
        z = noise[:, s + 1] if st["draws"] else None
        x = apply_step(st, x, eps, z)
        if trace is not None and s == 0:
            trace["eps_first"], trace["x_first"] = eps.clone(), x.clone()
    return x


def antithetic_t(batch: int, T: int, generator=None) -> torch.Tensor:
    """Training steps: half drawn uniformly, the other half mirrored (T−1−t)."""
    t = torch.randint(0, T, (batch // 2 + 1,), generator=generator)
    return torch.cat([t, T - 1 - t])[:batch]


def training_loss(eps_model, schedule: Schedule, g_norm, context, mask, generator=None,
                  context_group: int = 1):
    """L1 between ε̂ and ε for a batch of normalised ground-truth grasps g_norm [B, d_x].

    ``context_group`` g: context and mask hold one row per g consecutive grasps
    (``EpsModel.forward``); 1, the default, one row per grasp."""
    b = g_norm.shape[0]
    t = antithetic_t(b, schedule.T, generator)
    eps = torch.randn(g_norm.shape, generator=generator)
    x_t = schedule.sqrt_abar[t][:, None] * g_norm + schedule.sqrt_1m_abar[t][:, None] * eps
    return (eps_model(x_t, t, context, mask, context_group=context_group) - eps).abs().mean()

