//! The local control socket: a Unix stream socket, mode 0600, that takes the same commands as the
//! keys, one word per line (`takeoff`, `land`, `emergency-land`, `kill`, `waypoint`, `consensus`,
//! `quit`, `reset`, `status`), answering one line each (`ok …` / `err …`; `status` answers the
//! status text then `.`). A connection whose peer uid (SO_PEERCRED) is not the socket owner's
//! is refused. Each connection may send at most [`RATE_PER_S`] ordinary commands per second
//! (burst [`RATE_BURST`]), and all connections together [`GLOBAL_RATE_PER_S`] commands that
//! change something (`status` only counts against its own connection); beyond that a line gets
//! `err rate limited` and, after
//! [`MAX_REFUSED_IN_A_ROW`] refusals in a row, is closed. Kill, land, emergency-land and quit are
//! never rate limited. [`ctl`] is the `flockd ctl` client (blocking std socket).

use std::io::{BufRead, BufReader, Write};
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader as TokioBufReader};
use tokio::net::{UnixListener, UnixStream};

use super::keys::{parse_word, word_of};
use super::view::render;
use super::OperatorError;
use crate::mission::OperatorCommand;
use crate::runtime::OperatorPort;

/// Longest command line accepted.
const MAX_LINE: usize = 256;

/// Ordinary commands (and `status`) per second one connection may send.
pub const RATE_PER_S: f64 = 20.0;
/// The burst a connection may send at once.
pub const RATE_BURST: f64 = 20.0;
/// Rate-limited lines in a row after which the connection is closed.
pub const MAX_REFUSED_IN_A_ROW: u32 = 100;

/// All connections together (a client that reconnects in a loop is still bounded).
pub const GLOBAL_RATE_PER_S: f64 = 2.0 * RATE_PER_S;

/// A token bucket: `rate_per_s` tokens per second up to `burst`. Time is an argument.
#[derive(Debug, Clone, Copy)]
pub struct RateLimit {
    tokens: f64,
    last_s: f64,
    rate_per_s: f64,
    burst: f64,
}

impl RateLimit {
    /// One connection's bucket ([`RATE_PER_S`], [`RATE_BURST`]), full at time `now_s`.
    pub fn new(now_s: f64) -> Self {
        Self::with(now_s, RATE_PER_S, RATE_BURST)
    }

    /// A bucket of `rate_per_s` up to `burst`, full at `now_s`.
    pub fn with(now_s: f64, rate_per_s: f64, burst: f64) -> Self {
        RateLimit {
            tokens: burst,
            last_s: now_s,
            rate_per_s,
            burst,
        }
    }

    /// Take one token at `now_s`; false when the bucket is empty.
    pub fn allow(&mut self, now_s: f64) -> bool {
        let dt = (now_s - self.last_s).max(0.0);
        self.last_s = now_s;
        self.tokens = (self.tokens + dt * self.rate_per_s).min(self.burst);
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            true
        } else {
            false
        }
    }
}

/// The bucket every connection shares, and the count of refused lines for a once-a-second log.
#[derive(Debug)]
struct Shared {
    limit: RateLimit,
    refused: u64,
    last_warn_s: f64,
}

impl Shared {
    /// Count one refused line at `now_s`; the number to report when a warning is due.
    fn refused(&mut self, now_s: f64) -> Option<u64> {
        self.refused += 1;
        if now_s - self.last_warn_s >= 1.0 {
            self.last_warn_s = now_s;
            return Some(std::mem::take(&mut self.refused));
        }
        None
    }
}

fn lock_shared(m: &std::sync::Mutex<Shared>) -> std::sync::MutexGuard<'_, Shared> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Commands that are never rate limited (they stop or land the swarm).
fn is_safety_word(w: &str) -> bool {
    matches!(
        parse_word(w),
        Some(
            OperatorCommand::Kill
                | OperatorCommand::Land
                | OperatorCommand::EmergencyLand
                | OperatorCommand::Quit
        )
    )
}

/// Where the socket lives by default: `$XDG_RUNTIME_DIR/flockd.sock`, else `/tmp/flockd.sock`.
pub fn default_socket_path() -> PathBuf {
    match std::env::var_os("XDG_RUNTIME_DIR") {
        Some(d) if !d.is_empty() => PathBuf::from(d).join("flockd.sock"),
        _ => PathBuf::from("/tmp/flockd.sock"),
    }
}

fn sock_err(path: &Path, source: std::io::Error) -> OperatorError {
    OperatorError::Socket {
        path: path.to_path_buf(),
        source,
    }
}

/// A bound control socket (removed on drop).
#[derive(Debug)]
pub struct ControlSocket {
    listener: UnixListener,
    path: PathBuf,
    owner_uid: u32,
}

impl ControlSocket {
    /// Bind `path` (inside a tokio runtime), mode 0600. A stale socket file nobody listens on is
    /// replaced; a live one is an error.
    pub fn bind(path: &Path) -> Result<Self, OperatorError> {
        if path.exists() {
            if std::os::unix::net::UnixStream::connect(path).is_ok() {
                return Err(sock_err(
                    path,
                    std::io::Error::new(
                        std::io::ErrorKind::AddrInUse,
                        "another flockd is listening there",
                    ),
                ));
            }
            std::fs::remove_file(path).map_err(|e| sock_err(path, e))?;
        }
        let listener = UnixListener::bind(path).map_err(|e| sock_err(path, e))?;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600))
            .map_err(|e| sock_err(path, e))?;
        let owner_uid = std::fs::metadata(path)
            .map_err(|e| sock_err(path, e))?
            .uid();
        Ok(ControlSocket {
            listener,
            path: path.to_path_buf(),
            owner_uid,
        })
    }

    /// The socket path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Accept connections forever, one task each.
    pub async fn serve(self, shared: Arc<OperatorPort>) {
        let t0 = tokio::time::Instant::now();
        let global = Arc::new(std::sync::Mutex::new(Shared {
            limit: RateLimit::with(0.0, GLOBAL_RATE_PER_S, GLOBAL_RATE_PER_S),
            refused: 0,
            last_warn_s: f64::NEG_INFINITY,
        }));
        loop {
            match self.listener.accept().await {
                Ok((stream, _)) => {
                    let sh = Arc::clone(&shared);
                    let owner = self.owner_uid;
                    let g = Arc::clone(&global);
                    tokio::spawn(async move {
                        if let Err(e) = handle(stream, owner, sh, t0, g).await {
                            tracing::debug!(error = %e, "control connection ended");
                        }
                    });
                }
                Err(e) => {
                    tracing::warn!(error = %e, "control socket accept failed");
                    tokio::time::sleep(std::time::Duration::from_millis(50)).await;
                }
            }
        }
    }
}

impl Drop for ControlSocket {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// The reply to one command line.
pub fn reply(line: &str, shared: &OperatorPort) -> String {
    let w = line.trim();
    if w == "status" {
        let mut s = render(&shared.status()).join("\n");
        s.push_str("\n.\n");
        return s;
    }
    match parse_word(w) {
        Some(cmd) => {
            if shared.command(cmd) {
                format!("ok {}\n", word_of(cmd))
            } else {
                format!("err command queue full, {} dropped\n", word_of(cmd))
            }
        }
        None => format!(
            "err unknown command `{}` (takeoff land emergency-land kill waypoint consensus quit reset status)\n",
            w.chars().take(40).collect::<String>()
        ),
    }
}

async fn handle(
    stream: UnixStream,
    owner_uid: u32,
    shared: Arc<OperatorPort>,
    t0: tokio::time::Instant,
    global: Arc<std::sync::Mutex<Shared>>,
) -> std::io::Result<()> {
    let peer = stream.peer_cred()?.uid();
    let (rd, mut wr) = stream.into_split();
    if peer != owner_uid {
        tracing::warn!(
            peer_uid = peer,
            "control connection from another user refused"
        );
        wr.write_all(format!("err refused: uid {peer} is not the daemon's user\n").as_bytes())
            .await?;
        return Ok(());
    }
    let mut lines = TokioBufReader::new(rd).lines();
    let mut limit = RateLimit::new(t0.elapsed().as_secs_f64());
    let mut refused_in_a_row = 0u32;
    let mut refused_total = 0u64;
    while let Some(line) = lines.next_line().await? {
        if line.len() > MAX_LINE {
            wr.write_all(b"err line too long\n").await?;
            break;
        }
        let now_s = t0.elapsed().as_secs_f64();
        // `status` changes nothing: only the per-connection limit applies to it.
        let allowed = is_safety_word(line.trim())
            || (limit.allow(now_s)
                && (line.trim() == "status" || lock_shared(&global).limit.allow(now_s)));
        if !allowed {
            refused_in_a_row += 1;
            refused_total += 1;
            if let Some(n) = lock_shared(&global).refused(now_s) {
                tracing::warn!(
                    refused = n,
                    per_connection_per_s = RATE_PER_S,
                    all_per_s = GLOBAL_RATE_PER_S,
                    "control socket: commands rate limited (kill, land, emergency-land and quit always pass)"
                );
            }
            if refused_in_a_row >= MAX_REFUSED_IN_A_ROW {
                tracing::debug!(refused_total, "control connection closed: command flood");
                wr.write_all(b"err flood: connection closed\n").await?;
                break;
            }
            wr.write_all(
                format!("err rate limited: at most {RATE_PER_S} commands/s per connection\n")
                    .as_bytes(),
            )
            .await?;
            continue;
        }
        refused_in_a_row = 0;
        wr.write_all(reply(&line, &shared).as_bytes()).await?;
    }
    Ok(())
}

/// `flockd ctl`: send one command to the daemon at `path` and return its reply.
pub fn ctl(path: &Path, word: &str) -> Result<String, OperatorError> {
    let mut s = std::os::unix::net::UnixStream::connect(path).map_err(|e| sock_err(path, e))?;
    s.set_read_timeout(Some(std::time::Duration::from_secs(5)))
        .map_err(|e| sock_err(path, e))?;
    // A daemon that refuses this peer answers and closes before reading, so a failed write is
    // not the end: read its reply first, and report the write error only if there is none.
    let sent = s
        .write_all(format!("{}\n", word.trim()).as_bytes())
        .and_then(|()| s.shutdown(std::net::Shutdown::Write));
    let mut out = String::new();
    let mut rd = BufReader::new(s);
    loop {
        let mut line = String::new();
        match rd.read_line(&mut line) {
            Ok(0) => break,
            Ok(_) => {
                let end = line.trim_end() == "." || (word.trim() != "status");
                out.push_str(&line);
                if end {
                    break;
                }
            }
            Err(e) => {
                if out.is_empty() {
                    return Err(sock_err(path, sent.err().unwrap_or(e)));
                }
                break;
            }
        }
    }
    if let (Err(e), true) = (&sent, out.is_empty()) {
        return Err(sock_err(path, std::io::Error::new(e.kind(), e.to_string())));
    }
    if out.starts_with("err") {
        return Err(OperatorError::Refused(out.trim_end().to_owned()));
    }
    if out.is_empty() {
        return Err(OperatorError::Refused(
            "no reply (connection closed)".into(),
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bucket_allows_a_burst_then_the_rate() {
        let mut r = RateLimit::new(0.0);
        let burst = (0..100).filter(|_| r.allow(0.0)).count();
        assert_eq!(burst, 20);
        // One second later: 20 more, at 1 ms spacing only as many as have refilled.
        let later = (0..1000)
            .filter(|k| r.allow(1.0 + f64::from(*k) * 0.001))
            .count();
        assert!((39..=41).contains(&later), "{later}");
    }

    #[test]
    fn safety_words_are_never_limited() {
        for w in ["kill", "land", "emergency-land", "quit"] {
            assert!(is_safety_word(w), "{w}");
        }
        for w in ["takeoff", "consensus", "waypoint", "reset", "status"] {
            assert!(!is_safety_word(w), "{w}");
        }
    }
}
