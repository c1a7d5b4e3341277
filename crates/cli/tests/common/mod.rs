//! Helpers shared by the CLI's integration tests (each test binary uses a subset).
#![allow(dead_code, clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Run the `mmplace` binary built for these tests.
pub fn mmplace(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mmplace")).args(args).output().expect("binary runs")
}

/// Fail with the command's stderr unless it succeeded.
pub fn ok(o: &Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// A file under `tests/fixtures/` at the workspace root.
pub fn fixture(name: &str) -> PathBuf {
    // At run time first: a build cache shared by checkouts at other paths would bake in theirs.
    Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").into()))
        .join("../../tests/fixtures")
        .join(name)
}
