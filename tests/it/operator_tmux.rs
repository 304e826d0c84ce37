//! Runs `tests/tmux_keys.sh`: the real `flockd run --emulated` terminal driven by tmux
//! send-keys (take off, consensus, land, take off, kill, quit). Skipped when tmux is missing.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

#[test]
fn keyboard_through_tmux_send_keys() {
    let root = env!("CARGO_MANIFEST_DIR");
    let out = std::process::Command::new("bash")
        .arg(format!("{root}/tests/tmux_keys.sh"))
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
    assert!(text.contains("tmux key test passed") || text.contains("skipped"));
}
