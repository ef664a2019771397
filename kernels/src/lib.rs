//! `partdex-kernels`: the hand-written compute kernels of partdex.
//!
//! One kernel per file. Every kernel has a portable scalar reference; SIMD variants are chosen
//! once at start-up by CPU detection ([`cpu::detect`]) and tested against the scalar reference.
//! The crate never assumes a CPU at build time: do not build with `target-cpu=native`.

#![warn(missing_docs)]

pub mod convert;
pub mod cpu;
