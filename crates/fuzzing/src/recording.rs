use tactile_signal::{SampleTopic, Schema, read_recording};

use crate::scratch::Scratch;

/// Reads `data` as an MCAP recording, then builds each sample topic's
/// uniform trace and received trace for the paper schema of its side.
///
/// Asserts: a trace built from a topic has one whole, finite row per
/// sample; a received trace's rows, duplicates and rejected messages
/// account for no more messages than the topic holds, and its gaps are
/// ascending row indices inside it.
pub fn recording(data: &[u8]) {
    let scratch = Scratch::new();
    let path = scratch.file("run.mcap", data);
    let Ok(recording) = read_recording(&path) else {
        return;
    };
    for topic in SampleTopic::ALL {
        let schema = Schema::paper_default(topic.side());
        let messages = recording.samples(topic).len();
        if let Ok(trace) = recording.trace(topic, &schema, 1000.0) {
            assert_eq!(trace.len(), messages);
            assert_eq!(trace.data.len(), messages * schema.len());
            assert!(trace.data.iter().all(|v| v.is_finite()));
        }
        if let Ok(received) = recording.received_trace(topic, &schema, None) {
            let rows = received.trace.len();
            assert!(rows + received.duplicates + received.rejected <= messages);
            assert!(received.gaps.windows(2).all(|w| w[0] < w[1]));
            assert!(received.gaps.iter().all(|&g| 0 < g && g < rows));
            assert!(received.trace.data.iter().all(|v| v.is_finite()));
        }
    }
}
