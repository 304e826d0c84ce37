//! Golden fixtures (fixtures/vicon, built by hand from mocap.md) decode to the expected poses, and
//! the Rust encoders reproduce them byte for byte.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use std::f64::consts::{FRAC_1_SQRT_2, FRAC_PI_2, PI};
use vicon::capture::ReplaySource;
use vicon::ds::state::{DsState, PacketKind};
use vicon::ds::wire::{split_packet, DsError, Split, Writer};
use vicon::udp::wire::{emit, ObjectItem, ObjectStream};
use vicon::{MocapFrame, MocapSource, Quat, RxStats};

fn fixture(name: &str) -> Vec<u8> {
    let p = format!("{}/../fixtures/vicon/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read(&p).unwrap_or_else(|e| panic!("{p}: {e}"))
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

fn quat_close(q: Quat, w: f64, x: f64, y: f64, z: f64) -> bool {
    close(q.w, w) && close(q.x, x) && close(q.y, y) && close(q.z, z)
}

#[test]
fn udp_two_objects_decodes() {
    let b = fixture("udp_two_objects.bin");
    let s = ObjectStream::parse(&b).unwrap();
    assert_eq!(s.frame_no(), 123_456);
    let mut f = MocapFrame::default();
    s.to_frame(flocktime::Instant::from_micros(5), &mut f)
        .unwrap();
    let cf1 = f.bodies.find("cf1").unwrap();
    assert_eq!(cf1.pos_m, [1.0, -0.5, 0.25]);
    assert!(
        quat_close(cf1.quat, FRAC_1_SQRT_2, 0.0, 0.0, FRAC_1_SQRT_2),
        "{:?}",
        cf1.quat
    );
    let cf2 = f.bodies.find("cf2").unwrap();
    assert!(close(cf2.pos_m[0], -1.5005) && cf2.pos_m[1] == 0.0 && cf2.pos_m[2] == 2.0);
    assert!(quat_close(cf2.quat, 0.0, 1.0, 0.0, 0.0), "{:?}", cf2.quat);
    assert!(!cf1.occluded && !cf2.occluded);
    // The encoder reproduces the fixture byte for byte.
    let items = [
        ObjectItem {
            name: "cf1",
            trans_mm: [1000.0, -500.0, 250.0],
            rot_xyz_rad: [0.0, 0.0, FRAC_PI_2],
        },
        ObjectItem {
            name: "cf2",
            trans_mm: [-1500.5, 0.0, 2000.0],
            rot_xyz_rad: [PI, 0.0, 0.0],
        },
    ];
    let mut out = [0u8; 1024];
    let n = emit(123_456, &items, Some(256), &mut out).unwrap();
    assert_eq!(&out[..n], &b[..]);
}

#[test]
fn udp_zero_object_is_occluded() {
    let b = fixture("udp_zero_object.bin");
    let mut f = MocapFrame::default();
    ObjectStream::parse(&b)
        .unwrap()
        .to_frame(flocktime::Instant::ZERO, &mut f)
        .unwrap();
    assert_eq!(f.frame_no, 7);
    assert!(f.bodies.find("lost").unwrap().occluded);
}

fn packets(b: &[u8]) -> Vec<&[u8]> {
    let mut v = Vec::new();
    let mut rest = b;
    while !rest.is_empty() {
        let Split::Packet { body, consumed } = split_packet(rest).unwrap() else {
            panic!("incomplete")
        };
        v.push(body);
        rest = &rest[consumed..];
    }
    v
}

#[test]
fn ds_stream_decodes_with_statics_occlusion_and_unchanged_rule() {
    let b = fixture("ds_server_stream.bin");
    let p = packets(&b);
    assert_eq!(p.len(), 4);
    let mut st = DsState::new();
    let mut f = MocapFrame::default();
    let mut stats = RxStats::default();
    let t = flocktime::Instant::from_micros(1);
    assert_eq!(
        st.on_packet(p[0], t, &mut f, &mut stats).unwrap(),
        PacketKind::ObjectEnums
    );
    assert_eq!(st.offered(), &[1, 2, 5, 23, 26, 29, 37, 39, 40]);

    assert_eq!(
        st.on_packet(p[1], t, &mut f, &mut stats).unwrap(),
        PacketKind::Frame
    );
    assert_eq!(f.frame_no, 41);
    assert_eq!(f.frame_period, Some(flocktime::Duration::from_millis(5)));
    assert_eq!(f.server_latency, Some(flocktime::Duration::from_millis(4)));
    let cf1 = f.bodies.find("cf1").unwrap();
    assert!(!cf1.occluded);
    assert_eq!(cf1.pos_m, [1.0, 2.0, 0.5]);
    assert!(
        quat_close(cf1.quat, FRAC_1_SQRT_2, 0.0, 0.0, FRAC_1_SQRT_2),
        "{:?}",
        cf1.quat
    );

    assert_eq!(
        st.on_packet(p[2], t, &mut f, &mut stats).unwrap(),
        PacketKind::Frame
    );
    assert_eq!(f.frame_no, 42);
    assert!(
        f.bodies.find("cf1").unwrap().occluded,
        "missing segment = occluded"
    );
    assert_eq!(f.server_latency, None);

    assert_eq!(
        st.on_packet(p[3], t, &mut f, &mut stats).unwrap(),
        PacketKind::Frame
    );
    assert_eq!(f.frame_no, 43);
    assert_eq!(f.frame_period, Some(flocktime::Duration::from_millis(10)));
    let cf1 = f
        .bodies
        .find("cf1")
        .expect("name kept by the unchanged rule");
    assert_eq!(cf1.pos_m, [-0.25, 0.0, 1.0]);
    assert!(quat_close(cf1.quat, 1.0, 0.0, 0.0, 0.0));
    assert_eq!(stats.rejected(), 0);
}

#[test]
fn ds_encoder_reproduces_offer_and_hello() {
    let b = fixture("ds_server_stream.bin");
    let mut v = Vec::new();
    let mut w = Writer::packet(&mut v);
    w.object_enums(&[1, 2, 5, 23, 26, 29, 37, 39, 40]);
    assert_eq!(w.finish(), &b[..56]);
    let hello = fixture("ds_client_hello.bin");
    let mut w = Writer::packet(&mut v);
    w.object_enums(&[1, 2, 5, 26, 37]);
    let mut got = w.finish().to_vec();
    let mut w = Writer::packet(&mut v);
    w.request_frame(true);
    got.extend_from_slice(w.finish());
    assert_eq!(got, hello);
}

#[test]
fn ds_yup_is_refused() {
    let b = fixture("ds_yup.bin");
    let p = packets(&b);
    let mut st = DsState::new();
    let mut stats = RxStats::default();
    let e = st.on_packet(
        p[0],
        flocktime::Instant::ZERO,
        &mut MocapFrame::default(),
        &mut stats,
    );
    assert_eq!(e, Err(DsError::YUp));
}

#[test]
fn capture_fixture_replays() {
    // Replay judges the stream like the live receiver (believed from its first datagram here):
    // the second record, frame 7 five milliseconds after frame 123456, does not fit the stream
    // and is dropped as a frame-number conflict.
    let guard = vicon::integrity::GuardConfig {
        establish_frames: 1,
        ..Default::default()
    };
    let mut src = ReplaySource::with_guard(fixture("capture_v1_udp.fvcap"), guard).unwrap();
    let f = *src
        .recv_timeout(flocktime::Duration::ZERO)
        .unwrap()
        .unwrap();
    assert_eq!((f.frame_no, f.rx_time.as_micros()), (123_456, 1_000_000));
    assert!(matches!(
        src.recv_timeout(flocktime::Duration::ZERO),
        Err(vicon::Error::Closed)
    ));
    let s = src.stats();
    assert_eq!((s.received, s.frames, s.integrity.frame_jumps), (2, 1, 1));
}
