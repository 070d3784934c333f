//! Replays the committed fuzz corpus and crashers through the fuzz targets' own checks,
//! with plain `cargo test` (no libFuzzer, no nightly): every file under
//! `fuzz/corpus/<target>/` and `fuzz/regressions/<target>/` must pass its target's check
//! without panicking. A crasher found by `scripts/fuzz` is fixed, then copied into
//! `fuzz/regressions/<target>/` so that it stays fixed.

#[path = "../fuzz/src/lib.rs"]
#[allow(dead_code)]
mod checks;

use std::path::Path;

#[test]
fn corpus_and_regressions_pass_every_check() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    let mut total = 0;
    for (name, check) in checks::TARGETS {
        let mut files = 0;
        for dir in ["corpus", "regressions"] {
            let Ok(entries) = std::fs::read_dir(root.join(dir).join(name)) else {
                continue;
            };
            for entry in entries {
                let path = entry.unwrap().path();
                if !path.is_file() {
                    continue;
                }
                let data = std::fs::read(&path).unwrap();
                let outcome = std::panic::catch_unwind(|| check(&data));
                assert!(outcome.is_ok(), "{name}: {} panics", path.display());
                files += 1;
            }
        }
        assert!(files > 0, "{name}: no corpus under fuzz/corpus/{name}");
        total += files;
    }
    eprintln!("{total} corpus files replayed");
}
