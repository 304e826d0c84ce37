//! Benchmark of one control tick (`flockd_core::control::Tick::step`) in the Consensus state with
//! trust on, for sparse (6 neighbours per UAV) and dense (complete) graphs. Plain `main`, timed
//! with `std::time::Instant`; prints a Markdown table. Run: `cargo bench -p flockd-core --bench
//! tick` (`TICK_N=10000` for one size only). The "2 threads" row gives the tick a two-thread
//! rayon pool as its `Fork` (`Tick::set_fork`), as the daemon does from
//! `PARALLEL_MIN_UAVS` UAVs: the Consensus passes run over two halves at once.

use std::hint::black_box;
use std::time::Instant as WallInstant;

use flockd_core::control::{
    Edge, GraphSpec, Leader, LinkHealth, Tick, TickConfig, TickInputs, TickState, UavMeasurement,
};
use flockd_core::mission::{Event, MissionState, OperatorCommand, Task};
use flocktime::{Duration, Instant};
use nalgebra::{Vector2, Vector3};

fn graph(n: usize, dense: bool) -> GraphSpec {
    let mut edges = Vec::new();
    for i in 0..n {
        if dense {
            for j in (0..n).filter(|&j| j != i) {
                edges.push(Edge { i, j, weight: 1.0 });
            }
        } else {
            // Ring lattice: ±1, ±2, ±3 → 6 neighbours (fewer when n < 7).
            for k in 1..=3usize {
                for j in [(i + k) % n, (i + n - k % n) % n] {
                    if j != i
                        && !edges
                            .iter()
                            .rev()
                            .take(6)
                            .any(|e: &Edge| e.i == i && e.j == j)
                    {
                        edges.push(Edge { i, j, weight: 1.0 });
                    }
                }
            }
        }
    }
    let pinning = (0..n)
        .map(|i| if i % 10 == 0 { 1.0 } else { 0.0 })
        .collect();
    let offsets = (0..n)
        .map(|i| Vector2::new((i % 100) as f64 * 0.5, (i / 100) as f64 * 0.5))
        .collect();
    match GraphSpec::from_edges(n, edges, pinning, offsets, Vector2::zeros()) {
        Ok(g) => g,
        Err(e) => {
            eprintln!("bad bench graph: {e}");
            std::process::exit(1);
        }
    }
}

struct Case {
    n: usize,
    dense: bool,
    threads: usize,
}

fn run(case: &Case) -> (usize, f64) {
    let g = graph(case.n, case.dense);
    let mut tick = match Tick::new(&g, TickConfig::default()) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("tick: {e}");
            std::process::exit(1);
        }
    };
    if case.threads > 1 {
        match rayon::ThreadPoolBuilder::new()
            .num_threads(case.threads)
            .build()
        {
            Ok(pool) => tick.set_fork(Some(std::sync::Arc::new(pool))),
            Err(e) => {
                eprintln!("thread pool: {e}");
                std::process::exit(1);
            }
        }
    }
    let edges = tick.csr().edge_count();
    let mut st: TickState = tick.new_state(Instant::ZERO);
    let mocap: Vec<UavMeasurement> = g
        .offsets_m()
        .iter()
        .enumerate()
        .map(|(i, o)| UavMeasurement {
            pos_m: Vector3::new(
                o.x + 0.01 * (i % 7) as f64,
                o.y - 0.02 * (i % 5) as f64,
                0.7,
            ),
            vel_mps: Vector3::new(0.01, -0.02, 0.0),
            yaw_rad: 0.01,
            valid: true,
        })
        .collect();
    let links = vec![
        LinkHealth {
            link_ok: true,
            battery_low: false
        };
        case.n
    ];
    let mut now = Instant::ZERO;
    let mut step = |now: Instant, events: &[Event], st: &mut TickState| -> MissionState {
        let inp = TickInputs {
            mocap: &mocap,
            links: &links,
            events,
            leader: Leader::default(),
        };
        let out = tick.step(now, &inp, st);
        black_box(out.commands);
        out.record.state
    };
    step(now, &[Event::Operator(OperatorCommand::TakeOff)], &mut st);
    now = now + Duration::from_millis(5);
    step(now, &[Event::PreflightPassed], &mut st);
    now = now + Duration::from_secs(4);
    step(now, &[], &mut st);
    now = now + Duration::from_millis(5);
    let s = step(
        now,
        &[Event::Operator(OperatorCommand::SwitchTask(
            Task::Consensus,
        ))],
        &mut st,
    );
    if s != MissionState::Consensus {
        eprintln!("not in consensus: {s:?}");
        std::process::exit(1);
    }
    // Calibrate to ~0.3 s of work, then take the best of 5 batches.
    let mut iters = 1u64;
    loop {
        let t0 = WallInstant::now();
        for _ in 0..iters {
            now = now + Duration::from_millis(5);
            step(now, &[], &mut st);
        }
        if t0.elapsed().as_secs_f64() > 0.05 || iters > 1 << 24 {
            break;
        }
        iters *= 2;
    }
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t0 = WallInstant::now();
        for _ in 0..iters {
            now = now + Duration::from_millis(5);
            step(now, &[], &mut st);
        }
        best = best.min(t0.elapsed().as_secs_f64() * 1e9 / iters as f64);
    }
    (edges, best)
}

fn main() {
    let cases = [
        Case {
            n: 3,
            dense: true,
            threads: 1,
        },
        Case {
            n: 3,
            dense: false,
            threads: 1,
        },
        Case {
            n: 100,
            dense: false,
            threads: 1,
        },
        Case {
            n: 1_000,
            dense: false,
            threads: 1,
        },
        Case {
            n: 10_000,
            dense: false,
            threads: 1,
        },
        Case {
            n: 10_000,
            dense: false,
            threads: 2,
        },
        Case {
            n: 100,
            dense: true,
            threads: 1,
        },
        Case {
            n: 1_000,
            dense: true,
            threads: 1,
        },
    ];
    println!("| N | graph | edges | ns/tick | ns/edge | ns/UAV |");
    println!("|---:|---|---:|---:|---:|---:|");
    // `TICK_N=10000` runs only the cases of that size (e.g. for `perf record`).
    let only_n: Option<usize> = std::env::var("TICK_N").ok().and_then(|v| v.parse().ok());
    for c in cases.iter().filter(|c| only_n.map_or(true, |n| n == c.n)) {
        let (edges, ns) = run(c);
        let per_edge = if edges > 0 {
            ns / edges as f64
        } else {
            f64::NAN
        };
        println!(
            "| {} | {} | {} | {:.0} | {:.1} | {:.1} |",
            c.n,
            match (c.dense, c.threads) {
                (true, _) => "dense",
                (false, 1) => "sparse (6 nbrs)",
                (false, _) => "sparse (6 nbrs), 2 threads",
            },
            edges,
            ns,
            per_edge,
            ns / c.n as f64
        );
    }
}
