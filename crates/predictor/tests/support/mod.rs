//! What the predictor crate's integration tests share: where the committed
//! model bundles are.

use std::path::{Path, PathBuf};

use tactile_signal::Side;

/// `models/` at the repository root, or `TACTILE_MODELS_DIR`.
pub fn models_dir() -> PathBuf {
    match std::env::var_os("TACTILE_MODELS_DIR") {
        Some(dir) => PathBuf::from(dir),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models"),
    }
}

/// The bundle directory, or `None` (with a message) when it is absent
/// outside CI; in CI a missing bundle fails the test.
pub fn bundle_dir(side: Side, arch: &str) -> Option<PathBuf> {
    let dir = models_dir().join(format!("{side}-{arch}"));
    if dir.join("bundle.json").is_file() {
        return Some(dir);
    }
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("model bundle {} is missing", dir.display());
    }
    eprintln!("skipping: model bundle {} is missing", dir.display());
    None
}
