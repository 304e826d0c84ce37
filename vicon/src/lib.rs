//! flockd's mocap crate: wire codecs for the Vicon Tracker UDP object stream and the DataStream
//! protocol, mocap sources, the fake Vicon and pose quality. Control decisions belong to the daemon.
#![deny(missing_docs)]
