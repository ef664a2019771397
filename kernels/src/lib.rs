//! `partdex-kernels`: the hand-written compute kernels of partdex.
//!
//! One kernel per file. Every kernel has a portable scalar form; SIMD variants (AVX2+FMA,
//! AVX-512) are chosen once at start-up by CPU detection ([`cpu::detect`]) and every variant is
//! tested against the scalar one — bit for bit, since all variants follow the same arithmetic
//! order (see [`gemm`] and [`multiversion`]). The crate never assumes a CPU at build time: do not
//! build with `target-cpu=native`.

#![warn(missing_docs)]
// Kernels index several arrays by the same loop variable; iterator chains would obscure them.
#![allow(clippy::needless_range_loop)]

pub mod multiversion;

pub mod act;
pub mod attention;
pub mod ball_query;
pub mod convert;
pub mod cpu;
pub mod fps;
pub mod gemm;
pub mod group;
pub mod math;
pub mod neighbors;
pub mod norm;
