//! Unit tests of the pose-quality stage.

use super::*;
use crate::body::Body;

fn frame(frame_no: u32, rx_us: u64, bodies: &[(&str, [f64; 3], bool)]) -> MocapFrame {
    let mut f = MocapFrame {
        frame_no,
        rx_time: Instant::from_micros(rx_us),
        ..Default::default()
    };
    for (name, p, occ) in bodies {
        f.bodies
            .push(Body {
                name: BodyName::from_str(name).unwrap(),
                pos_m: *p,
                quat: Quat::IDENTITY,
                occluded: *occ,
            })
            .unwrap();
    }
    f
}

/// A pose that changes every frame (so the frozen detector stays quiet).
fn p(k: u32) -> [f64; 3] {
    [k as f64 * 1e-4, 0.0, 1.0]
}

fn step(q: &mut PoseQuality, f: &MocapFrame) -> FrameVerdict {
    q.step(f.rx_time, f)
}

#[test]
fn absent_body_is_held_then_stale_after_three_frames() {
    let mut q = PoseQuality::new(QualityConfig::default());
    for k in 1..=5 {
        step(
            &mut q,
            &frame(
                k,
                k as u64 * 5000,
                &[("a", p(k), false), ("b", p(k), false)],
            ),
        );
    }
    assert_eq!(q.estimate("a").unwrap().status, BodyStatus::Fresh);
    let expect = [
        (6, BodyStatus::Held),
        (7, BodyStatus::Held),
        (8, BodyStatus::Stale),
        (9, BodyStatus::Stale),
    ];
    for (k, st) in expect {
        // "b" keeps coming, "a" has stopped appearing.
        step(&mut q, &frame(k, k as u64 * 5000, &[("b", p(k), false)]));
        let a = q.estimate("a").unwrap();
        assert_eq!(a.status, st, "frame {k}");
        assert_eq!(a.status.is_valid(), st == BodyStatus::Held);
        assert_eq!(a.age_frames, u64::from(k - 5));
    }
    // It comes back where it could be: fresh again, velocity restarted.
    step(
        &mut q,
        &frame(10, 50_000, &[("a", p(10), false), ("b", p(10), false)]),
    );
    let a = q.estimate("a").unwrap();
    assert_eq!((a.status, a.vel_mps), (BodyStatus::Fresh, [0.0; 3]));
    // Re-acquisition passes the same speed gate (on host time since its last sample): 1 m away
    // 30 ms after being stale is rejected, however it came back.
    for k in 11..=14 {
        step(&mut q, &frame(k, k as u64 * 5000, &[("b", p(k), false)]));
    }
    step(
        &mut q,
        &frame(
            15,
            75_000,
            &[("a", [1.0, 1.0, 1.0], false), ("b", p(15), false)],
        ),
    );
    let a = q.estimate("a").unwrap();
    assert!(a.rejected && !a.status.is_valid(), "{a:?}");
}

#[test]
fn gaps_in_frame_numbers_count_toward_staleness() {
    let mut q = PoseQuality::new(QualityConfig::default());
    step(&mut q, &frame(10, 0, &[("a", p(10), false)]));
    // Frames 11..=12 lost on the wire; 13 arrives without "a": 3 frame numbers since it was seen.
    step(&mut q, &frame(13, 15_000, &[("b", p(13), false)]));
    assert_eq!(q.estimate("a").unwrap().status, BodyStatus::Stale);
    assert_eq!(q.stats().gaps, 2);
}

#[test]
fn stream_stop_makes_bodies_stale_by_time() {
    let mut q = PoseQuality::new(QualityConfig::default());
    step(&mut q, &frame(1, 1_000_000, &[("a", p(1), false)]));
    assert!(q.tick(Instant::from_micros(1_014_999))[0].status.is_valid());
    assert_eq!(
        q.tick(Instant::from_micros(1_015_000))[0].status,
        BodyStatus::Stale
    );
}

#[test]
fn occluded_body_is_never_valid() {
    let mut q = PoseQuality::new(QualityConfig::default());
    step(&mut q, &frame(1, 0, &[("a", p(1), false)]));
    step(&mut q, &frame(2, 5000, &[("a", [0.0; 3], true)]));
    let a = q.estimate("a").unwrap();
    assert_eq!(a.status, BodyStatus::Occluded);
    assert!(!a.status.is_valid());
    // Still invalid while absent afterwards, until a real sample arrives.
    step(&mut q, &frame(3, 10_000, &[]));
    assert!(!q.estimate("a").unwrap().status.is_valid());
    step(&mut q, &frame(4, 15_000, &[("a", p(4), false)]));
    assert!(q.estimate("a").unwrap().status.is_valid());
    // An occluded body seen for the first time is not valid either.
    step(&mut q, &frame(5, 20_000, &[("new", [0.0; 3], true)]));
    assert!(!q.estimate("new").unwrap().status.is_valid());
    assert_eq!(q.stats().occluded, 2);
}

#[test]
fn duplicates_out_of_order_and_u32_wrap() {
    let mut q = PoseQuality::new(QualityConfig::default());
    let b = |k: u32| frame(k, 0, &[("a", p(k % 1000), false)]);
    assert_eq!(step(&mut q, &b(u32::MAX - 1)), FrameVerdict::Accepted);
    assert_eq!(step(&mut q, &b(u32::MAX)), FrameVerdict::Accepted);
    assert_eq!(step(&mut q, &b(u32::MAX)), FrameVerdict::Duplicate);
    assert_eq!(step(&mut q, &b(1)), FrameVerdict::Accepted); // 0 skipped across the wrap
    assert_eq!(step(&mut q, &b(u32::MAX)), FrameVerdict::OutOfOrder);
    assert_eq!(step(&mut q, &b(2)), FrameVerdict::Accepted);
    let s = q.stats();
    assert_eq!(
        (s.frames, s.gaps, s.duplicates, s.out_of_order, s.restarts),
        (4, 1, 1, 1, 0)
    );
    // A jump far back is a tracker restart, not out-of-order.
    assert_eq!(step(&mut q, &b(2_000_000)), FrameVerdict::Restart);
    assert_eq!(step(&mut q, &b(5)), FrameVerdict::Restart);
    assert_eq!(q.stats().restarts, 2);
}

#[test]
fn outliers_are_rejected_and_counted() {
    let cfg = QualityConfig {
        volume: Some(Volume {
            min_m: [-2.0, -2.0, 0.0],
            max_m: [2.0, 2.0, 2.5],
        }),
        ..Default::default()
    };
    let mut q = PoseQuality::new(cfg);
    step(&mut q, &frame(1, 0, &[("a", [0.0, 0.0, 1.0], false)]));
    // 0.1 m in 5 ms = 20 m/s > 3 m/s.
    step(&mut q, &frame(2, 5000, &[("a", [0.1, 0.0, 1.0], false)]));
    let a = q.estimate("a").unwrap();
    assert!(a.rejected && a.status == BodyStatus::Held && a.pos_m == [0.0, 0.0, 1.0]);
    // 0.01 m over 2 frames (10 ms) = 1 m/s: fine, relative to the last accepted sample.
    step(&mut q, &frame(3, 10_000, &[("a", [0.01, 0.0, 1.0], false)]));
    assert_eq!(q.estimate("a").unwrap().status, BodyStatus::Fresh);
    // Outside the volume.
    step(&mut q, &frame(4, 15_000, &[("a", [0.01, 0.0, 3.0], false)]));
    assert!(q.estimate("a").unwrap().rejected);
    let s = q.stats();
    assert_eq!((s.outlier_speed, s.outlier_volume), (1, 1));
}

#[test]
fn frozen_tracker_is_flagged() {
    let mut q = PoseQuality::new(QualityConfig::default());
    for k in 1..=3 {
        step(
            &mut q,
            &frame(k, k as u64 * 5000, &[("a", [0.5, 0.5, 1.0], false)]),
        );
    }
    let a = q.estimate("a").unwrap();
    assert_eq!(a.status, BodyStatus::Frozen);
    assert!(!a.status.is_valid());
    assert_eq!(q.stats().frozen, 1);
}

#[test]
fn velocity_uses_frame_numbers_not_arrival_times() {
    let mut q = PoseQuality::new(QualityConfig::default());
    // 1 m/s along x at 200 Hz; every third frame lost; arrival times jittered wildly.
    let mut rx = 0u64;
    for k in 0..300u32 {
        if k % 3 == 1 {
            continue;
        }
        rx += [1000, 9000, 4000][k as usize % 3];
        let x = f64::from(k) * 0.005;
        let f = frame(k, rx, &[("a", [x, 0.0, 1.0], false)]);
        q.step(f.rx_time, &f);
    }
    let v = q.estimate("a").unwrap().vel_mps;
    assert!((v[0] - 1.0).abs() < 1e-9 && v[1].abs() < 1e-12, "{v:?}");
}

#[test]
fn velocity_uses_the_stream_period_when_given() {
    let mut q = PoseQuality::new(QualityConfig::default());
    for k in 0..200u32 {
        let mut f = frame(
            k,
            u64::from(k) * 10_000,
            &[("a", [f64::from(k) * 0.01, 0.0, 1.0], false)],
        );
        f.frame_period = Some(Duration::from_millis(10)); // 100 Hz stream, 1 m/s
        q.step(f.rx_time, &f);
    }
    assert!((q.estimate("a").unwrap().vel_mps[0] - 1.0).abs() < 1e-9);
}
