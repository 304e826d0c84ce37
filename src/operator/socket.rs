//! The local control socket: a Unix stream socket, mode 0600, that takes the same commands as the
//! keys, one word per line (`takeoff`, `land`, `emergency-land`, `kill`, `waypoint`, `consensus`,
//! `quit`, `reset`, `status`), answering one line each (`ok …` / `err …`; `status` answers the
//! status text then `.`). A connection whose peer uid (SO_PEERCRED) is not the socket owner's
//! is refused. [`ctl`] is the `flockd ctl` client (blocking std socket).

use std::io::{BufRead, BufReader, Write};
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader as TokioBufReader};
use tokio::net::{UnixListener, UnixStream};

use super::keys::{parse_word, word_of};
use super::view::render;
use super::OperatorError;
use crate::runtime::OperatorPort;

/// Longest command line accepted.
const MAX_LINE: usize = 256;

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
        loop {
            match self.listener.accept().await {
                Ok((stream, _)) => {
                    let sh = Arc::clone(&shared);
                    let owner = self.owner_uid;
                    tokio::spawn(async move {
                        if let Err(e) = handle(stream, owner, sh).await {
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
    while let Some(line) = lines.next_line().await? {
        if line.len() > MAX_LINE {
            wr.write_all(b"err line too long\n").await?;
            break;
        }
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
