//! Driver tests against the emulated Crazyradio: init sequence, every vendor request, settings
//! cache, inline on/off, ack decoding (legacy, inline, inline + RSSI), no-ack broadcasts including
//! the PA two-packet split, invalid settings, USB timeouts, a vanishing dongle, version gating, scan.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use flocktime::{Clock, Duration, SimClock};
use radio::dongle::usb::request as rq;
use radio::dongle::*;
use std::sync::{Arc, Mutex};

const CF: [u8; 5] = [0xE7, 0xE7, 0xE7, 0xE7, 0x01];

fn target(ch: u8) -> RadioTarget {
    RadioTarget {
        channel: ch,
        rate: RateCode::R2M,
        address: CF,
    }
}

fn emu(model: DongleModel) -> EmulatedCrazyradio {
    EmulatedCrazyradio::new(model, SimClock::new(), 7)
}

fn open(model: DongleModel) -> Crazyradio<EmulatedCrazyradio> {
    Crazyradio::open(emu(model), DriverConfig::default()).unwrap()
}

fn with_peer(
    model: DongleModel,
    link: LinkModel,
) -> (Crazyradio<EmulatedCrazyradio>, Arc<Mutex<ScriptedPeer>>) {
    let mut e = emu(model);
    let peer = Arc::new(Mutex::new(ScriptedPeer::new(80, RateCode::R2M, CF)));
    e.add_peer(Box::new(peer.clone()), link);
    (Crazyradio::open(e, DriverConfig::default()).unwrap(), peer)
}

fn requests(r: &Crazyradio<EmulatedCrazyradio>) -> Vec<(u8, u16)> {
    r.backend()
        .control_history
        .iter()
        .map(|(q, v, _, _)| (*q, *v))
        .collect()
}

const INIT: [(u8, u16); 8] = [
    (rq::SET_DATA_RATE, 2),
    (rq::SET_RADIO_CHANNEL, 2),
    (rq::SET_CONT_CARRIER, 0),
    (rq::SET_RADIO_ADDRESS, 0),
    (rq::SET_RADIO_POWER, 3),
    (rq::SET_RADIO_ARC, 3),
    (rq::SET_RADIO_ARD, 0xA0),
    (rq::ACK_ENABLE, 1),
];

#[test]
fn init_sequence_on_every_model() {
    let pa = open(DongleModel::PaRelease053);
    assert_eq!(requests(&pa), INIT.to_vec());
    assert_eq!(pa.inline_mode(), InlineMode::Off);
    assert_eq!(pa.kind(), DongleKind::CrazyradioPa);
    assert_eq!(pa.backend().control_history[3].3, vec![0xE7; 5]);
    assert_eq!(pa.backend().tx_state(), (3, 3, 0xA0, false));

    let cr54 = open(DongleModel::CR2_LATEST);
    let mut want = INIT.to_vec();
    want.push((rq::SET_INLINE_MODE, 2));
    assert_eq!(requests(&cr54), want);
    assert_eq!(cr54.inline_mode(), InlineMode::OnWithRssi);
    assert_eq!(cr54.version().to_string(), "5.4");

    // 5.2 has inline but not RSSI: the driver gates mode 2 on the version and asks for mode 1.
    let cr52 = open(DongleModel::Crazyradio2 { minor: 2 });
    assert_eq!(cr52.inline_mode(), InlineMode::On);
    assert_eq!(requests(&cr52).last(), Some(&(rq::SET_INLINE_MODE, 1)));
    let cr50 = open(DongleModel::Crazyradio2 { minor: 0 });
    assert_eq!(cr50.inline_mode(), InlineMode::Off);
    assert_eq!(requests(&cr50), INIT.to_vec());
}

#[test]
fn open_drains_stale_in_packets() {
    let mut e = emu(DongleModel::PaMaster9955);
    e.inject_stale_in(&[0x01, 0xF7]);
    e.inject_stale_in(&[0x00]);
    let mut r = Crazyradio::open(e, DriverConfig::default()).unwrap();
    let (ack, _) = (r.send(&target(2), &[0xFF]).unwrap(), ());
    assert!(
        !ack.acked,
        "no peer: the stale ack must not be read as ours"
    );
}

#[test]
fn every_vendor_request_reaches_the_dongle() {
    let mut r = open(DongleModel::PaMaster9955);
    r.set_power(1).unwrap();
    r.set_arc(7).unwrap();
    r.set_ard_delay(Duration::from_micros(1000)).unwrap();
    assert_eq!(r.backend().tx_state(), (1, 7, 3, false));
    r.set_ard_bytes(5).unwrap();
    r.set_cont_carrier(true).unwrap();
    assert_eq!(r.backend().tx_state(), (1, 7, 0x85, true));
    r.set_cont_carrier(false).unwrap();
    r.set_channel(60).unwrap();
    r.set_data_rate(RateCode::R250K).unwrap();
    r.set_address([1, 2, 3, 4, 5]).unwrap();
    r.set_ack_enable(false).unwrap();
    assert_eq!(
        r.backend().radio_state(),
        (60, RateCode::R250K, [1, 2, 3, 4, 5], false, InlineMode::Off)
    );
    // PA lacks inline and the CR2 loss simulation; the driver refuses without sending 0x30.
    let before = r.control_transfers();
    assert!(matches!(
        r.set_inline_mode(InlineMode::On),
        Err(Error::Unsupported {
            feature: Feature::Inline,
            ..
        })
    ));
    assert!(matches!(
        r.set_loss_simulation(10, 10),
        Err(Error::Unsupported { .. })
    ));
    assert_eq!(r.control_transfers(), before);

    let mut c = open(DongleModel::CR2_LATEST);
    c.set_loss_simulation(100, 0).unwrap();
    assert_eq!(c.backend().control_history.last().unwrap().3, vec![100, 0]);
}

#[test]
fn firmware_scan_request() {
    let mut e = emu(DongleModel::PaMaster9955);
    e.add_peer(
        Box::new(ScriptedPeer::new(10, RateCode::R2M, [0xE7; 5])),
        LinkModel::PERFECT,
    );
    e.add_peer(
        Box::new(ScriptedPeer::new(11, RateCode::R2M, [0xE7; 5])),
        LinkModel::PERFECT,
    );
    let mut r = Crazyradio::open(e, DriverConfig::default()).unwrap();
    let found = r.firmware_scan(0, 125, &[0xFF]).unwrap();
    // At 2M the PA steps by two channels: 10 is found, 11 is skipped.
    assert_eq!(found.iter().collect::<Vec<_>>(), vec![10]);
    let host = r
        .scan_channels(RateCode::R2M, [0xE7; 5], 0..=125, &[0xFF])
        .unwrap();
    assert_eq!(host.iter().collect::<Vec<_>>(), vec![10, 11]);
}

#[test]
fn settings_cache_skips_redundant_control_transfers() {
    let (mut r, _) = with_peer(DongleModel::PaMaster9955, LinkModel::PERFECT);
    let t = target(80);
    r.send(&t, &[0xFF]).unwrap();
    let after_first = r.control_transfers();
    for _ in 0..10 {
        r.send(&t, &[0xFF]).unwrap();
    }
    assert_eq!(
        r.control_transfers(),
        after_first,
        "same target: no control transfers"
    );
    let mut other = t;
    other.address[4] = 2;
    r.send(&other, &[0xFF]).unwrap();
    assert_eq!(
        r.control_transfers(),
        after_first + 1,
        "only the address changes"
    );
}

#[test]
fn inline_mode_transitions() {
    let (mut r, _) = with_peer(DongleModel::CR2_LATEST, LinkModel::PERFECT);
    let base = r.control_transfers();
    // Inline on: setters only update the cache (a control transfer would turn inline off).
    r.set_channel(80).unwrap();
    r.set_address(CF).unwrap();
    r.set_ack_enable(false).unwrap();
    assert_eq!(r.control_transfers(), base);
    for ch in [80, 81, 80] {
        r.send(&target(ch), &[0xFF]).unwrap();
    }
    assert_eq!(
        r.control_transfers(),
        base,
        "per-packet settings ride in the header"
    );
    assert_eq!(r.backend().radio_state().4, InlineMode::OnWithRssi);
    // Off: the driver must re-send channel/rate/address/ack before the next legacy packet.
    r.set_inline_mode(InlineMode::Off).unwrap();
    let ack = r.send(&target(80), &[0xFF]).unwrap();
    assert!(ack.acked && ack.rssi_dbm.is_none());
    let tail: Vec<u8> = requests(&r).iter().rev().take(5).map(|x| x.0).collect();
    assert_eq!(
        tail,
        vec![
            rq::ACK_ENABLE,
            rq::SET_RADIO_ADDRESS,
            rq::SET_RADIO_CHANNEL,
            rq::SET_DATA_RATE,
            rq::SET_INLINE_MODE
        ]
    );
    r.set_inline_mode(InlineMode::On).unwrap();
    let ack = r.send(&target(80), &[0xFF]).unwrap();
    assert!(ack.acked && ack.rssi_dbm.is_none());
}

#[test]
fn firmware_turns_inline_off_on_legacy_setters() {
    // Raw backend: SET_RADIO_CHANNEL / ADDRESS / DATA_RATE / ACK_ENABLE turn inline off on the CR2.
    for req in [rq::SET_RADIO_CHANNEL, rq::SET_DATA_RATE, rq::ACK_ENABLE] {
        let mut e = emu(DongleModel::CR2_LATEST);
        e.control_out(rq::SET_INLINE_MODE, 2, 0, &[], Duration::from_secs(1))
            .unwrap();
        e.control_out(req, 1, 0, &[], Duration::from_secs(1))
            .unwrap();
        assert_eq!(e.radio_state().4, InlineMode::Off, "request {req:#x}");
    }
    let mut e = emu(DongleModel::CR2_LATEST);
    e.control_out(rq::SET_INLINE_MODE, 1, 0, &[], Duration::from_secs(1))
        .unwrap();
    e.control_out(
        rq::SET_RADIO_ADDRESS,
        0,
        0,
        &[1, 2, 3, 4, 5],
        Duration::from_secs(1),
    )
    .unwrap();
    assert_eq!(e.radio_state().4, InlineMode::Off);
    // Values above 2 STALL (the feature probe); 5.2 STALLs mode 2.
    let err = e
        .control_out(rq::SET_INLINE_MODE, 3, 0, &[], Duration::from_secs(1))
        .unwrap_err();
    assert_eq!(err.kind(), UsbErrorKind::Stall);
    let mut e52 = emu(DongleModel::Crazyradio2 { minor: 2 });
    assert!(e52
        .control_out(rq::SET_INLINE_MODE, 2, 0, &[], Duration::from_secs(1))
        .is_err());
    // The PA has no inline mode at all.
    let mut pa = emu(DongleModel::PaRelease053);
    assert!(pa
        .control_out(rq::SET_INLINE_MODE, 1, 0, &[], Duration::from_secs(1))
        .is_err());
    assert!(pa
        .control_out(rq::SET_MODE, 0, 0, &[], Duration::from_secs(1))
        .is_err());
}

#[test]
fn ack_decoding_legacy_inline_and_rssi() {
    for model in [
        DongleModel::PaRelease053,
        DongleModel::Crazyradio2 { minor: 2 },
        DongleModel::CR2_LATEST,
    ] {
        let link = LinkModel {
            rssi_dbm: -50,
            rssi_jitter_db: 0,
            ..LinkModel::PERFECT
        };
        let (mut r, peer) = with_peer(model, link);
        peer.lock().unwrap().push_reply(&[0x52, 1, 2, 3]);
        let ack = r.send(&target(80), &[0x3C, 9, 9]).unwrap();
        assert!(ack.acked, "{model:?}");
        assert_eq!(ack.retries, 0);
        assert_eq!(ack.payload(), &[0x52, 1, 2, 3]);
        let want_rssi = if model == DongleModel::CR2_LATEST {
            Some(-50)
        } else {
            None
        };
        assert_eq!(ack.rssi_dbm, want_rssi, "{model:?}");
        assert!(
            ack.power_detector,
            "-50 dBm is above the -64 dBm detector threshold"
        );
        assert_eq!(peer.lock().unwrap().heard, vec![vec![0x3C, 9, 9]]);
        // Nobody on channel 81: not acked, retries reported as ARC.
        let lost = r.send(&target(81), &[0xFF]).unwrap();
        assert!(!lost.acked && lost.retries == 3 && lost.payload().is_empty());
    }
}

#[test]
fn hardware_retries_are_reported() {
    let (mut r, _) = with_peer(DongleModel::PaMaster9955, LinkModel::lossy(0.5, 0.0));
    let mut retries = [0u32; 4];
    let mut lost = 0;
    for _ in 0..400 {
        let a = r.send(&target(80), &[0xFF]).unwrap();
        if a.acked {
            retries[usize::from(a.retries)] += 1;
        } else {
            lost += 1;
        }
    }
    // P(k retries) = 0.5^(k+1); lost = 0.5^4.
    assert!(
        retries[0] > 150 && retries[1] > 70 && retries[2] > 25 && retries[3] > 10,
        "{retries:?}"
    );
    assert!((10..45).contains(&lost), "{lost}");
}

#[test]
fn no_ack_broadcasts_and_the_pa_pair_split() {
    let pair = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../fixtures/crazyradio/pa_pair_broadcast_positions.bin"
    ))
    .unwrap();
    let (a, b) = pair.split_at(29);
    let bt = RadioTarget::broadcast(80, RateCode::R2M);
    for (model, transfers) in [
        (DongleModel::PaMaster9955, 1),
        (DongleModel::Crazyradio2V1 { patched: true }, 1),
        (DongleModel::Crazyradio2 { minor: 0 }, 1),
        (DongleModel::CR2_LATEST, 2),
    ] {
        let (mut r, peer) = with_peer(model, LinkModel::PERFECT);
        let outs = r.backend().log().bulk_out;
        assert_eq!(
            r.send_no_ack_pair(&bt, a, b).unwrap(),
            transfers,
            "{model:?}"
        );
        assert_eq!(r.backend().log().bulk_out - outs, u64::from(transfers));
        if transfers == 1 {
            assert_eq!(
                r.backend().last_bulk_out(),
                &pair[..],
                "one 58-byte OUT, row 44"
            );
        }
        assert_eq!(
            peer.lock().unwrap().heard_broadcast,
            vec![a.to_vec(), b.to_vec()],
            "{model:?}"
        );
        // A single broadcast; legacy mode must not leave an IN packet behind, inline reads its reply.
        r.send_no_ack(&bt, &[0x6D, 0x09]).unwrap();
        let ack = r.send(&target(80), &[0xFF]).unwrap();
        assert!(ack.acked, "the next unicast reads its own ack ({model:?})");
    }
    // The PA 0.53 cannot broadcast: the driver refuses rather than send into the void.
    let (mut r, peer) = with_peer(DongleModel::PaRelease053, LinkModel::PERFECT);
    assert!(matches!(
        r.send_no_ack_pair(&bt, a, b),
        Err(Error::Unsupported {
            feature: Feature::Broadcast,
            ..
        })
    ));
    assert!(r.send_no_ack(&bt, &[0x6D, 0x09]).is_err());
    assert!(peer.lock().unwrap().heard_broadcast.is_empty());
    // Unequal halves never go as one transfer.
    let (mut r, _) = with_peer(DongleModel::PaMaster9955, LinkModel::PERFECT);
    assert_eq!(r.send_no_ack_pair(&bt, a, &b[..20]).unwrap(), 2);
}

#[test]
fn invalid_settings_are_refused() {
    let mut c = open(DongleModel::CR2_LATEST);
    assert_eq!(
        c.set_channel(101).unwrap_err(),
        Error::InvalidSetting(InvalidSetting::Channel {
            channel: 101,
            max: 100
        })
    );
    assert!(matches!(
        c.send(&target(101), &[0xFF]),
        Err(Error::InvalidSetting(_))
    ));
    let slow = RadioTarget {
        rate: RateCode::R250K,
        ..target(80)
    };
    assert!(matches!(
        c.send(&slow, &[0xFF]),
        Err(Error::Unsupported {
            feature: Feature::Rate250K,
            ..
        })
    ));
    assert!(matches!(
        c.set_arc(16),
        Err(Error::InvalidSetting(InvalidSetting::Arc(16)))
    ));
    assert!(matches!(
        c.set_power(4),
        Err(Error::InvalidSetting(InvalidSetting::Power(4)))
    ));
    assert!(matches!(c.set_ard_bytes(33), Err(Error::InvalidSetting(_))));
    assert!(matches!(
        c.send(&target(80), &[0; 33]),
        Err(Error::InvalidSetting(InvalidSetting::PayloadLength(33)))
    ));
    assert!(matches!(
        c.send(&target(80), &[]),
        Err(Error::InvalidSetting(_))
    ));
    let mut p = open(DongleModel::PaRelease053);
    assert!(p.set_channel(125).is_ok() && p.set_channel(126).is_err());
    assert_eq!(
        c.set_data_rate(RateCode::Unknown(3)).unwrap_err().kind(),
        ErrorKind::InvalidSetting
    );

    // What the CR2 firmware does when invalid settings reach it anyway.
    let mut e = emu(DongleModel::CR2_LATEST);
    let t = Duration::from_millis(10);
    e.control_out(rq::SET_INLINE_MODE, 1, 0, &[], t).unwrap();
    let hdr = wire::InlineOutHeader {
        rate: RateCode::R2M,
        ack_enable: true,
        channel: 101,
        address: CF,
    };
    let mut out = [0u8; 40];
    let n = hdr.emit(&[0xFF], &mut out).unwrap();
    e.bulk_out(&out[..n], t).unwrap();
    let mut buf = [0u8; 64];
    let n = e.bulk_in(&mut buf, t).unwrap();
    assert_eq!(&buf[..n], &[0x02, 0x04], "inline invalid-settings reply");
    // Legacy mode, 250K, ack disabled: still a stale 00 IN (§1.7).
    e.control_out(rq::SET_DATA_RATE, 0, 0, &[], t).unwrap();
    e.control_out(rq::ACK_ENABLE, 0, 0, &[], t).unwrap();
    e.bulk_out(&[0xFF], t).unwrap();
    assert_eq!(e.bulk_in(&mut buf, t).unwrap(), 1);
    assert_eq!(buf[0], 0x00);
}

#[test]
fn usb_timeouts_surface_as_timeout_errors() {
    let (mut r, _) = with_peer(DongleModel::CR2_LATEST, LinkModel::PERFECT);
    r.backend_mut()
        .fail_next(UsbOp::BulkIn, UsbErrorKind::Timeout);
    let e = r.send(&target(80), &[0xFF]).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Timeout);
    assert!(e.is_transient());
    // The late reply is still in the endpoint; a drain clears it and the radio works again.
    r.drain().unwrap();
    assert!(r.send(&target(80), &[0xFF]).unwrap().acked);
    r.backend_mut()
        .fail_next(UsbOp::ControlOut, UsbErrorKind::Timeout);
    assert_eq!(r.set_power(0).unwrap_err().kind(), ErrorKind::Timeout);
    // A bulk IN with nothing pending times out after the configured timeout, in simulated time.
    let mut e = emu(DongleModel::CR2_LATEST);
    let t0 = e.clock().now();
    assert_eq!(
        e.bulk_in(&mut [0u8; 64], Duration::from_millis(10))
            .unwrap_err()
            .kind(),
        UsbErrorKind::Timeout
    );
    assert_eq!(e.clock().now() - t0, Duration::from_millis(10));
}

#[test]
fn a_vanishing_dongle_is_an_error_not_a_panic() {
    let (mut r, _) = with_peer(DongleModel::CR2_LATEST, LinkModel::PERFECT);
    assert!(r.send(&target(80), &[0xFF]).unwrap().acked);
    r.backend_mut().set_plugged(false);
    for _ in 0..3 {
        let e = r.send(&target(80), &[0xFF]).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Disconnected);
        assert!(!e.is_transient());
        assert!(r
            .send_no_ack(&RadioTarget::broadcast(80, RateCode::R2M), &[0x6D])
            .is_err());
    }
    assert!(r.reset().is_err());
}

#[derive(Debug)]
struct Relabel(EmulatedCrazyradio, DeviceDescriptor);

impl UsbBackend for Relabel {
    fn descriptor(&self) -> &DeviceDescriptor {
        &self.1
    }
    fn control_out(
        &mut self,
        r: u8,
        v: u16,
        i: u16,
        d: &[u8],
        t: Duration,
    ) -> Result<(), UsbError> {
        self.0.control_out(r, v, i, d, t)
    }
    fn control_in(
        &mut self,
        r: u8,
        v: u16,
        i: u16,
        b: &mut [u8],
        t: Duration,
    ) -> Result<usize, UsbError> {
        self.0.control_in(r, v, i, b, t)
    }
    fn bulk_out(&mut self, d: &[u8], t: Duration) -> Result<usize, UsbError> {
        self.0.bulk_out(d, t)
    }
    fn bulk_in(&mut self, b: &mut [u8], t: Duration) -> Result<usize, UsbError> {
        self.0.bulk_in(b, t)
    }
}

#[test]
fn version_and_id_gating() {
    let relabel = |vid, bcd| {
        let e = emu(DongleModel::PaRelease053);
        let d = DeviceDescriptor {
            vendor_id: vid,
            product_id: 0x7777,
            bcd_device: bcd,
            serial: None,
        };
        Crazyradio::open(Relabel(e, d), DriverConfig::default())
    };
    assert!(matches!(
        relabel(0x1234, 0x0053).unwrap_err(),
        Error::NotACrazyradio { vid: 0x1234, .. }
    ));
    let e = relabel(0x1915, 0x0040).unwrap_err();
    assert!(matches!(e, Error::UnsupportedFirmware(_)));
    assert!(e.to_string().contains("0x0040"), "{e}");
    assert!(relabel(0x1915, 0x0053).is_ok());
}

#[test]
fn timing_model_in_simulated_time() {
    let clock = SimClock::new();
    let mut e = EmulatedCrazyradio::new(DongleModel::CR2_LATEST, clock.clone(), 1);
    e.add_peer(
        Box::new(ScriptedPeer::new(80, RateCode::R2M, CF)),
        LinkModel::PERFECT,
    );
    let mut r = Crazyradio::open(e, DriverConfig::default()).unwrap();
    let t0 = clock.now();
    for _ in 0..100 {
        r.send(&target(80), &[0xFF]).unwrap();
    }
    assert_eq!(
        clock.now() - t0,
        Duration::from_micros(70_000),
        "0.7 ms per inline OUT+IN"
    );
    let t1 = clock.now();
    r.set_power(2).unwrap();
    assert_eq!(
        clock.now() - t1,
        Duration::from_micros(2500),
        "2.5 ms per control transfer"
    );
}

#[test]
fn scan_finds_crazyflies() {
    let factory = || {
        let mut e = emu(DongleModel::CR2_LATEST);
        e.add_peer(
            Box::new(ScriptedPeer::new(80, RateCode::R2M, CF)),
            LinkModel::PERFECT,
        );
        e.add_peer(
            Box::new(ScriptedPeer::new(20, RateCode::R1M, [0xE7; 5])),
            LinkModel::PERFECT,
        );
        Ok(vec![e, emu(DongleModel::PaMaster9955)])
    };
    let report = scan(
        factory,
        0..=125,
        &[RateCode::R250K, RateCode::R1M, RateCode::R2M],
        &[CF, [0xE7; 5]],
    )
    .unwrap();
    assert_eq!(report.dongles.len(), 2);
    let hits: Vec<_> = report
        .hits
        .iter()
        .map(|h| (h.address[4], h.channel, h.rate))
        .collect();
    assert_eq!(
        hits,
        vec![(0x01, 80, RateCode::R2M), (0xE7, 20, RateCode::R1M)]
    );
    let none = scan(
        || Ok(Vec::<EmulatedCrazyradio>::new()),
        0..=10,
        &[RateCode::R2M],
        &[CF],
    );
    assert!(matches!(none, Err(Error::NotFound(_))));
}
