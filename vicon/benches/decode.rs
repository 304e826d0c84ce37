//! Decode cost per datagram/packet with 13 bodies: Tracker UDP (parse + convert to a MocapFrame)
//! and DataStream (session state on one frame packet). Run: `cargo bench -p flockd-vicon --bench decode`.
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
use vicon::fake::udp::encode;
use vicon::fake::{FakeVicon, NoiseModel, Scripted};
use vicon::rot::matrix_from_quat;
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
    println!(
        "| DataStream frame packet (state) | {} | {ds_ns:.0} |",
        dynamic.len()
    );
}
