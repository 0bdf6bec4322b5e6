use tactile_predictor::{Bundle, Golden};
use tactile_signal::Schema;

use crate::scratch::{Scratch, split_at_nul};

/// Splits `data` at its first NUL into `bundle.json` and `golden.json`,
/// parses the metadata, checks it against the paper schema of its side and
/// against its own schema through [`Bundle::load`], and parses the golden
/// cases.
///
/// The directory holds no `model.onnx`: a load stops at the network, so
/// each input costs the JSON and the schema checks rather than an ONNX
/// compile, and replaying the golden cases (which needs the network) is
/// left to the predictor crate's tests. Asserts that no load succeeds
/// without a network.
pub fn bundle(data: &[u8]) {
    let (metadata, golden) = split_at_nul(data);
    let scratch = Scratch::new();
    scratch.file("bundle.json", metadata);
    if let Ok(metadata) = Bundle::read_metadata(scratch.dir()) {
        for schema in [Schema::paper_default(metadata.side), metadata.schema] {
            assert!(
                Bundle::load(scratch.dir(), &schema).is_err(),
                "a bundle without model.onnx loaded"
            );
        }
    }
    let _ = serde_json::from_slice::<Golden>(golden);
}
