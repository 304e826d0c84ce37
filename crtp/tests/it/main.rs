//! The integration tests of `flockd-crtp`, one test binary (each module is one former test file;
//! filter with `cargo test -p flockd-crtp --test it <module or test name>`).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

mod crtp_golden;
mod crtp_props;
