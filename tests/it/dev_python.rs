//! The dev-only Python venv the independent-reader tests use (`target/pyenv`, made by
//! `tests/dev/pyenv.sh`, which `.ci/run` calls): its interpreter, or `None` with a "skipped" line.

use std::path::PathBuf;

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `target/pyenv/bin/python` (under `CARGO_TARGET_DIR` when set), or `None` after printing why
/// the calling test is skipped.
pub fn python() -> Option<PathBuf> {
    let target =
        std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| root().join("target"), PathBuf::from);
    let python = target.join("pyenv/bin/python");
    if python.exists() {
        Some(python)
    } else {
        println!("skipped: no {} (run tests/dev/pyenv.sh)", python.display());
        None
    }
}
