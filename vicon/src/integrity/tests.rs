//! Tests of the stream guard: establishment, second senders, frame numbers that do not fit,
//! late datagrams and restarts only after the old stream stopped.

use super::*;

fn addr(port: u16) -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], port))
}

fn ms(t: u64) -> Instant {
    Instant::from_micros(t * 1000)
}

/// Feed the real stream from port 1000 at 200 Hz for frames `0..n`, starting at frame `f0`.
fn feed(g: &mut StreamGuard, f0: u32, t0_ms: u64, n: u32) -> Vec<Judgement> {
    (0..n)
        .map(|k| g.judge(ms(t0_ms + 5 * u64::from(k)), addr(1000), f0 + k))
        .collect()
}

#[test]
fn a_stream_is_believed_after_probation() {
    let mut g = StreamGuard::new(GuardConfig::default());
    let j = feed(&mut g, 100, 0, 7);
    assert_eq!(j[..4], [Judgement::Drop; 4]);
    assert_eq!(j[4], Judgement::NewFrame { restart: false });
    assert_eq!(j[5], Judgement::NewFrame { restart: false });
    assert_eq!(g.established(), Some(addr(1000)));
    assert_eq!(g.integrity().probation, 4);
    assert_eq!(g.integrity().conflicts(), 0);
}

#[test]
fn a_second_sender_is_a_conflict_and_never_used() {
    let mut g = StreamGuard::new(GuardConfig::default());
    feed(&mut g, 100, 0, 10);
    // The attacker copies the frame numbers exactly, from another port of the same host.
    for k in 0..100u32 {
        let t = 50 + 5 * u64::from(k);
        assert_eq!(g.judge(ms(t), addr(2000), 110 + k), Judgement::Drop);
        assert_eq!(
            g.judge(ms(t), addr(1000), 110 + k),
            Judgement::NewFrame { restart: false }
        );
    }
    let i = g.integrity();
    assert_eq!(i.second_sender, 100);
    let last = i.last.unwrap();
    assert_eq!(last.kind, ConflictKind::SecondSender);
    assert_eq!((last.from, last.stream), (addr(2000), Some(addr(1000))));
}

#[test]
fn frame_numbers_that_do_not_fit_are_conflicts() {
    let mut g = StreamGuard::new(GuardConfig::default());
    feed(&mut g, 100, 0, 10);
    // Ten empty frames numbered real + 900 from the stream's own address.
    for k in 0..10u32 {
        assert_eq!(
            g.judge(ms(50 + u64::from(k)), addr(1000), 1009 + k),
            Judgement::Drop
        );
    }
    // The real stream goes on undisturbed.
    assert_eq!(
        g.judge(ms(50), addr(1000), 110),
        Judgement::NewFrame { restart: false }
    );
    assert_eq!(g.integrity().frame_jumps, 10);
    // Random numbers: none fits.
    let mut x = 0x9e37_79b9_u32;
    for _ in 0..1000 {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        assert_eq!(g.judge(ms(52), addr(1000), x), Judgement::Drop);
    }
    assert_eq!(
        g.judge(ms(55), addr(1000), 111),
        Judgement::NewFrame { restart: false }
    );
}

#[test]
fn late_and_repeated_numbers() {
    let mut g = StreamGuard::new(GuardConfig::default());
    feed(&mut g, 100, 0, 10);
    assert_eq!(g.judge(ms(46), addr(1000), 109), Judgement::SameFrame);
    assert_eq!(g.judge(ms(46), addr(1000), 105), Judgement::Drop);
    assert_eq!(g.integrity().out_of_order, 1);
    assert_eq!(g.integrity().conflicts(), 0);
}

#[test]
fn a_gap_after_a_host_stall_fits() {
    let mut g = StreamGuard::new(GuardConfig::default());
    feed(&mut g, 100, 0, 10);
    // 60 ms later, 12 frames on: fits (elapsed time allows 3 + 1.5 × 12).
    assert_eq!(
        g.judge(ms(105), addr(1000), 121),
        Judgement::NewFrame { restart: false }
    );
    assert_eq!(g.integrity().frame_jumps, 0);
}

#[test]
fn a_restart_is_accepted_only_when_the_old_stream_stops() {
    let mut g = StreamGuard::new(GuardConfig::default());
    feed(&mut g, 100, 0, 10);
    // A new numbering while the old stream runs: conflicts.
    for k in 0..10u32 {
        let t = 50 + 5 * u64::from(k);
        assert_eq!(g.judge(ms(t), addr(1000), 70_000 + k), Judgement::Drop);
        assert!(matches!(
            g.judge(ms(t), addr(1000), 110 + k),
            Judgement::NewFrame { .. }
        ));
    }
    assert_eq!(g.integrity().frame_jumps, 10);
    // The old stream stops at t = 95 ms; the new one (another port: Tracker restarted) takes
    // over after 100 ms of silence, after its own probation.
    let j: Vec<_> = (0..6u32)
        .map(|k| g.judge(ms(200 + 5 * u64::from(k)), addr(3000), 5 + k))
        .collect();
    assert_eq!(j[..4], [Judgement::Drop; 4]);
    assert_eq!(j[4], Judgement::NewFrame { restart: true });
    assert_eq!(g.established(), Some(addr(3000)));
    assert_eq!(g.integrity().restarts, 1);
}

#[test]
fn two_streams_from_the_start_are_never_believed() {
    let mut g = StreamGuard::new(GuardConfig::default());
    for k in 0..100u32 {
        let t = 5 * u64::from(k);
        assert_eq!(g.judge(ms(t), addr(1000), 100 + k), Judgement::Drop);
        assert_eq!(g.judge(ms(t), addr(2000), 900 + k), Judgement::Drop);
    }
    assert_eq!(g.established(), None);
    assert!(g.integrity().second_sender >= 199);
    // The conflict says no stream is believed (for the log line that explains "not seen").
    assert_eq!(g.integrity().last.map(|c| c.stream), Some(None));
}
