//! The paper's Client/Server CSV files as a real recording would have them:
//! the server on its own clock, every stamp jittered.

use std::path::Path;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use tactile_signal::{Trace, TracePair, write_paper_csv};

use crate::SimError;

/// Gaussian noise on written time stamps: `N(0, sd²)` µs per stamp, drawn in
/// row order from a ChaCha8 stream seeded with `seed`, so the same seed
/// writes the same stamps. A standard deviation `≤ 0` draws nothing and adds
/// 0 to every stamp.
#[derive(Debug, Clone)]
pub struct StampJitter {
    normal: Normal<f64>,
    rng: ChaCha8Rng,
    active: bool,
}

impl StampJitter {
    /// Jitter of standard deviation `sd_us` µs from `seed`; `sd_us` must be
    /// finite (negative means none).
    pub fn new(sd_us: f64, seed: u64) -> Result<Self, SimError> {
        let invalid = || SimError::InvalidParameter {
            field: "jitter-sd-us",
            value: sd_us,
            reason: "time-stamp jitter must be finite",
        };
        if !sd_us.is_finite() {
            return Err(invalid());
        }
        Ok(StampJitter {
            normal: Normal::new(0.0, sd_us.max(0.0)).map_err(|_| invalid())?,
            rng: ChaCha8Rng::seed_from_u64(seed),
            active: sd_us > 0.0,
        })
    }

    /// The next stamp's offset, µs.
    pub fn next_us(&mut self) -> f64 {
        if self.active {
            self.normal.sample(&mut self.rng)
        } else {
            0.0
        }
    }
}

/// Options for [`write_jittered_client_server`].
#[derive(Debug, Clone, PartialEq)]
pub struct PaperCsvOptions {
    /// Added to every time stamp of the server file (µs): the server clock
    /// minus the client clock.
    pub server_clock_offset_us: i64,
    /// Standard deviation of the Gaussian noise on each written time stamp
    /// (µs; see [`StampJitter`]); 0 for none.
    pub jitter_sd_us: f64,
    /// Seed of the client file's jitter; the server file uses `seed + 1`.
    pub seed: u64,
}

impl Default for PaperCsvOptions {
    fn default() -> Self {
        PaperCsvOptions {
            server_clock_offset_us: 0,
            jitter_sd_us: 0.0,
            seed: 0,
        }
    }
}

/// [`write_paper_csv`] with the stamps offset by `clock_offset_us` and
/// jittered by [`StampJitter::new(jitter_sd_us, seed)`](StampJitter::new)
/// (each offset clipped by the writer to ±0.45 periods).
pub fn write_jittered_paper_csv(
    trace: &Trace,
    path: impl AsRef<Path>,
    clock_offset_us: i64,
    jitter_sd_us: f64,
    seed: u64,
) -> Result<(), SimError> {
    let mut jitter = StampJitter::new(jitter_sd_us, seed)?;
    write_paper_csv(trace, path, clock_offset_us, || jitter.next_us())?;
    Ok(())
}

/// Writes a pair as the paper's Client (operator) and Server (robot) files,
/// the server on a clock `options.server_clock_offset_us` ahead, both files'
/// stamps jittered.
pub fn write_jittered_client_server(
    pair: &TracePair,
    client: impl AsRef<Path>,
    server: impl AsRef<Path>,
    options: &PaperCsvOptions,
) -> Result<(), SimError> {
    write_jittered_paper_csv(
        &pair.operator,
        client,
        0,
        options.jitter_sd_us,
        options.seed,
    )?;
    write_jittered_paper_csv(
        &pair.robot,
        server,
        options.server_clock_offset_us,
        options.jitter_sd_us,
        options.seed.wrapping_add(1),
    )
}
