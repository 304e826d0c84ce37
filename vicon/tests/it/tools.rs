//! The library entry points behind `flockd fake-vicon` and `flockd capture`, run briefly over
//! loopback (port 0). They are real-time tools, so these tests use short durations with wide margins.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use flocktime::{Duration, SystemClock};
use std::net::SocketAddr;
use std::sync::atomic::AtomicBool;
use vicon::capture::{run_capture, CaptureArgs, CaptureInput, ReplaySource};
use vicon::ds::client::DataStreamConfig;
use vicon::fake::ds_server::DataStreamServer;
use vicon::fake::{run_fake_vicon, FakeProtocol, FakeViconArgs};
use vicon::udp::source::{UdpObjectSource, UdpSourceConfig};
use vicon::MocapSource;

fn lo() -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], 0))
}

#[test]
fn run_fake_vicon_udp_feeds_a_receiver() {
    let cfg = UdpSourceConfig {
        bind: lo(),
        ..Default::default()
    };
    let mut rx = UdpObjectSource::bind(cfg, SystemClock::new()).unwrap();
    let args = FakeViconArgs {
        protocol: FakeProtocol::Udp {
            bind: lo(),
            dest: rx.local_addr().unwrap(),
        },
        duration: Some(Duration::from_millis(200)),
        ..Default::default()
    };
    let stop = AtomicBool::new(false);
    let h = std::thread::spawn(move || run_fake_vicon(&args, &stop).unwrap());
    let mut got = 0;
    while let Some(f) = rx.recv_timeout(Duration::from_millis(500)).unwrap() {
        assert_eq!(f.bodies.len(), 3);
        got += 1;
    }
    let stats = h.join().unwrap();
    // The first 4 frames are the stream's probation (believed after 5 that fit).
    assert!(
        stats.sent > 10 && got + 4 == stats.sent,
        "{got} of {stats:?}"
    );
}

#[test]
fn run_capture_records_a_datastream_session_for_replay() {
    let server = DataStreamServer::bind(lo(), false).unwrap();
    let addr = server.local_addr().unwrap();
    let h = std::thread::spawn(move || {
        let mut c = server
            .accept_timeout(Duration::from_secs(5))
            .unwrap()
            .unwrap();
        let mut gen = vicon::fake::FakeVicon::new(
            vicon::fake::Scripted::circles(2),
            Default::default(),
            200.0,
            1,
            1,
        );
        let mut out = Vec::new();
        for _ in 0..50 {
            gen.step(&mut out);
            c.send_frame(out[0].frame_no, &out[0].bodies, None).unwrap();
        }
    });
    let path =
        std::env::temp_dir().join(format!("flockd-vicon-capture-{}.fvcap", std::process::id()));
    let args = CaptureArgs {
        input: CaptureInput::DataStream(DataStreamConfig {
            server: addr,
            ..Default::default()
        }),
        out: path.clone(),
        duration: Some(Duration::from_millis(1000)),
    };
    let stats = run_capture(&args, &AtomicBool::new(false)).unwrap();
    h.join().unwrap();
    assert_eq!(stats.rx.frames, 50);
    assert_eq!(stats.records, 51, "offer + 50 frames");
    let mut rep = ReplaySource::open(&path).unwrap();
    let mut n = 0;
    while let Ok(Some(f)) = rep.recv_timeout(Duration::ZERO) {
        n += 1;
        assert_eq!(f.frame_no, n);
        assert_eq!(f.bodies.len(), 2);
    }
    assert_eq!(n, 50);
    std::fs::remove_file(&path).unwrap();
}
