//! A Foxglove layout for a gateway's recordings (and its live view): one
//! tab per side with a plot per channel (what arrived, what went out, the
//! substitutes marked as dots), and a tab of the online error per channel
//! beside the events.
//!
//! Built from the configuration's schemas, so a user's own robot gets plots
//! named after its own channels (`gatewayd --config FILE --foxglove-layout`);
//! `deploy/foxglove-layout.json` is this for the shipped `edge.toml`.
//! Paths follow Foxglove's message path syntax: `/robot/out.values.f_x`
//! (the side's schema, [`tactile_signal::sample_schema`], names each
//! channel; `values[6]` where it cannot), a filter `{predictor!=0}` keeps
//! the substituted samples only, and `/stats` indexes the
//! [`StatsSnapshot`](crate::StatsSnapshot) JSON.

use serde_json::{Value, json};
use tactile_signal::{SampleTopic, Schema, Side, channel_fields};

use crate::config::Config;

/// Plots per row of a side's tab.
const COLUMNS: usize = 3;

/// The layout for `config`'s two schemas.
pub fn foxglove_layout(config: &Config) -> Value {
    let mut panels = serde_json::Map::new();
    let mut tabs = Vec::new();
    for side in Side::ALL {
        let schema = &config.direction(side).params.schema;
        let ids = side_plots(side, schema, &mut panels);
        tabs.push(json!({"title": side.name(), "layout": grid(&ids)}));
    }
    let mut ids = Vec::new();
    for (index, side) in Side::ALL.into_iter().enumerate() {
        let schema = &config.direction(side).params.schema;
        let id = format!("Plot!error-{}", side.name());
        let mut paths: Vec<Value> = (0..schema.len())
            .map(|c| {
                let path = format!("/stats.directions[{index}].channels[{c}].rmse_vs_hold");
                series(&path, &schema.channels[c].name, true)
            })
            .collect();
        paths.push(series(
            &format!("/stats.directions[{index}].mean_rmse_vs_hold"),
            "mean",
            true,
        ));
        let title = format!(
            "{} stream: online RMSE / hold RMSE (below 1: better than holding)",
            side.name()
        );
        panels.insert(id.clone(), plot(&title, paths));
        ids.push(id);
    }
    let events = "RawMessages!events".to_owned();
    panels.insert(
        events.clone(),
        json!({"topicPath": "/events", "diffEnabled": false, "expansion": "all"}),
    );
    ids.push(events);
    tabs.push(json!({"title": "online error", "layout": grid(&ids)}));
    panels.insert(
        "Tab!tactile".to_owned(),
        json!({"activeTabIdx": 0, "tabs": tabs}),
    );
    json!({
        "configById": panels,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1},
        "layout": "Tab!tactile",
    })
}

/// One plot per channel of `side`: in, out, and the substitutes as dots.
fn side_plots(
    side: Side,
    schema: &Schema,
    panels: &mut serde_json::Map<String, Value>,
) -> Vec<String> {
    let input = SampleTopic::new(side, true).topic();
    let output = SampleTopic::new(side, false).topic();
    let names: Vec<String> = schema.names().map(str::to_owned).collect();
    let fields = channel_fields(&names);
    schema
        .channels
        .iter()
        .enumerate()
        .map(|(c, channel)| {
            let id = format!("Plot!{}-{}", side.name(), channel.name);
            let value = match &fields {
                Some(fields) => format!("values.{}", fields[c]),
                None => format!("values[{c}]"),
            };
            let paths = vec![
                series(&format!("{input}.{value}"), "in", true),
                series(&format!("{output}.{value}"), "out", true),
                series(
                    &format!("{output}{{predictor!=0}}.{value}"),
                    "substituted",
                    false,
                ),
            ];
            panels.insert(id.clone(), plot(&format!("{side} {}", channel.name), paths));
            id
        })
        .collect()
}

fn series(path: &str, label: &str, line: bool) -> Value {
    json!({
        "value": path,
        "label": label,
        "enabled": true,
        "timestampMethod": "receiveTime",
        "showLine": line,
    })
}

fn plot(title: &str, paths: Vec<Value>) -> Value {
    json!({
        "title": title,
        "paths": paths,
        "showXAxisLabels": true,
        "showYAxisLabels": true,
        "showLegend": true,
        "legendDisplay": "floating",
        "showPlotValuesInLegend": false,
        "isSynced": true,
        "xAxisVal": "timestamp",
        "sidebarDimension": 240,
    })
}

/// Panels in rows of [`COLUMNS`], as Foxglove's binary split tree.
fn grid(ids: &[String]) -> Value {
    let rows: Vec<Value> = ids.chunks(COLUMNS).map(|row| split(row, "row")).collect();
    split(&rows, "column")
}

/// `items` side by side (`row`) or stacked (`column`), equal shares.
fn split<T: Clone + Into<Value>>(items: &[T], direction: &str) -> Value {
    match items {
        [] => Value::Null,
        [one] => one.clone().into(),
        [first, rest @ ..] => json!({
            "first": first.clone().into(),
            "second": split(rest, direction),
            "direction": direction,
            "splitPercentage": 100.0 / items.len() as f64,
        }),
    }
}
