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
    #[error("flockd ctl {command} ({})", .socket.display())]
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
}

/// Send `args.command` to the daemon on `args.socket`; write its reply to `out`.
pub fn run(args: &CtlArgs, out: &mut dyn Write) -> Result<(), Error> {
    let reply =
        crate::operator::socket::ctl(&args.socket, &args.command).map_err(|source| Error::Ctl {
            command: args.command.clone(),
            socket: args.socket.clone(),
            source: Box::new(source),
        })?;
    out.write_all(reply.as_bytes())?;
    Ok(())
}
