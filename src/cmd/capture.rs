//! `flockd capture`: record raw Vicon datagrams (UDP) or packets (DataStream) with their receive
//! times into a file, then write what was captured (the recorder is `vicon::capture`).

use std::io::Write;
use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use vicon::capture::CaptureInput;

use super::Protocol;

/// The arguments of `flockd capture`.
#[derive(Debug, Clone)]
pub struct CaptureArgs {
    /// `Udp`: listen on `bind`; `DataStream`: connect to `server`.
    pub protocol: Protocol,
    /// UDP bind address.
    pub bind: SocketAddr,
    /// Accept UDP datagrams only from this IP.
    pub sender: IpAddr,
    /// DataStream server.
    pub server: SocketAddr,
    /// Output file.
    pub out: PathBuf,
    /// Stop after this many seconds (finite, >= 0); `None`: until interrupted.
    pub seconds: Option<f64>,
}

/// Why `flockd capture` failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The source or the output file failed.
    #[error("capture failed")]
    Capture(#[source] vicon::Error),
    /// The summary could not be written.
    #[error("cannot write the summary")]
    Output(#[from] std::io::Error),
    /// Nothing was recorded (a capture that silently holds nothing would mislead a test).
    #[error("nothing was captured into {out}: {why}")]
    Empty {
        /// The output file.
        out: String,
        /// What the source saw.
        why: String,
    },
}

/// Capture as `args` says; write the statistics to `out` when it stops.
pub fn run(args: &CaptureArgs, out: &mut dyn Write) -> Result<(), Error> {
    let input = match args.protocol {
        Protocol::Udp => CaptureInput::Udp(vicon::udp::source::UdpSourceConfig {
            bind: args.bind,
            sender_ip: Some(args.sender),
            sender_port: None,
            ..Default::default()
        }),
        Protocol::DataStream => CaptureInput::DataStream(vicon::ds::client::DataStreamConfig {
            server: args.server,
            ..Default::default()
        }),
    };
    let capture = vicon::capture::CaptureArgs {
        input,
        out: args.out.clone(),
        duration: args.seconds.map(std::time::Duration::from_secs_f64),
    };
    let stop = AtomicBool::new(false);
    let stats = vicon::capture::run_capture(&capture, &stop).map_err(Error::Capture)?;
    let r = &stats.rx;
    writeln!(
        out,
        "capture: {} records -> {} (received {}, frames {}, bad sender {}, malformed {}, \
         truncated {}, oversize {}, kept in part {} ({} items skipped), conflicts {} (second \
         sender {}, frame numbers {}, body {}), late {}, frames incomplete {})",
        stats.records,
        args.out.display(),
        r.received,
        r.frames,
        r.bad_sender,
        r.malformed,
        r.truncated,
        r.oversize,
        r.partial,
        r.items_skipped,
        r.integrity.conflicts(),
        r.integrity.second_sender,
        r.integrity.frame_jumps,
        r.integrity.body_conflicts,
        r.integrity.out_of_order,
        r.assembly.incomplete
    )?;
    if stats.records == 0 {
        let why = match args.protocol {
            Protocol::Udp if r.bad_sender > 0 => format!(
                "{} datagrams came from other senders than {} (--sender)",
                r.bad_sender, args.sender
            ),
            Protocol::Udp => format!("no datagram arrived on {} (--bind)", args.bind),
            Protocol::DataStream => format!("no frame came from {} (--server)", args.server),
        };
        return Err(Error::Empty {
            out: args.out.display().to_string(),
            why,
        });
    }
    Ok(())
}
