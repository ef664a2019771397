"""DDPM schedule, ancestral sampler and training loss (docs/MODEL.md, "Diffusion").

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


@torch.no_grad()
def sample(eps_model, schedule: Schedule, context, mask, noise: torch.Tensor, trace: dict = None):
    """Run the ancestral sampler for a batch.

    noise [B, T, d_x]: row 0 is x_T, row s is z at step t = T − s (docs/DETERMINISM.md stream layout).
    context [B, M, C], mask [B, M]. Returns the normalised x_0 [B, d_x]. ``trace`` (optional dict)
    receives ``eps_first`` and ``x_first`` (ε̂ and x after the first step, t = T−1).
    """
    T = schedule.T
    x = noise[:, 0].clone()
    for s, t in enumerate(range(T - 1, -1, -1)):
        tt = torch.full((x.shape[0],), t, dtype=torch.long)
        eps = eps_model(x, tt, context, mask)
        z = noise[:, s + 1] if t > 0 else None
        x = schedule.step(x, eps, t, z)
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

