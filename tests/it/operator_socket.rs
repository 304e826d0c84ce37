//! The control socket: mode 0600, every command word reaches the daemon's queue (kill also bumps
//! the kill epoch at once), `status` answers the status text, unknown words are refused, and a
//! connection from another user is refused (as root: a client run as `nobody` via `runuser`).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use std::os::unix::fs::PermissionsExt;
use std::path::PathBuf;
use std::sync::Arc;

use flockd::mission::{OperatorCommand, Task};
use flockd::operator::socket::{ctl, ControlSocket};
use flockd::runtime::wires::{ControlPorts, Wiring};
use flockd::runtime::OperatorPort;

/// The daemon side the socket talks to: the operator's port and the control thread's ports.
struct Served {
    _wiring: Wiring,
    control: ControlPorts,
    op: OperatorPort,
}

impl Served {
    /// The next command the control thread would take: a latched safety command (land,
    /// emergency land, quit) first, else the queue's head.
    fn next_command(&self) -> Option<OperatorCommand> {
        self.control
            .critical
            .take()
            .next()
            .or_else(|| self.control.commands.try_recv().ok())
    }
    fn kill_epoch(&self) -> u64 {
        self.op.kill_epoch()
    }
}

/// A path in the temp dir removed when the test ends (the served sockets outlive their tests'
/// threads otherwise).
struct TempPath(PathBuf);

impl std::ops::Deref for TempPath {
    type Target = PathBuf;
    fn deref(&self) -> &PathBuf {
        &self.0
    }
}

impl AsRef<std::path::Path> for TempPath {
    fn as_ref(&self) -> &std::path::Path {
        &self.0
    }
}

impl Drop for TempPath {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

fn sock_path(tag: &str) -> TempPath {
    TempPath(std::env::temp_dir().join(format!("flockd-test-{tag}-{}.sock", std::process::id())))
}

/// Serve `path` on a background tokio runtime; returns the daemon side.
fn serve(path: &std::path::Path, chmod: Option<u32>) -> Served {
    let wiring = Wiring::new(&[3]);
    let shared = Served {
        control: wiring.control(),
        op: wiring.operator(),
        _wiring: wiring,
    };
    let sh = Arc::new(shared.op.clone());
    let p = path.to_path_buf();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        rt.block_on(async move {
            let sock = ControlSocket::bind(&p).unwrap();
            if let Some(m) = chmod {
                std::fs::set_permissions(&p, std::fs::Permissions::from_mode(m)).unwrap();
            }
            tx.send(()).unwrap();
            sock.serve(sh).await;
        });
    });
    rx.recv().unwrap();
    shared
}

#[test]
fn commands_reach_the_daemon_and_the_socket_is_0600() {
    let path = sock_path("cmds");
    let shared = serve(&path, None);
    let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600);
    for (word, cmd) in [
        ("takeoff", OperatorCommand::TakeOff),
        ("consensus", OperatorCommand::SwitchTask(Task::Consensus)),
        ("waypoint", OperatorCommand::SwitchTask(Task::Waypoint)),
        ("land", OperatorCommand::Land),
        ("emergency-land", OperatorCommand::EmergencyLand),
        ("quit", OperatorCommand::Quit),
        ("reset", OperatorCommand::Reset),
    ] {
        let r = ctl(&path, word).unwrap();
        assert_eq!(r.trim(), format!("ok {word}"));
        assert_eq!(shared.next_command(), Some(cmd));
    }
    assert_eq!(shared.kill_epoch(), 0);
    assert_eq!(ctl(&path, "kill").unwrap().trim(), "ok kill");
    assert_eq!(
        shared.kill_epoch(),
        1,
        "kill acts at once through the epoch"
    );
    let status = ctl(&path, "status").unwrap();
    assert!(status.contains("state:"), "{status}");
    let err = ctl(&path, "fly-away").unwrap_err().to_string();
    assert!(err.contains("unknown command"), "{err}");
    println!("status reply:\n{status}");
}

fn as_nobody(args: &[&str]) -> Option<std::process::Output> {
    let is_root = std::process::Command::new("id")
        .arg("-u")
        .output()
        .ok()
        .is_some_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
    if !is_root {
        println!("skipped: not root");
        return None;
    }
    let out = std::process::Command::new("runuser")
        .args(["-u", "nobody", "--"])
        .args(args)
        .output();
    match out {
        Ok(o) => Some(o),
        Err(e) => {
            println!("skipped: runuser unavailable ({e})");
            None
        }
    }
}

#[test]
fn another_user_is_refused() {
    // The flockd binary must be executable by `nobody`: copy it to a world-readable place.
    let exe = PathBuf::from(env!("CARGO_BIN_EXE_flockd"));
    let copy =
        TempPath(std::env::temp_dir().join(format!("flockd-test-bin-{}", std::process::id())));
    std::fs::copy(&exe, &copy).unwrap();
    std::fs::set_permissions(&copy, std::fs::Permissions::from_mode(0o755)).unwrap();
    let copy_s = copy.to_str().unwrap().to_owned();

    // 1. The socket as created (0600, owned by us): the other user cannot even connect.
    let path = sock_path("perm");
    let shared = serve(&path, None);
    let p = path.to_str().unwrap().to_owned();
    if let Some(o) = as_nobody(&[&copy_s, "ctl", "--socket", &p, "kill"]) {
        let err = String::from_utf8_lossy(&o.stderr);
        println!(
            "nobody on a 0600 socket: exit {:?}: {}",
            o.status.code(),
            err.trim()
        );
        assert!(!o.status.success());
        // `flockd ctl` refuses a socket that is not its user's before it even connects.
        assert!(
            err.contains("belongs to uid 0, not to you (uid 65534)"),
            "{err}"
        );
        assert_eq!(shared.kill_epoch(), 0);
    }

    // 2. Even if the file mode were opened up, SO_PEERCRED refuses another uid.
    let path2 = sock_path("cred");
    let shared2 = serve(&path2, Some(0o666));
    let p2 = path2.to_str().unwrap().to_owned();
    if let Some(o) = as_nobody(&[&copy_s, "ctl", "--socket", &p2, "kill"]) {
        let err = String::from_utf8_lossy(&o.stderr);
        println!(
            "nobody on a 0666 socket: exit {:?}: {}",
            o.status.code(),
            err.trim()
        );
        assert!(!o.status.success());
        // `flockd ctl` itself refuses a socket that is not its user's before connecting.
        assert!(
            err.contains("belongs to uid 0, not to you (uid 65534)"),
            "{err}"
        );
        assert_eq!(shared2.kill_epoch(), 0, "the other user's kill did nothing");
        assert_eq!(shared2.next_command(), None);
    }
    // 3. A raw client of another uid is refused by the daemon (SO_PEERCRED): it answers at
    // once, before reading (so the client only reads: a write could race the close).
    let raw = format!(
        "import socket; s = socket.socket(socket.AF_UNIX); s.connect({p2:?}); \
         print(s.recv(200).decode().strip())"
    );
    if let Some(o) = as_nobody(&["python3", "-c", &raw]) {
        let out = String::from_utf8_lossy(&o.stdout);
        println!("raw client as nobody: {}", out.trim());
        assert!(
            out.contains("refused: uid 65534"),
            "{out} {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert_eq!(shared2.kill_epoch(), 0);
    }
    let _ = std::fs::remove_file(&copy);
}

/// Issue 13: a socket another user bound first (here `nobody`, answering "ok kill" to anything,
/// in a directory everyone may write) is refused by both the daemon and `flockd ctl`, with the
/// reason.
#[test]
fn r13_a_socket_squatted_by_another_user_is_refused_by_daemon_and_client() {
    let dir = std::env::temp_dir().join(format!("flockd-squat-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o1777)).unwrap();
    let path = dir.join("flockd.sock");
    let server = format!(
        "import socket, os\n\
         s = socket.socket(socket.AF_UNIX)\n\
         s.bind({:?})\n\
         os.chmod({:?}, 0o666)\n\
         s.listen(8)\n\
         import signal; signal.alarm(20)\n\
         print('ready', flush=True)\n\
         while True:\n\
         \x20   c, _ = s.accept()\n\
         \x20   c.recv(100)\n\
         \x20   c.send(b'ok kill\\n')\n\
         \x20   c.close()\n",
        path.to_str().unwrap(),
        path.to_str().unwrap()
    );
    let Some(_) = as_nobody(&["true"]) else {
        return;
    };
    let mut child = std::process::Command::new("runuser")
        .args(["-u", "nobody", "--", "python3", "-c", &server])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(child.stdout.take().unwrap()),
        &mut line,
    )
    .unwrap();
    assert_eq!(line.trim(), "ready");
    let chain = |e: &dyn std::error::Error| {
        let mut s = e.to_string();
        let mut src = e.source();
        while let Some(x) = src {
            s = format!("{s}: {x}");
            src = x.source();
        }
        s
    };
    let client = chain(&ctl(&path, "kill").unwrap_err());
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let daemon = chain(
        &rt.block_on(async { ControlSocket::bind(&path).map(|_| ()) })
            .unwrap_err(),
    );
    let _ = child.kill();
    let _ = child.wait();
    let _ = std::fs::remove_dir_all(&dir);
    println!("flockd ctl: {client}");
    println!("daemon: {daemon}");
    for e in [&client, &daemon] {
        assert!(
            e.contains("belongs to uid 65534, not to you (uid 0)"),
            "{e}"
        );
    }
}

/// Issue 13: 2,000 idle connections and a 64 MiB line do not lock out the operator: `status`
/// answers within 1 s (the idlest connections are closed beyond 64; the line is refused after
/// 256 bytes without being buffered).
#[test]
fn r13_idle_connections_and_a_huge_line_do_not_lock_out_the_operator() {
    use std::io::{Read, Write};
    let path = sock_path("idle");
    let _shared = serve(&path, None);
    let mut idle = Vec::new();
    for _ in 0..2000 {
        if let Ok(s) = std::os::unix::net::UnixStream::connect(&path) {
            idle.push(s);
        }
    }
    let mut big = std::os::unix::net::UnixStream::connect(&path).unwrap();
    big.set_write_timeout(Some(std::time::Duration::from_secs(2)))
        .unwrap();
    let chunk = vec![b'x'; 1 << 20];
    let mut sent = 0usize;
    for _ in 0..64 {
        match big.write(&chunk) {
            Ok(n) => sent += n,
            Err(_) => break,
        }
    }
    let mut reply = String::new();
    big.set_read_timeout(Some(std::time::Duration::from_secs(2)))
        .unwrap();
    let _ = big.read_to_string(&mut reply);
    let t = std::time::Instant::now();
    let status = ctl(&path, "status").unwrap();
    let dt = t.elapsed();
    println!(
        "{} idle connections opened, {sent} bytes of one line written before the daemon closed it \
         ({:?}); status answered in {dt:?}",
        idle.len(),
        reply.trim()
    );
    assert!(status.contains("state:"));
    assert!(dt < std::time::Duration::from_secs(1), "{dt:?}");
    assert!(reply.contains("line too long"), "{reply}");
    assert!(sent < 64 << 20, "the daemon stopped reading: {sent} bytes");
}
