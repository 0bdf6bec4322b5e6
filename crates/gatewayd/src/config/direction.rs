//! Validation of one direction's sections: `[<side>]` (the schema),
//! `[<side>.predictor]`, `[<side>.safety]` and `[<side>.accuracy-range]`.

use tactile_predictor::BuildError;
use tactile_signal::{ChannelKind, MAX_CHANNELS, Schema, Side};

use super::raw::{RawDirection, RawSafety};
use super::resolve::Resolver;
use super::{ConfigError, DirectionConfig};
use crate::direction::{DirectionParams, Envelope, SafetyParams, StreamParams};

impl Resolver<'_> {
    pub(super) fn direction(
        &self,
        key: &str,
        side: Side,
        raw: &RawDirection,
        stream: &StreamParams,
    ) -> Result<DirectionConfig, ConfigError> {
        let field = |name: &str| format!("{key}.{name}");
        let schema = self.schema(&field("schema"), side, &raw.schema)?;
        let safety = self.safety(key, &raw.safety, &schema, stream)?;
        let mut accuracy_range: Vec<f64> = schema.channels.iter().map(|c| 2.0 * c.limit).collect();
        for (name, value) in &raw.accuracy_range {
            let f = field(&format!("accuracy-range.{name}"));
            let Some(i) = schema.index_of(name) else {
                return Err(self.invalid(&f, format!("no channel `{name}` in the {key} schema")));
            };
            accuracy_range[i] = self.positive(&f, *value)?;
        }
        let mut predictor = self.required(&field("predictor"), &raw.predictor)?;
        predictor.resolve_paths(self.base);
        // What a start would refuse, refused now, except a present bundle's
        // content (`crate::build` loads it).
        predictor
            .check(&schema)
            .map_err(|e| self.predictor_error(&field("predictor"), e))?;
        Ok(DirectionConfig {
            params: DirectionParams {
                schema,
                stream: stream.clone(),
                safety,
                accuracy_range,
            },
            predictor,
        })
    }

    fn schema(&self, field: &str, side: Side, name: &str) -> Result<Schema, ConfigError> {
        let schema = match name {
            "paper-default" => Schema::paper_default(side),
            "one-dof" => Schema::one_dof(side),
            "six-dof" => Schema::six_dof(side),
            file => {
                let path = self.base.join(file);
                let schema = Schema::from_toml_path(&path).map_err(|e| {
                    self.invalid(
                        field,
                        format!("`{file}` is neither paper-default, one-dof, six-dof nor a readable schema file: {e}"),
                    )
                })?;
                if schema.side != side {
                    return Err(self.invalid(
                        field,
                        format!(
                            "{} describes the {} side",
                            path.display(),
                            schema.side.name()
                        ),
                    ));
                }
                schema
            }
        };
        if schema.len() > MAX_CHANNELS {
            return Err(self.invalid(
                field,
                format!("{} channels exceed the wire's {MAX_CHANNELS}", schema.len()),
            ));
        }
        Ok(schema)
    }

    fn safety(
        &self,
        key: &str,
        raw: &RawSafety,
        schema: &Schema,
        stream: &StreamParams,
    ) -> Result<SafetyParams, ConfigError> {
        let field = |name: &str| format!("{key}.safety.{name}");
        let count = |name: &str, value: &Option<u32>| -> Result<u32, ConfigError> {
            let value = self.required(&field(name), value)?;
            if !(1..=1_000_000).contains(&value) {
                return Err(self.invalid(
                    &field(name),
                    format!("must lie in 1..=1000000, got {value}"),
                ));
            }
            Ok(value)
        };
        let max_predictions = count("max-predictions", &raw.max_predictions)?;
        let recover_samples = count("recover-samples", &raw.recover_samples)?;
        let number = |name: &str, value: &Option<f64>| -> Result<f64, ConfigError> {
            self.positive(&field(name), self.required(&field(name), value)?)
        };
        let variance_limit = number("variance-limit", &raw.variance_limit)?;
        let force_ramp_ns = self.duration_ns(
            &field("force-ramp-ms"),
            number("force-ramp-ms", &raw.force_ramp_ms)?,
            1e6,
        )?;
        let release_ramp_ns = self.duration_ns(
            &field("release-ramp-ms"),
            number("release-ramp-ms", &raw.release_ramp_ms)?,
            1e6,
        )?;
        let kind = |k: ChannelKind| match k {
            ChannelKind::Position => ("position", &raw.position_limit, &raw.position_step),
            ChannelKind::Velocity => ("velocity", &raw.velocity_limit, &raw.velocity_step),
            ChannelKind::Force => ("force", &raw.force_limit, &raw.force_step),
        };
        let mut envelope = Vec::with_capacity(schema.len());
        for c in &schema.channels {
            let (name, limit, step) = kind(c.kind);
            let limit = number(&format!("{name}-limit"), limit)?.min(c.limit);
            let max_step = number(&format!("{name}-step"), step)?;
            envelope.push(Envelope {
                min: -limit,
                max: limit,
                max_step,
            });
        }
        for (name, o) in &raw.envelope {
            let f = |k: &str| field(&format!("envelope.{name}.{k}"));
            let Some(i) = schema.index_of(name) else {
                return Err(self.invalid(
                    &field(&format!("envelope.{name}")),
                    format!("no channel `{name}` in the {key} schema"),
                ));
            };
            let e = &mut envelope[i];
            let limit = schema.channels[i].limit;
            for (k, value, slot) in [("min", o.min, &mut e.min), ("max", o.max, &mut e.max)] {
                if let Some(v) = value {
                    if !(v.is_finite() && v.abs() <= limit) {
                        return Err(self.invalid(
                            &f(k),
                            format!(
                                "must be finite and within the schema's limit ±{limit}, got {v}"
                            ),
                        ));
                    }
                    *slot = v;
                }
            }
            if let Some(v) = o.max_step {
                e.max_step = self.positive(&f("max-step"), v)?;
            }
            if e.min >= e.max {
                return Err(self.invalid(
                    &f("max"),
                    format!("must exceed min ({} >= {})", e.min, e.max),
                ));
            }
        }
        let safety = SafetyParams {
            max_predictions,
            recover_samples,
            variance_limit,
            force_ramp_ns,
            release_ramp_ns,
            envelope,
        };
        self.safe_state_in_time(key, &safety, schema, stream)?;
        Ok(safety)
    }

    /// Refuses timings under which a silent stream could be declared lost
    /// before its output reached the safe state. After the last arrival the
    /// hold engages at the latest when the budget is spent, `slack + (N+1)·T`;
    /// the force then ramps down over `ramp`, and the envelope lets velocity
    /// and force fall by one step per sample, so reaching zero takes at
    /// most `max(ramp, ⌈limit/step⌉·T)` more. All of it must fit in the
    /// stream timeout.
    fn safe_state_in_time(
        &self,
        key: &str,
        safety: &SafetyParams,
        schema: &Schema,
        stream: &StreamParams,
    ) -> Result<(), ConfigError> {
        let period = stream.period_ns as f64;
        let settle = schema
            .channels
            .iter()
            .zip(&safety.envelope)
            .filter(|(c, _)| c.kind != ChannelKind::Position)
            .map(|(_, e)| (e.max.max(-e.min) / e.max_step).ceil() * period)
            .fold(safety.force_ramp_ns as f64, f64::max);
        let needed =
            stream.slack_ns as f64 + f64::from(safety.max_predictions + 1) * period + settle;
        if needed >= stream.stream_timeout_ns as f64 {
            return Err(self.invalid(
                &format!("{key}.safety.max-predictions"),
                format!(
                    "the output reaches the safe state {:.1} ms after the last sample \
                     (slack + (max-predictions + 1) periods + the force ramp or the \
                     envelope's steps down to zero), not before gateway.stream-timeout-ms \
                     ({:.1} ms): lower max-predictions or force-ramp-ms, or raise the timeout",
                    needed / 1e6,
                    stream.stream_timeout_ns as f64 / 1e6
                ),
            ));
        }
        Ok(())
    }

    /// A predictor error under the dotted key of the spec (`prefix`).
    pub(super) fn predictor_error(&self, prefix: &str, e: BuildError) -> ConfigError {
        match e {
            BuildError::Config { field, message } => {
                self.invalid(&format!("{prefix}.{field}"), message)
            }
            BuildError::BundleAt { field, source } => {
                self.invalid(&format!("{prefix}.{field}"), source.to_string())
            }
            other => self.invalid(prefix, other.to_string()),
        }
    }
}
