//! flockd's mocap crate: wire codecs for the Vicon Tracker UDP object stream and the DataStream
//! protocol, mocap sources, the fake Vicon and pose quality. Control decisions belong to the daemon.
//!
//! Layout: [`body`] (data model), [`rot`] (rotation conversions), [`udp`] (object stream codec and
//! receiver), [`ds`] (DataStream codec, session state, back-off, TCP client), [`source`] (the
//! [`MocapSource`] seam, [`Error`], receive counters), [`quality`] (pose quality and velocity),
//! [`capture`] (capture file format, recorder, replay), [`fake`] (fake Vicon sender/server),
//! [`fuzz`] (fuzz bodies run by stable tests).
#![deny(missing_docs)]

pub mod body;
pub mod capture;
pub mod ds;
pub mod fake;
pub mod fuzz;
pub mod quality;
pub mod rot;
pub mod source;
pub mod udp;

pub use body::{Bodies, Body, BodyName, MocapFrame, Quat, MAX_BODIES, MAX_NAME_LEN};
pub use quality::{BodyEstimate, BodyStatus, PoseQuality, QualityConfig};
pub use source::{Error, ErrorKind, MocapSource, RxStats};
