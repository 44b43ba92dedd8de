//! Instruction sets and lane-wise reductions for the kernel's hot loops.
//!
//! Every vectorised loop of the kernel sums in [`LANES`] partial sums (element `p` into sum
//! `p mod LANES`) combined in one fixed order ([`total`]), and uses only correctly rounded IEEE
//! operations (Rust never contracts `a·b + c` into an FMA). Its portable, AVX2 and AVX-512
//! builds therefore give bitwise identical results, so a job checkpointed on one node type
//! resumes exactly on another. Loops the compiler vectorises by itself are built three times
//! from one body by `multiversion!`; the pair kernel, which needs gathers and masks, is written
//! once over the lane operations of [`Lanes`] ([`Portable`], `Avx2`, `Avx512`, and `Loads`
//! of either, which reads by scalar loads instead of gathers). The per-particle loops run on
//! the widest instruction set the CPU runs; the pair kernel on whichever of its builds is
//! fastest here, timed once per process (`kernel::interaction::PairKernel::fastest`).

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

/// One instruction set's arithmetic on [`LANES`] lanes of `f64`: the vocabulary of kernels
/// written once ([`crate::kernel::interaction`]'s pair kernel) and compiled for every
/// instruction set.
///
/// A value of an implementing type is a token that the CPU runs its instructions ([`Portable`]
/// everywhere; [`Avx2::new`] and [`Avx512::new`] only after detection), so the lane operations
/// are safe to call wherever a token exists. Every operation is lane-wise and correctly rounded
/// (IEEE 754 `+ − × ÷ √`, never fused, comparisons ordered), so the implementations give
/// bitwise the same lanes from the same inputs (tested), and a generic kernel gives bitwise
/// the same result on every instruction set. A kernel is fast on AVX2 or AVX-512 only where it
/// is inlined (`#[inline(always)]`) into a function compiled with that target feature.
pub(crate) trait Lanes: Copy {
    /// [`LANES`] `f64`s.
    type F: Copy;
    /// [`LANES`] results of a comparison.
    type Mask: Copy;
    /// [`LANES`] `u32` indices.
    type Index: Copy;

    /// `x` in every lane.
    fn splat(self, x: f64) -> Self::F;
    /// `a + b`.
    fn add(self, a: Self::F, b: Self::F) -> Self::F;
    /// `a − b`.
    fn sub(self, a: Self::F, b: Self::F) -> Self::F;
    /// `a · b`.
    fn mul(self, a: Self::F, b: Self::F) -> Self::F;
    /// `a / b`.
    fn div(self, a: Self::F, b: Self::F) -> Self::F;
    /// `√a`.
    fn sqrt(self, a: Self::F) -> Self::F;
    /// `a < b` (false where either is NaN).
    fn lt(self, a: Self::F, b: Self::F) -> Self::Mask;
    /// `a` where `m` holds, `+0` elsewhere.
    fn select_or_zero(self, m: Self::Mask, a: Self::F) -> Self::F;
    /// The lanes in order.
    fn to_array(self, a: Self::F) -> [f64; LANES];
    /// `a` in the lanes, in order.
    fn load_array(self, a: [f64; LANES]) -> Self::F;
    /// [`LANES`] indices from `p`.
    ///
    /// # Safety
    /// `p` is valid for reading [`LANES`] `u32`s (no alignment required).
    unsafe fn load_indices(self, p: *const u32) -> Self::Index;
    /// [`LANES`] bytes from `p`, each reduced to its low four bits (an index into a 16-entry
    /// table).
    ///
    /// # Safety
    /// `p` is valid for reading [`LANES`] bytes.
    unsafe fn load_nibbles(self, p: *const u8) -> Self::Index;
    /// `base[i]` for the index `i` of every lane.
    ///
    /// # Safety
    /// `base[i]` is readable for every lane's `i`, and `i < 2³¹`.
    unsafe fn gather(self, base: *const f64, i: Self::Index) -> Self::F;
    /// `(base[i][0], base[i][1])` for the index `i` of every lane.
    ///
    /// # Safety
    /// `base[i]` is readable for every lane's `i`, and `2 i < 2³¹`.
    unsafe fn gather_pairs(self, base: *const [f64; 2], i: Self::Index) -> (Self::F, Self::F);
}

/// [`Lanes`] in plain Rust (auto-vectorised for the compilation target), every CPU: the
/// reference the intrinsics implementations are tested against.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Portable;

impl Portable {
    // Plain loops over initialised arrays: `array::map` and `from_fn` go through `MaybeUninit`
    // and cost extra moves in the pair kernel.
    #[inline(always)]
    fn map(a: [f64; LANES], f: impl Fn(f64) -> f64) -> [f64; LANES] {
        let mut out = a;
        for x in &mut out {
            *x = f(*x);
        }
        out
    }

    #[inline(always)]
    fn zip(a: [f64; LANES], b: [f64; LANES], f: impl Fn(f64, f64) -> f64) -> [f64; LANES] {
        let mut out = a;
        for (x, y) in out.iter_mut().zip(b) {
            *x = f(*x, y);
        }
        out
    }
}

impl Lanes for Portable {
    type F = [f64; LANES];
    type Mask = [bool; LANES];
    type Index = [u32; LANES];

    #[inline(always)]
    fn splat(self, x: f64) -> Self::F {
        [x; LANES]
    }
    #[inline(always)]
    fn add(self, a: Self::F, b: Self::F) -> Self::F {
        Self::zip(a, b, |x, y| x + y)
    }
    #[inline(always)]
    fn sub(self, a: Self::F, b: Self::F) -> Self::F {
        Self::zip(a, b, |x, y| x - y)
    }
    #[inline(always)]
    fn mul(self, a: Self::F, b: Self::F) -> Self::F {
        Self::zip(a, b, |x, y| x * y)
    }
    #[inline(always)]
    fn div(self, a: Self::F, b: Self::F) -> Self::F {
        Self::zip(a, b, |x, y| x / y)
    }
    #[inline(always)]
    fn sqrt(self, a: Self::F) -> Self::F {
        Self::map(a, f64::sqrt)
    }
    #[inline(always)]
    fn lt(self, a: Self::F, b: Self::F) -> Self::Mask {
        let mut m = [false; LANES];
        for l in 0..LANES {
            m[l] = a[l] < b[l];
        }
        m
    }
    #[inline(always)]
    fn select_or_zero(self, m: Self::Mask, a: Self::F) -> Self::F {
        let mut out = [0.0; LANES];
        for l in 0..LANES {
            if m[l] {
                out[l] = a[l];
            }
        }
        out
    }
    #[inline(always)]
    fn to_array(self, a: Self::F) -> [f64; LANES] {
        a
    }
    #[inline(always)]
    fn load_array(self, a: [f64; LANES]) -> Self::F {
        a
    }
    #[inline(always)]
    unsafe fn load_indices(self, p: *const u32) -> Self::Index {
        // SAFETY: caller's contract
        unsafe { p.cast::<[u32; LANES]>().read_unaligned() }
    }
    #[inline(always)]
    unsafe fn load_nibbles(self, p: *const u8) -> Self::Index {
        // SAFETY: caller's contract
        let bytes = unsafe { p.cast::<[u8; LANES]>().read_unaligned() };
        let mut out = [0; LANES];
        for l in 0..LANES {
            out[l] = u32::from(bytes[l] & 15);
        }
        out
    }
    #[inline(always)]
    unsafe fn gather(self, base: *const f64, i: Self::Index) -> Self::F {
        let mut out = [0.0; LANES];
        for l in 0..LANES {
            // SAFETY: caller's contract
            out[l] = unsafe { *base.add(i[l] as usize) };
        }
        out
    }
    #[inline(always)]
    unsafe fn gather_pairs(self, base: *const [f64; 2], i: Self::Index) -> (Self::F, Self::F) {
        let (mut x, mut y) = ([0.0; LANES], [0.0; LANES]);
        for l in 0..LANES {
            // SAFETY: caller's contract
            let p = unsafe { *base.add(i[l] as usize) };
            (x[l], y[l]) = (p[0], p[1]);
        }
        (x, y)
    }
}

/// [`Lanes`] `S` with its gathers done as one scalar load per lane, the arithmetic on `S`'s
/// registers: bitwise the same results, and faster than gather instructions on CPUs whose
/// microcode makes those slow (the mitigation of Gather Data Sampling slows `vgatherdpd`
/// several-fold on Intel Skylake to Ice Lake).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Loads<S>(pub(crate) S);

impl<S: Lanes> Lanes for Loads<S> {
    type F = S::F;
    type Mask = S::Mask;
    type Index = [u32; LANES];

    #[inline(always)]
    fn splat(self, x: f64) -> Self::F {
        self.0.splat(x)
    }
    #[inline(always)]
    fn add(self, a: Self::F, b: Self::F) -> Self::F {
        self.0.add(a, b)
    }
    #[inline(always)]
    fn sub(self, a: Self::F, b: Self::F) -> Self::F {
        self.0.sub(a, b)
    }
    #[inline(always)]
    fn mul(self, a: Self::F, b: Self::F) -> Self::F {
        self.0.mul(a, b)
    }
    #[inline(always)]
    fn div(self, a: Self::F, b: Self::F) -> Self::F {
        self.0.div(a, b)
    }
    #[inline(always)]
    fn sqrt(self, a: Self::F) -> Self::F {
        self.0.sqrt(a)
    }
    #[inline(always)]
    fn lt(self, a: Self::F, b: Self::F) -> Self::Mask {
        self.0.lt(a, b)
    }
    #[inline(always)]
    fn select_or_zero(self, m: Self::Mask, a: Self::F) -> Self::F {
        self.0.select_or_zero(m, a)
    }
    #[inline(always)]
    fn to_array(self, a: Self::F) -> [f64; LANES] {
        self.0.to_array(a)
    }
    #[inline(always)]
    fn load_array(self, a: [f64; LANES]) -> Self::F {
        self.0.load_array(a)
    }
    #[inline(always)]
    unsafe fn load_indices(self, p: *const u32) -> Self::Index {
        // SAFETY: caller's contract
        unsafe { Portable.load_indices(p) }
    }
    #[inline(always)]
    unsafe fn load_nibbles(self, p: *const u8) -> Self::Index {
        // SAFETY: caller's contract
        unsafe { Portable.load_nibbles(p) }
    }
    #[inline(always)]
    unsafe fn gather(self, base: *const f64, i: Self::Index) -> Self::F {
        // SAFETY: caller's contract
        self.0.load_array(unsafe { Portable.gather(base, i) })
    }
    #[inline(always)]
    unsafe fn gather_pairs(self, base: *const [f64; 2], i: Self::Index) -> (Self::F, Self::F) {
        // SAFETY: caller's contract
        let (x, y) = unsafe { Portable.gather_pairs(base, i) };
        (self.0.load_array(x), self.0.load_array(y))
    }
}

/// [`Lanes`] on x86-64 AVX2: two 4-lane registers (lanes 0–3 and 4–7), gathers for the loads.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy, Debug)]
pub(crate) struct Avx2(());

#[cfg(target_arch = "x86_64")]
impl Avx2 {
    /// The token, where the CPU runs AVX2.
    #[cfg(test)]
    pub(crate) fn new() -> Option<Self> {
        std::arch::is_x86_feature_detected!("avx2").then_some(Self(()))
    }

    /// The token without detection.
    ///
    /// # Safety
    /// The CPU runs AVX2.
    #[inline(always)]
    pub(crate) unsafe fn new_unchecked() -> Self {
        Self(())
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{Avx2, Lanes, LANES};
    use std::arch::x86_64::*;

    /// `op` on both halves.
    macro_rules! halves {
        ($op:ident($($a:ident),*)) => {
            // SAFETY: a token exists, so the CPU runs AVX2
            unsafe { [$op($($a[0]),*), $op($($a[1]),*)] }
        };
    }

    impl Lanes for Avx2 {
        type F = [__m256d; 2];
        type Mask = [__m256d; 2];
        type Index = [__m128i; 2];

        #[inline(always)]
        fn splat(self, x: f64) -> Self::F {
            // SAFETY: a token exists, so the CPU runs AVX2
            let v = unsafe { _mm256_set1_pd(x) };
            [v, v]
        }
        #[inline(always)]
        fn add(self, a: Self::F, b: Self::F) -> Self::F {
            halves!(_mm256_add_pd(a, b))
        }
        #[inline(always)]
        fn sub(self, a: Self::F, b: Self::F) -> Self::F {
            halves!(_mm256_sub_pd(a, b))
        }
        #[inline(always)]
        fn mul(self, a: Self::F, b: Self::F) -> Self::F {
            halves!(_mm256_mul_pd(a, b))
        }
        #[inline(always)]
        fn div(self, a: Self::F, b: Self::F) -> Self::F {
            halves!(_mm256_div_pd(a, b))
        }
        #[inline(always)]
        fn sqrt(self, a: Self::F) -> Self::F {
            halves!(_mm256_sqrt_pd(a))
        }
        #[inline(always)]
        fn lt(self, a: Self::F, b: Self::F) -> Self::Mask {
            halves!(lt(a, b))
        }
        #[inline(always)]
        fn select_or_zero(self, m: Self::Mask, a: Self::F) -> Self::F {
            halves!(_mm256_and_pd(m, a))
        }
        #[inline(always)]
        fn to_array(self, a: Self::F) -> [f64; LANES] {
            let mut out = [0.0; LANES];
            // SAFETY: two 4-lane stores into 8 doubles; the CPU runs AVX2
            unsafe {
                _mm256_storeu_pd(out.as_mut_ptr(), a[0]);
                _mm256_storeu_pd(out.as_mut_ptr().add(4), a[1]);
            }
            out
        }
        #[inline(always)]
        fn load_array(self, a: [f64; LANES]) -> Self::F {
            // SAFETY: two 4-lane loads of 8 doubles; the CPU runs AVX2
            unsafe { [_mm256_loadu_pd(a.as_ptr()), _mm256_loadu_pd(a.as_ptr().add(4))] }
        }
        #[inline(always)]
        unsafe fn load_indices(self, p: *const u32) -> Self::Index {
            // SAFETY: caller's contract (8 readable u32s); the CPU runs AVX2
            unsafe { [_mm_loadu_si128(p as *const __m128i), _mm_loadu_si128(p.add(4) as *const __m128i)] }
        }
        #[inline(always)]
        unsafe fn load_nibbles(self, p: *const u8) -> Self::Index {
            // SAFETY: caller's contract (8 readable bytes); the CPU runs AVX2
            unsafe {
                let fifteen = _mm_set1_epi32(15);
                let lo = (p as *const i32).read_unaligned();
                let hi = (p.add(4) as *const i32).read_unaligned();
                [
                    _mm_and_si128(_mm_cvtepu8_epi32(_mm_cvtsi32_si128(lo)), fifteen),
                    _mm_and_si128(_mm_cvtepu8_epi32(_mm_cvtsi32_si128(hi)), fifteen),
                ]
            }
        }
        #[inline(always)]
        unsafe fn gather(self, base: *const f64, i: Self::Index) -> Self::F {
            // SAFETY: caller's contract; the CPU runs AVX2
            unsafe { [_mm256_i32gather_pd::<8>(base, i[0]), _mm256_i32gather_pd::<8>(base, i[1])] }
        }
        #[inline(always)]
        unsafe fn gather_pairs(self, base: *const [f64; 2], i: Self::Index) -> (Self::F, Self::F) {
            let base = base as *const f64;
            // SAFETY: caller's contract (2i < 2³¹ so the doubled offsets do not wrap); AVX2
            unsafe {
                let i2 = [_mm_slli_epi32::<1>(i[0]), _mm_slli_epi32::<1>(i[1])];
                (self.gather(base, i2), self.gather(base.add(1), i2))
            }
        }
    }

    /// `a < b`, ordered and quiet (false where either is NaN), as a lane mask.
    #[inline(always)]
    unsafe fn lt(a: __m256d, b: __m256d) -> __m256d {
        // SAFETY: caller runs AVX2
        unsafe { _mm256_cmp_pd::<_CMP_LT_OQ>(a, b) }
    }
}

/// [`Lanes`] on x86-64 AVX-512F: one 8-lane register, gathers for the loads, a mask register
/// for the comparisons.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy, Debug)]
pub(crate) struct Avx512(());

#[cfg(target_arch = "x86_64")]
impl Avx512 {
    /// The token, where the CPU runs AVX-512F.
    #[cfg(test)]
    pub(crate) fn new() -> Option<Self> {
        std::arch::is_x86_feature_detected!("avx512f").then_some(Self(()))
    }

    /// The token without detection.
    ///
    /// # Safety
    /// The CPU runs AVX-512F.
    #[inline(always)]
    pub(crate) unsafe fn new_unchecked() -> Self {
        Self(())
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::{Avx512, Lanes, LANES};
    use std::arch::x86_64::*;

    // SAFETY (every `unsafe` block below without its own comment): a token exists, so the CPU
    // runs AVX-512F (and with it AVX2).
    impl Lanes for Avx512 {
        type F = __m512d;
        type Mask = __mmask8;
        type Index = __m256i;

        #[inline(always)]
        fn splat(self, x: f64) -> Self::F {
            unsafe { _mm512_set1_pd(x) }
        }
        #[inline(always)]
        fn add(self, a: Self::F, b: Self::F) -> Self::F {
            unsafe { _mm512_add_pd(a, b) }
        }
        #[inline(always)]
        fn sub(self, a: Self::F, b: Self::F) -> Self::F {
            unsafe { _mm512_sub_pd(a, b) }
        }
        #[inline(always)]
        fn mul(self, a: Self::F, b: Self::F) -> Self::F {
            unsafe { _mm512_mul_pd(a, b) }
        }
        #[inline(always)]
        fn div(self, a: Self::F, b: Self::F) -> Self::F {
            unsafe { _mm512_div_pd(a, b) }
        }
        #[inline(always)]
        fn sqrt(self, a: Self::F) -> Self::F {
            unsafe { _mm512_sqrt_pd(a) }
        }
        #[inline(always)]
        fn lt(self, a: Self::F, b: Self::F) -> Self::Mask {
            unsafe { _mm512_cmp_pd_mask::<_CMP_LT_OQ>(a, b) }
        }
        #[inline(always)]
        fn select_or_zero(self, m: Self::Mask, a: Self::F) -> Self::F {
            unsafe { _mm512_maskz_mov_pd(m, a) }
        }
        #[inline(always)]
        fn to_array(self, a: Self::F) -> [f64; LANES] {
            let mut out = [0.0; LANES];
            // SAFETY: one 8-lane store into 8 doubles; AVX-512F
            unsafe { _mm512_storeu_pd(out.as_mut_ptr(), a) };
            out
        }
        #[inline(always)]
        fn load_array(self, a: [f64; LANES]) -> Self::F {
            // SAFETY: one 8-lane load of 8 doubles; AVX-512F
            unsafe { _mm512_loadu_pd(a.as_ptr()) }
        }
        #[inline(always)]
        unsafe fn load_indices(self, p: *const u32) -> Self::Index {
            // SAFETY: caller's contract (8 readable u32s); AVX-512F
            unsafe { _mm256_loadu_si256(p as *const __m256i) }
        }
        #[inline(always)]
        unsafe fn load_nibbles(self, p: *const u8) -> Self::Index {
            // SAFETY: caller's contract (8 readable bytes); AVX-512F
            unsafe {
                let bytes = _mm_loadl_epi64(p as *const __m128i);
                _mm256_and_si256(_mm256_cvtepu8_epi32(bytes), _mm256_set1_epi32(15))
            }
        }
        #[inline(always)]
        unsafe fn gather(self, base: *const f64, i: Self::Index) -> Self::F {
            // SAFETY: caller's contract; AVX-512F
            unsafe { _mm512_i32gather_pd::<8>(i, base) }
        }
        #[inline(always)]
        unsafe fn gather_pairs(self, base: *const [f64; 2], i: Self::Index) -> (Self::F, Self::F) {
            let base = base as *const f64;
            // SAFETY: caller's contract (2i < 2³¹ so the doubled offsets do not wrap); AVX-512F
            unsafe {
                let i2 = _mm256_slli_epi32::<1>(i);
                (self.gather(base, i2), self.gather(base.add(1), i2))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Awkward operands: signed zeros, subnormals, the extremes of the range, infinities, NaN,
    /// values that round differently, negatives (for `√`).
    const SPECIAL: [f64; 16] = [
        0.0,
        -0.0,
        5e-324,
        -2.2250738585072014e-308,
        1.7976931348623157e308,
        -1.7976931348623157e308,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
        1.0,
        0.1,
        1.0 / 3.0,
        -7.25,
        std::f64::consts::SQRT_2,
        1e-160,
        6.02214076e23,
    ];

    /// Bitwise equality, any NaN equal to any NaN (NaN payloads depend on operand order, which
    /// the compiler may swap for `+` and `×`; a NaN in the kernel is an error anyway).
    fn same(a: [f64; LANES], b: [f64; LANES]) -> bool {
        a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
    }

    /// Every binary and unary operation, the comparison and the zeroing select of `s` on
    /// every pair of [`SPECIAL`] operands, lanes in order (inlined, as in a kernel).
    #[inline(always)]
    fn arithmetic<S: Lanes>(s: S) -> Vec<[f64; LANES]> {
        let mut out = Vec::new();
        for shift in 0..SPECIAL.len() {
            let a: [f64; LANES] = std::array::from_fn(|l| SPECIAL[l]);
            let b: [f64; LANES] = std::array::from_fn(|l| SPECIAL[(l + shift) % SPECIAL.len()]);
            let c: [f64; LANES] = std::array::from_fn(|l| SPECIAL[LANES + l]);
            let d: [f64; LANES] = std::array::from_fn(|l| SPECIAL[(LANES + l + shift) % SPECIAL.len()]);
            for (a, b) in [(a, b), (c, d), (a, d), (c, b)] {
                // SAFETY: reads of 8 f64 from arrays of 8
                let (va, vb) = unsafe {
                    let ia = s.load_indices([0, 1, 2, 3, 4, 5, 6, 7].as_ptr());
                    (s.gather(a.as_ptr(), ia), s.gather(b.as_ptr(), ia))
                };
                out.push(s.to_array(s.add(va, vb)));
                out.push(s.to_array(s.sub(va, vb)));
                out.push(s.to_array(s.mul(va, vb)));
                out.push(s.to_array(s.div(va, vb)));
                out.push(s.to_array(s.sqrt(va)));
                out.push(s.to_array(s.select_or_zero(s.lt(va, vb), s.splat(1.0))));
                out.push(s.to_array(s.select_or_zero(s.lt(vb, va), vb)));
                out.push(s.to_array(s.splat(b[3])));
            }
        }
        out
    }

    /// Loads and gathers: indices, image codes reduced to four bits, single and paired
    /// gathers from a table, in lane order (inlined, as in a kernel).
    #[inline(always)]
    fn loads<S: Lanes>(s: S) -> Vec<[f64; LANES]> {
        let table: Vec<[f64; 2]> = (0..40).map(|i| [i as f64 + 0.25, -(i as f64) * 3.5]).collect();
        let flat: Vec<f64> = table.iter().flatten().copied().collect();
        let indices: [u32; 10] = [39, 0, 17, 17, 5, 38, 2, 11, 30, 1];
        let codes: [u8; 10] = [15, 0, 255, 16, 7, 0x3a, 1, 200, 9, 4];
        let mut out = Vec::new();
        for offset in [0, 1, 2] {
            // SAFETY: 8 of the 10 entries from `offset`, every index < 40
            unsafe {
                let i = s.load_indices(indices.as_ptr().add(offset));
                let code = s.load_nibbles(codes.as_ptr().add(offset));
                let (x, y) = s.gather_pairs(table.as_ptr(), i);
                let (cx, cy) = s.gather_pairs(table.as_ptr(), code);
                out.extend([x, y, cx, cy].map(|v| s.to_array(v)));
                out.push(s.to_array(s.gather(flat.as_ptr(), i)));
                out.push(s.to_array(s.gather(flat.as_ptr().add(1), code)));
            }
        }
        out
    }

    /// The reference: the portable lanes against scalar Rust, lane by lane.
    #[test]
    fn portable_lanes_are_the_scalar_operations() {
        let p = Portable;
        let a: [f64; LANES] = std::array::from_fn(|l| SPECIAL[l]);
        let b: [f64; LANES] = std::array::from_fn(|l| SPECIAL[LANES + l]);
        assert!(same(p.add(a, b), std::array::from_fn(|l| a[l] + b[l])));
        assert!(same(p.div(a, b), std::array::from_fn(|l| a[l] / b[l])));
        assert!(same(p.sqrt(b), std::array::from_fn(|l| b[l].sqrt())));
        assert_eq!(p.select_or_zero(p.lt(a, b), p.splat(2.0)), [0.0, 2.0, 2.0, 2.0, 0.0, 2.0, 0.0, 2.0]);
        let loads = loads(p);
        assert_eq!(loads[0], [39.25, 0.25, 17.25, 17.25, 5.25, 38.25, 2.25, 11.25]);
        // codes 15, 0, 255 → 15, 16 → 0, 7, 0x3a → 10, 1, 200 → 8
        assert_eq!(loads[2], [15.25, 0.25, 15.25, 0.25, 7.25, 10.25, 1.25, 8.25]);
        assert_eq!(loads[3], [-52.5, -0.0, -52.5, -0.0, -24.5, -35.0, -3.5, -28.0]);
        assert_eq!(loads[4], [-66.5, 0.25, -28.0, -28.0, -7.0, 19.25, 1.25, -17.5]);
    }

    /// AVX2 and AVX-512 lanes equal the portable ones bitwise on every operation and load
    /// (where this CPU runs them; elsewhere the test checks nothing for that instruction set).
    #[test]
    fn intrinsics_lanes_equal_portable_bitwise() {
        let (arith, load) = (arithmetic(Portable), loads(Portable));
        let check = |name: &str, a: Vec<[f64; LANES]>, l: Vec<[f64; LANES]>| {
            for (i, (x, y)) in a.iter().zip(&arith).enumerate() {
                assert!(same(*x, *y), "{name} arithmetic case {i}: {x:?} vs {y:?}");
            }
            assert_eq!(a.len(), arith.len());
            for (i, (x, y)) in l.iter().zip(&load).enumerate() {
                assert!(same(*x, *y), "{name} load case {i}: {x:?} vs {y:?}");
            }
            assert_eq!(l.len(), load.len());
        };
        #[cfg(target_arch = "x86_64")]
        {
            #[target_feature(enable = "avx2")]
            fn on_avx2(s: Avx2) -> (Vec<[f64; LANES]>, Vec<[f64; LANES]>) {
                (arithmetic(s), loads(s))
            }
            #[target_feature(enable = "avx512f")]
            fn on_avx512(s: Avx512) -> (Vec<[f64; LANES]>, Vec<[f64; LANES]>) {
                (arithmetic(s), loads(s))
            }
            if let Some(s) = Avx2::new() {
                // SAFETY: the token proves AVX2
                let (a, l) = unsafe { on_avx2(s) };
                check("AVX2", a, l);
            }
            if let Some(s) = Avx512::new() {
                // SAFETY: the token proves AVX-512F
                let (a, l) = unsafe { on_avx512(s) };
                check("AVX-512", a, l);
            }
        }
    }
}
