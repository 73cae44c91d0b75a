//! Sub-seeds. The engine gives every node one seed ([`crate::graph::plan::derive_seed`]: blake3
//! of the pipeline seed, the step id and the sweep assignment); everything random inside a step
//! draws from seeds derived here, so a part's stream depends only on the step seed and the
//! part's own identity (never on thread count or the other parts).
//!
//! - [`sub_seed`]: the seed of a part named by integers (e.g. person, hand, phase, candidate).
//! - [`tagged`]: the seed of a named stream of a step (a fixed tag per stream, see the `*_TAG`
//!   constants).
//! - [`SplitMix`]: a tiny generator for the few places that need only a handful of numbers.

/// The stream of the grasp stage's object surface samples.
pub const GRASP_SURFACE_TAG: u64 = 0x5eed_0b1e;
/// The stream of the composer's grasp jitter.
pub const COMPOSE_JITTER_TAG: u64 = 0x6d6f_6368_6900_0001;

/// SplitMix64's increment (the golden-ratio gamma).
const GAMMA: u64 = 0x9e37_79b9_7f4a_7c15;

/// SplitMix64's output for state `x`: `x + γ`, then the variant-13 mix (Steele et al. 2014).
pub fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(GAMMA);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The seed of the part `parts` of `seed`: `a₀ = splitmix64(seed)`, `aᵢ₊₁ =
/// splitmix64(aᵢ ^ splitmix64(partᵢ))`.
pub fn sub_seed(seed: u64, parts: &[u64]) -> u64 {
    parts
        .iter()
        .fold(splitmix64(seed), |acc, &v| splitmix64(acc ^ splitmix64(v)))
}

/// The seed of the stream `tag` of `seed`: `seed ^ tag` (kept from the first grasp and compose
/// steps, whose outputs depend on these exact values).
pub fn tagged(seed: u64, tag: u64) -> u64 {
    seed ^ tag
}

/// A SplitMix64 generator.
#[derive(Clone, Debug)]
pub struct SplitMix(pub u64);

impl SplitMix {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let z = splitmix64(self.0);
        self.0 = self.0.wrapping_add(GAMMA);
        z
    }

    /// A uniform number in `[0, 1)` with 24 random bits.
    pub fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix_matches_the_reference_stream() {
        // The first outputs of SplitMix64 seeded with 1234567 (Vigna's splitmix64.c).
        let mut g = SplitMix(1234567);
        assert_eq!(g.next_u64(), 6457827717110365317);
        assert_eq!(g.next_u64(), 3203168211198807973);
        assert_eq!(g.next_u64(), 9817491932198370423);
    }

    #[test]
    fn sub_seeds_differ_by_part_and_order() {
        let s = 42;
        assert_ne!(sub_seed(s, &[0, 1]), sub_seed(s, &[1, 0]));
        assert_ne!(sub_seed(s, &[0]), sub_seed(s, &[0, 0]));
        assert_ne!(sub_seed(s, &[3]), sub_seed(s + 1, &[3]));
        assert_eq!(sub_seed(s, &[]), splitmix64(s));
    }
}
