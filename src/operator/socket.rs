//! The local control socket: a Unix stream socket, mode 0600, that takes the same commands as the
//! keys, one word per line (`takeoff`, `land`, `emergency-land`, `kill`, `waypoint`, `consensus`,
//! `quit`, `reset`, `status`), answering one line each (`ok …` / `err …`; `status` answers the
//! status text then `.`). A connection whose peer uid (SO_PEERCRED) is not the socket owner's
//! is refused. Each connection may send at most [`RATE_PER_S`] ordinary commands per second
//! (burst [`RATE_BURST`]), and all connections together [`GLOBAL_RATE_PER_S`] commands that
//! change something (`status` only counts against its own connection); beyond that a line gets
//! `err rate limited` and, after
//! [`MAX_REFUSED_IN_A_ROW`] refusals in a row, is closed. Kill, land, emergency-land and quit are
//! never rate limited. Lines are read incrementally and refused past [`MAX_LINE`] bytes (never
//! buffered whole); at most [`MAX_CONNECTIONS`] stay open (a new one closes the idlest), and a
//! connection silent for [`IDLE_TIMEOUT`] is closed. The default socket lives in a directory only
//! the user can enter ([`default_socket_path`]); the daemon and [`ctl`] (the `flockd ctl`
//! client, blocking std socket) refuse a socket, or a default directory, owned by another user,
//! and `ctl` also checks the listening process's uid (SO_PEERCRED) before trusting an answer.

use std::io::{BufRead, BufReader, Write};
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use tokio::io::{AsyncBufReadExt, AsyncRead, AsyncWriteExt, BufReader as TokioBufReader};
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

/// Commands that are never rate limited (they stop or land the swarm, or land one UAV:
/// `land cf2`).
fn is_safety_word(w: &str) -> bool {
    w.starts_with("land ")
        || matches!(
            parse_word(w),
            Some(
                OperatorCommand::Kill
                    | OperatorCommand::Land
                    | OperatorCommand::EmergencyLand
                    | OperatorCommand::Quit
            )
        )
}

/// Most control connections open at once; a new one beyond it closes the one idle longest.
pub const MAX_CONNECTIONS: usize = 64;

/// A connection that sends no complete line for this long is closed.
pub const IDLE_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(30);

/// The uid this process runs as (the owner of `/proc/self`).
pub fn my_uid() -> Option<u32> {
    std::fs::metadata("/proc/self").ok().map(|m| m.uid())
}

/// Where the socket lives by default: `$XDG_RUNTIME_DIR/flockd.sock` (a directory only the user
/// can enter), else `flockd.sock` in a private directory `flockd-<uid>` (mode 0700) under the
/// temporary directory — never a fixed name in a directory every user can write, where another
/// user could bind it first.
pub fn default_socket_path() -> PathBuf {
    match std::env::var_os("XDG_RUNTIME_DIR") {
        Some(d) if !d.is_empty() => PathBuf::from(d).join("flockd.sock"),
        _ => private_dir().join("flockd.sock"),
    }
}

/// `flockd-<uid>` under the temporary directory.
fn private_dir() -> PathBuf {
    let uid = my_uid().map_or_else(|| "unknown".to_owned(), |u| u.to_string());
    std::env::temp_dir().join(format!("flockd-{uid}"))
}

fn denied(sock: &Path, why: String) -> OperatorError {
    sock_err(
        sock,
        std::io::Error::new(std::io::ErrorKind::PermissionDenied, why),
    )
}

/// The directory holding the socket must be the user's own and closed to others when it is the
/// default one (the private `flockd-<uid>`, created here with mode 0700, or
/// `$XDG_RUNTIME_DIR`); a directory the user named with `--socket` only has to exist (the
/// socket itself, and for `flockd ctl` the peer's uid, are still checked).
fn check_dir(sock: &Path) -> Result<(), OperatorError> {
    let Some(dir) = sock.parent().filter(|d| !d.as_os_str().is_empty()) else {
        return Ok(());
    };
    let default_private = dir == private_dir();
    if default_private && !dir.exists() {
        use std::os::unix::fs::DirBuilderExt;
        std::fs::DirBuilder::new()
            .mode(0o700)
            .create(dir)
            .map_err(|e| sock_err(sock, e))?;
    }
    let xdg = std::env::var_os("XDG_RUNTIME_DIR").map(PathBuf::from);
    if !default_private && xdg.as_deref() != Some(dir) {
        return Ok(());
    }
    let m = std::fs::symlink_metadata(dir).map_err(|e| sock_err(sock, e))?;
    let me = my_uid();
    if !m.is_dir() {
        return Err(denied(
            sock,
            format!("{} is not a directory", dir.display()),
        ));
    }
    if let Some(me) = me.filter(|&u| u != m.uid()) {
        return Err(denied(
            sock,
            format!(
                "{} belongs to uid {}, not to you (uid {me}): another user may be waiting \
                 there; refusing it (remove it, or pass --socket)",
                dir.display(),
                m.uid()
            ),
        ));
    }
    if m.mode() & 0o077 != 0 {
        return Err(denied(
            sock,
            format!(
                "{} has mode {:o}: other users could replace the socket (chmod 700 it)",
                dir.display(),
                m.mode() & 0o777
            ),
        ));
    }
    Ok(())
}

/// A socket file that exists must be the user's own.
fn check_socket_owner(sock: &Path) -> Result<(), OperatorError> {
    let Ok(m) = std::fs::symlink_metadata(sock) else {
        return Ok(());
    };
    match my_uid() {
        Some(me) if m.uid() != me => Err(denied(
            sock,
            format!(
                "the socket belongs to uid {}, not to you (uid {me}): another user's process; \
                 refusing it",
                m.uid()
            ),
        )),
        _ => Ok(()),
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
        check_dir(path)?;
        check_socket_owner(path)?;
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
        let mut conns: Vec<Arc<Conn>> = Vec::with_capacity(MAX_CONNECTIONS);
        let mut evicted = 0u64;
        loop {
            match self.listener.accept().await {
                Ok((stream, _)) => {
                    conns.retain(|c| !c.done.load(std::sync::atomic::Ordering::Relaxed));
                    if conns.len() >= MAX_CONNECTIONS {
                        // Close the one idle longest (a client that connects and says nothing
                        // must not lock the operator out).
                        if let Some(k) = (0..conns.len())
                            .min_by_key(|&k| conns.get(k).map_or(u64::MAX, |c| c.active_ms()))
                        {
                            let c = conns.swap_remove(k);
                            c.close.notify_one();
                            evicted += 1;
                            if evicted.is_power_of_two() {
                                tracing::warn!(
                                    evicted,
                                    max = MAX_CONNECTIONS,
                                    "control socket: too many connections, the idlest closed"
                                );
                            }
                        }
                    }
                    let conn = Arc::new(Conn::new(t0));
                    conns.push(Arc::clone(&conn));
                    let sh = Arc::clone(&shared);
                    let owner = self.owner_uid;
                    let g = Arc::clone(&global);
                    tokio::spawn(async move {
                        let r = tokio::select! {
                            r = handle(stream, owner, sh, t0, g, &conn) => r,
                            () = conn.close.notified() => Ok(()),
                        };
                        conn.done.store(true, std::sync::atomic::Ordering::Relaxed);
                        if let Err(e) = r {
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

/// One open connection, as the acceptor sees it.
#[derive(Debug)]
struct Conn {
    t0: tokio::time::Instant,
    /// Last activity, ms since `t0`.
    active_ms: std::sync::atomic::AtomicU64,
    close: tokio::sync::Notify,
    done: std::sync::atomic::AtomicBool,
}

impl Conn {
    fn new(t0: tokio::time::Instant) -> Self {
        let c = Conn {
            t0,
            active_ms: std::sync::atomic::AtomicU64::new(0),
            close: tokio::sync::Notify::new(),
            done: std::sync::atomic::AtomicBool::new(false),
        };
        c.touch();
        c
    }

    fn touch(&self) {
        let ms = u64::try_from(self.t0.elapsed().as_millis()).unwrap_or(u64::MAX);
        self.active_ms
            .store(ms, std::sync::atomic::Ordering::Relaxed);
    }

    fn active_ms(&self) -> u64 {
        self.active_ms.load(std::sync::atomic::Ordering::Relaxed)
    }
}

/// What one bounded line read got.
#[derive(Debug, PartialEq, Eq)]
enum LineRead {
    /// A complete line (without the newline) is in the buffer.
    Line,
    /// More than [`MAX_LINE`] bytes without a newline: the rest is not read.
    TooLong,
    /// The peer closed.
    Eof,
}

/// Read one line into `buf` (cleared first), never holding more than [`MAX_LINE`] bytes of it.
async fn read_line_bounded<R: AsyncRead + Unpin>(
    rd: &mut TokioBufReader<R>,
    buf: &mut Vec<u8>,
) -> std::io::Result<LineRead> {
    buf.clear();
    loop {
        let avail = rd.fill_buf().await?;
        if avail.is_empty() {
            return Ok(LineRead::Eof);
        }
        let (take, done) = match avail.iter().position(|&b| b == b'\n') {
            Some(k) => (k, true),
            None => (avail.len(), false),
        };
        if buf.len() + take > MAX_LINE {
            return Ok(LineRead::TooLong);
        }
        buf.extend_from_slice(avail.get(..take).unwrap_or(&[]));
        rd.consume(take + usize::from(done));
        if done {
            return Ok(LineRead::Line);
        }
    }
}

/// The reply to one command line.
pub fn reply(line: &str, shared: &OperatorPort) -> String {
    let w = line.trim();
    if w == "status" {
        let mut s = render(&shared.status(), super::view::LOG_WIDTH).join("\n");
        s.push_str("\n.\n");
        return s;
    }
    if let Some(name) = w.strip_prefix("land ").map(str::trim) {
        return match super::api::land_uav_command(name, &shared.status()) {
            Ok(cmd) if shared.command(cmd) => format!("ok land {name}\n"),
            Ok(_) => "err command queue full, land dropped\n".to_owned(),
            Err(why) => format!("err {why}\n"),
        };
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
    conn: &Conn,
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
    let mut rd = TokioBufReader::with_capacity(1024, rd);
    let mut buf = Vec::with_capacity(MAX_LINE);
    let mut limit = RateLimit::new(t0.elapsed().as_secs_f64());
    let mut refused_in_a_row = 0u32;
    let mut refused_total = 0u64;
    loop {
        let got =
            match tokio::time::timeout(IDLE_TIMEOUT, read_line_bounded(&mut rd, &mut buf)).await {
                Ok(r) => r?,
                Err(_) => {
                    wr.write_all(b"err idle: connection closed\n").await?;
                    break;
                }
            };
        match got {
            LineRead::Eof => break,
            LineRead::TooLong => {
                wr.write_all(format!("err line too long (max {MAX_LINE} bytes)\n").as_bytes())
                    .await?;
                break;
            }
            LineRead::Line => conn.touch(),
        }
        let line = String::from_utf8_lossy(&buf).into_owned();
        let now_s = t0.elapsed().as_secs_f64();
        // A JSON request (the versioned protocol, `super::api`) or a plain word.
        let json_op = line
            .trim_start()
            .starts_with('{')
            .then(|| super::api::op_of(&line).unwrap_or_default());
        let (safety, read_only) = match &json_op {
            Some(op) => (
                super::api::is_safety_op(op),
                matches!(op.as_str(), "status" | "hello" | "subscribe"),
            ),
            None => (is_safety_word(line.trim()), line.trim() == "status"),
        };
        // `status` changes nothing: only the per-connection limit applies to it.
        let allowed = safety
            || (limit.allow(now_s) && (read_only || lock_shared(&global).limit.allow(now_s)));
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
        if json_op.is_none() {
            wr.write_all(reply(&line, &shared).as_bytes()).await?;
            continue;
        }
        let r = super::api::reply(&line, &shared);
        wr.write_all(r.line.as_bytes()).await?;
        if let Some(every_s) = r.subscribe_every_s {
            // Status updates until the client sends anything or closes.
            let period = std::time::Duration::from_secs_f64(every_s);
            loop {
                tokio::select! {
                    _ = read_line_bounded(&mut rd, &mut buf) => return Ok(()),
                    () = tokio::time::sleep(period) => {
                        conn.touch();
                        let line = super::api::status_event(&shared.status());
                        wr.write_all(line.as_bytes()).await?;
                    }
                }
            }
        }
    }
    Ok(())
}

/// Connect to `path` and check who answers: the listening process must run as this user
/// (SO_PEERCRED), or its answer is not trusted (a socket squatted by another user).
fn connect_checked(path: &Path) -> Result<std::os::unix::net::UnixStream, OperatorError> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_io()
        .build()
        .map_err(|e| sock_err(path, e))?;
    let (s, peer) = rt
        .block_on(async {
            let s = UnixStream::connect(path).await?;
            let peer = s.peer_cred()?.uid();
            Ok::<_, std::io::Error>((s.into_std()?, peer))
        })
        .map_err(|e| sock_err(path, e))?;
    s.set_nonblocking(false).map_err(|e| sock_err(path, e))?;
    if let Some(me) = my_uid().filter(|&u| u != peer) {
        return Err(denied(
            path,
            format!(
                "the process listening there runs as uid {peer}, not as you (uid {me}): not \
                 flockd's daemon of this user; its answer is not trusted"
            ),
        ));
    }
    Ok(s)
}

/// `flockd ctl`: send one command to the daemon at `path` and return its reply.
pub fn ctl(path: &Path, word: &str) -> Result<String, OperatorError> {
    check_dir(path)?;
    if std::fs::symlink_metadata(path).is_err() {
        return Err(OperatorError::NoDaemon(path.to_path_buf()));
    }
    check_socket_owner(path)?;
    let mut s = match connect_checked(path) {
        Err(OperatorError::Socket { source, .. })
            if source.kind() == std::io::ErrorKind::ConnectionRefused =>
        {
            // A socket file left behind by a daemon that is gone.
            return Err(OperatorError::NoDaemon(path.to_path_buf()));
        }
        r => r?,
    };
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
        for w in ["kill", "land", "emergency-land", "quit", "land cf2"] {
            assert!(is_safety_word(w), "{w}");
        }
        for w in ["takeoff", "consensus", "waypoint", "reset", "status"] {
            assert!(!is_safety_word(w), "{w}");
        }
    }
}
