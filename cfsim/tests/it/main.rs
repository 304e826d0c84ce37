//! The integration tests of `flockd-cfsim`, one test binary (each module is one former test file;
//! filter with `cargo test -p flockd-cfsim --test it <module or test name>`).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

mod link_safelink;
mod link_scheduler;
mod link_stats;
mod sim_cf_firmware;
mod sim_cf_link;
mod sim_cf_profiles;
mod sim_cf_toc;
mod sim_cf_udp;
