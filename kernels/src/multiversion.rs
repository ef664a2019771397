//! `multiversion!`: one portable kernel body compiled three times — plain, with AVX2+FMA, and
//! with AVX-512 enabled — and a dispatcher taking the detected [`crate::cpu::Isa`].
//!
//! The bodies are written so that LLVM vectorises them (fixed-width lane loops, no float
//! reassociation) and so that every variant computes the same bits: Rust never contracts a
//! multiply and an add into an FMA on its own, and reductions keep their written order.

/// Define `pub fn name(v: Isa, args..) -> ret` from a body, in three target variants.
#[macro_export]
macro_rules! multiversion {
    ($(#[$m:meta])* $vis:vis fn $name:ident($($arg:ident : $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block) => {
        $(#[$m])*
        #[allow(clippy::too_many_arguments)]
        $vis fn $name(isa: $crate::cpu::Isa, $($arg: $ty),*) $(-> $ret)? {
            #[inline(always)]
            #[allow(clippy::too_many_arguments)]
            fn body($($arg: $ty),*) $(-> $ret)? $body
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx512f,avx512bw,avx2,fma,f16c")]
            #[allow(clippy::too_many_arguments)]
            unsafe fn v512($($arg: $ty),*) $(-> $ret)? { body($($arg),*) }
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2,fma,f16c")]
            #[allow(clippy::too_many_arguments)]
            unsafe fn v256($($arg: $ty),*) $(-> $ret)? { body($($arg),*) }
            match isa {
                // SAFETY: `isa` comes from `cpu::detect`/`cpu::supported`, so this CPU has
                // the features the instruction set enables.
                #[cfg(target_arch = "x86_64")]
                $crate::cpu::Isa::Avx512 => unsafe { v512($($arg),*) },
                // SAFETY: as above.
                #[cfg(target_arch = "x86_64")]
                $crate::cpu::Isa::Avx2Fma => unsafe { v256($($arg),*) },
                _ => body($($arg),*),
            }
        }
    };
}
