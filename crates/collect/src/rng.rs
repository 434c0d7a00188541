//! The seeded generator of the bootstrap and the tests: the contract's one SplitMix64
//! ([`durian_contract::rng`]), so a table's bootstrap seed gives the same resamples forever.

pub use durian_contract::rng::SplitMix64;
