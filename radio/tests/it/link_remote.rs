//! Radio-node lanes (issue 16): the wire format byte for byte against `fixtures/radio-node/`,
//! and a `RemoteLane` driving a `NodeServer` over the in-process transport: frames, broadcasts
//! and e-stops reach the node's lane, its downlink and link state come back, and a node that
//! stops reporting makes its links lost after the timeout. Simulated time throughout.

use flocktime::{Duration, Instant};
use radio::link::lane::{CrtpLink, LinkReport, Polled};
use radio::link::node_wire::{
    decode_report, decode_uplink, encode_estop, encode_report, FramesWriter, Item, ReportHead,
    ReportItem, UplinkKind, WireError, MOTORS_OFF_LINK,
};
use radio::link::remote::{ChannelTransport, NodeServer, RemoteLane};
use radio::link::scheduler::Class;
use radio::link::will::{CentralWill, Deputy};
use radio::link::{Frame, LinkError};

/// The lane fingerprint of the fixtures.
const LANE: u32 = 0xA1B2_C3D4;

fn fixture(name: &str) -> Vec<u8> {
    let p = format!(
        "{}/../fixtures/radio-node/{name}.hex",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&p).unwrap();
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .flat_map(|l| l.split_whitespace())
        .map(|h| u8::from_str_radix(h, 16).unwrap())
        .collect()
}

fn f(b: &[u8]) -> Frame {
    Frame::new(b).unwrap()
}

fn every_truncation_is_an_error(bytes: &[u8]) {
    // Each message through its own decoder: a report is decoded as a report, the others as
    // uplink messages (the other decoder would refuse it by its kind, which proves nothing).
    let is_report = bytes.get(2) == Some(&0x81);
    let decode = |b: &[u8]| {
        if is_report {
            decode_report(b, |_| {}).map(|_| ())
        } else {
            decode_uplink(b, |_| {}).map(|_| ())
        }
    };
    assert_eq!(decode(bytes), Ok(()), "the whole message decodes");
    for n in 0..bytes.len() {
        assert!(decode(&bytes[..n]).is_err(), "cut at {n}");
    }
    let mut longer = bytes.to_vec();
    longer.push(0);
    assert_eq!(decode(&longer), Err(WireError::Trailing(1)));
}

#[test]
fn the_wire_format_matches_the_fixtures_byte_for_byte() {
    // Frames.
    let mut buf = [0u8; 256];
    let mut w = FramesWriter::new(&mut buf, 0x0102_0304, 0x0011_2233_4455_6677, LANE);
    w.item(&Item::Unicast {
        link: 1,
        class: Class::Setpoint,
        frame: f(&[0x30, 0xAA, 0xBB]),
    });
    w.item(&Item::Broadcast(f(&[0x60, 0x01])));
    w.item(&Item::Unicast {
        link: 0,
        class: Class::Param,
        frame: f(&[0x2C, 0x02]),
    });
    let n = w.finish().unwrap();
    let want = fixture("frames");
    assert_eq!(&buf[..n], &want[..]);
    let mut items = Vec::new();
    let head = decode_uplink(&want, |it| items.push(it)).unwrap();
    assert_eq!(
        (head.kind, head.seq, head.sent_us, head.lane),
        (UplinkKind::Frames, 0x0102_0304, 0x0011_2233_4455_6677, LANE)
    );
    assert_eq!(items.len(), 3);
    assert_eq!(items[1], Item::Broadcast(f(&[0x60, 0x01])));
    every_truncation_is_an_error(&want);
    // E-stop.
    let n = encode_estop(
        &mut buf,
        7,
        0,
        LANE,
        &[f(&[0x6C, 0x03]), f(&[0x9C, 0x03])],
        &f(&[0x6C, 0x03]),
        Some(&f(&[0x3C, 0, 0])),
    )
    .unwrap();
    let want = fixture("estop");
    assert_eq!(&buf[..n], &want[..]);
    let mut items = Vec::new();
    let head = decode_uplink(&want, |it| items.push(it)).unwrap();
    assert_eq!(
        (head.kind, head.seq, head.sent_us),
        (UplinkKind::Estop, 7, 0)
    );
    assert_eq!(
        items.last(),
        Some(&Item::Unicast {
            link: MOTORS_OFF_LINK,
            class: Class::EmergencyStop,
            frame: f(&[0x3C, 0, 0])
        })
    );
    every_truncation_is_an_error(&want);
    // Will (the central side's table, encoded; decoded into a node's deputy).
    let mut will = CentralWill::new(3);
    will.set(2, Some([f(&[0x8C, 0x07, 0x00, 0x11]), f(&[0xFF, 0x05])]));
    will.set(0, Some([f(&[0x8C, 0x07, 0x00, 0x22]), f(&[0xFF, 0x05])]));
    let n = will
        .encode(&mut buf, 9, 0x0102_0304_0506_0708, LANE, Instant::ZERO)
        .unwrap();
    let want = fixture("will");
    assert_eq!(&buf[..n], &want[..]);
    let mut deputy = Deputy::new(3, Duration::from_millis(100));
    deputy.begin();
    let head = decode_uplink(&want, |it| match it {
        Item::Unicast {
            link,
            class: Class::Param,
            frame,
        } => deputy.add(link, frame),
        other => panic!("{other:?}"),
    })
    .unwrap();
    assert_eq!(deputy.end(Instant::ZERO), 0);
    assert_eq!(
        (head.kind, head.seq, head.lane),
        (UplinkKind::Will, 9, LANE)
    );
    assert_eq!(deputy.table(), will.table());
    every_truncation_is_an_error(&want);
    // A will names its links: a broadcast item in one is refused.
    let mut bad = want.clone();
    bad[21] = 0xFF;
    assert!(decode_uplink(&bad, |_| {}).is_err());
    // Report.
    let links = [
        LinkReport {
            up: true,
            lost: false,
            quality: 0.75,
            rssi_dbm: Some(-50.5),
            silent: Duration::from_micros(1500),
            usb_resyncs: 2,
        },
        LinkReport {
            up: false,
            lost: true,
            quality: 0.0,
            rssi_dbm: None,
            silent: Duration::from_millis(250),
            usb_resyncs: 2,
        },
    ];
    let head = ReportHead {
        seq: 9,
        sent_us: 1_797_000_000_123_456,
        lane: LANE,
        can_broadcast: true,
        uplink_silent_us: 2500,
        estop_seq: 7,
        alive: true,
        failovers: 0,
        errors: 3,
    };
    let n = encode_report(
        &mut buf,
        &head,
        &links,
        &[1],
        &[(0, f(&[0x00, 0x68, 0x69]))],
    )
    .unwrap();
    let want = fixture("report");
    assert_eq!(&buf[..n], &want[..]);
    let mut items = Vec::new();
    assert_eq!(decode_report(&want, |it| items.push(it)).unwrap(), head);
    assert_eq!(
        items,
        vec![
            ReportItem::Link(0, links[0]),
            ReportItem::Link(1, links[1]),
            ReportItem::EstopSent(1),
            ReportItem::Downlink(0, f(&[0x00, 0x68, 0x69])),
        ]
    );
    every_truncation_is_an_error(&want);
    // Not ours: refused by its first bytes; a small buffer is an overflow, not a panic.
    assert_eq!(
        decode_report(&[0x4E, 0x01, 0x81], |_| {}),
        Err(WireError::Header(0x4E, 0x01))
    );
    let mut tiny = [0u8; 5];
    assert_eq!(
        FramesWriter::new(&mut tiny, 1, 0, LANE).finish(),
        Err(WireError::Overflow)
    );
}

/// A node-side lane that records what it was given and answers from a script.
#[derive(Default)]
struct FakeLane {
    sent: Vec<(usize, Class, Frame)>,
    broadcasts: Vec<Vec<Frame>>,
    estops: Vec<(Vec<Frame>, Frame, Option<Frame>)>,
    downlink: Vec<(usize, Frame)>,
    estop_acks: Vec<usize>,
    quality: f32,
    no_broadcast: bool,
}

impl CrtpLink for FakeLane {
    fn links(&self) -> usize {
        2
    }
    fn send(&mut self, link: usize, class: Class, frame: &Frame) -> Result<(), LinkError> {
        if link >= 2 {
            return Err(LinkError::NoSuchLink(link));
        }
        self.sent.push((link, class, *frame));
        Ok(())
    }
    fn can_broadcast(&self) -> bool {
        !self.no_broadcast
    }
    fn broadcast(&mut self, frames: &[Frame]) -> Result<(), LinkError> {
        self.broadcasts.push(frames.to_vec());
        Ok(())
    }
    fn emergency_stop(
        &mut self,
        unicast: &[Frame],
        broadcast: &Frame,
        motors_off: Option<&Frame>,
    ) -> Result<(), LinkError> {
        self.estops
            .push((unicast.to_vec(), *broadcast, motors_off.copied()));
        self.estop_acks.extend([0, 1]);
        Ok(())
    }
    fn poll(&mut self, _now: Instant) -> Polled {
        Polled {
            worked: true,
            downlink: (!self.downlink.is_empty()).then(|| self.downlink.remove(0)),
            estop_sent: (!self.estop_acks.is_empty()).then(|| self.estop_acks.remove(0)),
            ..Polled::default()
        }
    }
    fn health(&self, link: usize, _now: Instant) -> LinkReport {
        LinkReport {
            up: true,
            lost: false,
            quality: self.quality - 0.1 * link as f32,
            rssi_dbm: Some(-40.0),
            silent: Duration::from_millis(2),
            usb_resyncs: 0,
        }
    }
    fn alive(&self) -> bool {
        true
    }
}

#[test]
fn a_remote_lane_drives_the_nodes_lane_and_loses_its_links_when_the_node_goes_quiet() {
    let (central_end, node_end) = ChannelTransport::pair(64);
    let timeout = Duration::from_millis(250);
    let mut central = RemoteLane::new(central_end, 2, true, timeout, LANE);
    let mut node = NodeServer::new(
        FakeLane {
            quality: 0.9,
            ..FakeLane::default()
        },
        node_end,
        LANE,
    );
    let t = |ms: u64| Instant::ZERO + Duration::from_millis(ms);
    // Before the node's first report the links are not up.
    assert!(!central.health(0, t(0)).up && central.health(0, t(0)).lost);
    // A batch: setpoints are latest-value, a newer one replaces the unsent one.
    central.send(0, Class::Setpoint, &f(&[0x30, 1])).unwrap();
    central.send(0, Class::Setpoint, &f(&[0x30, 2])).unwrap();
    central.send(1, Class::Pose, &f(&[0x60, 9])).unwrap();
    central.broadcast(&[f(&[0x60, 7])]).unwrap();
    assert_eq!(
        central.send(2, Class::Setpoint, &f(&[0x30])),
        Err(LinkError::NoSuchLink(2))
    );
    assert!(
        central.poll(t(1)).worked,
        "the batch goes out as one message"
    );
    node.lane_mut().downlink.push((1, f(&[0x00, b'o', b'k'])));
    node.step(t(1));
    assert_eq!(
        node.lane().sent,
        vec![
            (0, Class::Setpoint, f(&[0x30, 2])),
            (1, Class::Pose, f(&[0x60, 9]))
        ]
    );
    assert_eq!(node.lane().broadcasts, vec![vec![f(&[0x60, 7])]]);
    // Its report brings the downlink and the link state.
    let p = central.poll(t(2));
    assert_eq!(p.downlink, Some((1, f(&[0x00, b'o', b'k']))));
    let h = central.health(1, t(2));
    assert!(h.up && !h.lost);
    assert!((h.quality - 0.8).abs() < 1e-6);
    assert_eq!(h.rssi_dbm, Some(-40.0));
    // A kill: queued traffic dropped, each link's own form, the broadcast form, motors off.
    central.send(0, Class::Setpoint, &f(&[0x30, 3])).unwrap();
    central
        .emergency_stop(
            &[f(&[0x6C, 0x03]), f(&[0x9C, 0x03])],
            &f(&[0x6C, 0x03]),
            Some(&f(&[0x3C, 0, 0])),
        )
        .unwrap();
    node.step(t(3));
    node.step(t(4));
    assert_eq!(
        node.lane().sent.len(),
        2,
        "the setpoint queued before the kill is dropped"
    );
    assert_eq!(
        node.lane().estops,
        vec![(
            vec![f(&[0x6C, 0x03]), f(&[0x9C, 0x03])],
            f(&[0x6C, 0x03]),
            Some(f(&[0x3C, 0, 0]))
        )]
    );
    let mut acked = Vec::new();
    for ms in 5..8 {
        if let Some(k) = central.poll(t(ms)).estop_sent {
            acked.push(k);
        }
    }
    assert_eq!(acked, vec![0, 1], "the node says when each e-stop went out");
    // Heartbeats every 5 ms keep the links up; then the node stops.
    for ms in 8..200 {
        node.step(t(ms));
        central.poll(t(ms));
    }
    assert!(!central.health(0, t(200)).lost);
    let last = central.last_report().unwrap();
    assert!(!central.health(0, last + Duration::from_millis(249)).lost);
    let h = central.health(0, last + timeout);
    assert!(
        h.lost && h.quality == 0.0,
        "silent node: its links are lost"
    );
    let c = central.counters();
    assert_eq!((c.malformed, c.reports_missed, c.send_failures), (0, 0, 0));
    assert!(c.reports >= 35, "{c:?}");
    assert_eq!(node.counters().missed, 0);
}

#[test]
fn a_node_drops_a_malformed_message_whole() {
    let (mut central_end, node_end) = ChannelTransport::pair(8);
    let mut node = NodeServer::new(FakeLane::default(), node_end, LANE);
    let mut buf = [0u8; 64];
    let mut w = FramesWriter::new(&mut buf, 1, 0, LANE);
    w.item(&Item::Unicast {
        link: 0,
        class: Class::Setpoint,
        frame: f(&[0x30, 1]),
    });
    let n = w.finish().unwrap();
    // Cut off inside its only item, and with a count that promises more.
    use radio::link::remote::NodeTransport;
    assert!(central_end.send(&buf[..n - 1]));
    buf[19] = 2;
    assert!(central_end.send(&buf[..n]));
    node.step(Instant::ZERO);
    assert!(node.lane().sent.is_empty());
    assert_eq!(node.counters().malformed, 2);
}

#[test]
fn a_node_measures_the_transport_delay_from_the_senders_stamp() {
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::sync::Arc;
    let wall = Arc::new(AtomicU64::new(1_000_000));
    let (w1, w2) = (Arc::clone(&wall), Arc::clone(&wall));
    let (central_end, node_end) = ChannelTransport::pair(8);
    let mut central = RemoteLane::new(central_end, 2, true, Duration::from_millis(250), LANE)
        .with_stamp(Box::new(move || w1.load(Ordering::Relaxed)));
    let mut node = NodeServer::new(FakeLane::default(), node_end, LANE)
        .with_stamp(Box::new(move || w2.load(Ordering::Relaxed)));
    assert_eq!(node.delay_percentiles(), None);
    for (k, delay_us) in [350u64, 120, 900].into_iter().enumerate() {
        central
            .send(0, Class::Setpoint, &f(&[0x30, k as u8]))
            .unwrap();
        central.poll(Instant::ZERO);
        wall.fetch_add(delay_us, Ordering::Relaxed);
        node.step(Instant::ZERO);
    }
    assert_eq!(node.delay_percentiles(), Some((3, 350, 900, 900)));
}

/// A transport that loses what it sends while `lose` is set (as Zenoh's dropping publisher does:
/// the send still "succeeds").
struct Lossy {
    inner: ChannelTransport,
    lose: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

impl radio::link::remote::NodeTransport for Lossy {
    fn send(&mut self, msg: &[u8]) -> bool {
        if self.lose.load(std::sync::atomic::Ordering::Relaxed) {
            return true;
        }
        self.inner.send(msg)
    }
    fn recv(&mut self, buf: &mut [u8]) -> Option<usize> {
        self.inner.recv(buf)
    }
}

/// A daemon's lane (2 links, 250 ms link-lost timeout) and its node over a transport of
/// `capacity` messages whose daemon → node direction loses everything while the flag is set.
fn lossy_lane(
    capacity: usize,
) -> (
    RemoteLane<Lossy>,
    NodeServer<FakeLane, ChannelTransport>,
    std::sync::Arc<std::sync::atomic::AtomicBool>,
) {
    let (c, n) = ChannelTransport::pair(capacity);
    let lose = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let inner = Lossy {
        inner: c,
        lose: std::sync::Arc::clone(&lose),
    };
    let central = RemoteLane::new(inner, 2, true, Duration::from_millis(250), LANE);
    (central, NodeServer::new(FakeLane::default(), n, LANE), lose)
}

#[test]
fn a_lost_estop_is_sent_again_until_the_node_confirms_it_and_applied_once() {
    use std::sync::atomic::Ordering;
    let (mut central, node, lose) = lossy_lane(64);
    let mut node = node;
    let t = |ms: u64| Instant::ZERO + Duration::from_millis(ms);
    for ms in 0..10 {
        central.poll(t(ms));
        node.step(t(ms));
    }
    // The first e-stop message is lost on the way.
    lose.store(true, Ordering::Relaxed);
    central
        .emergency_stop(&[f(&[0x6C, 3])], &f(&[0x6C, 3]), None)
        .unwrap();
    lose.store(false, Ordering::Relaxed);
    assert!(central.estop_unconfirmed());
    for ms in 10..40 {
        central.poll(t(ms));
        node.step(t(ms));
    }
    assert_eq!(node.lane().estops.len(), 1, "applied exactly once");
    assert!(
        !central.estop_unconfirmed(),
        "confirmed by the node's report"
    );
    assert!(central.counters().estop_resends >= 1);
}

#[test]
fn a_node_that_no_longer_hears_the_daemon_makes_its_links_lost() {
    use std::sync::atomic::Ordering;
    let (mut central, node, lose) = lossy_lane(256);
    let mut node = node;
    let t = |ms: u64| Instant::ZERO + Duration::from_millis(ms);
    for ms in 0..100 {
        central.poll(t(ms));
        node.step(t(ms));
    }
    assert!(!central.health(0, t(100)).lost, "heartbeats keep it up");
    // Daemon → node fails; the node's reports still arrive and say so.
    lose.store(true, Ordering::Relaxed);
    for ms in 100..340 {
        central.poll(t(ms));
        node.step(t(ms));
    }
    assert!(!central.health(0, t(340)).lost);
    for ms in 340..400 {
        central.poll(t(ms));
        node.step(t(ms));
    }
    let h = central.health(0, t(400));
    assert!(
        h.lost && h.quality == 0.0,
        "one-way loss is a link loss: {h:?}"
    );
}

#[test]
fn another_configs_node_or_a_dongle_that_cannot_broadcast_is_refused() {
    let t = |ms: u64| Instant::ZERO + Duration::from_millis(ms);
    // Another fingerprint: the node refuses the frames, the daemon the reports.
    let (c, n) = ChannelTransport::pair(256);
    let mut central = RemoteLane::new(c, 2, true, Duration::from_millis(250), LANE);
    let mut node = NodeServer::new(FakeLane::default(), n, LANE ^ 1);
    central.send(0, Class::Setpoint, &f(&[0x30, 1])).unwrap();
    for ms in 0..20 {
        central.poll(t(ms));
        node.step(t(ms));
    }
    assert!(node.lane().sent.is_empty());
    assert!(node.counters().foreign > 0);
    assert!(central.counters().foreign > 0);
    assert!(central.health(0, t(20)).lost && !central.health(0, t(20)).up);
    // The config says the dongle broadcasts; the node's cannot: its links are lost.
    let (c, n) = ChannelTransport::pair(256);
    let mut central = RemoteLane::new(c, 2, true, Duration::from_millis(250), LANE);
    let mut node = NodeServer::new(
        FakeLane {
            no_broadcast: true,
            ..FakeLane::default()
        },
        n,
        LANE,
    );
    for ms in 0..20 {
        central.poll(t(ms));
        node.step(t(ms));
    }
    assert!(central.health(0, t(20)).lost);
}

#[test]
fn a_node_carries_out_the_will_once_the_daemon_falls_silent_and_never_after_an_estop() {
    use std::sync::atomic::Ordering;
    let t = |ms: u64| Instant::ZERO + Duration::from_millis(ms);
    let land = f(&[0x8C, 0x07, 0x00, 0x22]);
    let relax = f(&[0xFF, 0x05]);
    let run = |estop_first: bool| {
        let (mut central, node, lose) = lossy_lane(256);
        let mut node = node.with_will_after(Duration::from_millis(100));
        // In flight: link 1 has a will, link 0 none (say it already lands onboard).
        central.set_will(1, Some([land, relax]));
        for ms in 0..50 {
            central.poll(t(ms));
            node.step(t(ms));
        }
        assert_eq!(node.deputy().table().len(), 1);
        assert_eq!(node.counters().wills, 1, "sent once: not every poll");
        if estop_first {
            central
                .emergency_stop(&[f(&[0x6C, 3])], &f(&[0x6C, 3]), None)
                .unwrap();
            for ms in 50..60 {
                central.poll(t(ms));
                node.step(t(ms));
            }
            assert!(node.deputy().table().is_empty(), "an e-stop drops the will");
        }
        // The daemon falls silent (its messages no longer arrive).
        lose.store(true, Ordering::Relaxed);
        let sent_before = node.lane().sent.len();
        let mut fired_at = None;
        for ms in 60..400 {
            central.poll(t(ms));
            node.step(t(ms));
            if fired_at.is_none() && node.lane().sent.len() > sent_before {
                fired_at = Some(ms);
            }
        }
        (node, fired_at, sent_before)
    };
    let (node, fired_at, before) = run(false);
    // Last heard at 45 ms (a heartbeat every 5 ms), fired 100 ms later; link 1's land then
    // relax, twice; nothing for link 0; once per silence.
    assert_eq!(fired_at, Some(145));
    let after: Vec<_> = node.lane().sent[before..].to_vec();
    let pair = [(1, Class::Param, land), (1, Class::Param, relax)];
    assert_eq!(after, [pair, pair].concat());
    assert_eq!(node.counters().wills_fired, 1);
    let (node, fired_at, _) = run(true);
    assert_eq!(fired_at, None, "nothing after an e-stop");
    assert_eq!(node.counters().wills_fired, 0);
}

#[test]
fn a_will_the_daemon_stopped_refreshing_is_not_carried_out() {
    use std::sync::atomic::Ordering;
    let t = |ms: u64| Instant::ZERO + Duration::from_millis(ms);
    let (mut central, node, lose) = lossy_lane(256);
    let mut node = node.with_will_after(Duration::from_millis(100));
    let run = |from: u64,
               to: u64,
               central: &mut RemoteLane<Lossy>,
               node: &mut NodeServer<FakeLane, ChannelTransport>| {
        for ms in from..to {
            central.poll(t(ms));
            node.step(t(ms));
        }
    };
    central.set_will(1, Some([f(&[0x8C, 7]), f(&[0xFF, 5])]));
    run(0, 50, &mut central, &mut node);
    // The swarm lands: the empty table goes out once, and is lost; heartbeats go on.
    lose.store(true, Ordering::Relaxed);
    central.set_will(1, None);
    run(50, 52, &mut central, &mut node);
    lose.store(false, Ordering::Relaxed);
    run(52, 1000, &mut central, &mut node);
    // Then the daemon stops (e.g. quits after the landing): the node still holds the old
    // table, 1 s old, and does not carry it out.
    lose.store(true, Ordering::Relaxed);
    let sent = node.lane().sent.len();
    run(1000, 1300, &mut central, &mut node);
    assert_eq!(node.deputy().table().len(), 1, "the lost empty table");
    assert_eq!(node.lane().sent.len(), sent, "nothing sent");
    assert_eq!(
        (node.counters().wills_fired, node.counters().wills_stale),
        (0, 1)
    );
    node.step(t(1400));
    assert_eq!(node.counters().wills_stale, 1, "said once per silence");
}
