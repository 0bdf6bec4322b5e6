//! Validation of one direction's sections: `[<side>]` (the schema),
//! `[<side>.predictor]`, `[<side>.safety]` and `[<side>.accuracy-range]`.

use tactile_predictor::BuildError;
use tactile_signal::{ChannelKind, MAX_CHANNELS, Schema, Side};

use super::raw::{RawDirection, RawSafety};
use super::resolve::Resolver;
use super::{ConfigError, DirectionConfig};
use crate::direction::{DirectionParams, SafetyParams, StreamParams};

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
        let safety = self.safety(key, &raw.safety, &schema)?;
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
    ) -> Result<SafetyParams, ConfigError> {
        let field = |name: &str| format!("{key}.safety.{name}");
        let max_predictions = self.required(&field("max-predictions"), &raw.max_predictions)?;
        if max_predictions == 0 {
            return Err(self.invalid(&field("max-predictions"), "must be at least 1"));
        }
        let variance_limit = self.positive(
            &field("variance-limit"),
            self.required(&field("variance-limit"), &raw.variance_limit)?,
        )?;
        let ramp_ms = self.positive(
            &field("force-ramp-ms"),
            self.required(&field("force-ramp-ms"), &raw.force_ramp_ms)?,
        )?;
        let force_limit = self.positive(
            &field("force-limit"),
            self.required(&field("force-limit"), &raw.force_limit)?,
        )?;
        let output_limit = schema
            .channels
            .iter()
            .map(|c| match c.kind {
                ChannelKind::Force => c.limit.min(force_limit),
                _ => c.limit,
            })
            .collect();
        Ok(SafetyParams {
            max_predictions,
            variance_limit,
            force_ramp_ns: (ramp_ms * 1e6).round() as u64,
            output_limit,
        })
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
