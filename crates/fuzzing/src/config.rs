use std::path::Path;

use tactile_gatewayd::{Config, Direction};
use tactile_predictor::ZeroOrderHold;

/// Where the fuzzed config claims to live: relative paths in it (bundles,
/// schema files, the demo trace) resolve to nothing.
const CONFIG_PATH: &str = "/nonexistent/tactile-fuzz/edge.toml";

/// Parses and resolves `data` as a gateway configuration.
///
/// Asserts, of a configuration that resolves: each direction's schema has
/// the direction's side and one envelope and accuracy range per channel;
/// every envelope is finite, `min < max` inside the channel's limit, with a
/// positive step; the stream timing is ordered (a positive period, a lead
/// within it, a timeout past period plus slack, the reorder buffer within
/// the resync gap); and a [`Direction`] builds from each direction's
/// parameters.
pub fn config(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if names_a_device(text) {
        return;
    }
    let Ok(config) = Config::parse(text, Path::new(CONFIG_PATH)) else {
        return;
    };
    assert!(config.deadline_lead_ns <= config.operator.params.stream.period_ns);
    for (key, direction) in config.directions() {
        let params = &direction.params;
        let schema = &params.schema;
        assert_eq!(schema.side.name(), key);
        assert_eq!(params.safety.envelope.len(), schema.len());
        assert_eq!(params.accuracy_range.len(), schema.len());
        for (e, channel) in params.safety.envelope.iter().zip(&schema.channels) {
            assert!(
                e.min.is_finite() && e.max.is_finite() && e.min < e.max,
                "{e:?}"
            );
            assert!(-channel.limit <= e.min && e.max <= channel.limit, "{e:?}");
            assert!(e.max_step.is_finite() && e.max_step > 0.0, "{e:?}");
        }
        assert!(
            params
                .accuracy_range
                .iter()
                .all(|r| r.is_finite() && *r > 0.0)
        );
        let stream = &params.stream;
        assert!(stream.period_ns > 0);
        assert!(stream.stream_timeout_ns > stream.period_ns + stream.slack_ns);
        assert!(
            1 <= stream.reorder_capacity && stream.reorder_capacity as u64 <= stream.resync_gap
        );
        let predictor = ZeroOrderHold::new(schema.len(), 16).expect("a hold for a valid schema");
        let built = Direction::new(params.clone(), Box::new(predictor));
        assert_eq!(built.side(), schema.side);
    }
}

/// Whether any string in the document names a device or kernel file:
/// resolving reads a schema file and looks up bundle and trace paths, and
/// a path such as `/dev/stdin` would block the fuzzer rather than test the
/// resolver. Checked on the parsed strings, so a TOML escape cannot hide one.
fn names_a_device(text: &str) -> bool {
    fn walk(value: &toml::Value) -> bool {
        match value {
            toml::Value::String(s) => ["/dev", "/proc", "/sys"].iter().any(|p| s.contains(p)),
            toml::Value::Array(items) => items.iter().any(walk),
            toml::Value::Table(table) => table.values().any(walk),
            _ => false,
        }
    }
    match text.parse::<toml::Table>() {
        Ok(table) => table.values().any(walk),
        Err(_) => false,
    }
}
