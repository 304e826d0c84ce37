//! The Vicon DataStream protocol (TCP, default port 801): the pure codec ([`wire`]), the pure
//! session state ([`state`]), the reconnect policy ([`backoff`]) and the TCP client ([`client`],
//! the only module here that opens a socket).

pub mod backoff;
pub mod client;
pub mod state;
pub mod wire;
