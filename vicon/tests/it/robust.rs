//! Robustness: proptest round-trips (emit → parse) for both codecs, and 100,000 random or corrupted
//! datagrams / garbled TCP streams through the fuzz bodies: no panic, every rejection counted.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vicon::ds::state::{DsState, PacketKind};
use vicon::ds::wire::{split_packet, Split, Writer};
use vicon::rot::{matrix_from_quat, quat_from_euler_xyz};
use vicon::udp::wire::{emit, ObjectItem, ObjectStream};
use vicon::{fuzz, MocapFrame, RxStats};

fn name_strategy() -> impl Strategy<Value = String> {
    "[A-Za-z0-9_ -]{1,23}"
}

proptest! {
    #[test]
    fn udp_emit_parse_round_trip(
        frame_no in any::<u32>(),
        objs in prop::collection::vec((name_strategy(), prop::array::uniform3(-1e5f64..1e5), prop::array::uniform3(-3.2f64..3.2)), 0..13),
        pad in any::<bool>(),
    ) {
        let items: Vec<ObjectItem> = objs.iter().map(|(n, t, r)| ObjectItem { name: n, trans_mm: *t, rot_xyz_rad: *r }).collect();
        let mut buf = [0u8; 1024];
        let n = emit(frame_no, &items, pad.then_some(1024), &mut buf).unwrap();
        let s = ObjectStream::parse(&buf[..n]).unwrap();
        prop_assert_eq!(s.frame_no(), frame_no);
        prop_assert_eq!(s.items().collect::<Vec<_>>(), items);
    }

    #[test]
    fn ds_emit_parse_round_trip(
        frame_id in any::<u32>(),
        subjects in prop::collection::vec((prop::array::uniform3(-1e5f64..1e5), prop::array::uniform3(-3.1f64..3.1), any::<bool>()), 1..20),
    ) {
        let mut v = Vec::new();
        let mut w = Writer::packet(&mut v);
        w.stream_info(675_000).application_info(0);
        for i in 0..subjects.len() {
            w.subject_info(i as u32, format!("s{i}").as_bytes(), 7);
        }
        w.frame_info(frame_id);
        for (i, (t, r, occ)) in subjects.iter().enumerate() {
            let q = quat_from_euler_xyz(r[0], r[1], r[2]);
            if *occ { w.global_segments(i as u32, &[]); } else { w.global_segments(i as u32, &[(7, *t, matrix_from_quat(q))]); }
        }
        let pkt = w.finish().to_vec();
        let Split::Packet { body, .. } = split_packet(&pkt).unwrap() else { panic!() };
        let mut f = MocapFrame::default();
        let mut stats = RxStats::default();
        prop_assert_eq!(DsState::new().on_packet(body, flocktime::Instant::ZERO, &mut f, &mut stats).unwrap(), PacketKind::Frame);
        prop_assert_eq!(f.frame_no, frame_id);
        prop_assert_eq!(f.bodies.len(), subjects.len());
        for (i, (t, r, occ)) in subjects.iter().enumerate() {
            let b = f.bodies.find(&format!("s{i}")).unwrap();
            prop_assert_eq!(b.occluded, *occ);
            if !occ {
                for (p, t) in b.pos_m.iter().zip(t) { prop_assert!((p - t * 1e-3).abs() < 1e-12); }
                prop_assert!(b.quat.angle_to(quat_from_euler_xyz(r[0], r[1], r[2])) < 1e-6);
            }
        }
    }
}

fn valid_udp(rng: &mut ChaCha8Rng) -> Vec<u8> {
    let n = rng.gen_range(0..=13);
    let names: Vec<String> = (0..n).map(|i| format!("cf{i}")).collect();
    let items: Vec<ObjectItem> = names
        .iter()
        .map(|nm| ObjectItem {
            name: nm,
            trans_mm: [rng.gen(), rng.gen(), rng.gen()],
            rot_xyz_rad: [rng.gen(), 0.0, 1.0],
        })
        .collect();
    let mut buf = [0u8; 1024];
    let len = emit(
        rng.gen(),
        &items,
        rng.gen_bool(0.5).then_some(1024),
        &mut buf,
    )
    .unwrap();
    buf[..len].to_vec()
}

fn corrupt(rng: &mut ChaCha8Rng, mut v: Vec<u8>) -> Vec<u8> {
    match rng.gen_range(0..5) {
        0 => {
            let cut = rng.gen_range(0..=v.len());
            v.truncate(cut);
        }
        1 => {
            for _ in 0..rng.gen_range(1..8) {
                if !v.is_empty() {
                    let i = rng.gen_range(0..v.len());
                    v[i] = rng.gen();
                }
            }
        }
        2 => {
            let extra = rng.gen_range(0..600);
            v.extend((0..extra).map(|_| rng.gen::<u8>()));
        }
        3 => v = (0..rng.gen_range(0..1100)).map(|_| rng.gen()).collect(),
        _ => {
            if v.len() > 4 {
                v[4] = rng.gen(); // item count lies
            }
        }
    }
    v
}

#[test]
fn hundred_thousand_bad_datagrams_never_panic_and_are_counted() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut stats = RxStats::default();
    let mut f = MocapFrame::default();
    let mut ok = 0u64;
    for _ in 0..100_000 {
        let v = valid_udp(&mut rng);
        let v = corrupt(&mut rng, v);
        if fuzz::udp(&v, &mut f, &mut stats) {
            ok += 1;
        }
    }
    assert_eq!(stats.received, 100_000);
    assert_eq!(stats.frames, ok);
    assert_eq!(stats.frames + stats.rejected(), stats.received, "{stats:?}");
    assert!(stats.rejected() > 50_000, "{stats:?}");
    for c in [
        stats.truncated,
        stats.item_count,
        stats.item_id,
        stats.item_size,
        stats.bad_name,
        stats.non_finite,
        stats.oversize,
    ] {
        assert!(c > 0, "every reason exercised: {stats:?}");
    }
}

fn valid_ds_stream(rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mut out = Vec::new();
    let mut v = Vec::new();
    let mut w = Writer::packet(&mut v);
    w.object_enums(&[1, 2, 5, 9, 26, 37, 100_004]);
    out.extend_from_slice(w.finish());
    for k in 0..rng.gen_range(1..6u32) {
        let mut w = Writer::packet(&mut v);
        if k == 0 {
            w.contents(&[(9, 2)], &[])
                .stream_info(675_000)
                .application_info(0);
            w.subject_info(1, b"a", 1).subject_info(2, b"b", 1);
        }
        w.frame_info(k).latency_info(&[(b"x", 0.001)]);
        let r = matrix_from_quat(quat_from_euler_xyz(0.1, 0.2, rng.gen()));
        w.global_segments(1, &[(1, [1.0, 2.0, 3.0], r)])
            .global_segments(2, &[]);
        out.extend_from_slice(w.finish());
    }
    out
}

#[test]
fn garbled_and_truncated_tcp_streams_never_panic() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let mut stats = RxStats::default();
    let mut frames = 0;
    for i in 0..20_000 {
        let s = valid_ds_stream(&mut rng);
        let s = if i % 10 == 0 { s } else { corrupt(&mut rng, s) };
        let chunk = rng.gen_range(1..64);
        frames += fuzz::datastream(&s, chunk, &mut stats);
    }
    assert!(frames > 2_000, "{frames}");
    assert!(
        stats.bad_tag + stats.malformed + stats.bad_rotation + stats.non_finite > 1_000,
        "{stats:?}"
    );
    // And capture files.
    for _ in 0..5_000 {
        let mut cap = b"FLKDVCAP\x01\x00\x01\x00\x00\x00\x00\x00".to_vec();
        cap.extend((0..rng.gen_range(0..300)).map(|_| rng.gen::<u8>()));
        fuzz::capture(&cap);
        let mut cap = b"FLKDVCAP\x01\x00\x02\x00\x00\x00\x00\x00".to_vec();
        cap.extend((0..rng.gen_range(0..300)).map(|_| rng.gen::<u8>()));
        fuzz::capture(&cap);
    }
}
