//! Instruction sets and lane-wise reductions for the kernel's hot loops.
//!
//! Every vectorised loop of the kernel sums in [`LANES`] partial sums (element `p` into sum
//! `p mod LANES`) combined in one fixed order ([`total`]), and uses only correctly rounded IEEE
//! operations (Rust never contracts `a·b + c` into an FMA). Its portable, AVX2 and AVX-512
//! builds therefore give bitwise identical results, so a job checkpointed on one node type
//! resumes exactly on another; `multiversion!` builds the three from one
//! body and picks the widest the CPU runs.

/// Lanes of the kernel's partial sums and of the pair kernel's chunks (one AVX-512 register
/// of `f64`).
pub const LANES: usize = 8;

/// Instruction sets the kernel's hot loops are built for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// Plain Rust (SSE2 on x86-64), every CPU.
    Portable,
    /// x86-64 AVX2 (4 lanes of `f64` per instruction).
    Avx2,
    /// x86-64 AVX-512F (8 lanes of `f64` per instruction).
    Avx512,
}

impl Isa {
    /// The widest instruction set this CPU runs.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Self::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Self::Avx2;
            }
        }
        Self::Portable
    }

    /// `self` if this CPU runs it, else [`Self::Portable`].
    pub fn available(self) -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            let ok = match self {
                Self::Portable => true,
                Self::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
                Self::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            };
            if ok {
                return self;
            }
        }
        Self::Portable
    }
}

/// Lane-wise partial sums combined in one fixed order.
#[inline(always)]
pub fn total(s: [f64; LANES]) -> f64 {
    ((s[0] + s[1]) + (s[2] + s[3])) + ((s[4] + s[5]) + (s[6] + s[7]))
}

/// Lane-wise maxima combined (`max` is exact, so the order does not matter).
#[inline(always)]
pub fn maximum(s: [f64; LANES]) -> f64 {
    s.iter().copied().fold(0.0, f64::max)
}

/// `fn $name(args) -> ret` calling `$body(args)` (an `#[inline(always)]` function) compiled for
/// AVX-512F, AVX2 or the portable target, whichever is the widest the CPU runs.
macro_rules! multiversion {
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty = $body:ident;) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f")]
                fn avx512($($arg: $ty),*) -> $ret {
                    $body($($arg),*)
                }
                #[target_feature(enable = "avx2")]
                fn avx2($($arg: $ty),*) -> $ret {
                    $body($($arg),*)
                }
                match $crate::kernel::simd::Isa::detect() {
                    // SAFETY: the CPU has the instruction set (just detected)
                    $crate::kernel::simd::Isa::Avx512 => return unsafe { avx512($($arg),*) },
                    $crate::kernel::simd::Isa::Avx2 => return unsafe { avx2($($arg),*) },
                    $crate::kernel::simd::Isa::Portable => {}
                }
            }
            $body($($arg),*)
        }
    };
}
pub(crate) use multiversion;
