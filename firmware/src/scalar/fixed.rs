//! Elementary functions for simba's 32-bit fixed-point types, in integer arithmetic.
//!
//! simba evaluates them with the `cordic` crate: one iteration per fractional bit, each
//! converting a table entry from `U0F64` (64-bit shifts), and `sin_cos` recomputes the
//! CORDIC gain and divides by it on every call. On a Cortex-M0 (no FPU, 32x32->32 multiply,
//! no divide) that is thousands of instructions a call. Here every function is a short
//! polynomial or a few Newton steps on 32-bit integers in Q30 (30 fractional bits), with
//! `mulhi` (three 16x16 products) instead of 64-bit multiplies and divisions.
//!
//! The kernels take and return the raw bits of a fixed-point number with `T::FRAC`
//! fractional bits (see [`FracBits`]); the `Real` implementation in the parent module wraps
//! them. Accuracy is stated per function as an absolute error against the exact (f64)
//! value, and tested against `f64` below (for I16F16, one unit in the last place is
//! 2^-16 = 1.5e-5).

use core::marker::PhantomData;

/// The number of fractional bits of one of simba's 32-bit fixed-point types.
///
/// Implemented for 15 to 28 fractional bits, where the kernels' argument reduction fits in
/// 32 bits (see [`sin_cos`]); [`crate::scalar::Fixed`] has 16.
pub trait FracBits {
    /// Fractional bits: a value is `bits / 2^FRAC`.
    const FRAC: u32;
}

macro_rules! frac_bits {
    ($($t:ident = $f:literal),* $(,)?) => {
        $(impl FracBits for simba::scalar::$t {
            const FRAC: u32 = $f;
        })*
    };
}

frac_bits!(
    FixedI17F15 = 15,
    FixedI16F16 = 16,
    FixedI15F17 = 17,
    FixedI14F18 = 18,
    FixedI13F19 = 19,
    FixedI12F20 = 20,
    FixedI11F21 = 21,
    FixedI10F22 = 22,
    FixedI9F23 = 23,
    FixedI8F24 = 24,
    FixedI7F25 = 25,
    FixedI6F26 = 26,
    FixedI5F27 = 27,
    FixedI4F28 = 28,
);

/// 1.0 in Q30.
const ONE: i32 = 1 << 30;

/// `x` in Q30, rounded (for constants only: evaluated at compile time).
const fn q30(x: f64) -> i32 {
    let scaled = x * (ONE as f64);
    (if scaled >= 0.0 {
        scaled + 0.5
    } else {
        scaled - 0.5
    }) as i32
}

/// `(a b) / 2^32`, rounded down, within 2 units below the exact floor: the product of the
/// low halves and the carries of the cross products are dropped. Three 16x16->32 products
/// (the M0 multiplies 32x32->32 only; a 64-bit product is a call to `__aeabi_lmul`). No
/// term can overflow: |a_hi b_hi| <= 2^30 and |a_hi b_lo| < 2^31.
#[inline(always)]
pub(super) fn mulhi(a: i32, b: i32) -> i32 {
    let (ah, al) = (a >> 16, a & 0xffff);
    let (bh, bl) = (b >> 16, b & 0xffff);
    ah * bh + ((ah * bl) >> 16) + ((al * bh) >> 16)
}

/// The exact 64-bit product of two 32-bit integers: [`product_of_halves`] on 32-bit ARM
/// (the M0 has no 32x32->64 multiply, and `i64` arithmetic calls `__aeabi_lmul`, a 64x64
/// product; an M4F's `smull` would do, but the fixed-point build is the M0's), one native
/// multiply elsewhere (the host). Both are exact: the same bits either way.
#[inline(always)]
pub(crate) fn widening_mul(a: i32, b: i32) -> i64 {
    if cfg!(target_arch = "arm") {
        product_of_halves(a, b)
    } else {
        i64::from(a) * i64::from(b)
    }
}

/// `a b` from four 16x16 products. No partial product overflows: `ah bh` is within 2^30 in
/// magnitude, `ah bl` and `al bh` within 2^31 (a signed high half times an unsigned low
/// one), and `al bl` fits in `u32`.
#[inline(always)]
fn product_of_halves(a: i32, b: i32) -> i64 {
    let (ah, al) = (a >> 16, a & 0xffff);
    let (bh, bl) = (b >> 16, b & 0xffff);
    let low = i64::from((al as u32) * (bl as u32));
    let cross = i64::from(ah * bl) + i64::from(al * bh);
    (i64::from(ah * bh) << 32) + (cross << 16) + low
}

/// `(a b) / 2^FRAC` rounded down, wrapping as the `fixed` crate's `*` does (the same bits):
/// in 32-bit arithmetic from four 16x16 products on 32-bit ARM (`shifted_product`), the
/// exact product (`widening_mul`) shifted elsewhere. In debug builds a result outside
/// `i32` panics, as `*` does there.
#[inline(always)]
pub fn product<T: FracBits>(a: i32, b: i32) -> i32 {
    // On ARM in release only the debug check reads it, and it is removed.
    let exact = widening_mul(a, b) >> T::FRAC;
    debug_assert!(i32::try_from(exact).is_ok(), "fixed-point product overflow");
    if cfg!(target_arch = "arm") {
        shifted_product::<T>(a, b)
    } else {
        exact as i32
    }
}

/// `(a b) / 2^FRAC` rounded down and wrapped to 32 bits, without 64-bit arithmetic (on the
/// M0 a 64-bit sum or shift is several instructions, and `i64` products call
/// `__aeabi_lmul`). With a = ah 2^16 + al and b likewise (high halves signed, low halves
/// unsigned), a b = H 2^32 + (C1 + C2) 2^16 + L; the cross products C1, C2 are split at bit
/// 16 so that no sum overflows: their low halves and L's high half sum to below 3 2^16.
/// The low 16 bits of L never reach the result for FRAC >= 16 (they are below one unit of
/// the sum shifted by FRAC - 16); with fewer fractional bits this takes the 64-bit path.
#[inline(always)]
fn shifted_product<T: FracBits>(a: i32, b: i32) -> i32 {
    if T::FRAC < 16 {
        return (product_of_halves(a, b) >> T::FRAC) as i32;
    }
    let (ah, al) = (a >> 16, a & 0xffff);
    let (bh, bl) = (b >> 16, b & 0xffff);
    let (high, c1, c2) = (ah * bh, ah * bl, al * bh);
    let low = (al as u32) * (bl as u32);
    let middle = (low >> 16) + (c1 as u32 & 0xffff) + (c2 as u32 & 0xffff);
    let upper = high.wrapping_add(c1 >> 16).wrapping_add(c2 >> 16);
    upper
        .wrapping_shl(32 - T::FRAC)
        .wrapping_add((middle >> (T::FRAC - 16)) as i32)
}

/// `x` narrowed to 32 bits, saturated: one comparison of the high word (a 64-bit `clamp`
/// is two 64-bit comparisons and a check of its bounds on the M0).
#[inline(always)]
fn saturate(x: i64) -> i32 {
    let low = x as i32;
    if i64::from(low) == x {
        low
    } else if x < 0 {
        i32::MIN
    } else {
        i32::MAX
    }
}

/// `start + sign * sum(x y)` over `pairs` (raw bits of numbers with `T::FRAC` fractional
/// bits), rounded once to nearest and saturated: the products are summed exactly in 64 bits.
/// Rounding each product first, as a loop of fixed-point multiplications does, errs by up to
/// one unit per product, always downwards; here the whole sum is within half a unit.
///
/// Each product is below 2^62 in magnitude, so the 64-bit sum holds any two; the solver's
/// sums have at most six terms, of values below 2^7 (products below 2^(2 (7 + FRAC)), 2^56
/// in I11F21), far from the limit. In debug builds an overflow would panic.
#[inline(always)]
pub fn sum_of_products<T: FracBits>(
    start: i32,
    subtract: bool,
    pairs: impl IntoIterator<Item = (i32, i32)>,
) -> i32 {
    let mut sum: i64 = 0;
    for (x, y) in pairs {
        sum += widening_mul(x, y);
    }
    let total = (i64::from(start) << T::FRAC) + if subtract { -sum } else { sum };
    let rounded = (total + (1i64 << (T::FRAC - 1))) >> T::FRAC;
    saturate(rounded)
}

/// Product of two Q30 numbers in Q30, within 12 units (1.1e-8) below the exact product. The
/// callers keep every product below 2 in magnitude.
#[inline(always)]
fn mul30(a: i32, b: i32) -> i32 {
    mulhi(a, b) << 2
}

/// The leading zeros of a nonzero `x`, by halving: the M0 has no CLZ instruction, and
/// `u32::leading_zeros` is a call to `__clzsi2` (about twice as many instructions).
#[inline(always)]
fn leading_zeros(x: u32) -> u32 {
    let mut x = x;
    let mut n = 0;
    for step in [16, 8, 4, 2, 1] {
        if x >> (32 - step) == 0 {
            n += step;
            x <<= step;
        }
    }
    n
}

/// Q30 to `frac` fractional bits, rounded to nearest (`frac` <= 29).
#[inline(always)]
fn q30_to(v: i32, frac: u32) -> i32 {
    let shift = 30 - frac;
    (v + (1 << (shift - 1))) >> shift
}

/// The k with |x| 2^k in [1/2, 1) for the bits `x` of a fixed-point number (0 for zero).
pub fn unit_exponent<T: FracBits>(x: i32) -> i32 {
    let a = x.unsigned_abs();
    if a == 0 {
        return 0;
    }
    // The highest set bit is 31 - lz; a value in [1/2, 1) has it at FRAC - 1.
    T::FRAC as i32 - 1 - (31 - leading_zeros(a) as i32)
}

/// x 2^k of the bits of a fixed-point number: a shift, rounded to nearest (ties up) for
/// k < 0 and saturated for k > 0. In 32 bits: on the M0 a variable 64-bit shift is a call
/// (`__aeabi_lasr`, `__aeabi_llsl`), and the solver scales by powers of two in its loops.
pub fn scale_by_power_of_two(x: i32, k: i32) -> i32 {
    if k >= 0 {
        // x 2^k fits exactly when x lies between the limits shifted back.
        let k = k.min(31) as u32;
        if x > i32::MAX >> k {
            i32::MAX
        } else if x < i32::MIN >> k {
            i32::MIN
        } else {
            x << k
        }
    } else if k < -31 {
        // |x| <= 2^31, at most half of 2^-k: rounds to 0 (the one tie, -2^31 at k = -32,
        // up to 0).
        0
    } else {
        // floor(x / 2^k + 1/2): the floor, plus one when the first bit shifted out is set.
        let k = (-k) as u32;
        (x >> k) + ((x >> (k - 1)) & 1)
    }
}

/// The constants of the argument reduction of [`sin_cos`] for `T::FRAC` fractional bits.
struct Reduction<T>(PhantomData<T>);

impl<T: FracBits> Reduction<T> {
    /// pi/2 * 2^FRAC, rounded: the high part of pi/2.
    const PIO2_HI: i32 = {
        let x = core::f64::consts::FRAC_PI_2 * (1u32 << T::FRAC) as f64;
        (x + 0.5) as i32
    };
    /// What the high part leaves of pi/2, in Q30 of radians (at most 2^(29-FRAC)).
    const PIO2_LO: i32 = {
        let x = core::f64::consts::FRAC_PI_2 * (1u32 << T::FRAC) as f64;
        // Exact in f64: both terms are within one of each other's magnitude.
        let rest = x - Self::PIO2_HI as f64;
        let scaled = rest * (1u32 << (30 - T::FRAC)) as f64;
        (if scaled >= 0.0 {
            scaled + 0.5
        } else {
            scaled - 0.5
        }) as i32
    };
}

/// 2/pi in Q31.
const TWO_OVER_PI_Q31: i32 = 1_367_130_551;

/// `(sin x, cos x)` of the bits of a fixed-point angle, in the same format.
///
/// x = k pi/2 + r with |r| <= pi/4 + 1e-9: k from a Q31 2/pi, r from pi/2 in two parts (the
/// high part exact in `FRAC` bits, the rest in Q30), so r is within 2^-31 |k| of exact
/// (below 1e-8 for |x| < 40 rad). Then libm's single-precision kernels (`__sindf`,
/// `__cosdf`: degree 9 and 8, errors 2^-37.5 and 2^-34.1) evaluated in Q30, and the
/// quadrant of k.
///
/// Accuracy: within 6e-8 of the exact values before the final rounding to `FRAC` bits, so
/// within half a unit in the last place plus 6e-8 (tested below 1.0 ulp for I16F16 and
/// below 6e-8 + 0.5 ulp for I8F24 over their ranges against `f64`).
pub fn sin_cos<T: FracBits>(x: i32) -> (i32, i32) {
    // The kernels' own result at zero, without them: the seed's experiments hold pitch
    // and roll at zero, two angles of every Cartesian sample.
    if x == 0 {
        return (0, 1 << T::FRAC);
    }
    const S1: i32 = q30(-0.16666666641626524);
    const S2: i32 = q30(0.008333329385889463);
    const S3: i32 = q30(-0.00019839334836096632);
    const S4: i32 = q30(0.000002718311493989822);
    const C0: i32 = q30(-0.499999997251031);
    const C1: i32 = q30(0.04166662332373906);
    const C2: i32 = q30(-0.001388676377460993);
    const C3: i32 = q30(0.00002439044879627741);
    let f = T::FRAC;
    // x (2/pi) / 2 in units of 2^-FRAC, then k = round(x 2/pi).
    let t = mulhi(x, TWO_OVER_PI_Q31);
    let k = (t + (1 << (f - 2))) >> (f - 1);
    // k pi/2 is near x, so the wrapped difference is the true one.
    let r_hi = x.wrapping_sub(k.wrapping_mul(Reduction::<T>::PIO2_HI));
    // |k PIO2_LO| < 0.64 2^(60 - 2 FRAC) < 2^31 for FRAC >= 15, and |r_hi| 2^(30-FRAC) < 2.
    let r = (r_hi << (30 - f)) - k * Reduction::<T>::PIO2_LO;
    let z = mul30(r, r);
    let s = r + mul30(mul30(r, z), S1 + mul30(z, S2 + mul30(z, S3 + mul30(z, S4))));
    let c = ONE + mul30(z, C0) + mul30(mul30(z, z), C1 + mul30(z, C2 + mul30(z, C3)));
    let (s, c) = (q30_to(s, f), q30_to(c, f));
    match k & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// atan t for t in [-1, 1] in Q30, in Q30 (so in [-pi/4, pi/4]).
///
/// The odd minimax polynomial of degree 17 of Abramowitz and Stegun 4.4.49 (error 2e-8 on
/// [-1, 1]) in Q30: within 7e-8 of atan t.
fn atan_q30(t: i32) -> i32 {
    const A: [i32; 8] = [
        q30(-0.3333314528),
        q30(0.1999355085),
        q30(-0.1420889944),
        q30(0.1065626393),
        q30(-0.07528964),
        q30(0.0429096138),
        q30(-0.0161657367),
        q30(0.0028662257),
    ];
    let z = mul30(t, t);
    // Horner from the highest coefficient down.
    let p = A.iter().rev().fold(0, |p, &a| a + mul30(z, p));
    t + mul30(mul30(t, z), p)
}

/// n / d in Q30 for 0 <= n <= d, d > 0 (so in [0, 1]), without a divide: d is normalised to
/// E in [1, 2) and n multiplied by [`recip_q30`] of it.
///
/// Within 3e-8 of n / d.
fn div_q30(n: u32, d: u32) -> i32 {
    if d == 0 {
        return 0;
    }
    let (n, d) = if d >= 1 << 31 {
        (n >> 1, d >> 1)
    } else {
        (n, d)
    };
    let s = leading_zeros(d) - 1;
    // e in [2^30, 2^31): E in Q30. n << s <= e.
    let e = (d << s) as i32;
    let m = (n.min(d) << s) as i32;
    mul30(m, recip_q30(e)).clamp(0, ONE)
}

/// 1/m in Q30 at the middle m of each 64th of [1, 2): the seeds of [`recip_q30`].
#[allow(
    clippy::indexing_slicing,
    reason = "evaluated at compile time, over the table's own length"
)]
const RECIP_SEEDS: [i32; 64] = {
    let mut t = [0; 64];
    let mut i = 0;
    while i < 64 {
        t[i] = q30(1.0 / (1.0 + (i as f64 + 0.5) / 64.0));
        i += 1;
    }
    t
};

/// 1/E in Q30 for E in Q30 in [1, 2) (so in (0.5, 1]): two Newton steps from the table's
/// value at the middle of E's 64th (relative error at most 1/129, then 6.0e-5, 3.6e-9):
/// four products where a linear seed needed seven. Within 2e-8 of 1/E.
fn recip_q30(e: i32) -> i32 {
    // E's top six fractional bits pick the seed; the mask keeps the index in the table.
    let seed = RECIP_SEEDS.get(((e >> 24) & 63) as usize).copied();
    let mut y = seed.unwrap_or(ONE);
    for _ in 0..2 {
        y += mul30(y, ONE - mul30(e, y));
    }
    y
}

/// A nonzero magnitude `a` as `(e, s)` with `a = e 2^-s` and `e` in [2^30, 2^31): E = e in
/// Q30 in [1, 2) for [`recip_q30`]. `a = 2^31` is the one case with `s = -1`.
#[inline(always)]
fn normalised(a: u32) -> (i32, i32) {
    if a >= 1 << 31 {
        ((a >> 1) as i32, -1)
    } else {
        let s = leading_zeros(a) as i32 - 1;
        ((a << s) as i32, s)
    }
}

/// 1/x of the bits of a fixed-point number, in the same format, saturated at the largest
/// magnitude (also for x = 0, where `/` would panic): |x| normalised to E in [1, 2) for
/// `recip_q30`, then scaled back.
///
/// Within half a unit in the last place plus a relative 3e-8. For I16F16 that is 1/x
/// within one unit wherever |1/x| <= 256, against 200 to 300 instructions of a `/` on the
/// M0 (a 64-bit division).
pub fn reciprocal<T: FracBits>(x: i32) -> i32 {
    let a = x.unsigned_abs();
    if a == 0 {
        return i32::MAX;
    }
    let (e, s) = normalised(a);
    let y = recip_q30(e) as u32;
    // 2^(2 FRAC) / |x| = y 2^(2 FRAC + s - 60).
    let shift = 60 - 2 * T::FRAC as i32 - s;
    let magnitude = if shift <= 0 {
        if shift < -1 || y > (i32::MAX as u32) >> 1 {
            i32::MAX as u32
        } else {
            y << (-shift) as u32
        }
    } else if shift >= 32 {
        0
    } else {
        let shift = shift as u32;
        (y + (1 << (shift - 1))) >> shift
    };
    let magnitude = magnitude.min(i32::MAX as u32) as i32;
    if x < 0 { -magnitude } else { magnitude }
}

/// n/d of the bits of two fixed-point numbers, in the same format, as the fixed crate's `/`
/// computes it (`(n << FRAC) / d` in 64 bits, truncated toward zero) wherever that does not
/// overflow; saturated where it does, and for d = 0 (0/0 is 0), where `/` panics. For the
/// few divisions off the tick's path that keep `/`'s exact bits (a motion's step count, its
/// approach's duration, a stop's step): [`quotient`] is the fast one.
pub fn ratio<T: FracBits>(n: i32, d: i32) -> i32 {
    if d == 0 {
        return match n {
            0 => 0,
            n if n > 0 => i32::MAX,
            _ => i32::MIN,
        };
    }
    // |n 2^FRAC| < 2^62, so the quotient cannot overflow i64 (wrapping_div only differs
    // from `/` at i64::MIN / -1).
    saturate((i64::from(n) << T::FRAC).wrapping_div(i64::from(d)))
}

/// n/d of the bits of two fixed-point numbers, in the same format, rounded to nearest and
/// saturated (also for d = 0, where `/` would panic; 0/0 is 0): |d| normalised to E in
/// [1, 2) for `recip_q30`, then one exact 64-bit product with n and a shift.
///
/// Within half a unit in the last place plus a relative 4e-8 (the reciprocal's 2e-8 of a
/// value in (1/2, 1]), against 200 to 300 instructions of a `/` on the M0 (a 64-bit
/// division): about half as many.
// Not inlined: inlined copies grew the M0 image by 2.8 KB, for 1.4 % of its Cartesian tick.
#[inline(never)]
pub fn quotient<T: FracBits>(n: i32, d: i32) -> i32 {
    // Zero over anything is zero, as the reciprocal's product gives it.
    if n == 0 {
        return 0;
    }
    Divisor::new::<T>(d).divide(n)
}

/// A divisor of [`quotient`] with its reciprocal taken: one reciprocal for the quotients
/// of several numerators by it, each the same bits as [`quotient`]'s.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Divisor {
    /// 2^60 / E in Q30, where |d| = E 2^-s (above 2^29); 0 for d = 0.
    y: i32,
    /// 60 - FRAC - s: at least 2 for every supported format.
    shift: u32,
    negative: bool,
}

impl Divisor {
    /// The divisor `d` (the bits of a number with `T::FRAC` fractional bits).
    pub fn new<T: FracBits>(d: i32) -> Self {
        let a = d.unsigned_abs();
        if a == 0 {
            return Divisor {
                y: 0,
                shift: 0,
                negative: false,
            };
        }
        let (e, s) = normalised(a);
        Divisor {
            y: recip_q30(e),
            shift: (60 - T::FRAC as i32 - s) as u32,
            negative: d < 0,
        }
    }

    /// n / d, rounded to nearest and saturated (0 / 0 is 0, n / 0 the largest magnitude of
    /// n's sign).
    pub fn divide(&self, n: i32) -> i32 {
        if self.y == 0 {
            return match n {
                0 => 0,
                n if n > 0 => i32::MAX,
                _ => i32::MIN,
            };
        }
        // n 2^FRAC / |d| = n y 2^(FRAC + s - 60). Rounded as (x + 2^(k-1)) >> k, written
        // (x >> (k-1) + 1) >> 1: the same bits with one variable shift instead of two, and
        // that one of the two words (`shift_right`).
        let magnitude = (shift_right(widening_mul(n, self.y), self.shift - 1) + 1) >> 1;
        saturate(if self.negative { -magnitude } else { magnitude })
    }
}

/// `x >> k` for `k` in 1..64, by 32-bit shifts of the two words: on the M0 a variable
/// 64-bit shift is a call (`__aeabi_lasr`).
#[inline(always)]
fn shift_right(x: i64, k: u32) -> i64 {
    let (high, low) = ((x >> 32) as i32, x as u32);
    if k < 32 {
        let low = (low >> k) | ((high as u32) << (32 - k));
        (i64::from(high >> k) << 32) | i64::from(low)
    } else {
        i64::from(high >> (k - 32))
    }
}

/// `us` microseconds in seconds, as the bits of a number with `T::FRAC` fractional bits,
/// rounded to nearest and saturated: integer arithmetic, where the default path multiplies
/// in `f64` (soft double on a core without a double-precision FPU).
pub fn of_micros<T: FracBits>(us: u32) -> i32 {
    const MICROS: u64 = 1_000_000;
    let seconds = ((u64::from(us) << T::FRAC) + MICROS / 2) / MICROS;
    seconds.min(i32::MAX as u64) as i32
}

/// pi/2 in Q30.
const PIO2_Q30: i32 = q30(core::f64::consts::FRAC_PI_2);

/// atan(ay / ax) in Q30, in [0, pi/2], for magnitudes in any common scale (0 when ay is
/// zero, ax too): atan of the ratio of the smaller to the larger, reflected about pi/4 when
/// ay > ax.
///
/// Within 1e-7 of the exact angle.
fn atan2_q30(ay: u32, ax: u32) -> i32 {
    if ay <= ax {
        // On an axis (zero for both zero): what the kernels give, without them.
        if ay == 0 {
            return 0;
        }
        atan_q30(div_q30(ay, ax))
    } else {
        PIO2_Q30 - atan_q30(div_q30(ax, ay))
    }
}

/// The angle in [0, pi/2] of (|x|, |y|) in `T::FRAC` fractional bits, rounded (zero when
/// both are zero). The caller places it in its quadrant.
///
/// Within half a unit in the last place plus 1e-7 of the exact angle.
pub fn atan2_first_quadrant<T: FracBits>(y: i32, x: i32) -> i32 {
    q30_to(atan2_q30(y.unsigned_abs(), x.unsigned_abs()), T::FRAC)
}

/// The four-quadrant angle of (x, y) in `T::FRAC` fractional bits (zero when both are
/// zero): the first-quadrant angle in Q30, reflected about pi/2 in Q29 for x < 0 and
/// rounded once, so that the rounding of pi adds nothing.
///
/// Within half a unit in the last place plus 1e-7 of the exact angle.
// Not inlined: a few calls a tick; inlined, its copies and `sqrt`'s took 2.4 KB on the M0.
#[inline(never)]
pub fn atan2<T: FracBits>(y: i32, x: i32) -> i32 {
    in_quadrant::<T>(atan2_q30(y.unsigned_abs(), x.unsigned_abs()), y < 0, x < 0)
}

/// `(atan2(y, x), atan2(y, -x))` for x > `i32::MIN`, [`atan2`]'s bits: both angles place
/// one first-quadrant angle, so the pair costs one arctangent and one division.
#[inline(never)]
pub fn atan2_mirrored<T: FracBits>(y: i32, x: i32) -> (i32, i32) {
    let base = atan2_q30(y.unsigned_abs(), x.unsigned_abs());
    (
        in_quadrant::<T>(base, y < 0, x < 0),
        in_quadrant::<T>(base, y < 0, x > 0),
    )
}

/// The first-quadrant angle `base` (Q30) placed in its quadrant, in `T::FRAC` fractional
/// bits: reflected about pi/2 in Q29 when x is negative, rounded once, negated when y is.
#[inline]
fn in_quadrant<T: FracBits>(base: i32, y_negative: bool, x_negative: bool) -> i32 {
    const PI_Q29: i32 = (core::f64::consts::PI * (1u32 << 29) as f64 + 0.5) as i32;
    let angle = if x_negative {
        let shift = 29 - T::FRAC;
        (PI_Q29 - (base >> 1) + (1 << (shift - 1))) >> shift
    } else {
        q30_to(base, T::FRAC)
    };
    if y_negative { -angle } else { angle }
}

/// 1/sqrt(v) in Q30 for v in Q30 in [0.5, 2): a quadratic estimate on [1, 2) (minimax,
/// relative error 3.2e-3; on [0.5, 1) taken at 2v and scaled by sqrt 2), then two Newton
/// steps (1.5e-5, 3.5e-10).
fn inverse_sqrt_q30(v: i32) -> i32 {
    const C0: i32 = q30(1.579_638_646_176_256_8);
    const C1: i32 = q30(-0.730_513_694_303_172);
    const C2: i32 = q30(0.147_687_375_897_001_65);
    const SQRT_2: i32 = q30(core::f64::consts::SQRT_2);
    let mut y = if v >= ONE {
        C0 + mul30(v, C1 + mul30(v, C2))
    } else {
        let w = v << 1;
        mul30(C0 + mul30(w, C1 + mul30(w, C2)), SQRT_2)
    };
    for _ in 0..2 {
        // y += y (1 - v y^2) / 2, with v y formed first so that no product reaches 2.
        let t = mul30(mul30(v, y), y);
        y += mul30(y, (ONE - t) >> 1);
    }
    y
}

/// sqrt(v) in Q30 for v in Q30 in [0.5, 2): v [`inverse_sqrt_q30`]. Within 4e-8 of
/// sqrt(v).
fn sqrt_q30(v: i32) -> i32 {
    mul30(v, inverse_sqrt_q30(v))
}

/// A nonzero u with `frac` fractional bits (`frac` <= 30) as `(v, h)` for [`sqrt_q30`]:
/// v in Q30 in [0.5, 2) with sqrt(u 2^frac) = sqrt(v / 2^30) 2^h. u is normalised by an
/// even power of two (its lowest bit dropped when that takes a step down).
fn root_normalised(u: u32, frac: u32) -> (i32, u32) {
    // u 2^s in [2^30, 2^31), or one step lower so that 30 + frac - s is even.
    let s0 = leading_zeros(u) as i32 - 1;
    let s = if (30 + frac as i32 - s0) % 2 == 0 {
        s0
    } else {
        s0 - 1
    };
    let v = if s >= 0 { u << s } else { u >> 1 } as i32;
    (v, ((30 + frac as i32 - s) / 2) as u32)
}

/// `x / 2^shift` rounded to nearest (`shift` < 32).
#[inline(always)]
fn rounded_shift(x: u32, shift: u32) -> u32 {
    if shift == 0 {
        x
    } else {
        (x + (1 << (shift - 1))) >> shift
    }
}

/// sqrt(u / 2^frac) in `frac` fractional bits, rounded (`frac` <= 30), by [`sqrt_q30`] on
/// u normalised ([`root_normalised`]).
fn sqrt_frac(u: u32, frac: u32) -> u32 {
    if u == 0 {
        return 0;
    }
    let (v, h) = root_normalised(u, frac);
    rounded_shift(sqrt_q30(v) as u32, 30 - h)
}

/// Square root of the bits of a fixed-point number, in the same format; zero for x <= 0.
///
/// Exact to half a unit in the last place plus a relative 4e-8 (for I16F16 that is within
/// one unit over the whole range, tested against `f64`). When `FRAC` is odd and x >= 2^30
/// units, the lowest bit of x is dropped first.
// Not inlined: a few calls a tick; inlined, its copies and `atan2`'s took 2.4 KB on the M0.
#[inline(never)]
pub fn sqrt<T: FracBits>(x: i32) -> i32 {
    if x <= 0 {
        return 0;
    }
    sqrt_frac(x as u32, T::FRAC) as i32
}

/// sqrt(x) and 1/sqrt(x) of the bits of a fixed-point number, in the same format: what a
/// Cholesky pivot needs, from one inverse square root (a [`reciprocal`] of the root would
/// cost as much again). `(0, i32::MAX)` for x <= 0, as `reciprocal(sqrt(x))` gives.
///
/// The root has [`sqrt`]'s bits. The reciprocal is that of the exact root, not of the
/// rounded one: within half a unit in the last place plus a relative 4e-8, saturated at the
/// largest value.
pub fn root_and_reciprocal<T: FracBits>(x: i32) -> (i32, i32) {
    if x <= 0 {
        return (0, i32::MAX);
    }
    let (v, h) = root_normalised(x as u32, T::FRAC);
    let y = inverse_sqrt_q30(v);
    let root = rounded_shift(mul30(v, y) as u32, 30 - h) as i32;
    // 2^(2 FRAC) / sqrt(x 2^FRAC) = y 2^(2 FRAC - h - 30).
    let shift = 30 + h as i32 - 2 * T::FRAC as i32;
    let reciprocal = if shift >= 0 {
        rounded_shift(y as u32, shift as u32) as i32
    } else {
        // y < 2^31 / sqrt 2: one doubling can overflow, two always do.
        let up = (-shift) as u32;
        if up >= 2 || y > i32::MAX >> 1 {
            i32::MAX
        } else {
            y << up
        }
    };
    (root, reciprocal)
}

/// sqrt(a^2 + b^2) of the bits of two fixed-point numbers, in the same format, saturated at
/// the largest value: big sqrt(1 + (small / big)^2) with the ratio and the root in Q30 and
/// one 64-bit product at the end.
///
/// Within half a unit in the last place plus a relative 1.2e-7.
pub fn hypot(a: i32, b: i32) -> i32 {
    const SQRT_2: i32 = q30(core::f64::consts::SQRT_2);
    let (a, b) = (a.unsigned_abs(), b.unsigned_abs());
    let (big, small) = if a >= b { (a, b) } else { (b, a) };
    if big == 0 {
        return 0;
    }
    let r = div_q30(small, big);
    // (1 + r^2) / 2 in [0.5, 1]: the root of twice it is sqrt 2 times its root.
    let w_half = (ONE >> 1) + (mul30(r, r) >> 1);
    let g = mul30(sqrt_q30(w_half), SQRT_2);
    let h = (u64::from(big) * g as u64 + (1 << 29)) >> 30;
    h.min(i32::MAX as u64) as i32
}

/// asin x of the bits of a fixed-point number in [-1, 1] (clamped there), in the same
/// format: atan2(x, sqrt(1 - x) sqrt(1 + x)) in Q30. 1 - x is exact and its root is taken
/// after normalisation, so the cosine keeps its relative precision near |x| = 1 (where a
/// radicand formed in Q30 would lose it).
///
/// Within half a unit in the last place plus 1.5e-7 of the exact value.
pub fn asin<T: FracBits>(x: i32) -> i32 {
    let (s, c) = sine_cosine_q30::<T>(x);
    let angle = q30_to(atan2_q30(s, c), T::FRAC);
    if x < 0 { -angle } else { angle }
}

/// acos x of the bits of a fixed-point number in [-1, 1] (clamped there), in the same
/// format: atan2(sqrt(1 - x) sqrt(1 + x), |x|) as in [`asin`], reflected about pi/2 for
/// x < 0 in Q29 and rounded once.
///
/// Within half a unit in the last place plus 1.5e-7 of the exact value.
pub fn acos<T: FracBits>(x: i32) -> i32 {
    const PI_Q29: i32 = (core::f64::consts::PI * (1u32 << 29) as f64 + 0.5) as i32;
    let (s, c) = sine_cosine_q30::<T>(x);
    let base = atan2_q30(c, s);
    if x < 0 {
        let shift = 29 - T::FRAC;
        (PI_Q29 - (base >> 1) + (1 << (shift - 1))) >> shift
    } else {
        q30_to(base, T::FRAC)
    }
}

/// |x| clamped to 1 and sqrt(1 - x^2), both in Q30, from the bits of a fixed-point number:
/// 1 - |x| is exact and its root is taken after normalisation.
fn sine_cosine_q30<T: FracBits>(x: i32) -> (u32, u32) {
    const SQRT_2: i32 = q30(core::f64::consts::SQRT_2);
    let f = T::FRAC;
    let xq = (x.unsigned_abs().min(1 << f) << (30 - f)) as i32;
    let root_1mx = sqrt_frac((ONE - xq) as u32, 30) as i32;
    // sqrt(1 + x) = sqrt 2 sqrt((1 + x) / 2), the argument in [0.5, 1].
    let root_1px = mul30(sqrt_q30((ONE >> 1) + (xq >> 1)), SQRT_2);
    (xq as u32, mul30(root_1mx, root_1px).max(0) as u32)
}

/// The bits of the fixed-point number nearest to `x` (ties to even, as `fixed`'s `from_num`
/// does), saturated at the largest magnitude; NaN gives 0. Decodes the `f32` bits: no soft
/// float operation, no `f64`.
// Not inlined: the wire's values convert at a dozen places, mostly once per request; inlined,
// the copies took 6.2 KB of the M0 image.
#[inline(never)]
pub fn of_f32<T: FracBits>(x: f32) -> i32 {
    let bits = x.to_bits();
    let negative = bits >> 31 == 1;
    let exponent = ((bits >> 23) & 0xff) as i32;
    let mantissa = bits & 0x007f_ffff;
    if exponent == 0xff && mantissa != 0 {
        return 0;
    }
    // Subnormals are far below the resolution of every fixed type here.
    if exponent == 0 {
        return 0;
    }
    // |x| 2^FRAC = m 2^shift.
    let m = mantissa | 0x0080_0000;
    let shift = exponent - 150 + T::FRAC as i32;
    let magnitude = if shift >= 0 {
        // m < 2^24: up to a shift of 7 the product stays below 2^31.
        if shift > 7 {
            i32::MAX as u32
        } else {
            m << shift
        }
    } else if shift < -25 {
        0
    } else {
        let r = (-shift) as u32;
        let q = m >> r;
        let rest = m & ((1 << r) - 1);
        let half = 1 << (r - 1);
        if rest > half || (rest == half && q & 1 == 1) {
            q + 1
        } else {
            q
        }
    };
    let magnitude = magnitude.min(i32::MAX as u32) as i32;
    if negative { -magnitude } else { magnitude }
}

/// `bits / 2^FRAC` as the nearest `f32` (ties to even): the integer's own conversion,
/// then the exponent lowered by `FRAC` (exact: every nonzero value is at least 1 before).
pub fn as_f32<T: FracBits>(bits: i32) -> f32 {
    let f = bits as f32;
    if bits == 0 {
        return 0.0;
    }
    f32::from_bits(f.to_bits() - (T::FRAC << 23))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::advance_seed;
    use simba::scalar::{FixedI8F24, FixedI16F16};

    const U16: f64 = 1.0 / 65536.0;
    const U24: f64 = 1.0 / 16_777_216.0;

    fn val<T: FracBits>(bits: i32) -> f64 {
        bits as f64 / (1u64 << T::FRAC) as f64
    }

    #[test]
    fn frac_bits_match_the_types() {
        assert_eq!(FixedI16F16::from_num(1).to_bits(), 1 << FixedI16F16::FRAC);
        assert_eq!(FixedI8F24::from_num(1).to_bits(), 1 << FixedI8F24::FRAC);
        assert_eq!(
            simba::scalar::FixedI17F15::from_num(1).to_bits(),
            1 << simba::scalar::FixedI17F15::FRAC
        );
        assert_eq!(
            simba::scalar::FixedI4F28::from_num(1).to_bits(),
            1 << simba::scalar::FixedI4F28::FRAC
        );
    }

    #[test]
    fn leading_zeros_matches_the_library() {
        for k in 0..32 {
            for x in [
                1u32 << k,
                (1u32 << k) | 1,
                (1u32 << k).wrapping_mul(3) | (1 << k),
            ] {
                assert_eq!(leading_zeros(x), x.leading_zeros(), "{x:#x}");
            }
        }
        assert_eq!(leading_zeros(u32::MAX), 0);
    }

    #[test]
    fn reciprocal_is_within_half_an_ulp_and_a_relative_3e_8() {
        for bits in (1..i32::MAX - 7919)
            .step_by(7919)
            .chain(1..70_000)
            .flat_map(|b| [b, -b])
        {
            for (got, frac) in [
                (reciprocal::<FixedI16F16>(bits), 16),
                (reciprocal::<FixedI8F24>(bits), 24),
                (reciprocal::<simba::scalar::FixedI17F15>(bits), 15),
            ] {
                let one = (1u64 << frac) as f64;
                let want = (one * one / bits as f64).clamp(-(i32::MAX as f64), i32::MAX as f64);
                let bound = 0.5 + 3e-8 * want.abs() + 1e-9;
                assert!(
                    (got as f64 - want).abs() < bound,
                    "{bits} {frac}: {got} vs {want}"
                );
            }
        }
        assert_eq!(reciprocal::<FixedI16F16>(0), i32::MAX);
        assert_eq!(reciprocal::<FixedI16F16>(2 << 16), 1 << 15);
        assert_eq!(reciprocal::<FixedI16F16>(-4 << 16), -(1 << 14));
        assert_eq!(reciprocal::<FixedI16F16>(i32::MIN), -2);
        assert_eq!(reciprocal::<FixedI16F16>(1), i32::MAX);
    }

    /// Exact reference: the rational n 2^frac / d, rounded to nearest, in f64 from i128.
    fn exact_quotient(n: i32, d: i32, frac: u32) -> f64 {
        (i128::from(n) << frac) as f64 / d as f64
    }

    #[test]
    fn ratio_gives_the_bits_of_slash_and_saturates_where_it_would_fail() {
        let mut seed = 5u64;
        for i in 0..200_000 {
            advance_seed(&mut seed);
            // Quotients in range: a numerator below the divisor times 2^15 (I16F16).
            let d = (seed as i32) | 1;
            let n = if i % 2 == 0 {
                (seed >> 40) as i32 - (1 << 23)
            } else {
                ((seed >> 32) as i32) >> 2
            };
            let (x, y) = (FixedI16F16::from_bits(n), FixedI16F16::from_bits(d));
            if let Some(q) = x.0.checked_div(y.0) {
                assert_eq!(ratio::<FixedI16F16>(n, d), q.to_bits(), "{n} / {d}");
            }
        }
        assert_eq!(ratio::<FixedI16F16>(3 << 16, 2 << 16), 3 << 15);
        assert_eq!(ratio::<FixedI16F16>(-7, 2 << 16), -3);
        assert_eq!(ratio::<FixedI16F16>(1 << 30, 1), i32::MAX);
        assert_eq!(ratio::<FixedI16F16>(-(1 << 30), 1), i32::MIN);
        assert_eq!(ratio::<FixedI16F16>(1, 0), i32::MAX);
        assert_eq!(ratio::<FixedI16F16>(-1, 0), i32::MIN);
        assert_eq!(ratio::<FixedI16F16>(0, 0), 0);
    }

    #[test]
    fn quotient_is_within_half_an_ulp_and_a_relative_4e_8() {
        let mut seed = 11u64;
        for i in 0..300_000 {
            advance_seed(&mut seed);
            // Wide operands, then ones of the solver's sizes (|x| < 2^8 in I16F16).
            let (n, d) = if i % 2 == 0 {
                ((seed >> 32) as i32, seed as i32)
            } else {
                ((seed >> 40) as i32 - (1 << 23), (seed as i32) >> 8)
            };
            if d == 0 {
                continue;
            }
            for (got, frac) in [
                (quotient::<FixedI16F16>(n, d), 16),
                (quotient::<FixedI8F24>(n, d), 24),
                (quotient::<simba::scalar::FixedI17F15>(n, d), 15),
                (quotient::<simba::scalar::FixedI4F28>(n, d), 28),
            ] {
                let want = exact_quotient(n, d, frac);
                let clamped = want.clamp(i32::MIN as f64, i32::MAX as f64);
                let bound = 0.5 + 4e-8 * clamped.abs() + 1e-9;
                assert!(
                    (got as f64 - clamped).abs() <= bound,
                    "{n} / {d} at {frac} bits: {got} vs {want}"
                );
            }
        }
        assert_eq!(quotient::<FixedI16F16>(3 << 16, 2 << 16), 3 << 15);
        assert_eq!(quotient::<FixedI16F16>(-1 << 16, 4 << 16), -(1 << 14));
        assert_eq!(quotient::<FixedI16F16>(1 << 16, 0), i32::MAX);
        assert_eq!(quotient::<FixedI16F16>(-1, 0), i32::MIN);
        assert_eq!(quotient::<FixedI16F16>(0, 0), 0);
        assert_eq!(quotient::<FixedI16F16>(i32::MAX, 1), i32::MAX);
        assert_eq!(quotient::<FixedI16F16>(1 << 16, i32::MIN), -2);
    }

    /// `times` against the `fixed` crate's `*`, over operands whose product is in range
    /// (outside it both panic in debug builds).
    fn times_is_star<T: FracBits + crate::scalar::Real>(wrap: fn(i32) -> T, bits: fn(T) -> i32) {
        let mut seed = 29u64;
        let edges = [
            0,
            1,
            -1,
            0xffff,
            0x1_0000,
            -0x1_0000,
            1 << T::FRAC,
            -(1 << T::FRAC),
        ];
        let mut pairs: heapless::Vec<(i32, i32), 64> = heapless::Vec::new();
        for a in edges {
            for b in edges {
                let _ = pairs.push((a, b));
            }
        }
        let random = (0..200_000).map(|_| {
            advance_seed(&mut seed);
            // Magnitudes up to 2^(16 + k) for k in 0..15: products from tiny to the edge.
            let k = (seed >> 60) as u32;
            ((seed >> 32) as i32 >> (15 - k), (seed as i32) >> (15 - k))
        });
        for (a, b) in pairs.into_iter().chain(random) {
            let exact = (i64::from(a) * i64::from(b)) >> T::FRAC;
            if i32::try_from(exact).is_err() {
                continue;
            }
            let (x, y) = (wrap(a), wrap(b));
            assert_eq!(bits(x.times(y)), bits(x * y), "{a} {b}");
        }
    }

    #[test]
    fn times_gives_the_bits_of_star() {
        times_is_star::<crate::scalar::Fixed>(
            crate::scalar::Fixed::from_bits,
            crate::scalar::Fixed::to_bits,
        );
        times_is_star::<FixedI16F16>(FixedI16F16::from_bits, FixedI16F16::to_bits);
        times_is_star::<FixedI8F24>(FixedI8F24::from_bits, FixedI8F24::to_bits);
    }

    /// Every pair of the edges and random operands of every magnitude, products in range or
    /// not: the shifted product's bits are the exact product's, shifted and wrapped.
    fn shifted_product_is_the_exact_one_wrapped<T: FracBits>() {
        let mut seed = 31u64;
        let edges = [
            0,
            1,
            -1,
            0xffff,
            0x1_0000,
            -0x1_0000,
            0x7fff_0000,
            i32::MAX,
            i32::MIN,
        ];
        let random = (0..200_000).map(|_| {
            advance_seed(&mut seed);
            let k = (seed >> 59) as u32;
            ((seed >> 32) as i32 >> (k % 31), (seed as i32) >> (k / 2))
        });
        let pairs = edges
            .iter()
            .flat_map(|&a| edges.iter().map(move |&b| (a, b)));
        for (a, b) in pairs.chain(random) {
            let exact = ((i64::from(a) * i64::from(b)) >> T::FRAC) as i32;
            assert_eq!(
                shifted_product::<T>(a, b),
                exact,
                "{a} {b}, {} bits",
                T::FRAC
            );
        }
    }

    #[test]
    fn the_shifted_product_is_the_exact_product_shifted_and_wrapped() {
        shifted_product_is_the_exact_one_wrapped::<simba::scalar::FixedI17F15>();
        shifted_product_is_the_exact_one_wrapped::<FixedI16F16>();
        shifted_product_is_the_exact_one_wrapped::<crate::scalar::Fixed>();
        shifted_product_is_the_exact_one_wrapped::<FixedI8F24>();
        shifted_product_is_the_exact_one_wrapped::<simba::scalar::FixedI4F28>();
    }

    #[test]
    fn scaling_by_a_power_of_two_rounds_to_nearest_and_saturates() {
        let mut seed = 37u64;
        let edges = [
            0,
            1,
            -1,
            2,
            -2,
            3,
            -3,
            0x4000_0000,
            -0x4000_0000,
            i32::MAX,
            i32::MIN,
        ];
        let random = (0..100_000).map(|_| {
            advance_seed(&mut seed);
            (seed >> 32) as i32 >> ((seed >> 27) % 32)
        });
        for x in edges.into_iter().chain(random) {
            for k in -40..=40 {
                // x 2^k exactly in 128 bits, then rounded half up and saturated.
                let exact = if k >= 0 {
                    i128::from(x) << k
                } else {
                    (i128::from(x) + (1i128 << (-k - 1))) >> -k
                };
                let want = exact.clamp(i128::from(i32::MIN), i128::from(i32::MAX)) as i32;
                assert_eq!(scale_by_power_of_two(x, k), want, "{x} 2^{k}");
            }
        }
    }

    #[test]
    fn shift_right_is_the_arithmetic_shift() {
        let mut seed = 41u64;
        let edges = [
            0,
            1,
            -1,
            i64::MAX,
            i64::MIN,
            1 << 32,
            -(1 << 32),
            0xffff_ffff,
        ];
        let random = (0..100_000).map(|_| {
            advance_seed(&mut seed);
            (seed as i64) >> (seed >> 58)
        });
        for x in edges.into_iter().chain(random) {
            for k in 1..64 {
                assert_eq!(shift_right(x, k), x >> k, "{x} >> {k}");
            }
        }
    }

    #[test]
    fn the_product_of_halves_is_the_exact_product() {
        let mut seed = 13u64;
        let edges = [0, 1, -1, 0xffff, 0x1_0000, -0x1_0000, i32::MAX, i32::MIN];
        for a in edges {
            for b in edges {
                assert_eq!(
                    product_of_halves(a, b),
                    i64::from(a) * i64::from(b),
                    "{a} {b}"
                );
            }
        }
        for _ in 0..500_000 {
            advance_seed(&mut seed);
            let (a, b) = ((seed >> 32) as i32, seed as i32);
            assert_eq!(
                product_of_halves(a, b),
                i64::from(a) * i64::from(b),
                "{a} {b}"
            );
        }
    }

    #[test]
    fn sum_of_products_is_the_exact_sum_rounded_once() {
        let mut seed = 5u64;
        for i in 0..200_000 {
            let mut pairs = [(0i32, 0i32); 6];
            for p in pairs.iter_mut() {
                advance_seed(&mut seed);
                // Full-range factors for a single product, solver-sized ones for six.
                *p = if i % 3 == 0 {
                    ((seed >> 32) as i32, seed as i32)
                } else {
                    ((seed >> 40) as i32 - (1 << 23), (seed as i32) >> 8)
                };
            }
            let terms = if i % 3 == 0 { 1 } else { 6 };
            let start = (seed >> 13) as i32 >> 4;
            for subtract in [false, true] {
                let mut exact = i128::from(start) << 16;
                for &(x, y) in &pairs[..terms] {
                    let p = i128::from(x) * i128::from(y);
                    exact += if subtract { -p } else { p };
                }
                // Round half up, as an arithmetic shift of the sum plus one half does.
                let want = ((exact + (1 << 15)) >> 16).clamp(i32::MIN.into(), i32::MAX.into());
                let got =
                    sum_of_products::<FixedI16F16>(start, subtract, pairs[..terms].iter().copied());
                assert_eq!(
                    i128::from(got),
                    want,
                    "{start} {subtract} {:?}",
                    &pairs[..terms]
                );
            }
        }
    }

    #[test]
    fn of_micros_is_the_nearest_number_of_seconds() {
        for us in (0..u32::MAX - 99_991)
            .step_by(99_991)
            .chain([0, 1, 7, 20_000, 999_999])
        {
            for (got, frac) in [
                (of_micros::<FixedI16F16>(us), 16),
                (of_micros::<FixedI8F24>(us), 24),
            ] {
                let want = (us as f64 * 1e-6 * (1u64 << frac) as f64).min(i32::MAX as f64);
                assert!(
                    (got as f64 - want).abs() <= 0.5,
                    "{us} us at {frac} bits: {got} vs {want}"
                );
            }
        }
        // 20 ms is 1310.72 units of 2^-16 s.
        assert_eq!(of_micros::<FixedI16F16>(20_000), 1311);
        // 4295 s fits in I16F16; past 128 s, I8F24 saturates.
        assert_eq!(of_micros::<FixedI16F16>(u32::MAX), 281_474_977);
        assert_eq!(of_micros::<FixedI8F24>(u32::MAX), i32::MAX);
    }

    #[test]
    fn mulhi_is_within_two_units_below_the_exact_product() {
        let mut seed = 7u64;
        for _ in 0..200_000 {
            advance_seed(&mut seed);
            let a = (seed >> 32) as i32;
            let b = seed as i32;
            let exact = ((i64::from(a) * i64::from(b)) >> 32) as i32;
            let got = mulhi(a, b);
            assert!(
                (0..=2).contains(&(exact - got)),
                "{a} {b}: {got} vs {exact}"
            );
        }
    }

    fn sin_cos_worst<T: FracBits>(step: usize, max_bits: i32) -> f64 {
        let mut worst = 0.0f64;
        let mut bits = -max_bits;
        while bits <= max_bits {
            let (s, c) = sin_cos::<T>(bits);
            let x = val::<T>(bits);
            worst = worst
                .max((val::<T>(s) - x.sin()).abs())
                .max((val::<T>(c) - x.cos()).abs());
            bits = bits.saturating_add(step as i32);
            if bits == i32::MAX {
                break;
            }
        }
        worst
    }

    #[test]
    fn i16f16_sin_cos_is_within_one_ulp_of_f64() {
        // Every representable angle in [-8, 8], then a sparse sweep of the whole range.
        let dense = sin_cos_worst::<FixedI16F16>(1, 8 << 16);
        assert!(dense < 0.5 * U16 + 6e-8, "dense {dense:e}");
        let sparse = sin_cos_worst::<FixedI16F16>(9973, i32::MAX - 9973);
        // k pi/2 beyond 40 rad: the reduction adds up to 2^-31 |k| (1e-5 at 32767 rad).
        assert!(sparse < 0.5 * U16 + 1.1e-5, "sparse {sparse:e}");
        assert_eq!(sin_cos::<FixedI16F16>(0), (0, 1 << 16));
    }

    #[test]
    fn sin_cos_of_zero_is_zero_and_one_exactly_in_every_format() {
        // I16F16's is asserted with its accuracy above.
        assert_eq!(sin_cos::<simba::scalar::FixedI17F15>(0), (0, 1 << 15));
        assert_eq!(sin_cos::<simba::scalar::FixedI11F21>(0), (0, 1 << 21));
        assert_eq!(sin_cos::<FixedI8F24>(0), (0, 1 << 24));
        assert_eq!(sin_cos::<simba::scalar::FixedI4F28>(0), (0, 1 << 28));
    }

    #[test]
    fn i8f24_sin_cos_is_within_six_hundredths_of_a_micro_of_f64() {
        let worst = sin_cos_worst::<FixedI8F24>(3701, i32::MAX - 3701);
        assert!(worst < 0.5 * U24 + 6e-8, "{worst:e}");
    }

    #[test]
    fn recip_q30_is_within_2e_8_of_the_reciprocal() {
        let mut worst = 0.0f64;
        for e in (ONE..i32::MAX).step_by(97).chain([ONE, i32::MAX]) {
            let exact = (1u64 << 60) as f64 / f64::from(e);
            worst = worst.max((f64::from(recip_q30(e)) - exact).abs() / f64::from(ONE));
        }
        assert!(worst < 2e-8, "{worst:e}");
    }

    #[test]
    fn atan_q30_and_div_q30_are_within_their_stated_bounds() {
        let mut worst_atan = 0.0f64;
        for i in -(1 << 20)..=(1 << 20) {
            let t = i << 10;
            let got = atan_q30(t) as f64 / ONE as f64;
            worst_atan = worst_atan.max((got - (t as f64 / ONE as f64).atan()).abs());
        }
        assert!(worst_atan < 7e-8, "atan {worst_atan:e}");
        let mut worst_div = 0.0f64;
        let mut seed = 11u64;
        for _ in 0..200_000 {
            advance_seed(&mut seed);
            let d = ((seed >> 33) as u32).max(1) >> (seed as u32 % 31);
            let d = d.max(1);
            let n = ((seed >> 8) as u32 % 1_000_003) as u64 * u64::from(d) / 1_000_003;
            let got = div_q30(n as u32, d) as f64 / ONE as f64;
            worst_div = worst_div.max((got - n as f64 / f64::from(d)).abs());
        }
        assert!(worst_div < 3e-8, "div {worst_div:e}");
        assert!((0..32).contains(&(ONE - div_q30(u32::MAX, u32::MAX))));
        assert_eq!(div_q30(0, 5), 0);
    }

    #[test]
    fn i16f16_atan2_first_quadrant_is_within_one_ulp_of_f64() {
        let mut worst = 0.0f64;
        let mut seed = 3u64;
        for _ in 0..300_000 {
            advance_seed(&mut seed);
            // Magnitudes from 1 unit to the whole range, in every ratio.
            let y = ((seed >> 33) as i32) >> (seed % 31);
            let x = ((seed >> 1) as i32) >> ((seed >> 40) % 31);
            let got = val::<FixedI16F16>(atan2_first_quadrant::<FixedI16F16>(y, x));
            let want = if x == 0 && y == 0 {
                0.0
            } else {
                (y.unsigned_abs() as f64).atan2(x.unsigned_abs() as f64)
            };
            worst = worst.max((got - want).abs());
        }
        assert!(worst < 0.5 * U16 + 1e-7, "{worst:e}");
        assert_eq!(atan2_first_quadrant::<FixedI16F16>(0, 0), 0);
        assert_eq!(
            atan2_first_quadrant::<FixedI16F16>(i32::MIN, i32::MIN),
            51472
        );
    }

    #[test]
    fn the_mirrored_pair_is_atan2_of_the_point_and_of_its_mirror_image() {
        let mut seed = 9u64;
        let want = |y: i32, x: f64| {
            if y == 0 && x == 0.0 {
                0.0
            } else {
                (y as f64).atan2(x)
            }
        };
        let mut worst = 0.0f64;
        for _ in 0..300_000 {
            advance_seed(&mut seed);
            let y = ((seed >> 33) as i32) >> (seed % 31);
            let x = ((seed >> 1) as i32) >> ((seed >> 40) % 31);
            let x = x.max(i32::MIN + 1);
            let (a, b) = atan2_mirrored::<FixedI16F16>(y, x);
            assert_eq!(
                (a, b),
                (atan2::<FixedI16F16>(y, x), atan2::<FixedI16F16>(y, -x)),
                "{y} {x}"
            );
            let x = x as f64;
            worst = worst.max((val::<FixedI16F16>(a) - want(y, x)).abs());
            worst = worst.max((val::<FixedI16F16>(b) - want(y, -x)).abs());
        }
        assert!(worst < 0.5 * U16 + 1e-7, "{worst:e}");
        assert_eq!(atan2_mirrored::<FixedI16F16>(0, 0), (0, 0));
        assert_eq!(atan2_mirrored::<FixedI16F16>(0, 1 << 16), (0, 205887));
    }

    #[test]
    fn zero_over_any_divisor_is_zero() {
        for k in 0..31 {
            for d in [
                0,
                1i32 << k,
                -(1i32 << k),
                (1i32 << k) | 1,
                i32::MIN,
                i32::MAX,
            ] {
                assert_eq!(quotient::<FixedI16F16>(0, d), 0, "{d}");
                assert_eq!(quotient::<simba::scalar::FixedI11F21>(0, d), 0, "{d}");
            }
        }
    }

    #[test]
    fn a_point_on_the_x_axis_has_angle_zero_or_pi_exactly() {
        const PI_16: i32 = 205887;
        for k in 0..31 {
            for x in [1i32 << k, (1i32 << k) | 1, i32::MAX >> (30 - k)] {
                assert_eq!(atan2::<FixedI16F16>(0, x), 0, "{x}");
                assert_eq!(atan2::<FixedI16F16>(0, -x), PI_16, "{x}");
                assert_eq!(atan2_q30(0, x as u32), 0, "{x}");
            }
        }
    }

    #[test]
    fn sqrt_is_within_half_an_ulp_and_a_relative_4e_8() {
        for bits in (1..i32::MAX - 4999).step_by(4999).chain(1..100_000) {
            for (got, frac) in [
                (sqrt::<FixedI16F16>(bits), 16),
                (sqrt::<FixedI8F24>(bits), 24),
                (sqrt::<simba::scalar::FixedI17F15>(bits), 15),
            ] {
                let x = bits as f64 / (1u64 << frac) as f64;
                let want = x.sqrt() * (1u64 << frac) as f64;
                let bound = 0.5 + 4e-8 * want + 1e-9;
                // The dropped lowest bit (odd FRAC, large x) moves the root by < 2^-17 ulp.
                assert!(
                    (got as f64 - want).abs() < bound,
                    "{bits} {frac}: {got} vs {want}"
                );
            }
        }
        assert_eq!(sqrt::<FixedI16F16>(0), 0);
        assert_eq!(sqrt::<FixedI16F16>(-5), 0);
        assert_eq!(sqrt::<FixedI16F16>(4 << 16), 2 << 16);
        assert_eq!(sqrt::<FixedI16F16>(1 << 16), 1 << 16);
    }

    #[test]
    fn root_and_reciprocal_are_sqrts_bits_and_within_half_an_ulp_and_4e_8_of_its_reciprocal() {
        fn check<T: FracBits>(bits: i32) {
            let (root, reciprocal) = root_and_reciprocal::<T>(bits);
            assert_eq!(root, sqrt::<T>(bits), "{bits} {}", T::FRAC);
            let scale = (1u64 << T::FRAC) as f64;
            let want = scale / (bits as f64 / scale).sqrt();
            if want >= i32::MAX as f64 {
                assert_eq!(reciprocal, i32::MAX, "{bits} {}", T::FRAC);
            } else {
                assert!(
                    (reciprocal as f64 - want).abs() < 0.5 + 4e-8 * want,
                    "{bits} {}: {reciprocal} vs {want}",
                    T::FRAC
                );
            }
        }
        for bits in (1..i32::MAX - 4999).step_by(4999).chain(1..100_000) {
            check::<FixedI16F16>(bits);
            check::<simba::scalar::FixedI11F21>(bits);
            check::<FixedI8F24>(bits);
            check::<simba::scalar::FixedI17F15>(bits);
        }
        assert_eq!(root_and_reciprocal::<FixedI16F16>(0), (0, i32::MAX));
        assert_eq!(root_and_reciprocal::<FixedI16F16>(-5), (0, i32::MAX));
        assert_eq!(
            root_and_reciprocal::<FixedI16F16>(4 << 16),
            (2 << 16, 1 << 15)
        );
    }

    #[test]
    fn hypot_is_within_half_an_ulp_and_a_relative_1_2e_7() {
        let mut seed = 5u64;
        for _ in 0..300_000 {
            advance_seed(&mut seed);
            let a = ((seed >> 33) as i32) >> (seed % 31);
            let b = ((seed >> 1) as i32) >> ((seed >> 40) % 31);
            let want = (a as f64).hypot(b as f64);
            let got = hypot(a, b) as f64;
            let want = want.min(i32::MAX as f64);
            assert!(
                (got - want).abs() < 0.5 + 1.2e-7 * want,
                "{a} {b}: {got} vs {want}"
            );
        }
        assert_eq!(hypot(3 << 16, -4 << 16), 5 << 16);
        assert_eq!(hypot(0, 0), 0);
        assert_eq!(hypot(i32::MIN, i32::MIN), i32::MAX);
    }

    #[test]
    fn asin_is_within_half_an_ulp_and_1_5e_7() {
        let mut worst = 0.0f64;
        for bits in -(1 << 16)..=(1 << 16) {
            let got = val::<FixedI16F16>(asin::<FixedI16F16>(bits));
            worst = worst.max((got - val::<FixedI16F16>(bits).asin()).abs());
        }
        assert!(worst < 0.5 * U16 + 1.5e-7, "{worst:e}");
        let mut worst24 = 0.0f64;
        for bits in ((-(1 << 24))..=(1 << 24)).step_by(13) {
            let got = val::<FixedI8F24>(asin::<FixedI8F24>(bits));
            worst24 = worst24.max((got - val::<FixedI8F24>(bits).asin()).abs());
        }
        assert!(worst24 < 0.5 * U24 + 1.5e-7, "{worst24:e}");
        let mut worst_acos = 0.0f64;
        for bits in -(1 << 16)..=(1 << 16) {
            let got = val::<FixedI16F16>(acos::<FixedI16F16>(bits));
            worst_acos = worst_acos.max((got - val::<FixedI16F16>(bits).acos()).abs());
        }
        assert!(worst_acos < 0.5 * U16 + 1.5e-7, "acos {worst_acos:e}");
        assert_eq!(acos::<FixedI16F16>(-1 << 16), 205887);
        // Clamped outside [-1, 1].
        assert_eq!(asin::<FixedI16F16>(3 << 16), asin::<FixedI16F16>(1 << 16));
    }

    #[test]
    fn as_f32_is_the_nearest_f32_ties_to_even() {
        let mut seed = 3u64;
        let specials = [
            0,
            1,
            -1,
            i32::MAX,
            i32::MIN,
            0x0100_0001,
            0x0100_0003,
            -0x01ff_ffff,
        ];
        for i in 0..400_000u32 {
            advance_seed(&mut seed);
            // Full-width bits (ties and carries into the next power of two), then short ones.
            let bits = match i % 3 {
                0 => (seed >> 32) as i32,
                1 => (seed >> 32) as i32 >> (seed as u32 % 31),
                _ => specials[i as usize % specials.len()],
            };
            for (got, frac) in [
                (as_f32::<FixedI16F16>(bits), 16),
                (as_f32::<simba::scalar::FixedI11F21>(bits), 21),
                (as_f32::<FixedI8F24>(bits), 24),
            ] {
                // bits / 2^frac is exact in f64; `as f32` rounds it once, ties to even.
                let want = (f64::from(bits) / (1u64 << frac) as f64) as f32;
                assert_eq!(got.to_bits(), want.to_bits(), "{bits} at {frac} bits");
            }
        }
    }

    #[test]
    fn wire_conversions_agree_with_the_f64_path() {
        let mut seed = 9u64;
        for i in 0..400_000u32 {
            advance_seed(&mut seed);
            // Every exponent that matters, both signs, and exact ties.
            let x = if i % 4 == 0 {
                ((seed >> 40) as i32 - (1 << 23)) as f32 / 131072.0
            } else {
                let exponent = 100 + (seed >> 20) as u32 % 45;
                f32::from_bits(
                    ((seed >> 63) as u32) << 31
                        | exponent << 23
                        | ((seed >> 32) as u32 & 0x007f_ffff),
                )
            };
            if (f64::from(x) * 65536.0).abs() < 2.0e9 {
                let via_f64 = FixedI16F16::from_num(f64::from(x));
                assert_eq!(of_f32::<FixedI16F16>(x), via_f64.to_bits(), "{x:e}");
                assert_eq!(
                    as_f32::<FixedI16F16>(via_f64.to_bits()),
                    via_f64.0.to_num::<f64>() as f32
                );
            }
        }
        assert_eq!(of_f32::<FixedI16F16>(f32::NAN), 0);
        assert_eq!(of_f32::<FixedI16F16>(1.0e9), i32::MAX);
        assert_eq!(of_f32::<FixedI16F16>(-1.0e9), -i32::MAX);
        assert_eq!(of_f32::<FixedI16F16>(f32::INFINITY), i32::MAX);
        assert_eq!(as_f32::<FixedI16F16>(i32::MIN), -32768.0);
        assert_eq!(as_f32::<FixedI8F24>(1), U24 as f32);
    }
}
