//! The Vicon Tracker UDP object stream: the pure codec ([`wire`]) and the socket receiver
//! ([`source`], the only module here that touches a socket).

pub mod assemble;
pub mod ingest;
pub mod source;
pub mod wire;
