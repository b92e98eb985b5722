//! The unit tests' pseudo-random numbers: 64-bit linear congruential generators (Knuth's
//! MMIX multiplier), so that every run of a test draws the same operands and
//! configurations.

/// Advances `seed` by the generator of increment 1, whose states the scalar and
/// fixed-point tests take their operands' bits from.
pub(crate) fn advance_seed(seed: &mut u64) {
    *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
}

/// Advances `seed` by the generator of increment 1442695040888963407 and returns a number
/// in [0, 1) from the state's top 53 bits: the kinematics and solver tests' configurations.
pub(crate) fn uniform(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}
