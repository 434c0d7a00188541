//! The seeded generator of random starts: the contract's one SplitMix64
//! ([`durian_contract::rng`]), whose stream is fixed forever, so a seed names a configuration
//! across versions and platforms.

pub use durian_contract::rng::SplitMix64;
