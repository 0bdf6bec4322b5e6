//! Validation of `[demo]`: what `gatewayd --demo`'s peers replay and how
//! their link is impaired.

use super::raw::RawDemo;
use super::resolve::Resolver;
use super::{ConfigError, DemoConfig};
use crate::peer::TraceSource;

impl Resolver<'_> {
    pub(super) fn demo(&self, d: &RawDemo) -> Result<DemoConfig, ConfigError> {
        let duration = self.duration(
            "demo.duration-s",
            self.positive("demo.duration-s", d.duration_s)?,
            1e9,
        )?;
        let parsed = TraceSource::parse(&d.trace, tactile_sim::Task::TappingMaxStiffnessZ, d.seed)
            .map_err(|e| self.invalid("demo.trace", e))?;
        let trace = match parsed {
            TraceSource::File(path) => {
                let path = self.base.join(path);
                if !path.exists() {
                    return Err(self.invalid(
                        "demo.trace",
                        format!(
                            "{} does not exist (use `sim` or `sim:<task>` for the simulator)",
                            path.display()
                        ),
                    ));
                }
                path.display().to_string()
            }
            TraceSource::Simulated { .. } => d.trace.clone(),
        };
        let loss = self.probability("demo.loss", d.loss)?;
        let burst_start = self.probability("demo.burst-start", d.burst_start)?;
        let burst_length = self.positive("demo.burst-length", d.burst_length)?;
        if burst_length < 1.0 {
            return Err(self.invalid("demo.burst-length", "must be at least 1 sample"));
        }
        Ok(DemoConfig {
            duration,
            trace,
            seed: d.seed,
            loss,
            burst_start,
            burst_length,
            jitter_us: self.non_negative("demo.jitter-us", d.jitter_us)?,
            delay_us: self.non_negative("demo.delay-us", d.delay_us)?,
        })
    }
}
