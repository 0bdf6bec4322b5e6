//! Trace files: the importers and exporters, one module per format, and the
//! one error they all return.

mod client_server;
mod delimited;
mod detect;
mod error;
mod iotactilesim;
mod npy;
mod resample;
mod table;

pub use client_server::{
    ClientServerOptions, ClockAlignment, read_client_server, write_client_server, write_paper_csv,
};
pub use delimited::{
    DelimitedOptions, DelimitedTrace, TimeUnit, read_delimited, read_delimited_with_gaps,
    write_delimited,
};
pub use detect::{TraceFormat, detect_format};
pub use error::{FormatError, FormatErrorKind, Location};
pub use iotactilesim::read_iotactilesim;
pub use npy::{read_npy, write_npy};
pub use resample::{
    Resample, ResampleError, ResampleOptions, ResampleReport, Resampled, STEP_TOLERANCE, resample,
};
pub use table::Delimiter;
