//! The integration tests of `flockd-core`, one test binary (each module is one former test file;
//! filter with `cargo test -p flockd-core --test it <module or test name>`).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

mod control_closed_loop;
mod control_law;
mod control_props;
mod mission_machine;
