//! `flockd ctl COMMAND`: send one operator command to a running `flockd run` over its control
//! socket and write the daemon's reply (the socket protocol is `crate::operator::socket`).

use std::io::Write;
use std::path::PathBuf;

use crate::operator::OperatorError;

/// The arguments of `flockd ctl`.
#[derive(Debug, Clone)]
pub struct CtlArgs {
    /// The command word (`takeoff`, `land`, ..., `status`).
    pub command: String,
    /// The control socket path.
    pub socket: PathBuf,
}

/// Why `flockd ctl` failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The daemon could not be reached or refused the command.
    #[error("flockd ctl {command}")]
    Ctl {
        /// The command word.
        command: String,
        /// The control socket path.
        socket: PathBuf,
        /// Why.
        #[source]
        source: Box<OperatorError>,
    },
    /// The reply could not be written.
    #[error("cannot write the reply")]
    Output(#[from] std::io::Error),
    /// Not a command word (checked before the socket is touched).
    #[error("flockd ctl: unknown command `{0}`; commands: {WORDS}")]
    Unknown(String),
}

/// The command words `flockd ctl` takes.
pub const WORDS: &str =
    "takeoff, land, emergency-land, kill, waypoint, consensus, quit, reset, ack, status";

/// True when `w` is a command the daemon takes (the key words, and `status`).
pub fn is_command(w: &str) -> bool {
    w.trim() == "status"
        || crate::operator::keys::parse_word(w).is_some()
        // `land cf1`: one robot lands alone (the daemon checks the name).
        || w.trim().strip_prefix("land ").is_some_and(|n| !n.trim().is_empty())
}

/// Send `args.command` to the daemon on `args.socket`; write its reply to `out`.
pub fn run(args: &CtlArgs, out: &mut dyn Write) -> Result<(), Error> {
    if !is_command(&args.command) {
        return Err(Error::Unknown(args.command.clone()));
    }
    let reply =
        crate::operator::socket::ctl(&args.socket, &args.command).map_err(|source| Error::Ctl {
            command: args.command.clone(),
            socket: args.socket.clone(),
            source: Box::new(source),
        })?;
    out.write_all(reply.as_bytes())?;
    Ok(())
}
