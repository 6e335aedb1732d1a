//! Independent random streams from one experiment seed.
//!
//! A suite's seed `k` names the scenario (for basel: the k-th set of real
//! series), and the optimizer and the online adjuster draw from streams of
//! their own derived from it, so that no two purposes read the same ChaCha
//! stream: with one shared seed, the optimizer's first draws would be the
//! scenario generator's, and changing one would silently shift the other.

/// What a derived seed is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stream {
    /// The offline optimizer (`fortune_plan::run`).
    Optimizer,
    /// The online method of a mission (On-RandA's draws).
    Online,
    /// Window realisations sampled from a probabilistic forecast.
    Samples,
    /// The optimizer of a closed-loop re-plan.
    Replan,
}

impl Stream {
    /// Fixed tags (ASCII of the purpose): part of the results' definition,
    /// never to be changed — a new purpose gets a new tag.
    const fn tag(self) -> u64 {
        match self {
            Self::Optimizer => u64::from_be_bytes(*b"optimize"),
            Self::Online => u64::from_be_bytes(*b"online\0\0"),
            Self::Samples => u64::from_be_bytes(*b"samples\0"),
            Self::Replan => u64::from_be_bytes(*b"replan\0\0"),
        }
    }
}

/// The seed of `stream` for experiment seed `seed`: SplitMix64 (Steele,
/// Lea and Flood 2014, the finaliser of `java.util.SplittableRandom`) of
/// `seed ^ tag`. Written out here rather than taken from a crate, so that
/// the published tables stay reproducible across dependency versions.
pub fn derive_seed(seed: u64, stream: Stream) -> u64 {
    let mut z = (seed ^ stream.tag()).wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of `stream` for the `index`-th use within experiment seed
/// `seed` (e.g. the re-plan at boundary `index`): independent across
/// indices as across streams.
pub fn derive_at(seed: u64, stream: Stream, index: u64) -> u64 {
    derive_seed(derive_seed(seed, stream) ^ index, stream)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_matches_the_reference() {
        // SplitMix64's first outputs from state 0 (the reference
        // implementation's test vector), reached with seed = tag.
        let t = Stream::Optimizer.tag();
        assert_eq!(derive_seed(t, Stream::Optimizer), 0xE220_A839_7B1D_CDAF);
    }

    #[test]
    fn streams_are_stable_and_distinct() {
        // Pinned: the published tables depend on these.
        assert_eq!(derive_seed(0, Stream::Optimizer), 0xFC89_1E0E_6B9B_15A2);
        assert_eq!(derive_seed(0, Stream::Online), 0xD3B1_878A_591B_52CF);
        for seed in 0..1000 {
            let o = derive_seed(seed, Stream::Optimizer);
            assert_ne!(o, seed);
            assert_ne!(o, derive_seed(seed, Stream::Online));
            assert_ne!(o, derive_seed(seed + 1, Stream::Optimizer));
        }
    }
}
