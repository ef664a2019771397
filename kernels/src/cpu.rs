//! Runtime CPU feature detection and the kernel instruction set (ISA) it selects.

use std::fmt;
use std::sync::OnceLock;

/// The family of kernel implementations selected for this CPU.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Isa {
    /// Portable Rust, no SIMD assumptions (always available; the reference).
    Scalar,
    /// x86-64 with AVX2 and FMA (and F16C).
    Avx2Fma,
    /// x86-64 with AVX-512F (plus AVX2/FMA/F16C).
    Avx512,
}

impl Isa {
    /// Short stable name, as printed in logs and benchmark reports.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Scalar => "scalar",
            Isa::Avx2Fma => "avx2+fma",
            Isa::Avx512 => "avx512",
        }
    }
}

impl fmt::Display for Isa {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The best variant this CPU supports. Detected once; later calls return the cached value.
///
/// Setting the environment variable `PARTDEX_KERNELS=scalar` (or `avx2`) before the first call
/// caps the choice, for debugging and for comparing variants in benchmarks.
pub fn detect() -> Isa {
    static CHOICE: OnceLock<Isa> = OnceLock::new();
    *CHOICE.get_or_init(|| {
        let best = best_supported();
        match std::env::var("PARTDEX_KERNELS").ok().as_deref() {
            Some("scalar") => Isa::Scalar,
            Some("avx2") => best.min(Isa::Avx2Fma),
            _ => best,
        }
    })
}

/// Every variant this CPU can run, scalar first (used by tests to check each against scalar).
pub fn supported() -> Vec<Isa> {
    let best = best_supported();
    [Isa::Scalar, Isa::Avx2Fma, Isa::Avx512].into_iter().filter(|v| *v <= best).collect()
}

fn best_supported() -> Isa {
    #[cfg(target_arch = "x86_64")]
    {
        let avx2 = std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma")
            && std::arch::is_x86_feature_detected!("f16c");
        // the AVX-512 variants enable avx512f and avx512bw (`multiversion!`)
        if avx2
            && std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512bw")
        {
            return Isa::Avx512;
        }
        if avx2 {
            return Isa::Avx2Fma;
        }
    }
    Isa::Scalar
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detect_is_stable_and_supported() {
        let v = detect();
        assert_eq!(v, detect());
        assert!(supported().contains(&v));
        assert_eq!(supported()[0], Isa::Scalar);
    }
}
