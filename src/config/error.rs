//! Config errors. Every validation error carries the key path it is about (`robots.cf2.uri`,
//! `graph.adjacency[2]`) and a [`Problem`] that says what is wrong with the offending value.
//! YAML syntax and schema errors keep serde_yaml's own path and line/column.

use std::path::PathBuf;

use radio::uri::UriError;

/// Why a config did not load.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// YAML syntax error, unknown key, wrong type or non-finite number (message has the key path
    /// and the line/column; cut to [`super::limits::MAX_MESSAGE_CHARS`]).
    #[error("{0}")]
    Yaml(String),
    /// Too large or too deeply nested to parse.
    #[error(transparent)]
    Limits(#[from] super::limits::LimitError),
    /// A value that parsed but is not acceptable.
    #[error("{key}: {problem}")]
    Invalid {
        /// The key path, e.g. `robots.cf2.uri`.
        key: String,
        /// What is wrong.
        problem: Problem,
    },
}

impl From<serde_yaml::Error> for ConfigError {
    /// The parser's message, cut (not kept as a source: a chain would repeat it in full).
    fn from(e: serde_yaml::Error) -> Self {
        let msg = super::limits::cut(&e.to_string());
        // Say what to do about the two commonest: a missing section and a misspelt key.
        let hint = if msg.starts_with("missing field") {
            " (every key and section is shown, with its default, in config/lab.yaml)"
        } else if msg.contains("unknown field") {
            " (misspelt? the keys accepted there are listed)"
        } else {
            ""
        };
        ConfigError::Yaml(format!("{msg}{hint}"))
    }
}

impl ConfigError {
    /// An [`ConfigError::Invalid`] at `key`.
    pub fn invalid(key: impl Into<String>, problem: Problem) -> Self {
        ConfigError::Invalid {
            key: key.into(),
            problem,
        }
    }

    /// The validation problem, if this is one.
    pub fn problem(&self) -> Option<&Problem> {
        match self {
            ConfigError::Invalid { problem, .. } => Some(problem),
            ConfigError::Io { .. } | ConfigError::Yaml(_) | ConfigError::Limits(_) => None,
        }
    }
}

/// What is wrong with a value.
#[derive(Debug, thiserror::Error)]
pub enum Problem {
    /// A URI that does not parse.
    #[error("{0}")]
    Uri(#[from] UriError),
    /// A required key is missing.
    #[error("is required")]
    Missing,
    /// A key that makes no sense in this context.
    #[error("is not allowed {context}")]
    NotAllowed {
        /// Where it is not allowed, e.g. `for mocap kind sim`.
        context: &'static str,
    },
    /// A key flockd recognises but does not act on: rejected rather than silently ignored.
    #[error("is not supported: {why}")]
    Unsupported {
        /// What happens instead, and what to do.
        why: &'static str,
    },
    /// A matrix row of the wrong length.
    #[error("row {row} has {got} entries, expected {expected}")]
    RowLength {
        /// Row index (0-based).
        row: usize,
        /// Entries found.
        got: usize,
        /// Entries expected.
        expected: usize,
    },
    /// A list of the wrong length.
    #[error("has {got} entries, expected {expected} ({what})")]
    Length {
        /// Entries found.
        got: usize,
        /// Entries expected.
        expected: usize,
        /// What the entries correspond to.
        what: &'static str,
    },
    /// A negative weight or gain.
    #[error("must be >= 0, got {value}")]
    Negative {
        /// The value.
        value: f64,
    },
    /// A real number outside its allowed range.
    #[error("{value} is out of {min}..={max}")]
    OutOfRange {
        /// The value.
        value: f64,
        /// Lower bound (inclusive).
        min: f64,
        /// Upper bound (inclusive).
        max: f64,
    },
    /// A number that must be strictly positive.
    #[error("must be > 0, got {value}")]
    NotPositive {
        /// The value.
        value: f64,
    },
    /// An integer outside its allowed range.
    #[error("{value} is out of {min}..={max}")]
    IntOutOfRange {
        /// The value.
        value: u64,
        /// Lower bound (inclusive).
        min: u64,
        /// Upper bound (inclusive).
        max: u64,
    },
    /// A rate that does not divide another.
    #[error("{value} Hz does not divide {of} Hz ({what})")]
    NotDivisor {
        /// The rate.
        value: u32,
        /// The rate it must divide.
        of: u32,
        /// Why.
        what: &'static str,
    },
    /// A non-zero diagonal entry in the adjacency matrix.
    #[error("a UAV cannot be its own neighbour: a_ii of {robot} is {value}, must be 0")]
    SelfLoop {
        /// The robot.
        robot: String,
        /// The diagonal entry.
        value: f64,
    },
    /// Assumption 2: nobody sees the leader.
    #[error("no UAV is pinned to the leader: at least one g_i must be > 0 (Assumption 2)")]
    NoPinned,
    /// Assumption 1: some UAVs have no path to a pinned UAV.
    #[error(
        "{} cannot reach the leader: no path along edges a_ij > 0 (i listens to j) to a UAV with g_i > 0",
        names.join(", ")
    )]
    Unreachable {
        /// The robots that cannot reach the leader, in graph order.
        names: Vec<String>,
    },
    /// Two robots with the same name (through `robots_from` and overlays).
    #[error("robot name `{name}` is used twice")]
    DuplicateName {
        /// The name.
        name: String,
    },
    /// A value that another robot already uses.
    #[error("{what} {value} is already used by {other}")]
    Duplicate {
        /// What is duplicated, e.g. `address E7E7E7E7E1 on channel`.
        what: &'static str,
        /// The duplicated value.
        value: String,
        /// The robot that uses it first.
        other: String,
    },
    /// A name that refers to no robot.
    #[error("unknown robot `{name}`")]
    UnknownRobot {
        /// The name.
        name: String,
    },
    /// A type name that refers to no robot type.
    #[error("unknown robot type `{name}`")]
    UnknownType {
        /// The name.
        name: String,
    },
    /// A 2×2 weight matrix that is not symmetric positive definite.
    #[error("must be symmetric positive definite, {reason}")]
    NotSpd {
        /// Why not, with numbers.
        reason: String,
    },
    /// The robots on one dongle need more radio time than it has.
    #[error("dongle {dongle}: {message}")]
    RadioBudget {
        /// The dongle selector.
        dongle: String,
        /// The budget verdict, with what to change.
        message: String,
    },
    /// Lemma 1 (W M + Mᵀ W > 0 with W = diag(1/q), q = M⁻¹1) fails for M = L + G.
    #[error("L + G fails Lemma 1: {0}")]
    Lemma1(crate::control::BoundError),
    /// No enabled robots.
    #[error("no enabled robots")]
    NoRobots,
    /// A dongle firmware version that is not one of the known ones for its kind.
    #[error("`{value}` is not a known {kind} firmware (accepted: {accepted})")]
    UnknownFirmware {
        /// What was written.
        value: String,
        /// The dongle kind, as in the config (`crazyradio-pa`).
        kind: &'static str,
        /// The accepted values.
        accepted: &'static str,
    },
    /// A URI the dongle cannot use.
    #[error("{what} is not supported by the Crazyradio 2.0 (dongle {dongle}){hint}")]
    DongleLimit {
        /// What is unsupported, e.g. `channel 110`.
        what: String,
        /// The dongle selector.
        dongle: String,
        /// Extra advice.
        hint: &'static str,
    },
    /// A robot whose transport cannot carry its role (e.g. a broadcast URI as a robot URI).
    #[error("{0}")]
    BadTransport(&'static str),
    /// Two formation slots too close together.
    #[error("formation slot is {distance_m:.3} m from {other}'s; slots must be at least {min_m} m apart")]
    SlotsTooClose {
        /// The other robot.
        other: String,
        /// Horizontal distance between the slots, m.
        distance_m: f64,
        /// Required minimum, m.
        min_m: f64,
    },
    /// Two robots that start (on the ground) too close together.
    #[error("starts {distance_m:.3} m from {other}'s start; Crazyflies must start at least {min_m} m apart (omit initial_position_m to start each under its slot)")]
    StartsTooClose {
        /// The other robot.
        other: String,
        /// Horizontal distance between the starts, m.
        distance_m: f64,
        /// Required minimum, m.
        min_m: f64,
    },
    /// A point outside the flight volume.
    #[error("{what} ({x:.3}, {y:.3}, {z:.3}) m is outside mocap.flight_volume")]
    OutsideVolume {
        /// What the point is.
        what: &'static str,
        /// x, m.
        x: f64,
        /// y, m.
        y: f64,
        /// z, m.
        z: f64,
    },
    /// An ordering constraint between two values.
    #[error("{0}")]
    Order(String),
    /// A network address that does not parse.
    #[error("`{value}` is not {expected}")]
    BadAddress {
        /// As written.
        value: String,
        /// What was expected, e.g. `an IP:port socket address`.
        expected: &'static str,
    },
    /// `robots_from` file could not be read.
    #[error("cannot read {file} (relative to the config file): {source}")]
    RobotsFromIo {
        /// The file as written in the config.
        file: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// `robots_from` file is not an acceptable crazyflies.yaml.
    #[error("{file}: {source}")]
    RobotsFrom {
        /// The file as written in the config.
        file: String,
        /// What is wrong inside it.
        source: super::crazyswarm::CrazyswarmError,
    },
    /// A `firmware_params` key that is not `group.name`.
    #[error("{name:?} is not a parameter name of the form group.name (each part 1..=26 bytes)")]
    BadParamName {
        /// The key as written.
        name: String,
    },
    /// A `zenoh` setting that cannot work.
    #[error("{0}")]
    Zenoh(String),
    /// A radio-node setting that cannot work.
    #[error("{0}")]
    Node(String),
    /// A `firmware_logging` topic the firmware cannot run.
    #[error("{0}")]
    FirmwareLogging(String),
    /// A crazyflies.yaml robot flockd cannot fly.
    #[error("robot {robot} has motion_capture.enabled: false in {file}; flockd needs motion capture for every enabled robot")]
    NoMotionCapture {
        /// Robot name.
        robot: String,
        /// The file as written.
        file: String,
    },
}
