//! The trace importers of the signal crate.

use tactile_signal::{
    ClientServerOptions, ClockAlignment, DelimitedOptions, Schema, Side, TimeUnit, Trace,
    read_client_server, read_delimited, read_iotactilesim, read_npy,
};

use crate::scratch::{Scratch, split_at_nul};

/// What every importer promises of a trace it returns: whole rows, every
/// value finite (each importer refuses a NaN or an infinity by position),
/// a finite positive rate, and the schema it was asked for.
fn assert_trace(trace: &Trace, schema: &Schema) {
    assert_eq!(&trace.schema, schema);
    assert!(trace.rate_hz.is_finite() && trace.rate_hz > 0.0);
    assert_eq!(trace.data.len() % schema.len(), 0, "ragged rows");
    assert!(
        trace.data.iter().all(|v| v.is_finite()),
        "a non-finite value read"
    );
}

/// Reads `data` as an IoTactileSim log (`sDB.txt`); asserts a trace read is
/// well formed (whole finite rows, positive rate, the paper's operator schema).
pub fn iotactilesim(data: &[u8]) {
    let scratch = Scratch::new();
    let path = scratch.file("sDB.txt", data);
    if let Ok(trace) = read_iotactilesim(&path) {
        assert_trace(&trace, &Schema::paper_default(Side::Operator));
    }
}

/// Reads `data` as delimited text, once by channel name at a fixed rate and
/// once with a `time_s` column on the one-DOF robot schema; asserts each
/// trace read is well formed.
pub fn delimited(data: &[u8]) {
    let scratch = Scratch::new();
    let path = scratch.file("trace.csv", data);
    let paper = Schema::paper_default(Side::Operator);
    if let Ok(trace) = read_delimited(&path, &paper, &DelimitedOptions::default()) {
        assert_trace(&trace, &paper);
    }
    let one_dof = Schema::one_dof(Side::Robot);
    let timed = DelimitedOptions {
        time_column: Some(("time_s".to_owned(), TimeUnit::Seconds)),
        ..DelimitedOptions::default()
    };
    if let Ok(trace) = read_delimited(&path, &one_dof, &timed) {
        assert_trace(&trace, &one_dof);
    }
}

/// Reads `data` as a `.npy` array for the 9-channel and the one-channel
/// schema (the latter also takes a 1-D array); asserts each trace read is
/// well formed.
pub fn npy(data: &[u8]) {
    let scratch = Scratch::new();
    let path = scratch.file("trace.npy", data);
    for schema in [
        Schema::paper_default(Side::Operator),
        Schema::one_dof(Side::Operator),
    ] {
        if let Ok(trace) = read_npy(&path, &schema, 1000.0, 0) {
            assert_trace(&trace, &schema);
        }
    }
}

/// Reads `data`, split at its first NUL into the Client and the Server CSV,
/// as the paper's pair under a shared clock and under first-sample
/// alignment; asserts both traces are well formed and equally long.
pub fn client_server(data: &[u8]) {
    let (client, server) = split_at_nul(data);
    let scratch = Scratch::new();
    let client = scratch.file("Client.csv", client);
    let server = scratch.file("Server.csv", server);
    for alignment in [ClockAlignment::SharedClock, ClockAlignment::FirstSample] {
        let options = ClientServerOptions {
            alignment,
            ..ClientServerOptions::default()
        };
        if let Ok(pair) = read_client_server(&client, &server, &options) {
            assert_trace(&pair.operator, &Schema::paper_default(Side::Operator));
            assert_trace(&pair.robot, &Schema::paper_default(Side::Robot));
            assert_eq!(pair.operator.len(), pair.robot.len());
        }
    }
}
