//! Runs `tests/tmux_keys.sh`: the real `flockd run --emulated` terminal driven by tmux
//! send-keys (take off, consensus, land, take off, kill, quit), and `tests/tmux_view.sh`: the status
//! view of `flockd sim --realtime` at 80 and 160 columns. Skipped when tmux is missing.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

/// Run `tests/<script>` on this build's binary; it must pass, saying `passed` (or skip).
fn run_script(script: &str, passed: &str) {
    let root = env!("CARGO_MANIFEST_DIR");
    let out = std::process::Command::new("bash")
        .arg(format!("{root}/tests/{script}"))
        .env("FLOCKD_BIN", env!("CARGO_BIN_EXE_flockd"))
        .output()
        .expect("bash runs");
    let text = String::from_utf8_lossy(&out.stdout);
    println!("{text}");
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains(passed) || text.contains("skipped"));
}

#[test]
fn keyboard_through_tmux_send_keys() {
    run_script("tmux_keys.sh", "tmux key test passed");
}

/// Issue 14: `tests/tmux_view.sh` drives the status view of `flockd sim --realtime` at 80 and 160
/// columns (in flight, after a failsafe, after a kill) and checks its fields and widths.
#[test]
fn status_view_through_tmux_at_80_and_160_columns() {
    run_script("tmux_view.sh", "tmux view test passed");
}
