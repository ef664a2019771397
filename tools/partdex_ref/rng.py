"""Deterministic random streams shared bit-for-bit with the Rust runtime (docs/DETERMINISM.md).

The exact definitions are written down in ``docs/DETERMINISM.md``; this module is the executable
form. Everything here is pure Python integers and f64 floats so that it matches the Rust code
(``partdex::rng``) exactly.

* ``splitmix64_next(state) -> (state', output)``: Vigna's SplitMix64.
* ``mix64(z)``: one SplitMix64 step from state ``z`` (the output only); used as a hash.
* ``stream_seed(seed, tag, a, b) = mix64(mix64(mix64(seed ^ tag) ^ a) ^ b)``.
* ``Xoshiro256pp(seed)``: state = four consecutive SplitMix64 outputs from ``seed``.
* ``u01`` = (next >> 11) * 2**-53 in [0, 1).
* ``Normal``: Box–Muller in f64 on pairs: u1 = 1 - u01 (in (0, 1]), u2 = u01,
  r = sqrt(-2 ln u1), z0 = r cos(2 pi u2), z1 = r sin(2 pi u2); z0 first, then z1; rounded to f32.
"""

from __future__ import annotations

import math

import numpy as np

MASK64 = (1 << 64) - 1
GOLDEN = 0x9E3779B97F4A7C15

# Stream tags (docs/DETERMINISM.md): one named stream per kind of random choice.
TAG_NOISE = 0x6E6F697365  # "noise": (seed, part n, sample k) -> the candidate's diffusion noise
TAG_RESAMPLE_OBJECT = 0x6F626A  # "obj": resampling of the whole object to n_points
TAG_RESAMPLE_PART = 0x70617274  # "part": resampling of part n to n_points (a = n)

# Noise draws per candidate: x_T (d_x normals) then z for t = T-1 .. 1 (d_x each).


def mix64(z: int) -> int:
    """SplitMix64 output for state ``z`` (one step: add the golden gamma, then finalise)."""
    z = (z + GOLDEN) & MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK64
    return z ^ (z >> 31)


def stream_seed(seed: int, tag: int, a: int = 0, b: int = 0) -> int:
    """Seed of the named stream ``(tag, a, b)`` under the request seed."""
    return mix64(mix64(mix64((seed ^ tag) & MASK64) ^ (a & MASK64)) ^ (b & MASK64))


def rotl(x: int, k: int) -> int:
    return ((x << k) | (x >> (64 - k))) & MASK64


class Xoshiro256pp:
    """xoshiro256++ seeded with four consecutive SplitMix64 outputs of ``seed``."""

    def __init__(self, seed: int):
        s = seed & MASK64
        st = []
        for _ in range(4):
            st.append(mix64(s))
            s = (s + GOLDEN) & MASK64
        self.s = st

    def next_u64(self) -> int:
        s = self.s
        result = (rotl((s[0] + s[3]) & MASK64, 23) + s[0]) & MASK64
        t = (s[1] << 17) & MASK64
        s[2] ^= s[0]
        s[3] ^= s[1]
        s[1] ^= s[2]
        s[0] ^= s[3]
        s[2] ^= t
        s[3] = rotl(s[3], 45)
        return result

    def u01(self) -> float:
        """Uniform f64 in [0, 1): the top 53 bits of the next output times 2**-53."""
        return (self.next_u64() >> 11) * (1.0 / 9007199254740992.0)


class NormalStream:
    """Standard normal f32 values from a xoshiro256++ stream (Box–Muller in f64, pairs)."""

    def __init__(self, seed: int):
        self.rng = Xoshiro256pp(seed)
        self.spare: float | None = None

    def next(self) -> float:
        if self.spare is not None:
            z, self.spare = self.spare, None
            return z
        u1 = 1.0 - self.rng.u01()
        u2 = self.rng.u01()
        r = math.sqrt(-2.0 * math.log(u1))
        a = 2.0 * math.pi * u2
        self.spare = r * math.sin(a)
        return r * math.cos(a)

    def fill(self, n: int) -> np.ndarray:
        """The next ``n`` normals, each rounded to f32."""
        return np.array([self.next() for _ in range(n)], dtype=np.float64).astype(np.float32)


def candidate_noise(seed: int, part: int, sample: int, steps: int, d_x: int) -> np.ndarray:
    """All noise of candidate (part, sample): ``[steps, d_x]`` f32.

    Row 0 is x_T; row s (1 <= s < steps) is z used at step t = steps - s (t = steps-1 .. 1).
    No draw is made for t = 0 (z = 0 there).
    """
    ns = NormalStream(stream_seed(seed, TAG_NOISE, part, sample))
    return ns.fill(steps * d_x).reshape(steps, d_x)


def resample_indices(stream: int, n_avail: int, n_out: int) -> np.ndarray:
    """Indices (int64) choosing ``n_out`` of ``n_avail`` points (docs/DETERMINISM.md).

    n_avail >= n_out: partial Fisher–Yates on 0..n_avail: for i < n_out, j = i + floor(u*(N-i)),
    swap(i, j); the first n_out entries are the choice.
    n_avail < n_out: all n_avail points in order, then n_out - n_avail draws floor(u*N).
    """
    if n_avail <= 0:
        raise ValueError("cannot resample an empty point set")
    rng = Xoshiro256pp(stream)
    if n_avail >= n_out:
        idx = list(range(n_avail))
        for i in range(n_out):
            j = i + int(math.floor(rng.u01() * (n_avail - i)))
            idx[i], idx[j] = idx[j], idx[i]
        return np.array(idx[:n_out], dtype=np.int64)
    out = list(range(n_avail))
    for _ in range(n_out - n_avail):
        out.append(int(math.floor(rng.u01() * n_avail)))
    return np.array(out, dtype=np.int64)
