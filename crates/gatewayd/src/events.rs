//! The `/events` records of a recording: one flat object per event, typed
//! here so that the recording carries the JSON Schema of what it holds.
//!
//! Flat rather than one object shape per kind: a viewer (Foxglove) reads the
//! field list from the schema's `properties`, and every kind's fields are
//! then plottable by one path (`/events.sequence`); a field a kind lacks is
//! absent, never `null`.

use schemars::JsonSchema;
use serde::Serialize;
use tactile_signal::Side;

/// What happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum EventKind {
    /// A stream started (`sequence`; `resync` when it replaced a running one).
    SessionStart,
    /// No sample for the stream timeout; the safe sample went out (`last_sequence`).
    StreamLost,
    /// The safety hold engaged at `sequence` for `reason`.
    SafetyEngaged,
    /// A real sample (`sequence`) ended the safety hold.
    SafetyReleased,
    /// Input samples are being rejected (`reason`, `message`, `rejected` of `received`).
    Rejecting,
    /// New predictors were swapped in (`predictor` leads).
    PredictorReloaded,
    /// An input sample came from a publisher other than the one before it
    /// (`publisher`, `previous`, `changes` so far).
    InputPublisher,
}

/// One `/events` record.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct EventRecord {
    /// What happened.
    pub event: EventKind,
    /// Whose stream: `operator` or `robot`.
    pub side: String,
    /// Wall-clock time of the event, ns since the Unix epoch.
    pub t_ns: u64,
    /// The sequence the event concerns.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sequence: Option<u64>,
    /// Whether a running session was replaced.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resync: Option<bool>,
    /// The final safe sample's sequence.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub last_sequence: Option<u64>,
    /// The reason's label.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// The reason in words.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    /// Rejections since the previous report.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rejected: Option<u64>,
    /// Samples received since the previous report.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub received: Option<u64>,
    /// The leading predictor.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub predictor: Option<String>,
    /// The publisher now sending: an iceoryx2 publisher id, or
    /// `zenoh:<session id>` for the other site's gateway.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub publisher: Option<String>,
    /// The publisher before it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub previous: Option<String>,
    /// Publisher changes on this input so far.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub changes: Option<u64>,
}

impl EventRecord {
    /// A record of `event` on `side`'s stream at `t_ns`, no details yet.
    pub fn new(event: EventKind, side: Side, t_ns: u64) -> EventRecord {
        EventRecord {
            event,
            side: side.name().to_owned(),
            t_ns,
            sequence: None,
            resync: None,
            last_sequence: None,
            reason: None,
            message: None,
            rejected: None,
            received: None,
            predictor: None,
            publisher: None,
            previous: None,
            changes: None,
        }
    }

    /// The record as the JSON object the recording stores.
    pub fn to_json(&self) -> serde_json::Value {
        // A struct of strings, integers and booleans always serialises.
        serde_json::to_value(self).unwrap_or_default()
    }
}
