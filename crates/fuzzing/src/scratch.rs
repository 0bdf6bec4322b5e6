//! The importers, the recording reader and the bundle loader take paths, so
//! a target writes its input to a file first.

use std::path::{Path, PathBuf};

use tempfile::TempDir;

/// A fresh directory per input, removed on drop: nothing one input leaves
/// behind (a partial file, a stray name) can change how the next one reads.
pub(crate) struct Scratch {
    dir: TempDir,
}

impl Scratch {
    pub(crate) fn new() -> Scratch {
        Scratch {
            dir: tempfile::Builder::new()
                .prefix("tactile-fuzz-")
                .tempdir()
                .expect("a temporary directory for the fuzz input"),
        }
    }

    pub(crate) fn dir(&self) -> &Path {
        self.dir.path()
    }

    /// Writes `bytes` to `name` inside the directory.
    pub(crate) fn file(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let path = self.dir.path().join(name);
        std::fs::write(&path, bytes).expect("writing the fuzz input to a scratch file");
        path
    }
}

/// `data` up to its first NUL byte and everything after it: how the
/// two-file targets split one input (neither CSV nor JSON text holds a raw
/// NUL, so the seeds stay readable).
pub(crate) fn split_at_nul(data: &[u8]) -> (&[u8], &[u8]) {
    match data.iter().position(|&b| b == 0) {
        Some(i) => (&data[..i], &data[i + 1..]),
        None => (data, &[]),
    }
}
