//! Byte-for-byte checks of the Crazyradio USB wire codec and the driver's OUT transfers against
//! `fixtures/crazyradio/*.bin` (see its README for where each byte comes from).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use flocktime::SimClock;
use radio::dongle::wire::{self, AckStatus, InlineMode, InlineOutHeader, RateCode, Reply};
use radio::dongle::*;

fn fixture(name: &str) -> Vec<u8> {
    let path = format!(
        "{}/../fixtures/crazyradio/{name}",
        env!("CARGO_MANIFEST_DIR")
    );
    std::fs::read(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

#[test]
fn inline_out_fixtures_parse_and_re_emit() {
    for name in [
        "inline_out_broadcast_pose_ch80.bin",
        "inline_out_rpyt_ch80_acked.bin",
    ] {
        let bytes = fixture(name);
        let (h, payload) = InlineOutHeader::parse(&bytes).unwrap();
        assert_eq!(h.channel, 80);
        assert_eq!(h.rate, RateCode::R2M);
        let mut out = [0u8; 40];
        let n = h.emit(payload, &mut out).unwrap();
        assert_eq!(&out[..n], &bytes[..], "{name}");
    }
}

#[test]
fn driver_emits_row_45_and_the_rpyt_example() {
    let mut r = Crazyradio::open(
        EmulatedCrazyradio::new(DongleModel::CR2_LATEST, SimClock::new(), 3),
        DriverConfig::default(),
    )
    .unwrap();
    let row45 = fixture("inline_out_broadcast_pose_ch80.bin");
    r.send_no_ack(&RadioTarget::broadcast(80, RateCode::R2M), &row45[8..])
        .unwrap();
    assert_eq!(r.backend().last_bulk_out(), &row45[..]);
    let rpyt = fixture("inline_out_rpyt_ch80_acked.bin");
    let t = RadioTarget {
        channel: 80,
        rate: RateCode::R2M,
        address: DEFAULT_ADDRESS,
    };
    let ack = r.send(&t, &rpyt[8..]).unwrap();
    assert!(!ack.acked);
    assert_eq!(r.backend().last_bulk_out(), &rpyt[..]);
}

#[test]
fn legacy_in_fixtures() {
    let cases: [(&str, AckStatus, &[u8]); 3] = [
        (
            "legacy_in_ack_retry3_f7.bin",
            AckStatus {
                acked: true,
                retries: 3,
                ..Default::default()
            },
            &[0xF7],
        ),
        (
            "legacy_in_ack_first_try.bin",
            AckStatus {
                acked: true,
                ..Default::default()
            },
            &[],
        ),
        ("legacy_in_not_acked.bin", AckStatus::default(), &[]),
    ];
    for (name, status, payload) in cases {
        let bytes = fixture(name);
        let r = wire::parse_legacy_reply(&bytes).unwrap();
        assert_eq!((r.status, r.payload), (status, payload), "{name}");
        let mut out = [0u8; 40];
        let n = wire::emit_legacy_reply(status, payload, &mut out).unwrap();
        assert_eq!(&out[..n], &bytes[..], "{name}");
    }
}

/// (fixture, mode, status, RSSI magnitude, payload).
type InlineCase<'a> = (&'a str, InlineMode, AckStatus, Option<u8>, &'a [u8]);

#[test]
fn inline_in_fixtures() {
    let cases: [InlineCase<'_>; 3] = [
        (
            "inline1_in_ack_retry1_f7.bin",
            InlineMode::On,
            AckStatus {
                acked: true,
                retries: 1,
                ..Default::default()
            },
            None,
            &[0xF7],
        ),
        (
            "inline2_in_ack_rssi60_f3.bin",
            InlineMode::OnWithRssi,
            AckStatus {
                acked: true,
                power_detector: true,
                ..Default::default()
            },
            Some(60),
            &[0xF3],
        ),
        (
            "inline1_in_invalid_settings.bin",
            InlineMode::On,
            AckStatus {
                invalid_settings: true,
                ..Default::default()
            },
            None,
            &[],
        ),
    ];
    for (name, mode, status, rssi, payload) in cases {
        let bytes = fixture(name);
        let r = wire::parse_inline_reply(mode, &bytes).unwrap();
        assert_eq!(
            r,
            Reply {
                status,
                rssi_magnitude_db: rssi,
                payload
            },
            "{name}"
        );
        let mut out = [0u8; 40];
        let n = wire::emit_inline_reply(mode, &r, &mut out).unwrap();
        assert_eq!(&out[..n], &bytes[..], "{name}");
    }
}

#[test]
fn pa_pair_fixture_row_44() {
    let bytes = fixture("pa_pair_broadcast_positions.bin");
    assert_eq!(bytes.len(), 58);
    assert_eq!(
        &bytes[..15],
        &[
            0x6E, 0x01, 0x64, 0x00, 0x9C, 0xFF, 0xE8, 0x03, 0x02, 0xC8, 0x00, 0x38, 0xFF, 0xE8,
            0x03
        ]
    );
    assert_eq!(
        &bytes[29..37],
        &[0x6E, 0x05, 0xF4, 0x01, 0x0C, 0xFE, 0xE8, 0x03]
    );
    let (a, b) = wire::split_no_ack_out(&bytes, true);
    let mut out = [0u8; 64];
    let n = wire::emit_pair(a, b.unwrap(), &mut out).unwrap();
    assert_eq!(&out[..n], &bytes[..]);
}

#[test]
fn link_layer_fixtures_row_46() {
    assert_eq!(fixture("link_poll.bin"), [0xFF]);
    assert_eq!(fixture("link_safelink_on.bin"), [0xFF, 0x05, 0x01]);
    assert_eq!(fixture("link_safelink_off.bin"), [0xFF, 0x05, 0x00]);
}

#[test]
fn parsers_never_panic_on_arbitrary_bytes() {
    let mut buf = [0u8; 64];
    let mut x: u32 = 0x1234_5678;
    for len in 0..64 {
        for _ in 0..200 {
            for b in buf.iter_mut().take(len) {
                x ^= x << 13;
                x ^= x >> 17;
                x ^= x << 5;
                *b = x as u8;
            }
            let s = &buf[..len];
            let _ = wire::parse_legacy_reply(s);
            let _ = wire::parse_inline_reply(InlineMode::On, s);
            let _ = wire::parse_inline_reply(InlineMode::OnWithRssi, s);
            let _ = InlineOutHeader::parse(s);
            let _ = wire::split_no_ack_out(s, true);
        }
    }
}
