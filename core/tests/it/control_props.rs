//! Property tests of the tick: finite inputs give finite, saturated commands; zero error gives
//! only the hold terms; permuting the UAVs (and the graph) permutes the outputs; an invalid
//! measurement is never used and never poisons the neighbours.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use flockd_core::control::{
    Command, GraphSpec, Leader, LinkHealth, ParamError, Tick, TickConfig, TickInputs, TickState,
    UavMeasurement, UavStatus, UavThrust,
};
use flockd_core::mission::{Event, MissionState, OperatorCommand, Task};
use flocktime::{Duration, Instant};
use nalgebra::{DMatrix, Vector2, Vector3};
use proptest::prelude::*;

const LINK_OK: LinkHealth = LinkHealth {
    link_ok: true,
    battery_low: false,
};

fn meas(x: f64, y: f64, z: f64, vx: f64, vy: f64, vz: f64, yaw: f64) -> UavMeasurement {
    UavMeasurement {
        pos_m: Vector3::new(x, y, z),
        vel_mps: Vector3::new(vx, vy, vz),
        yaw_rad: yaw,
        valid: true,
    }
}

/// Drives `tick` into Consensus with the UAVs resting at `rest`; returns the time reached.
fn into_consensus(tick: &mut Tick, st: &mut TickState, rest: &[UavMeasurement]) -> Instant {
    let links = vec![LINK_OK; rest.len()];
    let mut now = Instant::ZERO;
    let mut step = |now: Instant, ev: &[Event], st: &mut TickState| {
        tick.step(
            now,
            &TickInputs {
                mocap: rest,
                links: &links,
                events: ev,
                leader: Leader::default(),
            },
            st,
        )
        .record
        .state
    };
    step(now, &[Event::Operator(OperatorCommand::TakeOff)], st);
    now = now + Duration::from_millis(5);
    assert_eq!(
        step(now, &[Event::PreflightPassed], st),
        MissionState::TakingOff
    );
    now = now + Duration::from_secs(4);
    assert_eq!(step(now, &[], st), MissionState::Hover);
    now = now + Duration::from_millis(5);
    let s = step(
        now,
        &[Event::Operator(OperatorCommand::SwitchTask(
            Task::Consensus,
        ))],
        st,
    );
    assert_eq!(s, MissionState::Consensus);
    now
}

fn ring_graph(n: usize, offsets: Vec<Vector2<f64>>, pin: &[f64]) -> GraphSpec {
    let mut a = DMatrix::zeros(n, n);
    for i in 0..n {
        a[(i, (i + 1) % n)] = 1.0 + i as f64 * 0.5;
        a[((i + 1) % n, i)] = 2.0;
    }
    GraphSpec::from_adjacency(&a, pin.to_vec(), offsets, Vector2::new(0.1, -0.2)).unwrap()
}

fn check_saturated(c: &Command, cfg: &TickConfig) {
    assert!(c.roll_deg.is_finite() && c.pitch_deg.is_finite() && c.yaw_rate_dps.is_finite());
    assert!(c.roll_deg.abs() <= cfg.controller.tilt_limit_deg);
    assert!(c.pitch_deg.abs() <= cfg.controller.tilt_limit_deg);
    assert!(c.yaw_rate_dps.abs() <= cfg.hold.max_yaw_rate_dps);
    let t = f64::from(c.thrust_pwm);
    assert!(c.thrust_pwm == 0 || (cfg.hold.min_pwm..=cfg.hold.max_pwm).contains(&t));
}

fn finite_meas() -> impl Strategy<Value = UavMeasurement> {
    let p = -1e6..1e6f64;
    let v = -1e3..1e3f64;
    (
        p.clone(),
        p.clone(),
        p,
        v.clone(),
        v.clone(),
        v,
        -100.0..100.0f64,
    )
        .prop_map(|(x, y, z, vx, vy, vz, yaw)| meas(x, y, z, vx, vy, vz, yaw))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn finite_inputs_give_finite_saturated_outputs(
        ms in prop::collection::vec(finite_meas(), 4),
        trust in any::<bool>(),
        ticks in 1usize..20,
    ) {
        let offsets = vec![Vector2::new(0.5, 0.0), Vector2::new(0.0, 0.5), Vector2::new(-0.5, 0.0), Vector2::new(0.0, -0.5)];
        let g = ring_graph(4, offsets, &[1.0, 0.0, 0.0, 2.0]);
        let mut cfg = TickConfig::default();
        cfg.trust.enabled = trust;
        let mut tick = Tick::new(&g, cfg.clone()).unwrap();
        let mut st = tick.new_state(Instant::ZERO);
        let rest: Vec<_> = (0..4).map(|i| meas(i as f64, 0.0, 0.7, 0.0, 0.0, 0.0, 0.0)).collect();
        let mut now = into_consensus(&mut tick, &mut st, &rest);
        for _ in 0..ticks {
            now = now + Duration::from_millis(5);
            let out = tick.step(now, &TickInputs { mocap: &ms, links: &[LINK_OK; 4], events: &[], leader: Leader::default() }, &mut st);
            for c in out.commands {
                check_saturated(c, &cfg);
            }
            for u in &out.record.uavs {
                prop_assert!(u.e_m.iter().chain(u.r_mps.iter()).chain(u.u_mps2.iter()).all(|v| v.is_finite()));
            }
            prop_assert!(out.record.edge_d.iter().all(|d| d.is_finite() && *d > 0.0 && *d <= 1.0));
        }
    }

    #[test]
    fn zero_error_gives_only_hold_terms(
        leader in (-5.0..5.0f64, -5.0..5.0f64),
        zs in prop::collection::vec(0.2..1.5f64, 4),
        yaws in prop::collection::vec(-3.0..3.0f64, 4),
        trust in any::<bool>(),
    ) {
        let offsets = vec![Vector2::new(0.5, 0.0), Vector2::new(0.0, 0.5), Vector2::new(-0.5, 0.0), Vector2::new(0.0, -0.5)];
        let g = ring_graph(4, offsets.clone(), &[1.0, 0.0, 0.0, 2.0]);
        let mut cfg = TickConfig::default();
        cfg.trust.enabled = trust;
        let mut tick = Tick::new(&g, cfg).unwrap();
        let mut st = tick.new_state(Instant::ZERO);
        let lead = Leader::fixed(Vector2::new(leader.0, leader.1));
        let on_slot: Vec<_> = (0..4)
            .map(|i| {
                let p = lead.pos_m + offsets[i];
                meas(p.x, p.y, zs[i], 0.0, 0.0, 0.0, yaws[i])
            })
            .collect();
        let now = into_consensus(&mut tick, &mut st, &on_slot);
        let out = tick.step(now + Duration::from_millis(5), &TickInputs { mocap: &on_slot, links: &[LINK_OK; 4], events: &[], leader: lead }, &mut st);
        for c in out.commands {
            prop_assert!(c.roll_deg.abs() < 1e-9 && c.pitch_deg.abs() < 1e-9, "{:?}", c);
            prop_assert!(c.thrust_pwm > 0);
        }
    }

    #[test]
    fn permuting_uavs_permutes_outputs(
        ms in prop::collection::vec((-3.0..3.0f64, -3.0..3.0f64, 0.3..1.2f64, -1.0..1.0f64, -1.0..1.0f64, -0.5..0.5f64), 5),
        perm in Just((0..5usize).collect::<Vec<_>>()).prop_shuffle(),
        trust in any::<bool>(),
    ) {
        // UAV i of the original is UAV perm[i] of the permuted problem.
        let n = 5;
        let offsets: Vec<_> = (0..n).map(|i| Vector2::new(i as f64 * 0.3, -(i as f64) * 0.2)).collect();
        let pin = [1.0, 0.0, 2.0, 0.0, 0.5];
        let g = ring_graph(n, offsets.clone(), &pin);
        let a = DMatrix::from_fn(n, n, |i, j| g.edges().iter().find(|e| e.i == i && e.j == j).map_or(0.0, |e| e.weight));
        let mut ap = DMatrix::zeros(n, n);
        let mut offp = vec![Vector2::zeros(); n];
        let mut pinp = vec![0.0; n];
        for i in 0..n {
            for j in 0..n {
                ap[(perm[i], perm[j])] = a[(i, j)];
            }
            offp[perm[i]] = offsets[i];
            pinp[perm[i]] = pin[i];
        }
        let gp = GraphSpec::from_adjacency(&ap, pinp, offp, g.leader_m()).unwrap();
        let mut cfg = TickConfig::default();
        cfg.trust.enabled = trust;
        let mut t1 = Tick::new(&g, cfg.clone()).unwrap();
        let mut t2 = Tick::new(&gp, cfg).unwrap();
        let mut s1 = t1.new_state(Instant::ZERO);
        let mut s2 = t2.new_state(Instant::ZERO);
        let m1: Vec<_> = ms.iter().map(|&(x, y, z, vx, vy, yaw)| meas(x, y, z, vx, vy, 0.0, yaw)).collect();
        let mut m2 = vec![UavMeasurement::default(); n];
        for i in 0..n {
            m2[perm[i]] = m1[i];
        }
        let mut now = into_consensus(&mut t1, &mut s1, &m1);
        into_consensus(&mut t2, &mut s2, &m2);
        for _ in 0..10 {
            now = now + Duration::from_millis(5);
            let links = [LINK_OK; 5];
            let c1 = t1.step(now, &TickInputs { mocap: &m1, links: &links, events: &[], leader: Leader::default() }, &mut s1).commands.to_vec();
            let c2 = t2.step(now, &TickInputs { mocap: &m2, links: &links, events: &[], leader: Leader::default() }, &mut s2).commands.to_vec();
            for i in 0..n {
                let (a, b) = (c1[i], c2[perm[i]]);
                prop_assert!((a.roll_deg - b.roll_deg).abs() < 1e-9 && (a.pitch_deg - b.pitch_deg).abs() < 1e-9, "{:?} vs {:?}", a, b);
                prop_assert!((a.yaw_rate_dps - b.yaw_rate_dps).abs() < 1e-9);
                prop_assert!((i32::from(a.thrust_pwm) - i32::from(b.thrust_pwm)).abs() <= 1);
            }
        }
    }
}

#[test]
fn invalid_measurement_is_held_then_dropped_and_never_poisons_neighbours() {
    let offsets = vec![
        Vector2::new(0.5, 0.0),
        Vector2::new(0.0, 0.5),
        Vector2::new(-0.5, 0.0),
        Vector2::new(0.0, -0.5),
    ];
    let g = ring_graph(4, offsets, &[1.0, 0.0, 0.0, 2.0]);
    let cfg = TickConfig::default();
    let mut tick = Tick::new(&g, cfg.clone()).unwrap();
    let mut st = tick.new_state(Instant::ZERO);
    let mut ms: Vec<_> = (0..4)
        .map(|i| meas(i as f64 * 0.3, 0.1, 0.7, 0.1, 0.0, 0.0, 0.0))
        .collect();
    let mut now = into_consensus(&mut tick, &mut st, &ms);
    now = now + Duration::from_millis(5);
    let before = tick
        .step(
            now,
            &TickInputs {
                mocap: &ms,
                links: &[LINK_OK; 4],
                events: &[],
                leader: Leader::default(),
            },
            &mut st,
        )
        .commands[1];
    // UAV 1 occluded, with garbage in the invalid sample.
    ms[1] = UavMeasurement {
        pos_m: Vector3::new(f64::NAN, 1e300, f64::INFINITY),
        valid: false,
        ..ms[1]
    };
    now = now + Duration::from_millis(5);
    let out = tick.step(
        now,
        &TickInputs {
            mocap: &ms,
            links: &[LINK_OK; 4],
            events: &[],
            leader: Leader::default(),
        },
        &mut st,
    );
    assert_eq!(out.record.uavs[1].status, UavStatus::Holding);
    // Holding keeps the last thrust but levels out (a held tilt would keep accelerating it).
    assert_eq!(
        out.commands[1].thrust_pwm, before.thrust_pwm,
        "holds its thrust"
    );
    assert_eq!(
        (
            out.commands[1].roll_deg,
            out.commands[1].pitch_deg,
            out.commands[1].yaw_rate_dps
        ),
        (0.0, 0.0, 0.0),
        "levels out while holding"
    );
    assert_eq!(out.record.state, MissionState::Consensus);
    // A valid-flagged but non-finite sample is also rejected.
    ms[1].valid = true;
    for _ in 0..25 {
        now = now + Duration::from_millis(5);
        let out = tick.step(
            now,
            &TickInputs {
                mocap: &ms,
                links: &[LINK_OK; 4],
                events: &[],
                leader: Leader::default(),
            },
            &mut st,
        );
        for c in out.commands {
            check_saturated(c, &cfg);
        }
        for u in &out.record.uavs {
            assert!(u.e_m.iter().chain(u.u_mps2.iter()).all(|v| v.is_finite()));
        }
    }
    // Past the 100 ms hold: Lost, open-loop level descent, and the mission lands.
    let out = tick.step(
        now + Duration::from_millis(5),
        &TickInputs {
            mocap: &ms,
            links: &[LINK_OK; 4],
            events: &[],
            leader: Leader::default(),
        },
        &mut st,
    );
    assert_eq!(out.record.uavs[1].status, UavStatus::Lost);
    assert_eq!(out.record.state, MissionState::Landing);
    let c = out.commands[1];
    assert_eq!((c.roll_deg, c.pitch_deg), (0.0, 0.0));
    assert_eq!(f64::from(c.thrust_pwm), cfg.hold.descent_pwm);
}

#[test]
fn link_loss_and_battery_land_the_swarm() {
    let offsets = vec![Vector2::zeros(); 4];
    let g = ring_graph(4, offsets, &[1.0, 1.0, 1.0, 1.0]);
    for bad in [
        LinkHealth {
            link_ok: false,
            battery_low: false,
        },
        LinkHealth {
            link_ok: true,
            battery_low: true,
        },
    ] {
        let mut tick = Tick::new(&g, TickConfig::default()).unwrap();
        let mut st = tick.new_state(Instant::ZERO);
        let ms: Vec<_> = (0..4)
            .map(|_| meas(0.0, 0.0, 0.7, 0.0, 0.0, 0.0, 0.0))
            .collect();
        let now = into_consensus(&mut tick, &mut st, &ms);
        let links = [LINK_OK, LINK_OK, bad, LINK_OK];
        let out = tick.step(
            now + Duration::from_millis(5),
            &TickInputs {
                mocap: &ms,
                links: &links,
                events: &[],
                leader: Leader::default(),
            },
            &mut st,
        );
        assert_eq!(out.record.state, MissionState::Landing, "{bad:?}");
    }
}

#[test]
fn r10_per_uav_thrust_needs_one_entry_per_uav_inside_the_clip() {
    let g = ring_graph(4, vec![Vector2::zeros(); 4], &[1.0, 0.0, 0.0, 0.0]);
    let cfg = |hover: &[f64]| TickConfig {
        uav_thrust: hover.iter().map(|&h| UavThrust::from_hover(h)).collect(),
        ..TickConfig::default()
    };
    assert!(Tick::new(&g, cfg(&[40000.0, 52000.0, 36000.0, 45000.0])).is_ok());
    assert_eq!(
        Tick::new(&g, cfg(&[40000.0, 52000.0])).unwrap_err(),
        ParamError::DimensionMismatch {
            field: "uav_thrust",
            expected: 4,
            got: 2
        }
    );
    // Above the 60000 clip (UAV 2), and not finite (UAV 1).
    assert!(matches!(
        Tick::new(&g, cfg(&[40000.0, 40000.0, 61000.0, 40000.0])),
        Err(ParamError::UavOutOfRange {
            index: 2,
            field: "hover_pwm",
            ..
        })
    ));
    assert!(matches!(
        Tick::new(&g, cfg(&[40000.0, f64::NAN, 40000.0, 40000.0])),
        Err(ParamError::UavOutOfRange { index: 1, .. })
    ));
    let mut c = cfg(&[40000.0; 4]);
    c.uav_thrust[3].descent_pwm = 61000.0;
    assert!(matches!(
        Tick::new(&g, c),
        Err(ParamError::UavOutOfRange {
            index: 3,
            field: "descent_pwm",
            ..
        })
    ));
}

/// Uniform numbers in [−0.5, 0.5) from `seed` (a small LCG: deterministic, no dependency).
fn lcg(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}

/// A ring lattice of `n` UAVs, each with its ±1, ±2, ±3 neighbours, edge i → j weighted
/// `weight(j)`.
fn ring6(n: usize, weight: impl Fn(usize) -> f64) -> Vec<flockd_core::control::Edge> {
    let mut edges = Vec::new();
    for i in 0..n {
        for k in 1..=3 {
            for j in [(i + k) % n, (i + n - k) % n] {
                edges.push(flockd_core::control::Edge {
                    i,
                    j,
                    weight: weight(j),
                });
            }
        }
    }
    edges
}

/// The Consensus tick works through the UAVs in blocks (trust, neighbour sums, flight passes per
/// block). With 300 UAVs on a 6-neighbour ring (three blocks), two Holding UAVs at a block edge
/// and one theta override, every edge's τ and d and every Fresh UAV's e_i are exactly the
/// per-edge law applied to the whole swarm at once.
#[test]
fn blockwise_consensus_tick_equals_the_per_edge_law_across_block_edges() {
    use flockd_core::control::law::{trust_tau, ErrorAcc};
    use flockd_core::control::TrustStep;
    let n = 300;
    // Seeded positions and offsets.
    let mut rnd = lcg(0x2545_f491_4f6c_dd1d);
    let edges = ring6(n, |j| 1.0 + 0.25 * (j % 3) as f64);
    let offsets: Vec<_> = (0..n)
        .map(|i| Vector2::new((i % 20) as f64 * 0.5, (i / 20) as f64 * 0.5))
        .collect();
    let pinning = (0..n).map(|i| if i % 7 == 0 { 1.5 } else { 0.0 }).collect();
    let g = GraphSpec::from_edges(n, edges, pinning, offsets.clone(), Vector2::zeros()).unwrap();
    let mut cfg = TickConfig::default();
    cfg.trust.enabled = true;
    cfg.trust.theta_overrides = vec![(128, 127, 0.05)];
    let mut tick = Tick::new(&g, cfg).unwrap();
    let mut st = tick.new_state(Instant::ZERO);
    let mut ms: Vec<_> = offsets
        .iter()
        .map(|o| {
            meas(
                o.x + 0.2 * rnd(),
                o.y + 0.2 * rnd(),
                0.7,
                rnd(),
                rnd(),
                0.0,
                0.1 * rnd(),
            )
        })
        .collect();
    let mut now = into_consensus(&mut tick, &mut st, &ms);
    // One more tick, UAVs 127 and 128 (the last of block 0, the first of block 1) invalid:
    // Holding, so their last aliases are still used.
    let held: Vec<_> = ms.clone();
    for m in ms.iter_mut() {
        m.pos_m.x += 0.05 * rnd();
        m.pos_m.y += 0.05 * rnd();
    }
    ms[127].valid = false;
    ms[128].pos_m.x = f64::NAN;
    let d_before = tick.last_output().record.edge_d.clone();
    now = now + Duration::from_millis(5);
    let links = vec![LINK_OK; n];
    let out = tick.step(
        now,
        &TickInputs {
            mocap: &ms,
            links: &links,
            events: &[],
            leader: Leader::default(),
        },
        &mut st,
    );
    let rec = out.record.clone();
    assert_eq!(rec.state, MissionState::Consensus);
    assert_eq!(rec.uavs[127].status, UavStatus::Holding);
    assert_eq!(rec.uavs[128].status, UavStatus::Holding);
    let used = |i: usize| if i == 127 || i == 128 { held[i] } else { ms[i] };
    let xa = |i: usize| used(i).pos_m.xy() - offsets[i];
    let v = |i: usize| used(i).vel_mps.xy();
    let tp = &tick.config().trust;
    let step = TrustStep::new(tp.eta_per_s, 0.005, tp.discretisation);
    let csr = tick.csr();
    let mut checked = 0;
    for i in 0..n {
        let row = csr.row(i);
        let mut sum = xa(i);
        for k in row.clone() {
            sum += xa(csr.col[k]);
        }
        let mean = sum / (row.len() + 1) as f64;
        let mut acc = ErrorAcc::default();
        for k in row.clone() {
            let j = csr.col[k];
            let tau = trust_tau(csr.theta_m[k], xa(j), mean);
            let d = step.apply(d_before[k], tau);
            assert_eq!(rec.edge_tau[k], tau, "tau of edge {i}->{j}");
            assert_eq!(rec.edge_d[k], d, "d of edge {i}->{j}");
            acc.add_neighbour(d * csr.weight[k], xa(i), v(i), xa(j), v(j));
            checked += 1;
        }
        let g_i = if i % 7 == 0 { 1.5 } else { 0.0 };
        acc.add_leader(g_i, xa(i), v(i), &Leader::default());
        if i != 127 && i != 128 {
            assert_eq!(rec.uavs[i].e_m, acc.e, "e of UAV {i}");
        }
    }
    assert_eq!(checked, 6 * n);
    // The override reached its edge (and only it).
    let k = csr.row(128).find(|&k| csr.col[k] == 127).unwrap();
    assert_eq!(csr.theta_m[k], 0.05);
}

/// From `PARALLEL_MIN_UAVS` UAVs a tick with a `Fork` runs the Consensus passes over two halves
/// at once. With 3,000 UAVs on a 6-neighbour ring (the halves split at UAV 1,536; ring edges
/// cross the split both ways), noisy measurements, Holding and Lost UAVs on both sides of the
/// split, a go-to (the general path), then UAVs lost for good (the swarm lands): every tick's
/// commands and record are the same bits with a two-thread pool as in one pass.
#[test]
fn two_halves_at_once_give_the_bits_of_one_pass() {
    use flockd_core::control::tick::PARALLEL_MIN_UAVS;
    let n = 3_000;
    assert!(n >= PARALLEL_MIN_UAVS);
    let mut rnd = lcg(0x9e37_79b9_7f4a_7c15);
    let edges = ring6(n, |_| 1.0);
    let offsets: Vec<_> = (0..n)
        .map(|i| Vector2::new((i % 50) as f64 * 0.5, (i / 50) as f64 * 0.5))
        .collect();
    let pinning = (0..n).map(|i| if i % 9 == 0 { 1.0 } else { 0.0 }).collect();
    let g = GraphSpec::from_edges(n, edges, pinning, offsets.clone(), Vector2::zeros()).unwrap();
    let mut cfg = TickConfig::default();
    cfg.trust.enabled = true;
    let mut one = Tick::new(&g, cfg.clone()).unwrap();
    let mut two = Tick::new(&g, cfg).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    two.set_fork(Some(std::sync::Arc::new(pool)));
    let (mut st1, mut st2) = (one.new_state(Instant::ZERO), two.new_state(Instant::ZERO));
    let mut ms: Vec<_> = offsets
        .iter()
        .map(|o| meas(o.x, o.y, 0.7, 0.0, 0.0, 0.0, 0.0))
        .collect();
    let now1 = into_consensus(&mut one, &mut st1, &ms);
    let mut now = into_consensus(&mut two, &mut st2, &ms);
    assert_eq!(now, now1);
    let links = vec![LINK_OK; n];
    let (mut flown, mut landing) = (0, false);
    for k in 0..120u32 {
        for m in ms.iter_mut() {
            m.pos_m.x += 0.01 * rnd();
            m.pos_m.y += 0.01 * rnd();
            m.vel_mps.x = rnd();
            m.vel_mps.y = rnd();
            m.valid = true;
        }
        // Holding at both sides of the split and at a block edge; Lost for good from tick 70.
        for i in [1_535, 1_536, 127] {
            ms[i].valid = k % 4 != 0;
        }
        if k >= 70 {
            ms[2_999].pos_m.x = f64::NAN;
            ms[5].valid = false;
        }
        let events: Vec<Event> = match k {
            30 => vec![Event::Operator(OperatorCommand::GoTo {
                uav: 1_600,
                pos_mm: [1_000, 1_000, 900],
                duration_ms: 200,
            })],
            _ => vec![],
        };
        now = now + Duration::from_millis(5);
        let inp = TickInputs {
            mocap: &ms,
            links: &links,
            events: &events,
            leader: Leader::default(),
        };
        let a = one.step(now, &inp, &mut st1);
        let (cmds_a, rec_a) = (a.commands.to_vec(), a.record.clone());
        let b = two.step(now, &inp, &mut st2);
        assert_eq!(cmds_a, b.commands, "commands differ at tick {k}");
        assert_eq!(&rec_a, b.record, "records differ at tick {k}");
        flown += usize::from(rec_a.state == MissionState::Consensus);
        if k == 40 {
            assert!(st1.goto()[1_600].is_some(), "the go-to runs");
        }
        landing |= rec_a.state == MissionState::Landing;
    }
    assert!(
        flown >= 60 && landing,
        "{flown} ticks in consensus, landing {landing}"
    );
    assert_eq!(st1, st2);
}
