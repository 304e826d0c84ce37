//! Issue 11: every emulated dongle firmware profile behaves as its firmware source says, and the
//! driver copes with each: PA 0.53 broadcasts never reach a peer; CR2 1.x is accepted, has no
//! inline mode and repeats broadcasts ARC + 1 times (before 1.2.1); CR2 5.x inline mode sends 1M
//! at 2M and the driver leaves inline mode for a 1M target; CR2 5.4 holds back a 64-byte OUT and
//! the driver never sends one; late replies are drained or matched away and counted; the
//! capabilities of every profile.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use flocktime::{Duration, SimClock};
use radio::dongle::usb::request as rq;
use radio::dongle::*;
use std::sync::{Arc, Mutex};

const CF: [u8; 5] = [0xE7, 0xE7, 0xE7, 0xE7, 0x01];
const T: Duration = Duration::from_millis(10);

fn target(rate: RateCode) -> RadioTarget {
    RadioTarget {
        channel: 80,
        rate,
        address: CF,
    }
}

type Peer = Arc<Mutex<ScriptedPeer>>;

fn emu_with_peer(model: DongleModel, rate: RateCode) -> (EmulatedCrazyradio, Peer) {
    let mut e = EmulatedCrazyradio::new(model, SimClock::new(), 3);
    let peer = Arc::new(Mutex::new(ScriptedPeer::new(80, rate, CF)));
    e.add_peer(Box::new(peer.clone()), LinkModel::PERFECT);
    (e, peer)
}

fn open_with_peer(
    model: DongleModel,
    rate: RateCode,
    cfg: DriverConfig,
) -> (Crazyradio<EmulatedCrazyradio>, Peer) {
    let (e, peer) = emu_with_peer(model, rate);
    (Crazyradio::open(e, cfg).unwrap(), peer)
}

/// Host → dongle the way the driver's legacy path does it: broadcast address, ack off, one OUT.
fn raw_no_ack(e: &mut EmulatedCrazyradio, out: &[u8]) {
    e.control_out(rq::SET_RADIO_CHANNEL, 80, 0, &[], T).unwrap();
    e.control_out(rq::SET_RADIO_ADDRESS, 0, 0, &BROADCAST_ADDRESS, T)
        .unwrap();
    e.control_out(rq::ACK_ENABLE, 0, 0, &[], T).unwrap();
    e.bulk_out(out, T).unwrap();
}

#[test]
fn r11_pa_053_no_ack_packets_never_reach_a_peer() {
    // crazyradio-firmware@0.53: wrong opcode, EN_DYN_ACK clear; the OUT is taken, no IN follows.
    let (mut e, peer) = emu_with_peer(DongleModel::PaRelease053, RateCode::R2M);
    raw_no_ack(&mut e, &[0x6D, 0x09, 0x05]);
    let pair = [0x6E; 58];
    e.bulk_out(&pair, T).unwrap();
    assert!(peer.lock().unwrap().heard_broadcast.is_empty());
    assert_eq!(e.log().radio_packets, 0, "nothing on the air");
    let err = e.bulk_in(&mut [0u8; 64], T).unwrap_err();
    assert_eq!(err.kind(), UsbErrorKind::Timeout, "and nothing on USB IN");
    // Acked packets still work on 0.53.
    e.control_out(rq::SET_RADIO_ADDRESS, 0, 0, &CF, T).unwrap();
    e.control_out(rq::ACK_ENABLE, 1, 0, &[], T).unwrap();
    e.bulk_out(&[0xFF], T).unwrap();
    let mut buf = [0u8; 64];
    let n = e.bulk_in(&mut buf, T).unwrap();
    assert_eq!(buf[..n][0] & 1, 1);
    // The same host traffic on 99.55 reaches the peer: one packet, then the pair split.
    let (mut m, mpeer) = emu_with_peer(DongleModel::PaMaster9955, RateCode::R2M);
    raw_no_ack(&mut m, &[0x6D, 0x09, 0x05]);
    m.bulk_out(&pair, T).unwrap();
    assert_eq!(mpeer.lock().unwrap().heard_broadcast.len(), 3);

    // The driver knows: no broadcast capability, refuses no-ack sends, unicasts work.
    let (mut r, peer) = open_with_peer(
        DongleModel::PaRelease053,
        RateCode::R2M,
        DriverConfig::default(),
    );
    assert!(!r.capabilities().broadcast);
    let bt = RadioTarget::broadcast(80, RateCode::R2M);
    let e = r.send_no_ack(&bt, &[0x6D]).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Unsupported);
    assert!(r.send(&target(RateCode::R2M), &[0xFF]).unwrap().acked);
    assert_eq!(peer.lock().unwrap().heard.len(), 1);
}

#[test]
fn r11_crazyradio2_v1_is_accepted_without_inline() {
    for (model, bcd, copies) in [
        (DongleModel::CR2_V1, 0x0302, 4),
        (DongleModel::Crazyradio2V1 { patched: true }, 0x0402, 1),
    ] {
        let (mut r, peer) = open_with_peer(model, RateCode::R2M, DriverConfig::default());
        assert_eq!(r.version().bcd(), bcd);
        assert_eq!(r.kind(), DongleKind::Crazyradio2);
        assert_eq!(r.inline_mode(), InlineMode::Off, "{model:?}");
        let c = r.capabilities();
        assert!(!c.inline && !c.inline_rssi && !c.loss_simulation && c.broadcast);
        assert_eq!(c.repeats_broadcasts, copies > 1);
        assert!(
            r.version().to_string().starts_with("1.x"),
            "{}",
            r.version()
        );
        // The driver never asked for inline mode (gated on the version).
        assert!(!r
            .backend()
            .control_history
            .iter()
            .any(|(q, ..)| *q == rq::SET_INLINE_MODE));
        assert!(matches!(
            r.set_inline_mode(InlineMode::On),
            Err(Error::Unsupported {
                feature: Feature::Inline,
                ..
            })
        ));
        assert!(r.send(&target(RateCode::R2M), &[0xFF]).unwrap().acked);
        // crazyradio2-firmware@1.2 src/esb.c: a no-ack packet goes out ARC + 1 = 4 times.
        r.send_no_ack(&RadioTarget::broadcast(80, RateCode::R2M), &[0x6D, 1])
            .unwrap();
        assert_eq!(
            peer.lock().unwrap().heard_broadcast.len(),
            copies,
            "{model:?}"
        );
        assert_eq!(
            r.send_no_ack_pair(
                &RadioTarget::broadcast(80, RateCode::R2M),
                &[0x6E; 24],
                &[0x6F; 24]
            )
            .unwrap(),
            1
        );
        // The 1.x firmware STALLs requests it does not know.
        let e = r.backend_mut();
        for (req, v, d) in [
            (rq::SET_INLINE_MODE, 1, &[][..]),
            (rq::CR2_PACKET_LOSS_SIM, 0, &[10, 10][..]),
            (rq::SET_DATA_RATE, 3, &[][..]),
        ] {
            assert_eq!(
                e.control_out(req, v, 0, d, T).unwrap_err().kind(),
                UsbErrorKind::Stall,
                "{req:#x}"
            );
        }
    }
}

/// The inline OUT header (§1.6) for `rate`, ack on.
fn inline_out(rate: RateCode, payload: &[u8]) -> Vec<u8> {
    let h = wire::InlineOutHeader {
        rate,
        ack_enable: true,
        channel: 80,
        address: CF,
    };
    let mut out = [0u8; 40];
    let n = h.emit(payload, &mut out).unwrap();
    out[..n].to_vec()
}

#[test]
fn r11_inline_header_rate_goes_to_esb_set_bitrate_unchanged() {
    // crazyradio2-firmware src/legacy_usb.c + esb.h: code 1 (1M) → radioBitrate2M (1),
    // code 2 (2M) → no case, the radio keeps its rate.
    let (mut e, peer_1m) = emu_with_peer(DongleModel::CR2_LATEST, RateCode::R1M);
    let peer_2m = Arc::new(Mutex::new(ScriptedPeer::new(80, RateCode::R2M, CF)));
    e.add_peer(Box::new(peer_2m.clone()), LinkModel::PERFECT);
    e.control_out(rq::SET_INLINE_MODE, 1, 0, &[], T).unwrap();
    e.bulk_out(&inline_out(RateCode::R1M, &[0x3C, 1]), T)
        .unwrap();
    assert_eq!(e.air_state(), (80, RateCode::R2M), "1M header → 2M radio");
    assert!(peer_1m.lock().unwrap().heard.is_empty());
    assert_eq!(peer_2m.lock().unwrap().heard.len(), 1);
    let mut buf = [0u8; 64];
    e.bulk_in(&mut buf, T).unwrap();
    // After a legacy 1M setting, a 2M inline header leaves the radio at 1M.
    e.control_out(rq::SET_DATA_RATE, 1, 0, &[], T).unwrap();
    e.control_out(rq::SET_INLINE_MODE, 1, 0, &[], T).unwrap();
    e.bulk_out(&inline_out(RateCode::R2M, &[0x3C, 2]), T)
        .unwrap();
    assert_eq!(e.air_state().1, RateCode::R1M);
    assert_eq!(peer_1m.lock().unwrap().heard, vec![vec![0x3C, 2]]);
}

#[test]
fn r11_driver_leaves_inline_mode_for_a_1m_target() {
    let (mut r, peer) = open_with_peer(
        DongleModel::CR2_LATEST,
        RateCode::R1M,
        DriverConfig::default(),
    );
    assert_eq!(r.inline_mode(), InlineMode::OnWithRssi);
    assert!(r.capabilities().inline_2m_only);
    let log = r.backend().control();
    log.record_out();
    let ack = r.send(&target(RateCode::R1M), &[0x3C, 7]).unwrap();
    assert!(ack.acked, "the 1M Crazyflie is reached in legacy mode");
    assert_eq!(r.inline_mode(), InlineMode::Off);
    assert_eq!(peer.lock().unwrap().heard, vec![vec![0x3C, 7]]);
    r.send(&target(RateCode::R2M), &[0xFF]).unwrap();
    r.reset().unwrap();
    assert_eq!(
        r.inline_mode(),
        InlineMode::Off,
        "stays legacy after a reset"
    );
    r.send(&target(RateCode::R1M), &[0x3C, 8]).unwrap();
    for (_, out) in log.take_out_log() {
        assert!(out.len() <= 32, "only legacy OUTs: {out:02X?}");
    }

    // Without the fallback: a clear error, nothing sent.
    let cfg = DriverConfig {
        inline_fallback: false,
        ..DriverConfig::default()
    };
    let (mut r, peer) = open_with_peer(DongleModel::CR2_LATEST, RateCode::R1M, cfg);
    let outs = r.backend().log().bulk_out;
    let e = r.send(&target(RateCode::R1M), &[0x3C, 7]).unwrap_err();
    assert!(
        matches!(
            e,
            Error::InlineRate {
                rate: RateCode::R1M,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("inline mode"), "{e}");
    assert_eq!(r.backend().log().bulk_out, outs);
    assert!(peer.lock().unwrap().heard.is_empty());
    assert_eq!(r.inline_mode(), InlineMode::OnWithRssi);
    // 250K is refused on every CR2, inline or not.
    let slow = target(RateCode::R250K);
    assert!(matches!(
        r.send(&slow, &[0xFF]),
        Err(Error::Unsupported {
            feature: Feature::Rate250K,
            ..
        })
    ));
}

#[test]
fn r11_cr2_5_4_holds_back_a_64_byte_out() {
    // crazyradio2-firmware@5.4 crazyradio_out_cb: a full 64-byte packet waits for a short one.
    let (mut e, peer) = emu_with_peer(DongleModel::CR2_LATEST, RateCode::R2M);
    raw_no_ack(&mut e, &[0x6E; 64]);
    assert!(peer.lock().unwrap().heard_broadcast.is_empty(), "held");
    assert_eq!(e.log().held_outs, 1);
    // The next OUT (the driver's next unicast, after ack on + address) releases it, merged:
    // the 65-byte command goes out acked as its first 32 bytes, the unicast is lost.
    e.control_out(rq::SET_RADIO_ADDRESS, 0, 0, &CF, T).unwrap();
    e.control_out(rq::ACK_ENABLE, 1, 0, &[], T).unwrap();
    e.bulk_out(&[0x3C, 1], T).unwrap();
    assert_eq!(peer.lock().unwrap().heard, vec![vec![0x6E; 32]]);
    // Older firmware takes it at once.
    let (mut e, peer) = emu_with_peer(DongleModel::Crazyradio2 { minor: 3 }, RateCode::R2M);
    raw_no_ack(&mut e, &[0x6E; 64]);
    assert_eq!(peer.lock().unwrap().heard_broadcast.len(), 2);

    // The driver never sends 64 bytes: 2 × 32-byte broadcasts go as two transfers on every
    // model that pairs (CR2 5.4 in legacy mode here), 2 × 31 as one.
    let legacy = DriverConfig {
        use_inline: false,
        ..DriverConfig::default()
    };
    for model in DongleModel::ALL {
        let (mut r, peer) = open_with_peer(model, RateCode::R2M, legacy);
        if !r.capabilities().broadcast {
            continue;
        }
        let log = r.backend().control();
        log.record_out();
        let bt = RadioTarget::broadcast(80, RateCode::R2M);
        for len in 1..=32usize {
            let a = vec![0x6E; len];
            let b = vec![0x6F; len];
            let n = r.send_no_ack_pair(&bt, &a, &b).unwrap();
            assert_eq!(
                n,
                if (17..=31).contains(&len) { 1 } else { 2 },
                "{model:?} {len}"
            );
        }
        let outs = log.take_out_log();
        assert!(outs.iter().all(|(_, o)| o.len() != 64), "{model:?}");
        let copies = if r.capabilities().repeats_broadcasts {
            4
        } else {
            1
        };
        assert_eq!(
            peer.lock().unwrap().heard_broadcast.len(),
            64 * copies,
            "{model:?}"
        );
    }
}

#[test]
fn r11_capabilities_per_profile() {
    // (model, broadcast, paired, inline, inline RSSI, repeats broadcasts, holds 64-byte OUTs)
    let table = [
        (
            DongleModel::PaRelease053,
            false,
            false,
            false,
            false,
            false,
            false,
        ),
        (
            DongleModel::PaMaster9955,
            true,
            true,
            false,
            false,
            false,
            false,
        ),
        (DongleModel::CR2_V1, true, true, false, false, true, false),
        (
            DongleModel::Crazyradio2V1 { patched: true },
            true,
            true,
            false,
            false,
            false,
            false,
        ),
        (
            DongleModel::Crazyradio2 { minor: 0 },
            true,
            true,
            false,
            false,
            false,
            false,
        ),
        (
            DongleModel::Crazyradio2 { minor: 2 },
            true,
            true,
            true,
            false,
            false,
            false,
        ),
        (DongleModel::CR2_LATEST, true, true, true, true, false, true),
    ];
    for (model, bc, pair, inline, rssi, reps, hold) in table {
        let r = Crazyradio::open(
            EmulatedCrazyradio::new(model, SimClock::new(), 1),
            DriverConfig::default(),
        )
        .unwrap();
        let c = r.capabilities();
        assert_eq!(
            (c.broadcast, c.paired_broadcast, c.inline, c.inline_rssi),
            (bc, pair, inline, rssi),
            "{model:?}"
        );
        assert_eq!(
            (c.repeats_broadcasts, c.holds_64_byte_out),
            (reps, hold),
            "{model:?}"
        );
        assert_eq!(c.rate_250k, !model.is_cr2());
        assert_eq!(c.max_channel, if model.is_cr2() { 100 } else { 125 });
        assert_eq!(r.pairs_in_one_transfer(), pair && !inline, "{model:?}");
    }
}

#[test]
fn r11_a_late_reply_shifts_a_naive_host_by_one() {
    // The fault itself (protocol notes §0.6): the reply comes after the host's IN timeout and
    // is what the next read returns.
    let (mut e, peer) = emu_with_peer(DongleModel::PaMaster9955, RateCode::R2M);
    peer.lock().unwrap().push_reply(&[0x01]);
    peer.lock().unwrap().push_reply(&[0x02]);
    e.control_out(rq::SET_RADIO_CHANNEL, 80, 0, &[], T).unwrap();
    e.control_out(rq::SET_RADIO_ADDRESS, 0, 0, &CF, T).unwrap();
    e.late_reply_next();
    let mut buf = [0u8; 64];
    e.bulk_out(&[0x3C, 1], T).unwrap();
    assert_eq!(
        e.bulk_in(&mut buf, T).unwrap_err().kind(),
        UsbErrorKind::Timeout
    );
    e.bulk_out(&[0x3C, 2], T).unwrap();
    let n = e.bulk_in(&mut buf, T).unwrap();
    assert_eq!(buf[0] & 1, 1);
    assert_eq!(
        &buf[1..n],
        &[0x01],
        "the first packet's ack, read as the second's"
    );
    assert_eq!(e.log().late_replies, 1);
}

#[test]
fn r11_driver_resynchronises_after_a_late_reply() {
    for model in [
        DongleModel::PaMaster9955,
        DongleModel::CR2_V1,
        DongleModel::CR2_LATEST,
    ] {
        let (mut r, peer) = open_with_peer(model, RateCode::R2M, DriverConfig::default());
        for k in 1..=4u8 {
            peer.lock().unwrap().push_reply(&[0x50 + k]);
        }
        let t = target(RateCode::R2M);
        r.backend_mut().late_reply_next();
        let e = r.send(&t, &[0x3C, 1]).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Timeout, "{model:?}");
        // The next answer is the next packet's own, not the late one.
        let a = r.send(&t, &[0x3C, 2]).unwrap();
        assert_eq!(a.payload(), &[0x52], "{model:?}");
        assert_eq!(r.resyncs(), 1);
        assert_eq!(r.backend().log().late_replies, 1);
        // A late reply before a broadcast is drained too.
        r.backend_mut().late_reply_next();
        assert!(r.send(&t, &[0x3C, 3]).is_err());
        r.send_no_ack(&RadioTarget::broadcast(80, RateCode::R2M), &[0x6D])
            .unwrap();
        assert_eq!(
            r.send(&t, &[0x3C, 4]).unwrap().payload(),
            &[0x54],
            "{model:?}"
        );
        assert_eq!(r.resyncs(), 2, "{model:?}");
    }
}

#[test]
fn r11_inline_replies_that_cannot_be_ours_are_discarded() {
    // No timeout, just a stale reply in the endpoint: inline matching catches it.
    let (mut r, _peer) = open_with_peer(
        DongleModel::CR2_LATEST,
        RateCode::R2M,
        DriverConfig::default(),
    );
    // An acked reply can never answer a no-ack packet.
    r.backend_mut().inject_stale_in(&[0x04, 0x01, 0x2D, 0xF7]);
    r.send_no_ack(&RadioTarget::broadcast(80, RateCode::R2M), &[0x6D])
        .unwrap();
    assert_eq!(r.resyncs(), 1);
    // A not-acked reply with 0 retries can never answer an acked packet at ARC 3 (it would say 3).
    r.backend_mut().inject_stale_in(&[0x03, 0x00, 0x00]);
    let lost = r
        .send(
            &RadioTarget {
                channel: 81,
                ..target(RateCode::R2M)
            },
            &[0xFF],
        )
        .unwrap();
    assert!(!lost.acked);
    assert_eq!(r.resyncs(), 2);
    let ok = r.send(&target(RateCode::R2M), &[0xFF]).unwrap();
    assert!(ok.acked, "in step again");
}
