//! Radio scheduler: class order (e-stop > setpoints > poses > params > polls), latest-value
//! setpoints, packed pose broadcasts with repeats and PA pairing, bounded queues. The run over
//! the emulated Crazyradio 2.0 with safelink Crazyflies is in `cfsim/tests/it/link_scheduler.rs`.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use flocktime::Instant;
use radio::dongle::*;
use radio::link::budget::PoseMode;
use radio::link::scheduler::{Class, PoseItem, Scheduler, SchedulerConfig, Transfer};
use radio::link::{LinkConfig, LinkError};

fn addr(i: u8) -> [u8; 5] {
    [0xE7, 0xE7, 0xE7, 0xE7, i]
}

fn target(i: u8) -> RadioTarget {
    RadioTarget {
        channel: 80,
        rate: RateCode::R2M,
        address: addr(i),
    }
}

fn no_safelink() -> LinkConfig {
    LinkConfig {
        safelink: false,
        ..LinkConfig::default()
    }
}

fn ack() -> Ack {
    ack_with(&[0xF3])
}

/// An ack carrying `payload`.
fn ack_with(payload: &[u8]) -> Ack {
    Ack::new(
        AckStatus {
            acked: true,
            ..Default::default()
        },
        None,
        payload,
    )
}

fn drain(s: &mut Scheduler, now: Instant) -> Vec<(Class, Vec<u8>)> {
    let mut out = Vec::new();
    while let Some(t) = s.next(now) {
        match t {
            Transfer::Unicast {
                class: Class::Poll, ..
            } => {
                s.complete(now, Ok(Some(&ack())));
                break;
            }
            Transfer::Unicast { class, frame, .. } => {
                out.push((class, frame.bytes().to_vec()));
                s.complete(now, Ok(Some(&ack())));
            }
            Transfer::Broadcast { class, frame, .. } => {
                out.push((class, frame.bytes().to_vec()));
                s.complete(now, Ok(None));
            }
        }
    }
    out
}

#[test]
fn classes_in_priority_order_and_latest_setpoint_wins() {
    let now = Instant::ZERO;
    let mut s = Scheduler::new(SchedulerConfig {
        broadcast_repeats: 2,
        ..SchedulerConfig::default()
    });
    for i in 0..3 {
        s.add_link(target(i), no_safelink(), now).unwrap();
    }
    s.submit_param(0, &[0x2E, 1]).unwrap();
    s.submit_setpoint(1, &[0x7C, 0x07, 1]).unwrap();
    s.submit_setpoint(1, &[0x7C, 0x07, 2]).unwrap(); // replaces the unsent one
    s.submit_setpoint(2, &[0x7C, 0x07, 3]).unwrap();
    s.submit_poses(&[PoseItem {
        id: 5,
        pos_mm: [1000, 2000, 500],
        quat_packed: 0xC000_0000,
    }]);
    let sent = drain(&mut s, now);
    let classes: Vec<Class> = sent.iter().map(|x| x.0).collect();
    assert_eq!(
        classes,
        vec![
            Class::Setpoint,
            Class::Setpoint,
            Class::Pose,
            Class::Pose,
            Class::Param
        ],
        "{sent:02X?}"
    );
    assert_eq!(sent[0].1, vec![0x7C, 0x07, 2]);
    assert_eq!(sent[1].1, vec![0x7C, 0x07, 3]);
    // §8 row 45's payload: one packed pose, id 5 at (1, 2, 0.5) m, identity.
    let row45 = [
        0x6D, 0x09, 0x05, 0xE8, 0x03, 0xD0, 0x07, 0xF4, 0x01, 0x00, 0x00, 0x00, 0xC0,
    ];
    assert_eq!(sent[2].1, row45.to_vec());
    assert_eq!(s.counters().setpoints_replaced, 1);

    // E-stop preempts everything queued and drops it.
    s.submit_setpoint(0, &[0x7C, 0x07, 9]).unwrap();
    s.submit_param(1, &[0x2E, 2]).unwrap();
    s.emergency_stop(&[0x9D, 0x03], Some(&[0x9D, 0x03]))
        .unwrap();
    let sent = drain(&mut s, now);
    let classes: Vec<Class> = sent.iter().map(|x| x.0).collect();
    assert_eq!(
        classes,
        vec![Class::EmergencyStop; 5],
        "2 broadcast repeats + 3 unicasts"
    );
}

#[test]
fn packed_positions_and_pa_pairing() {
    let now = Instant::ZERO;
    let cfg = SchedulerConfig {
        pose_mode: PoseMode::PackedPosition,
        pair_broadcasts: true,
        poll: false,
        ..SchedulerConfig::default()
    };
    let mut s = Scheduler::new(cfg);
    for i in 1..=8 {
        s.add_link(target(i), no_safelink(), now).unwrap();
    }
    let items: Vec<PoseItem> = (1..=8)
        .map(|k| PoseItem {
            id: k as u8,
            pos_mm: [100 * k, -100 * k, 1000],
            quat_packed: 0,
        })
        .collect();
    s.submit_poses(&items);
    let Some(Transfer::Broadcast {
        frame,
        second: Some(second),
        target,
        ..
    }) = s.next(now)
    else {
        panic!("expected a paired broadcast");
    };
    assert_eq!(target.address, [0xFF, 0xE7, 0xE7, 0xE7, 0xE7]);
    let row44 = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../fixtures/crazyradio/pa_pair_broadcast_positions.bin"
    ))
    .unwrap();
    assert_eq!([frame.bytes(), second.bytes()].concat(), row44, "§8 row 44");
    s.complete(now, Ok(None));
    assert!(s.next(now).is_none(), "one repeat, polling off: idle");
    // A newer frame of poses replaces an unsent older one.
    s.submit_poses(&items);
    s.submit_poses(&items[..4]);
    assert_eq!(s.counters().poses_replaced, 1);
    assert!(matches!(
        s.next(now),
        Some(Transfer::Broadcast { second: None, .. })
    ));
}

#[test]
fn r11_never_pairs_two_32_byte_broadcasts() {
    // 2 × 32 bytes would be a 64-byte OUT, which a Crazyradio 2.0 5.4 holds back.
    let now = Instant::ZERO;
    let mut s = Scheduler::new(SchedulerConfig {
        pair_broadcasts: true,
        poll: false,
        ..SchedulerConfig::default()
    });
    s.add_link(target(1), no_safelink(), now).unwrap();
    let f32 = radio::link::Frame::new(&[0x6E; 32]).unwrap();
    let f31 = radio::link::Frame::new(&[0x6E; 31]).unwrap();
    s.submit_broadcasts(&[f32, f32]);
    for _ in 0..2 {
        assert!(matches!(
            s.next(now),
            Some(Transfer::Broadcast { second: None, .. })
        ));
        s.complete(now, Ok(None));
    }
    s.submit_broadcasts(&[f31, f31]);
    assert!(matches!(
        s.next(now),
        Some(Transfer::Broadcast {
            second: Some(_),
            ..
        })
    ));
}

#[test]
fn bounded_queues() {
    let now = Instant::ZERO;
    let mut s = Scheduler::new(SchedulerConfig {
        max_links: 1,
        param_queue_len: 2,
        ..SchedulerConfig::default()
    });
    s.add_link(target(1), no_safelink(), now).unwrap();
    assert!(matches!(
        s.add_link(target(2), no_safelink(), now),
        Err(LinkError::QueueFull { capacity: 1 })
    ));
    s.submit_param(0, &[0x2E]).unwrap();
    s.submit_param(0, &[0x2E]).unwrap();
    assert_eq!(
        s.submit_param(0, &[0x2E]),
        Err(LinkError::QueueFull { capacity: 2 })
    );
    assert_eq!(s.submit_setpoint(3, &[0x7C]), Err(LinkError::NoSuchLink(3)));
    assert_eq!(
        s.submit_setpoint(0, &[0; 33]),
        Err(LinkError::FrameLength(33))
    );
}

#[test]
fn a_lost_setpoint_is_resent_unless_a_newer_one_waits_then_the_retry_carries_that() {
    for safelink in [false, true] {
        let now = Instant::ZERO;
        let mut s = Scheduler::new(SchedulerConfig::default());
        let cfg = LinkConfig {
            safelink,
            ..LinkConfig::default()
        };
        s.add_link(target(1), cfg, now).unwrap();
        if safelink {
            // The handshake: the Crazyflie echoes the enable packet.
            let Some(Transfer::Unicast { frame, .. }) = s.next(now) else {
                panic!()
            };
            let echo = Ack::new(
                AckStatus {
                    acked: true,
                    ..Default::default()
                },
                None,
                frame.bytes(),
            );
            s.complete(now, Ok(Some(&echo)));
        }
        let body = |f: &radio::link::Frame| f.bytes()[1..].to_vec();
        let header = |f: &radio::link::Frame| f.bytes()[0];
        // Lost, nothing newer: the same frame again.
        s.submit_setpoint(0, &[0x3C, 1]).unwrap();
        let Some(Transfer::Unicast { frame: f1, .. }) = s.next(now) else {
            panic!()
        };
        s.complete(now, Ok(Some(&Ack::lost(3))));
        let Some(Transfer::Unicast {
            frame: f1b, class, ..
        }) = s.next(now)
        else {
            panic!()
        };
        assert_eq!((f1b, class), (f1, Class::Setpoint), "same frame again");
        // Lost again, and a newer setpoint waits: the retry carries it, with the lost frame's
        // safelink bits.
        s.complete(now, Ok(Some(&Ack::lost(3))));
        s.submit_setpoint(0, &[0x3C, 2]).unwrap();
        let Some(Transfer::Unicast {
            frame: f2, class, ..
        }) = s.next(now)
        else {
            panic!()
        };
        assert_eq!(class, Class::Setpoint);
        assert_eq!(body(&f2), vec![2], "safelink {safelink}");
        assert_eq!(
            header(&f2),
            header(&f1),
            "same sequence bits (safelink {safelink})"
        );
        s.complete(now, Ok(Some(&ack())));
        // The ack may have been for a repeat the Crazyflie dropped (only the first ack was
        // lost): the newer setpoint goes once more as a new packet (new bits with safelink).
        let Some(Transfer::Unicast {
            frame: f3, class, ..
        }) = s.next(now)
        else {
            panic!()
        };
        assert_eq!((class, body(&f3)), (Class::Setpoint, vec![2]));
        if safelink {
            assert_ne!(header(&f3), header(&f2), "new sequence bits");
        }
        s.complete(now, Ok(Some(&ack())));
        assert!(
            !matches!(
                s.next(now),
                Some(Transfer::Unicast {
                    class: Class::Setpoint,
                    ..
                })
            ),
            "nothing left to send but polls"
        );
        let c = s.counters();
        assert_eq!((c.retries, c.retries_refreshed), (2, 1), "{c:?}");
    }
}

fn data_ack() -> Ack {
    // A log-data packet (port 5 ch 2) in the ack.
    ack_with(&[0x52, 0x42, 1, 0, 0])
}

#[test]
fn a_link_streaming_setpoints_is_polled_only_while_its_downlink_outpaces_them() {
    let t0 = Instant::from_millis(100);
    let mut s = Scheduler::new(SchedulerConfig::default());
    s.add_link(target(1), no_safelink(), t0).unwrap();
    // Idle link: polled (cflib's rule).
    assert!(matches!(
        s.next(t0),
        Some(Transfer::Unicast {
            class: Class::Poll,
            ..
        })
    ));
    s.complete(t0, Ok(Some(&ack())));
    // A setpoint, its ack carrying one downlink packet: the next setpoint's ack brings the
    // next one, so nothing is polled in between.
    s.submit_setpoint(0, &[0x7C, 0x07, 1]).unwrap();
    assert!(matches!(
        s.next(t0),
        Some(Transfer::Unicast {
            class: Class::Setpoint,
            ..
        })
    ));
    s.complete(t0, Ok(Some(&data_ack())));
    let t1 = t0 + flocktime::Duration::from_millis(1);
    assert_eq!(s.next(t1), None, "streaming, downlink keeping up: no poll");
    // A second full ack in a row: the downlink outpaces the setpoints, poll to drain it.
    s.submit_setpoint(0, &[0x7C, 0x07, 2]).unwrap();
    s.next(t1).unwrap();
    s.complete(t1, Ok(Some(&data_ack())));
    assert!(matches!(
        s.next(t1),
        Some(Transfer::Unicast {
            class: Class::Poll,
            ..
        })
    ));
    s.complete(t1, Ok(Some(&ack())));
    assert_eq!(s.next(t1), None, "drained: back to waiting for setpoints");
    // No setpoint for longer than the window: polled as an idle link again.
    let t2 = t1 + flocktime::Duration::from_millis(30);
    assert!(matches!(
        s.next(t2),
        Some(Transfer::Unicast {
            class: Class::Poll,
            ..
        })
    ));
    // The window off: cflib's rule throughout.
    let mut c = Scheduler::new(SchedulerConfig {
        stream_window: flocktime::Duration::ZERO,
        ..SchedulerConfig::default()
    });
    c.add_link(target(1), no_safelink(), t0).unwrap();
    c.submit_setpoint(0, &[0x7C, 0x07, 1]).unwrap();
    c.next(t0).unwrap();
    c.complete(t0, Ok(Some(&data_ack())));
    assert!(matches!(
        c.next(t1),
        Some(Transfer::Unicast {
            class: Class::Poll,
            ..
        })
    ));
}
