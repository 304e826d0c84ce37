//! The paper's controller as pure stages: parameters ([`params`]), the graph in CSR form
//! ([`graph`]), the per-agent equations and trust ([`law`]), the command mapping and holds
//! ([`command`]) with libm shortcuts that return the same bits ([`exact`]), the offline bound and
//! gain design ([`bound`]) and the whole per-tick pipeline, Steps 2–4 for all UAVs ([`tick`], with
//! the trust pass over all edges in the private `trust`). Nothing here reads a clock, does I/O or
//! allocates per tick. The YAML config, the radio encoding and the threads live elsewhere.

pub mod bound;
pub mod command;
pub mod exact;
pub mod graph;
pub mod law;
pub mod params;
pub mod tick;
mod trust;

pub use bound::{
    lemma1, riccati_gain, uub_bound, BoundError, BoundInputs, BoundReport, Lemma1Report,
    LyapunovChoice,
};
pub use command::Command;
pub use graph::{Csr, Edge, GraphSpec};
pub use law::{Leader, TrustStep};
pub use params::{
    AttitudeConvention, ControllerParams, HoldParams, ParamError, TrustDiscretisation, TrustParams,
    UavThrust, DESCENT_SHARE_OF_HOVER, GRAVITY_MPS2,
};
pub use tick::{
    LinkHealth, Tick, TickConfig, TickInputs, TickOutput, TickRecord, TickState, UavMeasurement,
    UavRecord, UavStatus,
};
