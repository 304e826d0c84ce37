//! The integration tests of `flockd-vicon`, one test binary (each module is one former test file;
//! filter with `cargo test -p flockd-vicon --test it <module or test name>`).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

mod golden;
mod loopback;
mod robust;
mod tools;
