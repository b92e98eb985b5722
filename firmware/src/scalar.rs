//! The scalar the firmware computes in, and the few functions whose library versions are
//! unsafe for fixed point.
//!
//! Every algorithm is generic over [`Real`]: `f32`, `f64`, or one of simba's fixed-point
//! types ([`Fixed`] is the one this project validates). Two traps of the fixed types are
//! handled here once: cordic's `atan2` divides `y / x` before reducing the angle (and
//! overflows when `|y| >> |x|`), and its `sqrt` misbehaves on large inputs; [`atan2`] and
//! [`sqrt`] below keep their arguments in the range where every scalar is accurate.

#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "`!(x > 0)` is true for NaN as well: the negation is the point"
)]

use nalgebra::{RealField, SMatrix};

/// A scalar the firmware can compute in: nalgebra's `RealField`, by value, plus the few
/// operations whose library versions do not suit every target.
pub trait Real: RealField + Copy {
    /// `(sin x, cos x)`. The library's by default; `f32` has its own (see [`sin_cos_f32`]).
    #[inline]
    fn sincos(self) -> (Self, Self) {
        self.sin_cos()
    }

    /// Arctangent.
    #[inline]
    fn arctan(self) -> Self {
        self.atan()
    }

    /// Arcsine.
    #[inline]
    fn arcsin(self) -> Self {
        self.asin()
    }

    /// Arccosine.
    #[inline]
    fn arccos(self) -> Self {
        self.acos()
    }

    /// The scalar of a wire value. Through `f64` by default; `f32` takes it as it is, so an
    /// f32 build never converts to double.
    #[inline]
    fn of_f32(x: f32) -> Self {
        Self::from_subset(&(x as f64))
    }

    /// The wire value of the scalar (see [`Real::of_f32`]).
    #[inline]
    fn as_f32(self) -> f32 {
        self.to_subset().unwrap_or(f64::NAN) as f32
    }

    /// A duration in microseconds, in seconds.
    #[inline]
    fn of_micros(us: u32) -> Self {
        Self::from_subset(&(f64::from(us) * 1e-6))
    }

    /// True when the value is a usable number (not NaN, not infinite).
    #[inline]
    fn finite(self) -> bool {
        self.to_subset().is_some_and(f64::is_finite)
    }

    /// Square root, zero for negative (or NaN) input: what [`sqrt`] computes. By default
    /// the library's, on a rescaled argument when the input is large.
    #[inline]
    fn root(self) -> Self {
        // Written as a negated comparison so that a NaN also yields zero.
        if !(self > Self::zero()) {
            return Self::zero();
        }
        if self > from_f64(256.0) {
            sqrt_large(self)
        } else {
            self.sqrt()
        }
    }

    /// Four-quadrant arctangent of `self / x`: what [`atan2`] computes. By default through
    /// [`Real::arctan`] on a ratio in [-1, 1].
    #[inline]
    fn arctan2(self, x: Self) -> Self {
        atan2_by_octant(self, x)
    }

    /// `(atan2(self, x), atan2(self, -x))`, the angles of a point and of its mirror image
    /// across the vertical axis: two [`Real::arctan2`] by default; fixed point shares their
    /// first-quadrant angle ([`fixed::atan2_mirrored`]), the same bits.
    #[inline]
    fn arctan2_mirrored(self, x: Self) -> (Self, Self) {
        (self.arctan2(x), self.arctan2(-x))
    }

    /// `1 / self`. A division by default; fixed point has a faster one ([`fixed::reciprocal`],
    /// saturating at zero): where one divisor serves several quotients, multiplying by its
    /// reciprocal saves the divisions.
    #[inline]
    fn reciprocal(self) -> Self {
        Self::one() / self
    }

    /// `(sqrt(self), 1 / sqrt(self))`, what a Cholesky pivot needs: [`Real::root`], then
    /// [`Real::reciprocal`] of it by default; fixed point takes both from one inverse root
    /// ([`fixed::root_and_reciprocal`]).
    #[inline]
    fn root_and_reciprocal(self) -> (Self, Self) {
        let root = self.root();
        (root, root.reciprocal())
    }

    /// The k with |self| 2^k in [1/2, 1) (0 for zero or a non-finite value). By halving or
    /// doubling by default; fixed point counts its bits.
    fn unit_exponent(self) -> i32 {
        let mut m = self.abs();
        if m.is_zero() || !m.finite() {
            return 0;
        }
        let (two, half) = (two::<Self>(), half::<Self>());
        let mut k = 0;
        while m >= Self::one() {
            m *= half;
            k -= 1;
        }
        while m < half {
            m *= two;
            k += 1;
        }
        k
    }

    /// `self * 2^k`. By halving or doubling by default; a shift in fixed point (rounded,
    /// saturated), exact wherever the result is representable.
    fn scale_by_power_of_two(self, k: i32) -> Self {
        let factor = if k >= 0 {
            two::<Self>()
        } else {
            half::<Self>()
        };
        (0..k.unsigned_abs()).fold(self, |x, _| x * factor)
    }

    /// For fixed point, `self` times a factor with 16 fractional bits, exactly, in 16
    /// fractional bits (rounded down): the raw product for integer arithmetic where the
    /// alternative is software floating point, as in the servos' pulses on a core without an
    /// FPU. `None` for floating point, which computes in its own arithmetic.
    #[inline]
    fn product_q16(self, _factor_q16: i32) -> Option<i64> {
        None
    }

    /// `self * b`, the same bits as `*`; fixed point forms the product from 16-bit halves
    /// ([`fixed::product`]), where `*` calls a 64x64-bit library multiply on the M0.
    #[inline]
    fn times(self, b: Self) -> Self {
        self * b
    }

    /// `self / d`: a division by default; fixed point divides without a 64-bit division
    /// ([`fixed::quotient`], saturating where `/` would overflow or panic).
    #[inline]
    fn quotient(self, d: Self) -> Self {
        self / d
    }

    /// `self / d`, the same bits as `/` wherever `/` gives a value; fixed point saturates
    /// where `/` would overflow, and at d = 0 (0/0 is 0), where `/` panics
    /// ([`fixed::ratio`]). For the divisions that must keep `/`'s bits;
    /// [`quotient`](Real::quotient) is the fast one.
    #[inline]
    fn ratio(self, d: Self) -> Self {
        self / d
    }

    /// Divides each of `values` by `d` in place, the same bits as
    /// [`quotient`](Real::quotient); fixed point takes the divisor's reciprocal once
    /// ([`fixed::Divisor`]).
    #[inline]
    fn divide_all(values: &mut [Self], d: Self) {
        for x in values {
            *x = x.quotient(d);
        }
    }

    /// The sum of the products of `pairs`: a dot product. In floating point the products
    /// are added in order, starting from the first (zero for none); fixed point sums them
    /// exactly and rounds once ([`fixed::sum_of_products`]).
    #[inline]
    fn sum_of_products(pairs: impl IntoIterator<Item = (Self, Self)>) -> Self {
        pairs
            .into_iter()
            .map(|(x, y)| x * y)
            .reduce(|acc, p| acc + p)
            .unwrap_or_else(Self::zero)
    }

    /// `self` minus the products of `pairs`, as the inner loops of a factorisation or a
    /// substitution compute it. In floating point one product is subtracted after another,
    /// in order; fixed point sums them exactly and rounds once ([`fixed::sum_of_products`]).
    #[inline]
    fn minus_products(self, pairs: impl IntoIterator<Item = (Self, Self)>) -> Self {
        pairs.into_iter().fold(self, |acc, (x, y)| acc - x * y)
    }

    /// `sqrt(self^2 + b^2)` without overflowing the squares: what [`hypot`] computes.
    #[inline]
    fn hypotenuse(self, b: Self) -> Self {
        let aa = self.abs();
        let ab = b.abs();
        let (big, small) = if aa >= ab { (aa, ab) } else { (ab, aa) };
        if big.is_zero() {
            return Self::zero();
        }
        let r = small / big;
        big * sqrt(Self::one() + r * r)
    }
}

impl Real for f64 {}

/// `f32` calls libm's single-precision routines by name: through nalgebra, a host build
/// with `std` would take the platform's C library instead, and a board and the host would
/// then disagree in the last bit. These three evaluate in `f32` only.
impl Real for f32 {
    #[inline]
    fn sincos(self) -> (f32, f32) {
        sin_cos_f32(self)
    }

    #[inline]
    fn arctan(self) -> f32 {
        libm::atanf(self)
    }

    /// `atan2(x, sqrt((1 - x)(1 + x)))`: libm's `asinf` takes a double square root for
    /// |x| >= 1/2. The factored radicand keeps the digits near |x| = 1; the error is that of
    /// `atanf` and `sqrtf`, a few units in the last place (tested below 3e-7 rad).
    #[inline]
    fn arcsin(self) -> f32 {
        let c = libm::sqrtf((1.0 - self) * (1.0 + self));
        if self.abs() > 1.0 {
            return f32::NAN;
        }
        atan2(self, c)
    }

    #[inline]
    fn arccos(self) -> f32 {
        libm::acosf(self)
    }

    #[inline]
    fn of_f32(x: f32) -> f32 {
        x
    }

    #[inline]
    fn as_f32(self) -> f32 {
        self
    }

    #[inline]
    fn of_micros(us: u32) -> f32 {
        us as f32 / 1.0e6
    }

    #[inline]
    fn finite(self) -> bool {
        self.is_finite()
    }
}

pub mod fixed;

/// simba's 32-bit fixed-point types compute their elementary functions in 32-bit integer
/// arithmetic ([`fixed`]) instead of simba's CORDIC, and convert to and from `f32` without
/// `f64`. Each function's accuracy against `f64` is stated in [`fixed`].
impl<Fract> Real for simba::scalar::FixedI32<Fract>
where
    Self: RealField + Copy + fixed::FracBits,
{
    /// Within half a unit in the last place plus 6e-8 ([`fixed::sin_cos`]).
    #[inline]
    fn sincos(self) -> (Self, Self) {
        let (s, c) = fixed::sin_cos::<Self>(self.to_bits());
        (Self::from_bits(s), Self::from_bits(c))
    }

    /// atan2(x, 1): within half a unit in the last place plus 1e-7.
    #[inline]
    fn arctan(self) -> Self {
        self.arctan2(Self::from_bits(1 << <Self as fixed::FracBits>::FRAC))
    }

    /// Clamped to [-1, 1]; within half a unit in the last place plus 1.5e-7 ([`fixed::asin`]).
    #[inline]
    fn arcsin(self) -> Self {
        Self::from_bits(fixed::asin::<Self>(self.to_bits()))
    }

    /// Clamped to [-1, 1]; within half a unit in the last place plus 1.5e-7 ([`fixed::acos`]).
    #[inline]
    fn arccos(self) -> Self {
        Self::from_bits(fixed::acos::<Self>(self.to_bits()))
    }

    /// Nearest value, saturated; NaN gives 0 ([`fixed::of_f32`]).
    #[inline]
    fn of_f32(x: f32) -> Self {
        Self::from_bits(fixed::of_f32::<Self>(x))
    }

    /// The nearest `f32`, as through `f64` ([`fixed::as_f32`]).
    #[inline]
    fn as_f32(self) -> f32 {
        fixed::as_f32::<Self>(self.to_bits())
    }

    /// Nearest value, saturated, in integer arithmetic ([`fixed::of_micros`]).
    #[inline]
    fn of_micros(us: u32) -> Self {
        Self::from_bits(fixed::of_micros::<Self>(us))
    }

    /// Fixed point has no NaN and no infinity.
    #[inline]
    fn finite(self) -> bool {
        true
    }

    /// Within half a unit in the last place plus a relative 4e-8 ([`fixed::sqrt`]).
    #[inline]
    fn root(self) -> Self {
        Self::from_bits(fixed::sqrt::<Self>(self.to_bits()))
    }

    /// Within half a unit in the last place plus 1e-7 ([`fixed::atan2`]).
    #[inline]
    fn arctan2(self, x: Self) -> Self {
        Self::from_bits(fixed::atan2::<Self>(self.to_bits(), x.to_bits()))
    }

    /// [`fixed::atan2_mirrored`]: [`Real::arctan2`]'s bits for both.
    #[inline]
    fn arctan2_mirrored(self, x: Self) -> (Self, Self) {
        let (a, b) = fixed::atan2_mirrored::<Self>(self.to_bits(), x.to_bits());
        (Self::from_bits(a), Self::from_bits(b))
    }

    /// Saturated at the largest magnitude (also at zero); within half a unit in the last
    /// place plus a relative 3e-8 ([`fixed::reciprocal`]).
    #[inline]
    fn reciprocal(self) -> Self {
        Self::from_bits(fixed::reciprocal::<Self>(self.to_bits()))
    }

    /// The root with [`Real::root`]'s bits, the reciprocal that of the exact root: within
    /// half a unit in the last place plus a relative 4e-8 ([`fixed::root_and_reciprocal`]).
    #[inline]
    fn root_and_reciprocal(self) -> (Self, Self) {
        let (root, reciprocal) = fixed::root_and_reciprocal::<Self>(self.to_bits());
        (Self::from_bits(root), Self::from_bits(reciprocal))
    }

    /// Counted from the bits ([`fixed::unit_exponent`]).
    #[inline]
    fn unit_exponent(self) -> i32 {
        fixed::unit_exponent::<Self>(self.to_bits())
    }

    /// A shift ([`fixed::scale_by_power_of_two`]).
    #[inline]
    fn scale_by_power_of_two(self, k: i32) -> Self {
        Self::from_bits(fixed::scale_by_power_of_two(self.to_bits(), k))
    }

    /// `(bits * factor) >> FRAC`: a 64-bit product of a value below 2^31 and a factor below
    /// 2^31 in magnitude, exact before the shift.
    #[inline]
    fn product_q16(self, factor_q16: i32) -> Option<i64> {
        Some(fixed::widening_mul(self.to_bits(), factor_q16) >> <Self as fixed::FracBits>::FRAC)
    }

    /// `*`'s bits, from four 16x16 products ([`fixed::product`]).
    #[inline]
    fn times(self, b: Self) -> Self {
        Self::from_bits(fixed::product::<Self>(self.to_bits(), b.to_bits()))
    }

    /// Within half a unit in the last place plus a relative 4e-8, saturated
    /// ([`fixed::quotient`]).
    #[inline]
    fn quotient(self, d: Self) -> Self {
        Self::from_bits(fixed::quotient::<Self>(self.to_bits(), d.to_bits()))
    }

    /// `/`'s bits, saturated instead of a panic ([`fixed::ratio`]).
    #[inline]
    fn ratio(self, d: Self) -> Self {
        Self::from_bits(fixed::ratio::<Self>(self.to_bits(), d.to_bits()))
    }

    /// One reciprocal for all ([`fixed::Divisor`]).
    #[inline]
    fn divide_all(values: &mut [Self], d: Self) {
        let d = fixed::Divisor::new::<Self>(d.to_bits());
        for x in values {
            *x = Self::from_bits(d.divide(x.to_bits()));
        }
    }

    /// Exact sum, rounded once to nearest and saturated ([`fixed::sum_of_products`]).
    #[inline]
    fn sum_of_products(pairs: impl IntoIterator<Item = (Self, Self)>) -> Self {
        let bits = pairs.into_iter().map(|(x, y)| (x.to_bits(), y.to_bits()));
        Self::from_bits(fixed::sum_of_products::<Self>(0, false, bits))
    }

    /// Exact difference, rounded once to nearest and saturated ([`fixed::sum_of_products`]).
    #[inline]
    fn minus_products(self, pairs: impl IntoIterator<Item = (Self, Self)>) -> Self {
        let bits = pairs.into_iter().map(|(x, y)| (x.to_bits(), y.to_bits()));
        Self::from_bits(fixed::sum_of_products::<Self>(self.to_bits(), true, bits))
    }

    /// Saturated at the largest value; within half a unit in the last place plus a
    /// relative 1.2e-7 ([`fixed::hypot`]).
    #[inline]
    fn hypotenuse(self, b: Self) -> Self {
        Self::from_bits(fixed::hypot(self.to_bits(), b.to_bits()))
    }
}

/// Largest |x| for which [`sin_cos_f32`] reduces its argument exactly (Cody-Waite with a
/// three-part pi/2 whose first part has 8 significant bits: k pi/2 stays exact for k < 2^13).
pub const SIN_COS_F32_EXACT_RANGE: f32 = 8192.0;

/// `(sin x, cos x)` computed in `f32` only.
///
/// libm's `sinf`/`cosf` evaluate in `f64`, which a Cortex-M4F (single-precision FPU) does
/// in software: the f32 firmware would link soft double and pay ~1000 instructions a call.
/// This is the classic single-precision scheme: x = k pi/2 + r with |r| <= pi/4 (pi/2 in
/// three parts, so r is exact for |x| <= [`SIN_COS_F32_EXACT_RANGE`]), then minimax
/// polynomials of degree 7 (sin) and 8 (cos) on r, and the quadrant of k.
///
/// Accuracy (tested against `f64` over [-8192, 8192] and densely over [-4 pi, 4 pi]): error
/// below 1.2e-7 absolute (measured 9.2e-8), about one unit in the last place of results
/// near one. Beyond the exact range the argument is first reduced modulo 2 pi in `f32`: the error
/// grows with |x| but stays below the resolution of x itself. NaN and infinities give NaN.
pub fn sin_cos_f32(x: f32) -> (f32, f32) {
    const FRAC_2_PI: f32 = core::f32::consts::FRAC_2_PI;
    const PIO2_1: f32 = 1.570_312_5;
    const PIO2_2: f32 = 4.837_513e-4;
    const PIO2_3: f32 = 7.549_79e-8;
    // 1.5 * 2^23: adding it rounds to an integer (to nearest) and leaves that integer in the
    // low mantissa bits, offset by 2^22, without a float-to-int conversion.
    const SHIFTER: f32 = 12_582_912.0;
    // Written so that NaN takes the slow path too.
    if !(x.abs() <= SIN_COS_F32_EXACT_RANGE) {
        return sin_cos_f32_far(x);
    }
    // The kernel's own result at either zero (its reduction turns -0 into +0), without
    // it: the seed's experiments hold pitch and roll at zero.
    if x == 0.0 {
        return (0.0, 1.0);
    }
    let t = x * FRAC_2_PI + SHIFTER;
    let kf = t - SHIFTER;
    let r = ((x - kf * PIO2_1) - kf * PIO2_2) - kf * PIO2_3;
    let z = r * r;
    let s = r + r * z * (-1.666_665_5e-1 + z * (8.332_161e-3 + z * -1.951_529_6e-4));
    let c = 1.0 - 0.5 * z + z * z * (4.166_664_6e-2 + z * (-1.388_731_6e-3 + z * 2.443_315_7e-5));
    // The quadrant: k mod 4 (the 2^22 offset is a multiple of 4).
    match t.to_bits() & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// [`sin_cos_f32`] beyond its exact range: NaN for NaN and infinities, else reduced modulo
/// 2 pi in `f32` first.
#[cold]
fn sin_cos_f32_far(x: f32) -> (f32, f32) {
    if !x.is_finite() {
        return (f32::NAN, f32::NAN);
    }
    sin_cos_f32(x % core::f32::consts::TAU)
}

/// The fixed-point type the firmware is validated in: 32 bits, 21 fractional bits.
///
/// The format is chosen from the arm's ranges: as many fractional bits as the largest
/// quantity leaves. The resolution, 2^-21 (0.48 um in metres, 0.48 urad), is what the
/// solver needs: the joint rates' relative error grows as a few units in the last place of
/// the Jacobian over the smallest eigenvalue of J^T J, sigma_min^2, which is 0.0025 at
/// sigma_min = 0.05; 16 fractional bits (I16F16) left 6 % there. Near the elbow
/// singularity (sigma_min 0.016) the slowdown follows sigma_min, and 20 bits still left the
/// arm's measured speed 6 % over its limit where 21 leave 3 % (f32: 2 %). The range,
/// +-1024, holds every quantity the firmware keeps in the scalar: lengths and coordinates
/// (at most [`crate::trajectory::MAX_COORDINATE`] = 10 m, a sum of three squares 300),
/// times (at most [`crate::trajectory::MAX_DURATION`] = 600 s), phases (omega t at most
/// [`crate::trajectory::MAX_PHASE`] = 628 rad plus a phase of at most
/// [`crate::trajectory::MAX_ANGLE`] = 100 rad), joint rates, Jacobian entries (below 1) and
/// the normal matrix with its factor and iterates (within 100, see `twist`). Pulse widths
/// and other wire values stay in `f32` and integers.
///
/// Bounds against `f64` over the arm's joint range, asserted in `tests/fixed_point.rs`:
/// FK position within 20 um, the IK tool position within 50 um, the IVK joint rates within
/// 0.5 % relative where sigma_min >= 0.05.
pub type Fixed = simba::scalar::FixedI11F21;

/// A short name of [`Fixed`] for reports.
pub const FIXED_NAME: &str = "I11F21";

/// Converts a constant into the scalar. For set-up paths (robot description, messages):
/// hot loops use values converted once.
#[inline]
pub fn from_f64<T: Real>(x: f64) -> T {
    T::from_subset(&x)
}

/// Converts a wire value (`f32`) into the scalar.
#[inline]
pub fn from_f32<T: Real>(x: f32) -> T {
    T::of_f32(x)
}

/// Converts the scalar to `f64` (reports, host side, tests).
#[inline]
pub fn to_f64<T: Real>(x: T) -> f64 {
    x.to_subset().unwrap_or(f64::NAN)
}

/// Converts the scalar to `f32` (wire).
#[inline]
pub fn to_f32<T: Real>(x: T) -> f32 {
    x.as_f32()
}

/// `2` in the scalar.
#[inline]
pub fn two<T: Real>() -> T {
    T::one() + T::one()
}

/// `1/2` in the scalar.
#[inline]
pub fn half<T: Real>() -> T {
    T::one() / two::<T>()
}

/// `a * b`, each product by [`Real::times`] and summed in order: `*`'s bits (fixed-point
/// sums are exact), without fixed point's 64-bit multiply calls on the M0.
#[inline]
pub fn matrix_product<T: Real, const R: usize, const K: usize, const C: usize>(
    a: &SMatrix<T, R, K>,
    b: &SMatrix<T, K, C>,
) -> SMatrix<T, R, C> {
    SMatrix::from_fn(|i, j| (0..K).fold(T::zero(), |acc, k| acc + a[(i, k)].times(b[(k, j)])))
}

/// `m * k`, each product by [`Real::times`]: `*`'s bits, without fixed point's 64-bit
/// multiply calls on the M0.
#[inline]
pub fn scaled<T: Real, const R: usize, const C: usize>(
    m: &SMatrix<T, R, C>,
    k: T,
) -> SMatrix<T, R, C> {
    m.map(|x| x.times(k))
}

/// Four-quadrant arctangent that only ever evaluates `atan` on a ratio in [-1, 1], so it
/// neither overflows nor loses precision in fixed point. `atan2(0, 0) = 0`.
#[inline]
pub fn atan2<T: Real>(y: T, x: T) -> T {
    y.arctan2(x)
}

/// [`atan2`] by octant reduction: the default of [`Real::arctan2`].
fn atan2_by_octant<T: Real>(y: T, x: T) -> T {
    let ay = y.abs();
    let ax = x.abs();
    if ax.is_zero() && ay.is_zero() {
        return T::zero();
    }
    let pi = T::pi();
    let half_pi = T::frac_pi_2();
    // The octant reduction: atan(|small| / |large|) is in [0, pi/4].
    let base = if ay <= ax {
        (ay / ax).arctan()
    } else {
        half_pi - (ax / ay).arctan()
    };
    let angle = if x < T::zero() { pi - base } else { base };
    if y < T::zero() { -angle } else { angle }
}

/// Square root, zero for negative (or NaN) input, evaluated on a rescaled argument when the
/// input is large so that fixed-point implementations stay in range.
#[inline]
pub fn sqrt<T: Real>(x: T) -> T {
    x.root()
}

/// The rescaled branch of [`sqrt`], kept out of line so that the common one inlines.
#[cold]
fn sqrt_large<T: Real>(x: T) -> T {
    let scaled = x / from_f64::<T>(256.0);
    // Only infinity is unchanged by the division: its root is itself (and the recursion
    // would not end).
    if scaled == x {
        return x;
    }
    // sqrt(x) = 16 sqrt(x / 256): keeps the library's argument small.
    let sixteen: T = from_f64(16.0);
    sixteen * sqrt(scaled)
}

/// `sqrt(a^2 + b^2)` without overflowing the intermediate squares in fixed point.
#[inline]
pub fn hypot<T: Real>(a: T, b: T) -> T {
    a.hypotenuse(b)
}

/// Wraps an angle into (-pi, pi] in constant time (one floor, no loop), for any finite input.
pub fn wrap_angle<T: Real>(a: T) -> T {
    let pi = T::pi();
    // Most angles are in range already (the division costs a reciprocal in fixed point).
    if a > -pi && a <= pi {
        return a;
    }
    let two_pi = T::two_pi();
    let turns = (a + pi).quotient(two_pi).floor();
    let w = a - turns * two_pi;
    // Rounding can leave w at exactly -pi (or a hair below): the range is half-open.
    if w <= -pi {
        w + two_pi
    } else if w > pi {
        w - two_pi
    } else {
        w
    }
}

/// True when the value is a usable number (not NaN, not infinite). Fixed point is always finite.
#[inline]
pub fn is_finite<T: Real>(x: T) -> bool {
    x.finite()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::advance_seed;

    #[test]
    fn matrix_product_gives_the_bits_of_star() {
        use nalgebra::{Matrix3, Vector3};
        let mut seed = 11u64;
        let mut next = || {
            advance_seed(&mut seed);
            // Rotation-sized entries, in [-1, 1].
            Fixed::from_bits(((seed >> 33) as i32 >> 9) - (1 << 21))
        };
        for _ in 0..2_000 {
            let a = Matrix3::<Fixed>::from_fn(|_, _| next());
            let b = Matrix3::<Fixed>::from_fn(|_, _| next());
            let v = Vector3::<Fixed>::from_fn(|_, _| next());
            assert_eq!(matrix_product(&a, &b.transpose()), a * b.transpose());
            assert_eq!(matrix_product(&a, &v), a * v);
        }
        let (a, b) = (
            Matrix3::new(1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0),
            Matrix3::identity(),
        );
        assert_eq!(matrix_product(&a, &b), a);
    }

    fn sin_cos_error(x: f32) -> f64 {
        let (s, c) = sin_cos_f32(x);
        let x = x as f64;
        (s as f64 - x.sin()).abs().max((c as f64 - x.cos()).abs())
    }

    #[test]
    fn f32_sin_cos_is_within_its_stated_accuracy() {
        let mut worst = 0.0f64;
        // Densely where joint angles and their sums live.
        for i in -400_000..=400_000 {
            let x = i as f32 * (4.0 * core::f32::consts::PI / 400_000.0);
            worst = worst.max(sin_cos_error(x));
        }
        // Sparsely over the whole exact range, and just beyond it.
        for i in -100_000..=100_000 {
            let x = i as f32 * 0.0819;
            worst = worst.max(sin_cos_error(x));
        }
        assert!(worst < 1.2e-7, "worst error {worst:e}");
        // Beyond the exact range the error stays below the argument's own resolution.
        for x in [8192.5f32, 1.0e4, 1.0e5, -3.3e5, 1.0e6] {
            let ulp = (f32::from_bits(x.abs().to_bits() + 1) - x.abs()) as f64;
            assert!(sin_cos_error(x) < ulp, "{x}: {:e}", sin_cos_error(x));
        }
    }

    #[test]
    fn f32_arcsin_and_arccos_are_within_a_few_ulp_of_f64() {
        let mut worst = 0.0f64;
        for i in -200_000..=200_000 {
            let x = i as f32 / 200_000.0;
            let xd = x as f64;
            worst = worst
                .max((Real::arcsin(x) as f64 - xd.asin()).abs())
                .max((Real::arccos(x) as f64 - xd.acos()).abs());
        }
        assert!(worst < 3e-7, "worst {worst:e}");
        assert_eq!(Real::arcsin(1.0f32), core::f32::consts::FRAC_PI_2);
        assert_eq!(Real::arcsin(0.0f32), 0.0);
        assert!(Real::arcsin(1.0001f32).is_nan());
    }

    #[test]
    fn f32_sin_cos_is_exact_at_zero_and_odd_in_sine() {
        // Both zeros give +0 and 1, bit for bit: the kernel's reduction makes -0 +0.
        for zero in [0.0f32, -0.0] {
            let (s, c) = sin_cos_f32(zero);
            assert_eq!((s.to_bits(), c.to_bits()), (0, 1.0f32.to_bits()), "{zero}");
        }
        for x in [0.1f32, 0.7, 1.5, 2.9, 3.5, 100.0] {
            let (s, c) = sin_cos_f32(x);
            let (sn, cn) = sin_cos_f32(-x);
            assert_eq!((sn, cn), (-s, c), "{x}");
        }
        let (s, c) = sin_cos_f32(f32::NAN);
        assert!(s.is_nan() && c.is_nan());
        assert!(sin_cos_f32(f32::INFINITY).0.is_nan());
        // The trait routes f32 here, and keeps the library's for f64.
        assert_eq!(Real::sincos(0.3f32), sin_cos_f32(0.3));
        assert_eq!(Real::sincos(0.3f64), 0.3f64.sin_cos());
    }

    #[test]
    fn atan2_matches_std_in_every_quadrant() {
        for i in 0..360 {
            let a = (i as f64).to_radians() * 1.0 - core::f64::consts::PI + 1e-3;
            for r in [1e-3, 0.5, 3.0] {
                let (y, x) = (r * a.sin(), r * a.cos());
                let got = atan2(y, x);
                assert!((got - y.atan2(x)).abs() < 1e-12, "{y} {x}: {got}");
            }
        }
        assert_eq!(atan2(0.0f64, 0.0), 0.0);
        assert!((atan2(1.0f64, 0.0) - core::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert!((atan2(0.0f64, -1.0) - core::f64::consts::PI).abs() < 1e-15);
    }

    #[test]
    fn atan2_in_fixed_point_survives_steep_ratios() {
        // cordic's own atan2 overflows here (y / x = 2e4 > I16F16 range).
        let y: Fixed = from_f64(2.0);
        let x: Fixed = from_f64(0.0001);
        let got = to_f64(atan2(y, x));
        assert!((got - 2.0f64.atan2(0.0001)).abs() < 1e-3, "{got}");
    }

    #[test]
    fn sqrt_and_hypot_stay_in_range_in_fixed_point() {
        // Near the top of the fixed type's range (+-1024).
        let x: Fixed = from_f64(1000.0);
        assert!((to_f64(sqrt(x)) - 1000f64.sqrt()).abs() < 1e-2);
        let h: Fixed = hypot(from_f64(150.0), from_f64(200.0));
        assert!((to_f64(h) - 250.0).abs() < 1e-2);
        assert_eq!(sqrt(-1.0f64), 0.0);
        assert_eq!(sqrt(f64::NAN), 0.0);
        assert_eq!(sqrt(f32::INFINITY), f32::INFINITY);
        assert_eq!(sqrt(1e30f32), 1e15);
    }

    #[test]
    fn wrap_angle_is_bounded_for_huge_input() {
        assert!((wrap_angle(3.0 * core::f64::consts::PI) - core::f64::consts::PI).abs() < 1e-12);
        let w = wrap_angle(1e30f64);
        assert!(w.is_finite() && w.abs() <= core::f64::consts::PI);
        for k in -40..40 {
            let a = 0.3 + k as f64 * core::f64::consts::TAU;
            assert!((wrap_angle(a) - 0.3).abs() < 1e-9, "{a}");
        }
        let f: Fixed = wrap_angle(from_f64(628.0));
        assert!((to_f64(f) - (628.0f64 - 100.0 * core::f64::consts::TAU)).abs() < 2e-3);
    }

    /// Angles in (-pi, pi] come back as they are; others land there, whole turns away.
    fn wraps_by_whole_turns<T: Real>(ulp: f64, turn_error: f64) {
        let pi = T::pi();
        let step = T::from_subset(&ulp);
        for a in [
            pi,
            pi - step,
            -pi + step,
            T::zero(),
            from_f64(0.3),
            from_f64(-3.0),
        ] {
            assert_eq!(wrap_angle(a), a, "{a}");
        }
        for a in [
            -pi,
            -pi - step,
            pi + step,
            from_f64(4.0),
            from_f64(-7.5),
            from_f64(20.0),
        ] {
            let w = wrap_angle(a);
            assert!(w > -pi && w <= pi, "{a} -> {w}");
            let turns = (to_f64(a) - to_f64(w)) / core::f64::consts::TAU;
            assert!((turns - turns.round()).abs() < turn_error, "{a} -> {w}");
        }
    }

    #[test]
    fn quotients_by_one_divisor_are_the_quotients_bit_for_bit() {
        let mut seed = 5u64;
        for _ in 0..20_000 {
            let mut next = || {
                advance_seed(&mut seed);
                (seed >> 32) as i32 >> (seed % 24)
            };
            let d = Fixed::from_bits(next());
            let n: [Fixed; 5] = core::array::from_fn(|_| Fixed::from_bits(next()));
            let mut q = n;
            Fixed::divide_all(&mut q, d);
            assert_eq!(q, n.map(|x| x.quotient(d)), "{d}");
            let (nf, df) = (n.map(to_f32), to_f32(d));
            let mut qf = nf;
            f32::divide_all(&mut qf, df);
            assert_eq!(qf.map(f32::to_bits), nf.map(|x| (x / df).to_bits()));
        }
        let zero = Fixed::from_bits(0);
        let n = [1, -1, 0].map(Fixed::from_bits);
        let mut q = n;
        Fixed::divide_all(&mut q, zero);
        assert_eq!(q, n.map(|x| x.quotient(zero)));
    }

    #[test]
    fn wrap_angle_keeps_angles_in_range_and_moves_others_by_whole_turns() {
        wraps_by_whole_turns::<f64>(1e-15, 1e-12);
        wraps_by_whole_turns::<f32>(5e-7, 1e-6);
        wraps_by_whole_turns::<Fixed>(1.0 / f64::from(1u32 << 21), 1e-5);
    }
}
