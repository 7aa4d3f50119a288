//! Portable, seedable random streams.
//!
//! Every random draw of a run comes from a [`Pcg64`] (a PCG generator, whose
//! output is fixed by its published algorithm, unlike `StdRng`) seeded from
//! `(experiment seed, run index, stream)`. Runs therefore do not depend on the
//! thread count or on which machine ran which run, and the streams are
//! independent: evaluating more policies never changes what the learners saw.

use rand::SeedableRng;
pub use rand_pcg::Pcg64;

/// The independent random streams of one run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stream {
    /// Draws of the behaviour policy.
    Behaviour = 1,
    /// Draws of the environment (start states, noise) while learning.
    Environment = 2,
    /// Draws made during evaluation (tie breaking, evaluation episodes).
    Evaluation = 3,
    /// Draws made when building a run (e.g. random tile offsets).
    Build = 4,
}

/// SplitMix64 finaliser: a bijective mixer of 64-bit words.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of `stream` in run `run` of an experiment seeded with `seed`.
pub fn run_seed(seed: u64, run: u64, stream: Stream) -> u64 {
    mix64(mix64(mix64(seed) ^ run) ^ stream as u64)
}

/// A generator for `stream` of run `run`.
pub fn run_rng(seed: u64, run: u64, stream: Stream) -> Pcg64 {
    Pcg64::seed_from_u64(run_seed(seed, run, stream))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_are_distinct_and_reproducible() {
        let a = run_rng(7, 3, Stream::Behaviour).next_u64();
        let b = run_rng(7, 3, Stream::Behaviour).next_u64();
        let c = run_rng(7, 3, Stream::Evaluation).next_u64();
        let d = run_rng(7, 4, Stream::Behaviour).next_u64();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
    }
}
