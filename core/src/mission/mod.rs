//! The mission logic: the swarm state machine of the paper's Fig. 3 made lab-safe
//! ([`machine`]) and mission scripts given as data ([`script`]). Pure: time is an argument.
//! Carrying out the actions (radio, preflight checks) is the runtime's job.

pub mod machine;
pub mod script;

pub use machine::{
    Action, Actions, Event, Faults, Mission, MissionParamError, MissionParams, MissionState,
    OperatorCommand, PreflightFailure, Task, MAX_ACTIONS,
};
pub use script::{MissionScript, ScriptEntry, ScriptError, ScriptRunner};
