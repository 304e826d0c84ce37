//! Decode cost per datagram/packet with 13 bodies: Tracker UDP (parse + convert to a MocapFrame;
//! and the live receiver's whole pipeline after the socket: lenient decode, stream guard, frame
//! assembly — also for 49 bodies in four datagrams per frame) and DataStream (session state on
//! one frame packet). Run: `cargo bench -p flockd-vicon --bench decode`.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use std::hint::black_box;
use std::time::Instant;
use vicon::ds::state::DsState;
use vicon::ds::wire::Writer;
use vicon::fake::udp::{encode, encode_part};
use vicon::fake::{FakeVicon, NoiseModel, Scripted};
use vicon::integrity::GuardConfig;
use vicon::rot::matrix_from_quat;
use vicon::udp::ingest::UdpIngest;
use vicon::udp::wire::ObjectStream;
use vicon::{MocapFrame, RxStats};

const N: u32 = 1_000_000;

fn main() {
    let mut gen = FakeVicon::new(
        Scripted::circles(13),
        NoiseModel {
            gaussian_sigma_m: 1e-4,
            ..Default::default()
        },
        200.0,
        1,
        1,
    );
    let mut out = Vec::new();
    gen.step(&mut out);
    let bodies = out[0].bodies;
    let mut dgram = [0u8; 1024];
    let n = encode(42, &bodies, true, &mut dgram).unwrap();
    assert_eq!(n, 1024);

    let mut frame = MocapFrame::default();
    let t0 = Instant::now();
    for i in 0..N {
        let d = black_box(&dgram[..n]);
        let s = ObjectStream::parse(d).unwrap();
        s.to_frame(flocktime::Instant::from_micros(u64::from(i)), &mut frame)
            .unwrap();
        black_box(&frame);
    }
    let udp_ns = t0.elapsed().as_nanos() as f64 / f64::from(N);

    // The live pipeline (UdpIngest), 13 bodies in one datagram and 49 in four, per frame.
    let ingest_ns = |n_bodies: usize| -> (f64, usize) {
        let mut gen = FakeVicon::new(
            Scripted::circles(n_bodies),
            NoiseModel::default(),
            200.0,
            1,
            1,
        );
        let mut out = Vec::new();
        gen.step(&mut out);
        let bodies = out[0].bodies;
        let names: Vec<vicon::BodyName> = bodies.as_slice().iter().map(|b| b.name).collect();
        let mut ing = UdpIngest::new(GuardConfig::default(), &names);
        let mut stats = RxStats::default();
        let from: std::net::SocketAddr = "127.0.0.1:50000".parse().unwrap();
        let frames = N / 4;
        let mut parts = 0;
        let mut dgrams: Vec<Vec<u8>> = Vec::new();
        let t0 = Instant::now();
        for k in 0..frames {
            // Encoding is not timed separately: it is cheap and done by the sender; subtract
            // it by encoding once per frame number into a reused set of buffers.
            dgrams.clear();
            let mut at = 0;
            loop {
                let mut buf = vec![0u8; 1024];
                let (n, next) = encode_part(k, &bodies, at, false, &mut buf).unwrap();
                buf.truncate(n);
                dgrams.push(buf);
                if next >= bodies.len() {
                    break;
                }
                at = next;
            }
            parts = dgrams.len();
            let t = flocktime::Instant::from_micros(5000 * u64::from(k));
            for d in &dgrams {
                ing.push(from, t, black_box(d), &mut stats);
            }
            black_box(ing.pop(None, &mut stats));
        }
        let total = t0.elapsed().as_nanos() as f64 / f64::from(frames);
        // The encoding part alone, to subtract.
        let t0 = Instant::now();
        for k in 0..frames {
            let mut at = 0;
            loop {
                let mut buf = vec![0u8; 1024];
                let (n, next) = encode_part(k, &bodies, at, false, &mut buf).unwrap();
                black_box(&buf[..n]);
                if next >= bodies.len() {
                    break;
                }
                at = next;
            }
        }
        let enc = t0.elapsed().as_nanos() as f64 / f64::from(frames);
        assert!(stats.frames >= u64::from(frames) - 5, "{stats:?}");
        (total - enc, parts)
    };
    let (ing13, p13) = ingest_ns(13);
    let (ing49, p49) = ingest_ns(49);

    // DataStream: statics once, then time a dynamic-only frame packet (the steady state).
    let mut v = Vec::new();
    let mut w = Writer::packet(&mut v);
    w.stream_info(675_000).application_info(0);
    for (i, b) in bodies.as_slice().iter().enumerate() {
        w.subject_info(i as u32, b.name.as_bytes(), 1);
    }
    w.frame_info(1);
    let statics = w.finish().to_vec();
    let mut w = Writer::packet(&mut v);
    w.frame_info(2).latency_info(&[(b"Data Collected", 0.002)]);
    for (i, b) in bodies.as_slice().iter().enumerate() {
        let t = [b.pos_m[0] * 1e3, b.pos_m[1] * 1e3, b.pos_m[2] * 1e3];
        w.global_segments(i as u32, &[(1, t, matrix_from_quat(b.quat))]);
    }
    let dynamic = w.finish().to_vec();
    let mut st = DsState::new();
    let mut stats = RxStats::default();
    st.on_packet(
        &statics[8..],
        flocktime::Instant::ZERO,
        &mut frame,
        &mut stats,
    )
    .unwrap();
    let t0 = Instant::now();
    for _ in 0..N {
        st.on_packet(
            black_box(&dynamic[8..]),
            flocktime::Instant::ZERO,
            &mut frame,
            &mut stats,
        )
        .unwrap();
        black_box(&frame);
    }
    let ds_ns = t0.elapsed().as_nanos() as f64 / f64::from(N);
    assert_eq!(frame.bodies.len(), 13);

    println!("| decode (13 bodies) | bytes | ns per datagram/packet |");
    println!("|---|---|---|");
    println!("| Tracker UDP parse + to_frame | {n} | {udp_ns:.0} |");
    println!("| Tracker UDP live pipeline (decode, guard, assembly), 13 bodies, {p13} datagram per frame | - | {ing13:.0} per frame |");
    println!("| Tracker UDP live pipeline, 49 bodies, {p49} datagrams per frame | - | {ing49:.0} per frame |");
    println!(
        "| DataStream frame packet (state) | {} | {ds_ns:.0} |",
        dynamic.len()
    );
}
