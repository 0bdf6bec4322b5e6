//! tactile-signal: the channel schema, the wire sample, traces and their
//! importers, supervised windows, metrics, network impairments and a bilateral
//! teleoperation simulator.
//!
//! (Crate overview to be written by the signal-core owner.)

// ---- signal-core owns the modules and re-exports below ----

// ---- signal-sim owns the modules and re-exports below ----
