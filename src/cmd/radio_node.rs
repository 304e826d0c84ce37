//! `flockd radio-node CONFIG --node NAME`: serve this machine's dongles (or `udp://` peers)
//! for the robots whose `node` is NAME to the central `flockd run` over Zenoh (issue 16;
//! `runtime::node_serve`, transport `operator::zenoh_node`). It connects to the config's
//! `zenoh.listen` endpoints (where the central daemon listens) unless `--connect` names
//! others, and runs until interrupted: stopping it in flight is a link loss for its
//! Crazyflies, and the central daemon acts per its link-lost policy. Needs the `zenoh` cargo
//! feature.

use std::io::Write;
use std::path::PathBuf;

use super::{load_config, InvalidConfig};

/// The arguments of `flockd radio-node`.
#[derive(Debug, Clone)]
pub struct RadioNodeArgs {
    /// The flockd YAML config (the same file as the central daemon's).
    pub config: PathBuf,
    /// The node's name (`robots.<name>.node`).
    pub node: String,
    /// Emulated dongles (no hardware).
    pub emulated: bool,
    /// Zenoh endpoints to connect to (default: the config's `zenoh.listen`).
    pub connect: Vec<String>,
}

/// Why `flockd radio-node` failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The config does not load.
    #[error(transparent)]
    Config(#[from] InvalidConfig),
    /// Nothing to serve, or it cannot be served.
    #[error("radio node {node}: {why}")]
    Node {
        /// The node.
        node: String,
        /// Why.
        why: String,
    },
    /// The lanes could not start.
    #[error(transparent)]
    Runtime(#[from] crate::runtime::RuntimeError),
    /// The output could not be written.
    #[error("cannot write the output")]
    Output(#[from] std::io::Error),
}

/// The endpoints a node dials: `connect`, or the central daemon's listen endpoints (a
/// wildcard address cannot be dialled: then `--connect` is needed).
pub fn endpoints(listen: &[String], connect: &[String]) -> Result<Vec<String>, String> {
    if !connect.is_empty() {
        return Ok(connect.to_vec());
    }
    if listen.is_empty() {
        return Err("the config's zenoh section listens nowhere: pass --connect tcp/HOST:PORT (where the central flockd run listens)".to_owned());
    }
    for e in listen {
        if e.contains("0.0.0.0") || e.contains("[::]") {
            return Err(format!(
                "the central daemon listens on {e}, which names no host: pass --connect tcp/HOST:PORT with its address"
            ));
        }
    }
    Ok(listen.to_vec())
}

/// Serve the node's lanes as `args` says, writing what it serves; returns when they stop.
pub fn run(args: &RadioNodeArgs, out: &mut dyn Write) -> Result<(), Error> {
    let c = load_config(&args.config)?;
    let fail = |why: String| Error::Node {
        node: args.node.clone(),
        why,
    };
    let own = crate::runtime::node_serve::node_config(&c, &args.node);
    if own.robots.is_empty() {
        return Err(fail(format!(
            "no robot in {} names this node (robots.<name>.node: {})",
            args.config.display(),
            args.node
        )));
    }
    let z = c
        .zenoh
        .clone()
        .ok_or_else(|| fail("the config has no zenoh section".to_owned()))?;
    serve(&c, &own, z, args, out, fail)
}

#[cfg(feature = "zenoh")]
fn serve(
    c: &crate::config::Config,
    own: &crate::config::Config,
    z: crate::config::types::ZenohConfig,
    args: &RadioNodeArgs,
    out: &mut dyn Write,
    fail: impl Fn(String) -> Error,
) -> Result<(), Error> {
    use crate::operator::zenoh_node::{connector, Side};
    use std::sync::Arc;
    let mut zc = z.clone();
    zc.connect = endpoints(&z.listen, &args.connect).map_err(&fail)?;
    zc.listen = Vec::new();
    zc.mode = crate::config::zenoh::ZenohMode::Peer;
    let session =
        crate::operator::zenoh_bridge::open_session(&zc).map_err(|e| fail(e.to_string()))?;
    let connect = connector(session, z, Side::Node);
    let clock: Arc<dyn flocktime::Clock> = Arc::new(flocktime::SystemClock::new());
    let names: Vec<&str> = own.robots.iter().map(|r| r.name.as_str()).collect();
    let run = if args.emulated {
        let dongles = crate::runtime::emulated::emulated_dongles(own, 1)?;
        crate::runtime::node_serve::start_node(c, &args.node, dongles, &connect, clock)?
    } else {
        let dongles = crate::runtime::daemon::open_dongles(own)?;
        crate::runtime::node_serve::start_node(c, &args.node, dongles, &connect, clock)?
    };
    writeln!(
        out,
        "radio node {}: serving {} ({} lanes: {}) to {:?}",
        args.node,
        names.join(", "),
        run.lanes().len(),
        run.lanes().join(", "),
        zc.connect
    )?;
    out.flush()?;
    let panicked = run.join();
    if panicked.is_empty() {
        Ok(())
    } else {
        Err(fail(format!(
            "lane thread {} panicked; the node stopped (its Crazyflies' links are lost for the central daemon)",
            panicked.join(", ")
        )))
    }
}

#[cfg(not(feature = "zenoh"))]
fn serve(
    _c: &crate::config::Config,
    _own: &crate::config::Config,
    _z: crate::config::types::ZenohConfig,
    _args: &RadioNodeArgs,
    _out: &mut dyn Write,
    fail: impl Fn(String) -> Error,
) -> Result<(), Error> {
    Err(fail(
        "this flockd was built without Zenoh: build it with `cargo build --release --features zenoh` (README \"Zenoh\")"
            .to_owned(),
    ))
}

#[cfg(test)]
mod tests {
    use super::endpoints;

    #[test]
    fn a_node_dials_the_central_listen_endpoints_unless_told_otherwise() {
        let l = vec!["tcp/127.0.0.1:7447".to_owned()];
        assert_eq!(endpoints(&l, &[]).unwrap(), l);
        let c = vec!["tcp/10.0.0.2:7447".to_owned()];
        assert_eq!(endpoints(&l, &c).unwrap(), c);
        let wild = vec!["tcp/0.0.0.0:7447".to_owned()];
        assert!(endpoints(&wild, &[]).unwrap_err().contains("--connect"));
        assert!(endpoints(&[], &[]).unwrap_err().contains("--connect"));
    }
}
