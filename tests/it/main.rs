//! The integration tests of `flockd`, one test binary (each module is one former test file;
//! filter with `cargo test -p flockd --test it <module or test name>`).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

mod cli_check;
mod config;
mod config_keys;
mod dev_python;
mod firmware_logging;
mod layout;
mod live_foxglove;
mod live_world;
mod operator_socket;
mod operator_tmux;
mod python_api;
mod r10_one_pipeline;
mod r11_matrix;
mod r12_arming;
mod r12_failsafes;
mod r16_allocs;
mod r7_udp_poll;
mod radio_node;
mod radio_plan;
mod record_mcap;
mod recorder_bounds;
mod runtime_faults;
mod runtime_services;
mod runtime_support;
mod sim_experiments;
mod sim_faults;
#[cfg(feature = "zenoh")]
mod zenoh_topics;
