//! Replays the committed fuzz corpus through every target: the regression
//! check CI runs on stable, in seconds, without a fuzzer.

use std::path::Path;

#[test]
fn every_target_replays_its_committed_corpus() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus");
    for (target, run) in tactile_fuzzing::TARGETS {
        let dir = root.join(target);
        let entries = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("no corpus for `{target}` at {}: {e}", dir.display()));
        let mut inputs = 0;
        for entry in entries {
            let path = entry.expect("a corpus entry").path();
            let data =
                std::fs::read(&path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
            // Named on failure: the panic message alone does not say which input.
            eprintln!("{target}: {}", path.display());
            run(&data);
            inputs += 1;
        }
        assert!(inputs > 0, "the corpus of `{target}` is empty");
    }
}
