//! Fake Vicon → real receivers over loopback sockets (port 0 only). Deterministic: the UDP tests run
//! sender and receiver in lock-step in one thread (send, then block on the receive with a generous
//! timeout), the DataStream tests rely on TCP flow control; nothing sleeps for timing.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use flocktime::{Duration, SystemClock};
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use vicon::capture::{CaptureWriter, Protocol, ReplaySource};
use vicon::ds::client::{DataStreamConfig, DataStreamSource, StreamMode};
use vicon::fake::ds_server::DataStreamServer;
use vicon::fake::udp::UdpSender;
use vicon::fake::{FakeVicon, NoiseModel, OutFrame, Scripted};
use vicon::integrity::GuardConfig;
use vicon::quality::{PoseQuality, QualityConfig};
use vicon::udp::source::{UdpObjectSource, UdpSourceConfig};
use vicon::{Bodies, MocapSource};

const FRAMES: u32 = 2000; // 10 s at 200 Hz
const WAIT: Duration = Duration::from_secs(5);

fn lo() -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], 0))
}

fn poses_match(got: &Bodies, want: &Bodies) -> bool {
    got.len() == want.len()
        && want.as_slice().iter().all(|w| {
            got.find(w.name.as_str()).is_some_and(|g| {
                !g.occluded
                    && (0..3).all(|i| (g.pos_m[i] - w.pos_m[i]).abs() < 1e-9)
                    && g.quat.angle_to(w.quat) < 1e-7
            })
        })
}

/// These lock-step tests expect every frame back: the stream is believed from its first
/// datagram (the 5-datagram probation is tested in `integrity` and `r13_stream_integrity`).
fn believe_at_once() -> GuardConfig {
    GuardConfig {
        establish_frames: 1,
        ..GuardConfig::default()
    }
}

/// A receiver that accepts only the returned sender.
fn udp_pair() -> (UdpObjectSource<SystemClock>, UdpSender) {
    let mut tx = UdpSender::bind(lo(), lo()).unwrap();
    let cfg = UdpSourceConfig {
        bind: lo(),
        sender_port: Some(tx.local_addr().unwrap().port()),
        guard: believe_at_once(),
        ..Default::default()
    };
    let rx = UdpObjectSource::bind(cfg, SystemClock::new()).unwrap();
    tx.set_dest(rx.local_addr().unwrap());
    (rx, tx)
}

#[test]
fn udp_2000_frames_3_bodies_all_correct() {
    let (mut rx, mut tx) = udp_pair();
    let mut gen = FakeVicon::new(Scripted::circles(3), NoiseModel::default(), 200.0, 1, 7);
    let mut q = PoseQuality::new(QualityConfig::default());
    let mut out = Vec::new();
    let (mut good, mut sent) = (0u32, 0u32);
    for _ in 0..FRAMES {
        gen.step(&mut out);
        for f in &out {
            tx.send(f.frame_no, &f.bodies).unwrap();
            sent += 1;
            if let Some(got) = rx.recv_timeout(WAIT).unwrap() {
                let got = *got;
                q.step(got.rx_time, &got);
                if got.frame_no == f.frame_no && poses_match(&got.bodies, gen.truth()) {
                    good += 1;
                }
            }
        }
    }
    assert_eq!(sent, FRAMES);
    assert!(
        f64::from(good) >= 0.999 * f64::from(FRAMES),
        "{good}/{FRAMES}"
    );
    assert_eq!(q.stats().gaps, 0);
    assert!(q.estimates().iter().all(|e| e.status.is_valid()));
    println!(
        "UDP: {good}/{FRAMES} frames with correct poses; rx {:?}",
        rx.stats()
    );
}

#[test]
fn udp_20_percent_dropped_equals_gap_count() {
    // Sent as fast as the loop runs, not at 200 Hz: a run of dropped frames then looks like a
    // frame-number jump faster than time allows. Give the guard a slack wider than any run.
    let mut tx = UdpSender::bind(lo(), lo()).unwrap();
    let cfg = UdpSourceConfig {
        bind: lo(),
        sender_port: Some(tx.local_addr().unwrap().port()),
        guard: GuardConfig {
            slack_frames: 100,
            ..believe_at_once()
        },
        ..Default::default()
    };
    let mut rx = UdpObjectSource::bind(cfg, SystemClock::new()).unwrap();
    tx.set_dest(rx.local_addr().unwrap());
    let noise = NoiseModel {
        frame_drop_prob: 0.2,
        ..Default::default()
    };
    let mut gen = FakeVicon::new(Scripted::circles(3), noise, 200.0, u32::MAX - 500, 99); // crosses the wrap
    let mut q = PoseQuality::new(QualityConfig::default());
    let mut out: Vec<OutFrame> = Vec::new();
    let mut dropped_inside = 0u64;
    let mut pending_drops = 0u64;
    let mut got_first = false;
    for _ in 0..FRAMES {
        gen.step(&mut out);
        if out.is_empty() {
            pending_drops += 1;
            continue;
        }
        for f in &out {
            tx.send(f.frame_no, &f.bodies).unwrap();
            let got = *rx.recv_timeout(WAIT).unwrap().expect("lock-step receive");
            assert_eq!(got.frame_no, f.frame_no);
            q.step(got.rx_time, &got);
        }
        if got_first {
            dropped_inside += pending_drops;
        }
        got_first = true;
        pending_drops = 0;
    }
    let dropped = gen.stats().dropped;
    assert!((300..500).contains(&dropped), "{dropped}");
    assert_eq!(q.stats().gaps, dropped_inside);
    assert_eq!(q.stats().frames, u64::from(FRAMES) - dropped);
    println!(
        "dropped {dropped} (inside the received span {dropped_inside}), gap counter {}",
        q.stats().gaps
    );
}

#[test]
fn spoofed_and_garbage_datagrams_are_rejected_and_counted() {
    let (mut rx, mut tx) = udp_pair();
    let mut spoof = UdpSender::bind(lo(), rx.local_addr().unwrap()).unwrap();
    let mut gen = FakeVicon::new(Scripted::circles(3), NoiseModel::default(), 200.0, 1, 3);
    let mut out = Vec::new();
    for k in 0..100u32 {
        gen.step(&mut out);
        let f = out[0];
        let mut fake = f.bodies;
        fake.as_mut_slice()[0].pos_m = [9.0, 9.0, 9.0];
        spoof.send(f.frame_no + 1, &fake).unwrap();
        if k % 2 == 0 {
            tx.send_raw(&[0xde, 0xad, 0xbe, 0xef, 13, 0]).unwrap(); // truncated
        }
        tx.send(f.frame_no, &f.bodies).unwrap();
        let got = rx.recv_timeout(WAIT).unwrap().expect("legit frame");
        assert_eq!(got.frame_no, f.frame_no);
        assert!(poses_match(&got.bodies, gen.truth()));
    }
    let s = rx.stats();
    assert_eq!(s.bad_sender, 100);
    assert_eq!(s.item_count, 50);
    assert_eq!(s.frames, 100);
    // A spoof from a different IP-port pair on the same host only: still rejected when alone.
    spoof.send(1, &out[0].bodies).unwrap();
    assert!(rx
        .recv_timeout(Duration::from_millis(200))
        .unwrap()
        .is_none());
    assert_eq!(rx.stats().bad_sender, 101);
}

#[test]
fn udp_capture_replays_identically() {
    let (mut rx, mut tx) = udp_pair();
    let w = Arc::new(Mutex::new(
        CaptureWriter::new(Vec::new(), Protocol::UdpObjectStream).unwrap(),
    ));
    let w2 = Arc::clone(&w);
    rx.set_tap(Box::new(move |t, b| {
        w2.lock().unwrap().record(t, b).unwrap()
    }));
    let mut gen = FakeVicon::new(
        Scripted::circles(3),
        NoiseModel {
            gaussian_sigma_m: 1e-4,
            ..Default::default()
        },
        200.0,
        1,
        5,
    );
    let mut out = Vec::new();
    let mut live = Vec::new();
    for _ in 0..200 {
        gen.step(&mut out);
        tx.send(out[0].frame_no, &out[0].bodies).unwrap();
        live.push(*rx.recv_timeout(WAIT).unwrap().unwrap());
    }
    drop(rx);
    let bytes = Arc::try_unwrap(w)
        .unwrap()
        .into_inner()
        .unwrap()
        .finish()
        .unwrap();
    let mut rep = ReplaySource::with_guard(bytes, believe_at_once()).unwrap();
    for l in &live {
        assert_eq!(rep.recv_timeout(Duration::ZERO).unwrap().unwrap(), l);
    }
    assert!(rep.recv_timeout(Duration::ZERO).is_err());
}

fn ds_client(addr: SocketAddr) -> DataStreamSource<SystemClock> {
    let cfg = DataStreamConfig {
        server: addr,
        backoff_initial: Duration::from_millis(10),
        backoff_max: Duration::from_millis(50),
        ..Default::default()
    };
    DataStreamSource::new(cfg, SystemClock::new())
}

/// Serve `frames` frames of the seeded generator, push or pull as the client asks.
fn serve(server: DataStreamServer, frames: u32, seed: u64) -> std::thread::JoinHandle<bool> {
    std::thread::spawn(move || {
        let Some(mut c) = server.accept_timeout(WAIT).unwrap() else {
            return false;
        };
        let mut gen = FakeVicon::new(Scripted::circles(3), NoiseModel::default(), 200.0, 1, seed);
        let mut out = Vec::new();
        for _ in 0..frames {
            gen.step(&mut out);
            c.send_frame(
                out[0].frame_no,
                &out[0].bodies,
                Some(Duration::from_millis(3)),
            )
            .unwrap();
        }
        c.is_push()
    })
}

fn expect_frames(client: &mut DataStreamSource<SystemClock>, frames: u32, seed: u64) -> u32 {
    let mut gen = FakeVicon::new(Scripted::circles(3), NoiseModel::default(), 200.0, 1, seed);
    let mut out = Vec::new();
    let mut good = 0;
    for _ in 0..frames {
        gen.step(&mut out);
        let Some(f) = client.recv_timeout(WAIT).unwrap() else {
            break;
        };
        if f.frame_no == out[0].frame_no
            && poses_match(&f.bodies, gen.truth())
            && f.frame_period == Some(Duration::from_millis(5))
            && f.server_latency == Some(Duration::from_millis(3))
        {
            good += 1;
        }
    }
    good
}

#[test]
fn datastream_2000_frames_server_push() {
    let server = DataStreamServer::bind(lo(), false).unwrap();
    let addr = server.local_addr().unwrap();
    let h = serve(server, FRAMES, 11);
    let mut client = ds_client(addr);
    let good = expect_frames(&mut client, FRAMES, 11);
    assert!(h.join().unwrap(), "server saw ServerPush");
    assert!(
        f64::from(good) >= 0.999 * f64::from(FRAMES),
        "{good}/{FRAMES}"
    );
    let s = client.stats();
    assert_eq!(
        (s.connects, s.pull_fallbacks, s.rejected()),
        (1, 0, 0),
        "{s:?}"
    );
    println!("DataStream: {good}/{FRAMES} frames with correct poses; {s:?}");
}

#[test]
fn datastream_falls_back_to_client_pull() {
    let server = DataStreamServer::bind(lo(), true).unwrap();
    let addr = server.local_addr().unwrap();
    let h = serve(server, 300, 12);
    let mut client = DataStreamSource::new(
        DataStreamConfig {
            server: addr,
            pull_fallback_after: Duration::from_millis(50),
            ..Default::default()
        },
        SystemClock::new(),
    );
    let good = expect_frames(&mut client, 300, 12);
    assert!(!h.join().unwrap(), "push was ignored");
    assert_eq!(good, 300);
    assert!(client.is_pulling());
    assert_eq!(client.stats().pull_fallbacks, 1);
}

#[test]
fn datastream_client_pull_mode() {
    let server = DataStreamServer::bind(lo(), false).unwrap();
    let addr = server.local_addr().unwrap();
    let h = serve(server, 200, 13);
    let cfg = DataStreamConfig {
        server: addr,
        mode: StreamMode::ClientPull,
        ..Default::default()
    };
    let mut client = DataStreamSource::new(cfg, SystemClock::new());
    assert_eq!(expect_frames(&mut client, 200, 13), 200);
    assert!(!h.join().unwrap());
}

#[test]
fn datastream_y_up_server_is_refused() {
    let mut server = DataStreamServer::bind(lo(), false).unwrap();
    server.axis = 1;
    let addr = server.local_addr().unwrap();
    let h = std::thread::spawn(move || {
        let mut c = server.accept_timeout(WAIT).unwrap().unwrap();
        let mut b = Bodies::new();
        Scripted::circles(1).bodies.iter().for_each(|(n, _)| {
            b.push(vicon::Body {
                name: *n,
                quat: vicon::Quat::IDENTITY,
                ..Default::default()
            })
            .unwrap()
        });
        let _ = c.send_frame(1, &b, None);
    });
    let mut client = ds_client(addr);
    let e = client.recv_timeout(WAIT).unwrap_err();
    assert!(matches!(e, vicon::Error::YUpServer));
    assert!(e.to_string().contains("Y-up"), "{e}");
    assert_eq!(client.stats().y_up, 1);
    h.join().unwrap();
}

#[test]
fn datastream_reconnects_after_loss_and_garbage() {
    let server = DataStreamServer::bind(lo(), false).unwrap();
    let addr = server.local_addr().unwrap();
    let h = std::thread::spawn(move || {
        // Session 1: 20 frames, then garbage (bad tag) -> client must drop and reconnect.
        let mut gen = FakeVicon::new(Scripted::circles(3), NoiseModel::default(), 200.0, 1, 1);
        let mut out = Vec::new();
        let mut c = server.accept_timeout(WAIT).unwrap().unwrap();
        for _ in 0..20 {
            gen.step(&mut out);
            c.send_frame(out[0].frame_no, &out[0].bodies, None).unwrap();
        }
        c.send_raw(&[0xff; 64]).unwrap();
        // Session 2 after the client reconnects: 20 more frames, then the server closes.
        let mut c = server.accept_timeout(WAIT).unwrap().unwrap();
        for _ in 0..20 {
            gen.step(&mut out);
            c.send_frame(out[0].frame_no, &out[0].bodies, None).unwrap();
        }
    });
    let mut client = ds_client(addr);
    let mut frames = Vec::new();
    while frames.len() < 40 {
        if let Some(f) = client.recv_timeout(WAIT).unwrap() {
            frames.push(f.frame_no);
        } else {
            break;
        }
    }
    h.join().unwrap();
    assert_eq!(frames, (1..=40).collect::<Vec<u32>>());
    let s = client.stats();
    assert_eq!((s.connects, s.bad_tag), (2, 1), "{s:?}");
}

/// Issue 13: a receiver bound to 0.0.0.0 with the Vicon host named takes that host's frames and
/// refuses another host's (here 127.0.0.2, a second loopback address); with no host named it
/// takes anyone's (the explicit `accept_any_sender`).
#[test]
fn r13_bound_to_any_address_it_believes_the_named_host_only() {
    let any = SocketAddr::from(([0, 0, 0, 0], 0));
    for (sender_ip, from, believed) in [
        (Some([127, 0, 0, 1]), [127, 0, 0, 1], true),
        (Some([127, 0, 0, 1]), [127, 0, 0, 2], false),
        (None, [127, 0, 0, 2], true),
    ] {
        let cfg = UdpSourceConfig {
            bind: any,
            sender_ip: sender_ip.map(std::net::IpAddr::from),
            sender_port: None,
            guard: believe_at_once(),
        };
        let mut rx = UdpObjectSource::bind(cfg, SystemClock::new()).unwrap();
        let port = rx.local_addr().unwrap().port();
        let mut tx = UdpSender::bind(
            SocketAddr::from((from, 0)),
            SocketAddr::from(([127, 0, 0, 1], port)),
        )
        .unwrap();
        let mut gen = FakeVicon::new(Scripted::circles(3), NoiseModel::default(), 200.0, 1, 7);
        let mut out = Vec::new();
        let mut got = 0;
        for _ in 0..20 {
            gen.step(&mut out);
            for f in &out {
                tx.send(f.frame_no, &f.bodies).unwrap();
                let wait = if believed {
                    WAIT
                } else {
                    Duration::from_millis(20)
                };
                if rx.recv_timeout(wait).unwrap().is_some() {
                    got += 1;
                }
            }
        }
        println!(
            "bound {}, believing {sender_ip:?}, frames from {from:?}: {got}/20 taken, {} bad sender",
            rx.local_addr().unwrap(),
            rx.stats().bad_sender
        );
        assert_eq!(got == 20, believed);
        if !believed {
            assert_eq!(got, 0);
            assert_eq!(rx.stats().bad_sender, 20);
        }
    }
}

/// 49 bodies, each frame split over four datagrams (13 + 13 + 13 + 10 objects) under one frame
/// number, through the real socket in lock-step (deterministic): every frame reaches the quality
/// stage complete, all 49 fresh.
#[test]
fn r13_49_bodies_in_multi_datagram_frames_lock_step() {
    let names: Vec<vicon::BodyName> = (1..=49)
        .map(|i| vicon::BodyName::from_str(&format!("cf{i}")).unwrap())
        .collect();
    let mut tx = UdpSender::bind(lo(), lo()).unwrap();
    let cfg = UdpSourceConfig {
        bind: lo(),
        sender_port: Some(tx.local_addr().unwrap().port()),
        ..Default::default()
    };
    let mut rx = UdpObjectSource::bind(cfg, SystemClock::new()).unwrap();
    rx.set_expected_bodies(&names);
    tx.set_dest(rx.local_addr().unwrap());
    let mut bodies = Bodies::new();
    for (i, n) in names.iter().enumerate() {
        let b = vicon::Body {
            name: *n,
            pos_m: [(i % 7) as f64 * 0.5, (i / 7) as f64 * 0.5, 1.0],
            quat: vicon::Quat::IDENTITY,
            occluded: false,
        };
        bodies.push(b).unwrap();
    }
    let mut q = PoseQuality::with_bodies(QualityConfig::default(), &names);
    let mut fresh = 0;
    for k in 0..FRAMES {
        for b in bodies.as_mut_slice() {
            b.pos_m[2] = 1.0 + 1e-4 * f64::from(k % 50);
        }
        tx.send(100 + k, &bodies).unwrap();
        // Probation: the first 4 frames are not handed on.
        let wait = if k < 5 {
            Duration::from_millis(30)
        } else {
            WAIT
        };
        if let Some(f) = rx.recv_timeout(wait).unwrap() {
            let f = *f;
            assert_eq!((f.frame_no, f.bodies.len()), (100 + k, 49));
            q.step(f.rx_time, &f);
            fresh += u32::from(
                q.estimates()
                    .iter()
                    .all(|e| e.status == vicon::quality::BodyStatus::Fresh),
            );
        }
    }
    let s = rx.stats();
    assert_eq!(s.received, 4 * u64::from(FRAMES));
    assert_eq!(
        (s.assembly.complete, s.assembly.incomplete),
        (u64::from(FRAMES) - 4, 0)
    );
    assert_eq!(fresh, FRAMES - 4);
}

/// Measurement (run with `--ignored --nocapture`; a timed test is not a CI test): 49 bodies at
/// 200 Hz in real time, four datagrams per frame, sent by the fake Vicon over loopback; the
/// receiver (expecting the 49) and the quality stage. BENCHMARKS.md has the figures.
#[test]
#[ignore = "real-time measurement; BENCHMARKS.md"]
fn r13_49_bodies_in_multi_datagram_frames_at_200_hz() {
    use std::sync::atomic::AtomicBool;
    use vicon::fake::{run_fake_vicon, FakeProtocol, FakeViconArgs, Trajectory};
    let names: Vec<vicon::BodyName> = (1..=49)
        .map(|i| vicon::BodyName::from_str(&format!("cf{i}")).unwrap())
        .collect();
    let bodies = Scripted {
        bodies: names
            .iter()
            .enumerate()
            .map(|(i, n)| {
                let c = [(i % 7) as f64 * 0.5, (i / 7) as f64 * 0.5, 1.0];
                let t = Trajectory::Circle {
                    center_m: c,
                    radius_m: 0.1,
                    period_s: 4.0,
                    phase_rad: i as f64,
                };
                (*n, t)
            })
            .collect(),
    };
    let tx_addr = std::net::UdpSocket::bind(lo()).unwrap();
    let from = tx_addr.local_addr().unwrap();
    drop(tx_addr);
    let cfg = UdpSourceConfig {
        bind: lo(),
        sender_port: Some(from.port()),
        ..Default::default()
    };
    let mut rx = UdpObjectSource::bind(cfg, SystemClock::new()).unwrap();
    rx.set_expected_bodies(&names);
    let frames = 2000u32;
    let args = FakeViconArgs {
        protocol: FakeProtocol::Udp {
            bind: from,
            dest: rx.local_addr().unwrap(),
        },
        duration: Some(Duration::from_millis(u64::from(frames) * 5)),
        bodies,
        ..Default::default()
    };
    let stop = AtomicBool::new(false);
    let h = std::thread::spawn(move || run_fake_vicon(&args, &stop).unwrap());
    let mut q = PoseQuality::with_bodies(QualityConfig::default(), &names);
    let (mut complete, mut all_fresh) = (0u64, 0u64);
    while let Some(f) = rx.recv_timeout(Duration::from_millis(500)).unwrap() {
        let f = *f;
        if f.bodies.len() == 49 && f.conflicted == 0 {
            complete += 1;
        }
        q.step(f.rx_time, &f);
        if q.estimates()
            .iter()
            .all(|e| e.status == vicon::quality::BodyStatus::Fresh)
        {
            all_fresh += 1;
        }
    }
    let sent = h.join().unwrap();
    let s = rx.stats();
    println!(
        "49 bodies: {} frames sent in {} datagrams; {complete} handed on complete, {all_fresh} \
         with all 49 fresh; assembly {:?}; integrity conflicts {}",
        sent.sent,
        s.received,
        s.assembly,
        s.integrity.conflicts()
    );
    assert_eq!(s.received, 4 * sent.sent);
    // The first 4 frames are the stream's probation.
    let believed = sent.sent - 4;
    assert!(
        complete as f64 >= 0.999 * believed as f64,
        "{complete}/{believed}"
    );
    assert!(
        all_fresh as f64 >= 0.999 * believed as f64,
        "{all_fresh}/{believed}"
    );
    assert_eq!(s.integrity.conflicts(), 0);
}

/// Issue 13: through the real socket, with only the IP allowlisted (any port of 127.0.0.1): once
/// the stream is established, a second local sender with cf1 displaced by 1 m and frame numbers
/// one ahead of the real ones never reaches the output (a second sender present from the very
/// start keeps either from being believed: `integrity::tests::two_streams_from_the_start…`); datagrams from the stream's own address whose numbers jump by 900
/// are dropped as conflicts and the real stream goes on; a restart is taken only after the old
/// stream stopped for 100 ms.
#[test]
fn r13_stream_integrity_over_loopback() {
    let mut tx = UdpSender::bind(lo(), lo()).unwrap();
    let cfg = UdpSourceConfig {
        bind: lo(),
        ..Default::default()
    };
    let mut rx = UdpObjectSource::bind(cfg, SystemClock::new()).unwrap();
    tx.set_dest(rx.local_addr().unwrap());
    let mut attacker = UdpSender::bind(lo(), rx.local_addr().unwrap()).unwrap();
    let mut gen = FakeVicon::new(Scripted::circles(3), NoiseModel::default(), 200.0, 1, 11);
    let mut out = Vec::new();
    let mut handed = 0;
    for k in 0..300u32 {
        gen.step(&mut out);
        let f = out[0];
        let mut fake = f.bodies;
        fake.as_mut_slice()[0].pos_m[0] += 1.0;
        if k >= 10 {
            attacker.send(f.frame_no + 1, &fake).unwrap();
        }
        tx.send(f.frame_no, &f.bodies).unwrap();
        if k % 30 == 7 {
            // From the stream's own address, numbered 900 ahead.
            tx.send(f.frame_no + 900, &fake).unwrap();
        }
        // Probation: the first 4 frames are not handed on.
        let wait = if k < 5 {
            Duration::from_millis(30)
        } else {
            WAIT
        };
        if let Some(got) = rx.recv_timeout(wait).unwrap() {
            assert_eq!(got.frame_no, f.frame_no);
            assert!(poses_match(&got.bodies, gen.truth()), "frame {k}");
            handed += 1;
        }
    }
    let i = rx.stats().integrity;
    println!("handed {handed}/300; integrity {i:?}");
    assert_eq!(handed, 296);
    assert_eq!(i.second_sender, 290);
    assert_eq!(i.frame_jumps, 10);
    assert_eq!(i.restarts, 0);
    // The real stream stops; the attacker's stream (its own numbering) is believed only after
    // 100 ms of silence and its own probation.
    std::thread::sleep(std::time::Duration::from_millis(120));
    let mut taken = 0;
    for k in 0..8u32 {
        attacker.send(50_000 + k, &out[0].bodies).unwrap();
        if rx
            .recv_timeout(Duration::from_millis(30))
            .unwrap()
            .is_some()
        {
            taken += 1;
        }
    }
    assert_eq!(rx.stats().integrity.restarts, 1);
    assert_eq!(taken, 4);
}
