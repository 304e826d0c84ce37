//! The integration tests of `flockd-radio`, one test binary (each module is one former test file;
//! filter with `cargo test -p flockd-radio --test it <module or test name>`).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

mod dongle_driver;
mod dongle_fixtures;
mod dongle_profiles;
mod link_lane;
mod link_remote;
mod link_safelink;
mod link_scheduler;
mod link_stats;
mod link_udp;
mod uri;
