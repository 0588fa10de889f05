//! Structure-of-arrays blocks of trajectories, and the instruction-set dispatch of the kernels.
//!
//! The batched simulators integrate [`LANES`] trajectories at once. Every state variable is a
//! `[f64; LANES]` and every kernel is written as scalar code inside `for l in 0..LANES`, with no
//! branches, calls or allocation, so that the compiler vectorises the loop across trajectories.
//! A kernel is compiled three times by [`multiversion!`](crate::multiversion): for AVX-512,
//! for AVX2 + FMA and portably, and the best one the CPU supports is picked at run time.
//!
//! The kernels use only IEEE operations (fused multiply-adds included, which are correctly
//! rounded whether done in hardware or in software), so the three versions give the same bits;
//! `PEGINSERT_SIMD=portable|avx2|avx512` forces one, which the tests use to check that.

use std::sync::atomic::{AtomicU8, Ordering};

/// Trajectories integrated together in one block (one AVX-512 or two AVX2 registers of `f64`).
pub const LANES: usize = 8;

/// One value per lane.
pub type Lanes = [f64; LANES];

/// The instruction set a kernel runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// Baseline x86-64 or any other architecture.
    Portable = 1,
    /// AVX2 with FMA (x86-64-v3).
    Avx2 = 2,
    /// AVX-512 F/DQ/VL (x86-64-v4).
    Avx512 = 3,
}

static SELECTED: AtomicU8 = AtomicU8::new(0);

impl Isa {
    /// The best instruction set this CPU supports.
    #[must_use]
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if is_x86_feature_detected!("avx512f")
                && is_x86_feature_detected!("avx512dq")
                && is_x86_feature_detected!("avx512vl")
                && is_x86_feature_detected!("avx2")
                && is_x86_feature_detected!("fma")
            {
                return Self::Avx512;
            }
            if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                return Self::Avx2;
            }
        }
        Self::Portable
    }

    /// The instruction set the kernels use: `PEGINSERT_SIMD` if set and supported, else the
    /// best one detected. Read once, then cached; [`Isa::select`] changes it.
    #[must_use]
    pub fn current() -> Self {
        match SELECTED.load(Ordering::Relaxed) {
            1 => Self::Portable,
            2 => Self::Avx2,
            3 => Self::Avx512,
            _ => {
                let best = Self::detect();
                let wanted = match std::env::var("PEGINSERT_SIMD").as_deref() {
                    Ok("portable") => Self::Portable,
                    Ok("avx2") => Self::Avx2.min(best),
                    _ => best,
                };
                SELECTED.store(wanted as u8, Ordering::Relaxed);
                wanted
            }
        }
    }

    /// Use `isa` from now on (clamped to what the CPU supports); returns the one in effect.
    /// Results do not depend on it, only speed does.
    pub fn select(isa: Self) -> Self {
        let chosen = isa.min(Self::detect());
        SELECTED.store(chosen as u8, Ordering::Relaxed);
        chosen
    }

    /// Lower-case name, as accepted by `PEGINSERT_SIMD`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Portable => "portable",
            Self::Avx2 => "avx2",
            Self::Avx512 => "avx512",
        }
    }

    fn min(self, other: Self) -> Self {
        if (self as u8) <= (other as u8) {
            self
        } else {
            other
        }
    }
}

/// Defines `fn name(args)` whose body is compiled for AVX-512, AVX2 + FMA and portably, and
/// calls the version [`Isa::current`] selects. Everything the body calls must be
/// `#[inline(always)]` so that it is compiled with the target features too.
#[macro_export]
#[doc(hidden)]
macro_rules! multiversion {
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $body:block) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) {
            #[inline(always)]
            fn portable($($arg: $ty),*) $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
                unsafe fn avx512($($arg: $ty),*) { portable($($arg),*) }
                #[target_feature(enable = "avx2,fma")]
                unsafe fn avx2($($arg: $ty),*) { portable($($arg),*) }
                match $crate::lanes::Isa::current() {
                    // SAFETY: `Isa::current` only returns an instruction set that
                    // `is_x86_feature_detected!` confirmed on this CPU.
                    $crate::lanes::Isa::Avx512 => return unsafe { avx512($($arg),*) },
                    // SAFETY: as above.
                    $crate::lanes::Isa::Avx2 => return unsafe { avx2($($arg),*) },
                    $crate::lanes::Isa::Portable => {}
                }
            }
            portable($($arg),*)
        }
    };
}

/// Splits `n` cases into blocks of [`LANES`]: the number of blocks.
#[must_use]
pub fn block_count(n: usize) -> usize {
    n.div_ceil(LANES)
}

/// Index of the case that lane `l` of block `b` integrates: padding lanes of the last block
/// repeat its last case, so every lane integrates a valid trajectory and none is written out.
#[must_use]
#[inline]
pub fn case_of_lane(block: usize, lane: usize, n: usize) -> usize {
    (block * LANES + lane).min(n - 1)
}
