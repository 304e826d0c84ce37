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

fn sock_path(tag: &str) -> PathBuf {
    std::env::temp_dir().join(format!("flockd-test-{tag}-{}.sock", std::process::id()))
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
    let copy = std::env::temp_dir().join(format!("flockd-test-bin-{}", std::process::id()));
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
        assert!(err.contains("Permission denied"), "{err}");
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
        assert!(err.contains("refused: uid 65534"), "{err}");
        assert_eq!(shared2.kill_epoch(), 0, "the other user's kill did nothing");
        assert_eq!(shared2.next_command(), None);
    }
    let _ = std::fs::remove_file(&copy);
}
