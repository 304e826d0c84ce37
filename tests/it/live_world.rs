//! Shared by the tests that fly the live daemon over loopback: `flockd world config/world.yaml`
//! on ephemeral ports (its fake Vicon sending to a port bound here and released), and
//! `flockd run --headless --no-script` on world.yaml rewritten to its addresses, plus any extra
//! YAML (e.g. a `zenoh:` section), with its control socket in a fresh folder.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};

/// The two processes and where the daemon listens.
pub struct LiveWorld {
    /// `flockd world`.
    pub world: Child,
    /// `flockd run`.
    pub daemon: Child,
    /// The daemon's control socket.
    pub sock: PathBuf,
    /// The test's folder (config, run folder, socket).
    pub dir: PathBuf,
    drain: Option<std::thread::JoinHandle<()>>,
}

/// Start both for the test `tag`, the daemon's config being world.yaml + `extra`; returns once
/// the control socket exists.
pub fn start(tag: &str, extra: &str) -> LiveWorld {
    let root = super::dev_python::root();
    let dir = std::env::temp_dir().join(format!("flockd-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // A port for the daemon's Vicon receiver: bound here (port 0), then released for it.
    let vicon = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap();
    let mut world = Command::new(env!("CARGO_BIN_EXE_flockd"))
        .arg("world")
        .arg(root.join("config/world.yaml"))
        .args(["--port", "0", "--seconds", "150", "--vicon-dest"])
        .arg(vicon.to_string())
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // `cf1: udp://127.0.0.1:PORT` per Crazyflie, then the fake Vicon line.
    let mut lines = BufReader::new(world.stdout.take().unwrap()).lines();
    let mut text = std::fs::read_to_string(root.join("config/world.yaml")).unwrap();
    loop {
        let line = lines
            .next()
            .expect("the world prints its addresses")
            .unwrap();
        if line.starts_with("fake Vicon") {
            break;
        }
        if let Some((name, uri)) = line.split_once(": udp://") {
            let k: u16 = name.trim_start_matches("cf").parse().unwrap();
            let fixed = format!("uri: udp://127.0.0.1:{}", 19849 + k);
            text = text.replace(&fixed, &format!("uri: udp://{uri}"));
        }
    }
    let drain = std::thread::spawn(move || for _ in lines {});
    let text = text
        .replace("bind: 127.0.0.1:51001", &format!("bind: {vicon}"))
        .replace("out_dir: runs", &format!("out_dir: {}", dir.display()))
        + extra;
    let cfg = dir.join("world.yaml");
    std::fs::write(&cfg, text).unwrap();
    let sock = dir.join("flockd.sock");
    let daemon = Command::new(env!("CARGO_BIN_EXE_flockd"))
        .arg("run")
        .arg(&cfg)
        .args(["--headless", "--no-script", "--socket"])
        .arg(&sock)
        .arg("--record-dir")
        .arg(dir.join("run"))
        .env("RUST_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t = std::time::Instant::now();
    while !sock.exists() {
        assert!(
            t.elapsed() < std::time::Duration::from_secs(20),
            "no socket"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    LiveWorld {
        world,
        daemon,
        sock,
        dir,
        drain: Some(drain),
    }
}

impl LiveWorld {
    /// Kill both (a failed test), then panic with `why`.
    pub fn fail(&mut self, why: &str) -> ! {
        let _ = self.daemon.kill();
        let _ = self.world.kill();
        panic!("{why}");
    }

    /// Wait for the daemon to exit, stop the world, clean up; the daemon's exit status.
    pub fn finish(mut self) -> ExitStatus {
        let st = self.daemon.wait().unwrap();
        let _ = self.world.kill();
        let _ = self.world.wait();
        if let Some(d) = self.drain.take() {
            d.join().unwrap();
        }
        let _ = std::fs::remove_dir_all(&self.dir);
        st
    }
}
