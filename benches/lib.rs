//! Criterion benches for tactile; see the `benches/` targets.
