//! Issue 16, Build 4 ("no allocation per tick at any N"): the control shell's tick — Steps 1–5,
//! the failsafes, the wills, the status view it publishes for the operator — allocates nothing
//! once the swarm flies. Counted with a counting global allocator (`allocation-counter`; only
//! this thread's allocations) around each step of the control shell while the lock-step
//! executor flies config/grid-49.yaml in the simulator: take-off, hover, consensus with trust,
//! a go-to, an offset change, one UAV landed alone, the swarm's landing. Only two kinds of tick
//! may allocate: the first status publish (the operator's slot fills its empty view: ~99
//! allocations at N = 49) and one in which a failsafe was noted (its message is formatted once
//! for the operator's view). Every other tick, state changes included, must not.

use std::collections::BTreeMap;

use flockd::config::Config;
use flockd::mission::{OperatorCommand, Task};
use flockd::runtime::lockstep::Stepped;
use flockd::runtime::DaemonOptions;
use flockd::sim::session::Session;
use flocktime::{Duration, Instant};

#[derive(Default, Debug)]
struct PerState {
    ticks: u64,
    /// Ticks that allocated (not the first publish, no failsafe noted).
    allocating: u64,
    allocations: u64,
    /// Ticks in which a failsafe was noted, and what they allocated.
    failsafe_ticks: u64,
    failsafe_allocations: u64,
    first: Option<f64>,
}

#[test]
fn r16_the_control_shell_allocates_nothing_per_tick_in_flight() {
    let root = super::dev_python::root();
    let cfg = Config::from_yaml_str(
        &std::fs::read_to_string(root.join("config/grid-49.yaml")).unwrap(),
        root.join("config"),
    )
    .unwrap();
    let mut s = Session::new(&cfg, 1, DaemonOptions::default()).unwrap();
    let op = s.operator().unwrap();
    // (time s, command): the operator drives the flight.
    let plan: [(f64, OperatorCommand); 6] = [
        (1.0, OperatorCommand::TakeOff),
        (7.0, OperatorCommand::SwitchTask(Task::Consensus)),
        (
            9.0,
            OperatorCommand::GoTo {
                uav: 3,
                pos_mm: [0, -2_600, 1_100],
                duration_ms: 1_000,
            },
        ),
        (
            10.5,
            OperatorCommand::SetOffset {
                uav: 24,
                offset_mm: [150, 0],
            },
        ),
        (11.0, OperatorCommand::LandUav { uav: 48 }),
        (12.0, OperatorCommand::Land),
    ];
    let end = Instant::from_secs_f64(19.0);
    let mut next = 0;
    let mut per_state: BTreeMap<&'static str, PerState> = BTreeMap::new();
    let mut last_state = "";
    let mut last_failsafes = (0, 0);
    // UAV 3's position at the end of its go-to, UAV 48's own state after its landing command.
    let (mut goto_end, mut landed_alone) = (None, None);
    loop {
        let now = s.now();
        if let Some(&(at, cmd)) = plan.get(next) {
            if now >= Instant::from_secs_f64(at) {
                assert!(op.command(cmd), "{cmd:?} refused");
                next += 1;
            }
        }
        // Step at most to the next command.
        let until = plan
            .get(next)
            .map_or(end, |&(at, _)| Instant::from_secs_f64(at).min(end))
            .max(now + Duration::from_micros(1));
        let mut who = Stepped::Reached;
        let info = allocation_counter::measure(|| who = s.step_once(until));
        match who {
            Stepped::Reached if s.now() >= end => break,
            Stepped::Control => {
                let view = op.status();
                let state = view.state;
                let failsafes = (view.failsafes.len(), view.failsafes_dropped);
                let t_s = s.now().as_secs_f64();
                if goto_end.is_none() && t_s >= 10.45 {
                    goto_end = view.uavs.get(3).map(|r| r.pos_m);
                }
                if landed_alone.is_none() && t_s >= 11.5 {
                    landed_alone = view.uavs.get(48).map(|r| r.state);
                }
                let e = per_state.entry(state).or_default();
                e.ticks += 1;
                let first_publish = last_state.is_empty() && !state.is_empty();
                if state != last_state {
                    last_state = state;
                    e.first.get_or_insert(t_s);
                }
                let failsafe_noted = failsafes != last_failsafes;
                last_failsafes = failsafes;
                if first_publish {
                    continue;
                }
                if failsafe_noted {
                    e.failsafe_ticks += 1;
                    e.failsafe_allocations += info.count_total;
                    continue;
                }
                if info.count_total > 0 {
                    e.allocating += 1;
                    e.allocations += info.count_total;
                }
            }
            _ => {}
        }
    }
    println!("{per_state:#?}\ngo-to end {goto_end:?}, UAV 48 {landed_alone:?}");
    let p = goto_end.unwrap();
    // It left its slot (0, -1.8, 0.7) for (0, -2.6, 1.1): out and up (this test is about
    // allocations; the go-to's tracking is not measured here).
    assert!(p[1] < -2.1 && p[2] > 0.85, "the go-to did not fly: {p:?}");
    assert_eq!(landed_alone, Some("onboard-land"));
    for state in ["taking_off", "hover", "consensus", "landing"] {
        let e = per_state.get(state);
        assert!(
            e.is_some_and(|e| e.ticks > 100),
            "the flight never reached {state}: {per_state:#?}"
        );
    }
    let allocating: u64 = per_state.values().map(|e| e.allocating).sum();
    assert_eq!(allocating, 0, "ticks that allocated: {per_state:#?}");
}
