//! Which reader a trace file needs, decided from its content, not its name:
//! a user's `run.log` may be CSV and a recording may have lost its suffix.

use std::io::Read;
use std::path::Path;

use super::{FormatError, FormatErrorKind};

/// The trace formats this crate (or, for `.npz`, the Python toolkit) reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum TraceFormat {
    /// The IoTactileSim haptic log (`sDB.txt`): header `time SF_x … MP_z`.
    IoTactileSim,
    /// One file of the paper's Client/Server CSV pair: header `Timestamp,Px,…,Fz,…`.
    PaperCsv,
    /// Delimited text with a header row naming the channels.
    Delimited,
    /// A NumPy `.npy` array.
    Npy,
    /// A NumPy `.npz` archive (a zip file).
    Npz,
    /// A gatewayd MCAP recording.
    Mcap,
}

impl TraceFormat {
    /// Every format, in the order `name` lists them.
    pub const ALL: [TraceFormat; 6] = [
        TraceFormat::IoTactileSim,
        TraceFormat::PaperCsv,
        TraceFormat::Delimited,
        TraceFormat::Npy,
        TraceFormat::Npz,
        TraceFormat::Mcap,
    ];

    /// The kebab-case name (`--format` on the command line).
    pub fn name(self) -> &'static str {
        match self {
            TraceFormat::IoTactileSim => "iotactilesim",
            TraceFormat::PaperCsv => "paper-csv",
            TraceFormat::Delimited => "delimited",
            TraceFormat::Npy => "npy",
            TraceFormat::Npz => "npz",
            TraceFormat::Mcap => "mcap",
        }
    }

    /// The format called `name`, if any.
    pub fn from_name(name: &str) -> Option<TraceFormat> {
        TraceFormat::ALL.into_iter().find(|f| f.name() == name)
    }
}

const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";
const NPY_MAGIC: &[u8] = b"\x93NUMPY";
const ZIP_MAGIC: &[u8] = b"PK\x03\x04";
/// Enough for any header row a reader here accepts to start inside it.
const PROBE_BYTES: u64 = 4096;

/// Detects the format of the file at `path` from its first bytes.
pub fn detect_format(path: impl AsRef<Path>) -> Result<TraceFormat, FormatError> {
    let path = path.as_ref();
    let mut head = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(PROBE_BYTES).read_to_end(&mut head))
        .map_err(FormatError::io(path))?;
    detect_bytes(&head).map_err(|kind| FormatError::file(path, kind))
}

fn detect_bytes(head: &[u8]) -> Result<TraceFormat, FormatErrorKind> {
    if head.is_empty() {
        return Err(FormatErrorKind::Empty);
    }
    for (magic, format) in [
        (MCAP_MAGIC, TraceFormat::Mcap),
        (NPY_MAGIC, TraceFormat::Npy),
        (ZIP_MAGIC, TraceFormat::Npz),
    ] {
        if head.starts_with(magic) {
            return Ok(format);
        }
    }
    // A probe may end inside a multi-byte character; only the first line matters.
    let text = match std::str::from_utf8(head) {
        Ok(t) => t,
        Err(e) if e.error_len().is_none() => {
            std::str::from_utf8(&head[..e.valid_up_to()]).unwrap_or_default()
        }
        Err(_) => return Err(unknown(head)),
    };
    let Some(first) = text.lines().map(str::trim).find(|l| !l.is_empty()) else {
        return Err(FormatErrorKind::Empty);
    };
    if first.chars().any(|c| c.is_control() && c != '\t') {
        return Err(unknown(head));
    }
    let cells: Vec<&str> = first
        .split(|c: char| c == ',' || c == ';' || c.is_whitespace())
        .filter(|c| !c.is_empty())
        .collect();
    let has = |name: &str| cells.iter().any(|c| c.eq_ignore_ascii_case(name));
    if has("SF_x") && has("MP_x") && has("MV_x") {
        return Ok(TraceFormat::IoTactileSim);
    }
    if cells
        .first()
        .is_some_and(|c| c.eq_ignore_ascii_case("Timestamp"))
        && has("Px")
        && has("Fz")
    {
        return Ok(TraceFormat::PaperCsv);
    }
    Ok(TraceFormat::Delimited)
}

fn unknown(head: &[u8]) -> FormatErrorKind {
    let shown: String = head
        .iter()
        .take(8)
        .map(|b| format!("{b:02x}"))
        .collect::<Vec<_>>()
        .join(" ");
    FormatErrorKind::UnknownFormat {
        found: format!("bytes {shown}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binary_formats_are_told_apart_by_their_magic() {
        assert_eq!(
            detect_bytes(b"\x89MCAP0\r\n...").ok(),
            Some(TraceFormat::Mcap)
        );
        assert_eq!(
            detect_bytes(b"\x93NUMPY\x01\x00").ok(),
            Some(TraceFormat::Npy)
        );
        assert_eq!(detect_bytes(b"PK\x03\x04rest").ok(), Some(TraceFormat::Npz));
    }

    #[test]
    fn text_headers_name_their_format() {
        let sdb = b"time\tSF_x\tSF_y\tSF_z\tMV_x\tMV_y\tMV_z\tMP_x\tMP_y\tMP_z\n1001\t0";
        assert_eq!(detect_bytes(sdb).ok(), Some(TraceFormat::IoTactileSim));
        let paper = b"Timestamp,Px,Py,Pz,Vx,Vy,Vz,Fx,Fy,Fz,PacketRate\n0,1";
        assert_eq!(detect_bytes(paper).ok(), Some(TraceFormat::PaperCsv));
        assert_eq!(
            detect_bytes(b"\n\ntime_s,p_x,v_x,f_x\n0,1,2,3\n").ok(),
            Some(TraceFormat::Delimited)
        );
    }

    #[test]
    fn garbage_and_empty_files_are_refused_with_what_was_found() {
        assert!(matches!(detect_bytes(b""), Err(FormatErrorKind::Empty)));
        assert!(matches!(
            detect_bytes(b"  \n \n"),
            Err(FormatErrorKind::Empty)
        ));
        let Err(FormatErrorKind::UnknownFormat { found }) = detect_bytes(b"\x00\x01\x02\xff\xfe")
        else {
            panic!("binary garbage must be refused");
        };
        assert_eq!(found, "bytes 00 01 02 ff fe");
    }

    #[test]
    fn a_probe_cut_inside_a_character_still_reads_its_header() {
        let mut head = b"p_x,v_x,f_x,note\n1,2,3,".to_vec();
        head.extend_from_slice(&"é".as_bytes()[..1]);
        assert_eq!(detect_bytes(&head).ok(), Some(TraceFormat::Delimited));
    }

    #[test]
    fn every_format_name_round_trips() {
        for f in TraceFormat::ALL {
            assert_eq!(TraceFormat::from_name(f.name()), Some(f));
        }
        assert_eq!(TraceFormat::from_name("xlsx"), None);
    }
}
