"""Deterministic weight synthesiser (counter-based), identical in Python and Rust.

Definition (also in docs/FORMATS.md, "The weight synthesiser"):

    name_hash = FNV-1a 64 of the tensor name's UTF-8 bytes
    h_i       = mix64(mix64(seed ^ name_hash) ^ i)       i = row-major flat index
    v_i       = 2 * ((h_i >> 11) * 2**-53) - 1           f64 in [-1, 1)

    weight, bias (Linear/Conv)  : f32(v_i * (1 / sqrt(fan_in)))   (PyTorch's default bound)
    norm weight (GN/LN/BN gamma): f32(1 + 0.1 * v_i)
    norm bias   (GN/LN/BN beta) : f32(0.1 * v_i)
    BatchNorm running_mean/var  : 0 / 1 (neutral statistics)
    normalizer.offset           : 0
    normalizer.scale            : 0.3 (48 pose dims), 0.5 (10 shape dims), 0.05 m (3 translation dims)

``mix64`` is the SplitMix64 step of ``partdex_ref.rng``. The arithmetic is exact in f64 up to the
final rounding to f32, so both implementations produce the same bits.
"""

from __future__ import annotations

import math

import numpy as np

from .config import tensor_specs
from .rng import GOLDEN, mix64

FNV_OFFSET = 0xCBF29CE484222325
FNV_PRIME = 0x100000001B3


def fnv1a64(s: str) -> int:
    h = FNV_OFFSET
    for byte in s.encode("utf-8"):
        h ^= byte
        h = (h * FNV_PRIME) & ((1 << 64) - 1)
    return h


def _mix64_np(z: np.ndarray) -> np.ndarray:
    z = z + np.uint64(GOLDEN)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def uniform_pm1(seed: int, name: str, n: int) -> np.ndarray:
    """The f64 values v_i in [-1, 1) of tensor ``name`` (n elements)."""
    key = np.uint64(mix64((seed ^ fnv1a64(name)) & ((1 << 64) - 1)))
    idx = np.arange(n, dtype=np.uint64)
    with np.errstate(over="ignore"):
        h = _mix64_np(key ^ idx)
    return (h >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0) * 2.0 - 1.0


def normalizer_scale(d_x: int) -> np.ndarray:
    s = np.empty(d_x, dtype=np.float32)
    s[:48] = 0.3
    s[48:58] = 0.5
    s[58:] = 0.05
    return s


def synth_tensor(seed: int, spec) -> np.ndarray:
    n = math.prod(spec.shape)
    if spec.kind in ("weight", "bias"):
        v = uniform_pm1(seed, spec.name, n) * (1.0 / math.sqrt(spec.fan_in))
    elif spec.kind == "norm_weight":
        v = 1.0 + 0.1 * uniform_pm1(seed, spec.name, n)
    elif spec.kind == "norm_bias":
        v = 0.1 * uniform_pm1(seed, spec.name, n)
    elif spec.kind in ("bn_mean", "offset"):
        v = np.zeros(n)
    elif spec.kind == "bn_var":
        v = np.ones(n)
    elif spec.kind == "scale":
        return normalizer_scale(n)
    else:
        raise ValueError(f"unknown tensor kind {spec.kind!r} for {spec.name}")
    return v.astype(np.float32).reshape(spec.shape)


def synthesize(cfg: dict, seed: int) -> dict:
    """Every tensor of ``cfg`` as f32 numpy arrays, keyed by name (module order)."""
    return {s.name: synth_tensor(seed, s) for s in tensor_specs(cfg)}
