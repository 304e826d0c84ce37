//! Closed-loop tests of the tick against a small z-up plant: the sign test (a displaced UAV
//! returns to its slot with the Crazyflie convention; the paper's roll sign diverges in y), the
//! trust test (a stubborn neighbour loses and regains trust), the mission script driving the
//! paper's schedule, and a mixed swarm whose UAVs each fly on their own hover thrust.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use flockd_core::control::{
    AttitudeConvention, Command, ControllerParams, GraphSpec, Leader, LinkHealth, Tick, TickConfig,
    TickInputs, TickState, UavMeasurement, UavThrust, GRAVITY_MPS2,
};
use flockd_core::mission::{
    Event, MissionScript, MissionState, OperatorCommand, ScriptRunner, Task,
};
use flocktime::{Duration, Instant};
use nalgebra::{DMatrix, Vector2, Vector3};

const G: f64 = GRAVITY_MPS2;
const DT_US: u64 = 5000;

/// One simulated Crazyflie in the VICON frame (x forward, y left, z up), linearised about hover:
/// a positive roll accelerates toward −y, a positive pitch toward −x (Crazyflie legacy RPYT),
/// first-order attitude lag 0.1 s, thrust z̈ = g·(pwm/hover)·cosφcosθ − g, ground at z = 0.
#[derive(Clone, Copy, Default)]
struct Body {
    pos: Vector3<f64>,
    vel: Vector3<f64>,
    roll: f64,
    pitch: f64,
    yaw: f64,
}

impl Body {
    fn step(&mut self, c: &Command, hover_pwm: f64, dt: f64) {
        let sub = 5;
        let h = dt / sub as f64;
        for _ in 0..sub {
            self.roll += (c.roll_deg.to_radians() - self.roll) * h / 0.1;
            self.pitch += (c.pitch_deg.to_radians() - self.pitch) * h / 0.1;
            self.yaw += c.yaw_rate_dps.to_radians() * h;
            let body = Vector2::new(-G * self.pitch, -G * self.roll);
            let (s, co) = self.yaw.sin_cos();
            let ax = co * body.x - s * body.y;
            let ay = s * body.x + co * body.y;
            let az = if c.thrust_pwm == 0 {
                -G
            } else {
                G * f64::from(c.thrust_pwm) / hover_pwm * self.roll.cos() * self.pitch.cos() - G
            };
            self.vel += Vector3::new(ax, ay, az) * h;
            self.pos += self.vel * h;
            if self.pos.z <= 0.0 {
                self.pos.z = 0.0;
                self.vel = Vector3::zeros();
            }
        }
    }

    fn measure(&self) -> UavMeasurement {
        UavMeasurement {
            pos_m: self.pos,
            vel_mps: self.vel,
            yaw_rad: self.yaw,
            valid: true,
        }
    }
}

struct Sim {
    tick: Tick,
    st: TickState,
    bodies: Vec<Body>,
    /// Per body: the PWM that really holds it in hover (its airframe).
    hover_pwm: Vec<f64>,
    /// A UAV whose mocap measurement is flagged invalid.
    blind: Option<usize>,
    now: Instant,
    slots: Vec<Vector2<f64>>,
    /// (uav, forced position) for a stubborn agent.
    stubborn: Option<(usize, Vector2<f64>)>,
}

fn exp3_graph() -> GraphSpec {
    let a = DMatrix::from_row_slice(3, 3, &[0., 1., 1., 1., 0., 1., 1., 1., 0.]);
    GraphSpec::from_adjacency(&a, vec![1.0; 3], paper_offsets(), Vector2::zeros()).unwrap()
}

fn paper_offsets() -> Vec<Vector2<f64>> {
    vec![
        Vector2::new(-0.5, 0.5),
        Vector2::new(0.5, 0.5),
        Vector2::new(-0.5, -0.5),
    ]
}

impl Sim {
    fn new(graph: GraphSpec, convention: AttitudeConvention) -> Sim {
        let cfg = TickConfig {
            controller: ControllerParams {
                convention,
                ..ControllerParams::default()
            },
            ..TickConfig::default()
        };
        Sim::with_config(graph, cfg)
    }

    /// Bodies whose airframes hover exactly at the thrust the controller is calibrated with.
    fn with_config(graph: GraphSpec, cfg: TickConfig) -> Sim {
        let slots: Vec<_> = graph
            .offsets_m()
            .iter()
            .map(|o| graph.leader_m() + o)
            .collect();
        let tick = Tick::new(&graph, cfg).unwrap();
        let hover_pwm = (0..tick.len())
            .map(|i| tick.hold(i).unwrap().hover_pwm)
            .collect();
        let st = tick.new_state(Instant::ZERO);
        let bodies = slots
            .iter()
            .map(|s| Body {
                pos: Vector3::new(s.x, s.y, 0.0),
                ..Body::default()
            })
            .collect();
        Sim {
            tick,
            st,
            bodies,
            hover_pwm,
            blind: None,
            now: Instant::ZERO,
            slots,
            stubborn: None,
        }
    }

    fn step(&mut self, events: &[Event]) -> MissionState {
        if let Some((i, p)) = self.stubborn {
            self.bodies[i].pos.x = p.x;
            self.bodies[i].pos.y = p.y;
            self.bodies[i].vel.x = 0.0;
            self.bodies[i].vel.y = 0.0;
        }
        let mut meas: Vec<_> = self.bodies.iter().map(Body::measure).collect();
        if let Some(i) = self.blind {
            meas[i].valid = false;
        }
        let links = vec![
            LinkHealth {
                link_ok: true,
                battery_low: false
            };
            self.bodies.len()
        ];
        let out = self.tick.step(
            self.now,
            &TickInputs {
                mocap: &meas,
                links: &links,
                events,
                leader: Leader::fixed(Vector2::zeros()),
            },
            &mut self.st,
        );
        let state = out.record.state;
        let cmds: Vec<Command> = out.commands.to_vec();
        for ((b, c), &hover) in self.bodies.iter_mut().zip(&cmds).zip(&self.hover_pwm) {
            b.step(c, hover, DT_US as f64 * 1e-6);
        }
        self.now = self.now + Duration::from_micros(DT_US);
        state
    }

    fn run_for(&mut self, secs: f64) {
        let n = (secs * 1e6 / DT_US as f64).round() as u64;
        for _ in 0..n {
            self.step(&[]);
        }
    }

    /// Take off through preflight into Hover.
    fn fly_to_hover(&mut self) {
        self.step(&[Event::Operator(OperatorCommand::TakeOff)]);
        assert_eq!(
            self.step(&[Event::PreflightPassed]),
            MissionState::TakingOff
        );
        self.run_for(4.0);
        assert_eq!(self.st.mission.state(), MissionState::Hover);
    }

    /// Take off through preflight and switch to consensus.
    fn fly_to_consensus(&mut self) {
        self.fly_to_hover();
        let s = self.step(&[Event::Operator(OperatorCommand::SwitchTask(
            Task::Consensus,
        ))]);
        assert_eq!(s, MissionState::Consensus);
        self.run_for(1.0);
    }

    fn slot_error(&self, i: usize) -> Vector2<f64> {
        self.bodies[i].pos.xy() - self.slots[i]
    }
}

#[test]
fn displaced_uav_returns_to_its_slot_crazyflie_convention() {
    for push in [
        Vector2::new(0.5, 0.0),
        Vector2::new(-0.5, 0.0),
        Vector2::new(0.0, 0.5),
        Vector2::new(0.0, -0.5),
    ] {
        let mut sim = Sim::new(exp3_graph(), AttitudeConvention::Crazyflie);
        sim.fly_to_consensus();
        // Altitude reached and held.
        assert!(
            (sim.bodies[0].pos.z - 0.7).abs() < 0.05,
            "z {}",
            sim.bodies[0].pos.z
        );
        sim.bodies[0].pos.x += push.x;
        sim.bodies[0].pos.y += push.y;
        sim.run_for(1.0);
        // Moving back: the error along the push has shrunk, not grown.
        let e1 = sim.slot_error(0);
        assert!(
            e1.dot(&push) < 0.8 * push.norm_squared(),
            "{push:?}: {e1:?}"
        );
        sim.run_for(24.0);
        for i in 0..3 {
            let e = sim.slot_error(i);
            assert!(e.norm() < 0.03, "push {push:?}: uav {i} error {e:?}");
        }
    }
}

#[test]
fn paper_roll_sign_diverges_in_y_in_a_z_up_frame() {
    // The roll-sign trap (controller-math §6): the same push in y with AttitudeConvention::Paper.
    let mut sim = Sim::new(exp3_graph(), AttitudeConvention::Paper);
    sim.fly_to_consensus();
    sim.bodies[0].pos.y += 0.1;
    sim.run_for(5.0);
    let e = sim.slot_error(0);
    assert!(e.y.abs() > 1.0, "y loop should diverge, error {e:?}");
    // The x loop uses the same sign in both conventions: a push in x alone still returns.
    let mut sim = Sim::new(exp3_graph(), AttitudeConvention::Paper);
    sim.fly_to_consensus();
    sim.bodies[0].pos.x += 0.5;
    sim.run_for(25.0);
    assert!(sim.slot_error(0).norm() < 0.03);
}

#[test]
fn stubborn_neighbour_loses_and_regains_trust() {
    // θ = 0.1 m, η = 2 s⁻¹ (defaults). UAV 0 is held 1 m off its slot for 4 s, then released.
    let mut sim = Sim::new(exp3_graph(), AttitudeConvention::Crazyflie);
    sim.fly_to_consensus();
    let csr = sim.tick.csr().clone();
    // Edges (i, 0): the weight i gives UAV 0.
    let into_0: Vec<usize> = (0..3)
        .flat_map(|i| csr.row(i).filter(|&k| csr.col[k] == 0).collect::<Vec<_>>())
        .collect();
    assert_eq!(into_0.len(), 2);
    assert!(into_0.iter().all(|&k| sim.st.d[k] > 0.95));
    sim.stubborn = Some((0, sim.slots[0] + Vector2::new(1.0, 0.0)));
    sim.run_for(2.0);
    for &k in &into_0 {
        assert!(sim.st.d[k] < 0.3, "d = {} after 2 s", sim.st.d[k]);
    }
    sim.run_for(2.0);
    // Released: it flies back to its slot; trust recovers.
    sim.stubborn = None;
    sim.run_for(15.0);
    for &k in &into_0 {
        assert!(sim.st.d[k] > 0.9, "d = {} after recovery", sim.st.d[k]);
    }
    assert!(sim.slot_error(0).norm() < 0.05);
}

#[test]
fn paper_script_runs_take_off_hold_consensus_land() {
    let script = MissionScript::paper(Some(20.0)).unwrap();
    let mut runner = ScriptRunner::new(Instant::ZERO);
    let mut sim = Sim::new(exp3_graph(), AttitudeConvention::Crazyflie);
    let mut seen = Vec::new();
    let mut preflight_sent = false;
    for _ in 0..(30 * 200) {
        let mut events = Vec::new();
        while let Some(c) = runner.next_due(&script, sim.now) {
            events.push(Event::Operator(c));
        }
        // The runtime answers preflight on the next tick.
        if sim.st.mission.state() == MissionState::Preflight && !preflight_sent {
            events.push(Event::PreflightPassed);
            preflight_sent = true;
        }
        let s = sim.step(&events);
        if seen.last() != Some(&s) {
            seen.push(s);
        }
    }
    use MissionState as S;
    assert_eq!(
        seen,
        vec![
            S::Preflight,
            S::TakingOff,
            S::Hover,
            S::Consensus,
            S::Landing,
            S::Idle
        ]
    );
    for b in &sim.bodies {
        assert!(b.pos.z < 0.01);
    }
}

/// Two airframes: a Crazyflie 2.1 hovering at 40000 PWM and a heavier brushless one at 52000.
fn mixed_swarm() -> Sim {
    let a = DMatrix::from_row_slice(2, 2, &[0., 1., 1., 0.]);
    let offsets = vec![Vector2::new(-0.5, 0.0), Vector2::new(0.5, 0.0)];
    let graph = GraphSpec::from_adjacency(&a, vec![1.0; 2], offsets, Vector2::zeros()).unwrap();
    let cfg = TickConfig {
        uav_thrust: MIXED_HOVER_PWM
            .iter()
            .map(|&h| UavThrust::from_hover(h))
            .collect(),
        ..TickConfig::default()
    };
    Sim::with_config(graph, cfg)
}

const MIXED_HOVER_PWM: [f64; 2] = [40000.0, 52000.0];

fn thrusts(sim: &Sim) -> Vec<f64> {
    sim.tick
        .last_output()
        .commands
        .iter()
        .map(|c| f64::from(c.thrust_pwm))
        .collect()
}

#[test]
fn r10_each_uav_hovers_and_descends_on_its_own_thrust() {
    let mut sim = mixed_swarm();
    sim.fly_to_hover();
    sim.run_for(6.0);
    for (i, b) in sim.bodies.iter().enumerate() {
        // The heavy one on the light one's 40000 would need +2.9 m/s² from the integrator,
        // beyond its ±2 m/s² clamp, and sag below the flight altitude.
        assert!((b.pos.z - 0.7).abs() < 0.01, "uav {i} z {}", b.pos.z);
        assert!(sim.slot_error(i).norm() < 0.01, "uav {i}");
    }
    // Hover at rest on its point, zero error: each command is its own hover thrust (the
    // integrator has nothing to absorb, the plant matches the calibration).
    for (i, (t, h)) in thrusts(&sim).iter().zip(MIXED_HOVER_PWM).enumerate() {
        assert!((t - h).abs() < 0.005 * h, "uav {i}: thrust {t}, hover {h}");
    }
    // Consensus at rest in the slots: the same.
    sim.step(&[Event::Operator(OperatorCommand::SwitchTask(
        Task::Consensus,
    ))]);
    sim.run_for(2.0);
    for (i, (t, h)) in thrusts(&sim).iter().zip(MIXED_HOVER_PWM).enumerate() {
        assert!((t - h).abs() < 0.005 * h, "uav {i}: thrust {t}, hover {h}");
    }
    // Emergency land: open-loop level descent at 85 % of each UAV's own hover.
    assert_eq!(
        sim.step(&[Event::Operator(OperatorCommand::EmergencyLand)]),
        MissionState::EmergencyLand
    );
    assert_eq!(thrusts(&sim), [34000.0, 44200.0]);
}

#[test]
fn r10_lost_mocap_descends_on_its_own_thrust() {
    let mut sim = mixed_swarm();
    sim.fly_to_hover();
    sim.run_for(2.0);
    // UAV 1 (the heavy one) goes blind: after the 100 ms hold it is Lost and descends open-loop
    // at 85 % of its own 52000; the swarm lands.
    sim.blind = Some(1);
    sim.run_for(0.2);
    assert_eq!(sim.st.mission.state(), MissionState::Landing);
    let t = thrusts(&sim);
    assert_eq!(t[1], 44200.0);
    // UAV 0 lands on its own 40000 ramp (a few percent below hover while descending).
    assert!((t[0] - 40000.0).abs() < 0.1 * 40000.0, "{t:?}");
}

/// Issue 15 item 4: a go-to flies one UAV to its point (horizontally and in height) on its ramp
/// while the others keep the formation (they do not follow a neighbour on a go-to); a task
/// switch ends it and the UAV rejoins its slot.
#[test]
fn r15_goto_flies_one_uav_there_and_a_task_switch_brings_it_back() {
    let mut sim = Sim::new(exp3_graph(), AttitudeConvention::Crazyflie);
    sim.fly_to_consensus();
    sim.run_for(4.0);
    let target = Vector3::new(0.2, 0.9, 1.1);
    let s = sim.step(&[Event::Operator(OperatorCommand::GoTo {
        uav: 1,
        pos_mm: [200, 900, 1100],
        duration_ms: 2000,
    })]);
    assert_eq!(s, MissionState::Consensus);
    assert!(sim.st.goto()[1].is_some());
    // The 2 s ramp (its velocity and acceleration fed forward), then 2 s to settle.
    sim.run_for(4.0);
    let p = sim.bodies[1].pos;
    assert!(
        (p - target).norm() < 0.05,
        "UAV 1 at {p:?}, target {target:?}"
    );
    for i in [0, 2] {
        assert!(sim.slot_error(i).norm() < 0.1, "UAV {i} keeps its slot");
        assert!((sim.bodies[i].pos.z - 0.7).abs() < 0.05);
    }
    // Waypoint tracking: the go-to ends, UAV 1 flies back to its slot and height.
    sim.step(&[Event::Operator(OperatorCommand::SwitchTask(Task::Waypoint))]);
    assert!(sim.st.goto()[1].is_none());
    sim.run_for(8.0);
    assert!(sim.slot_error(1).norm() < 0.05, "{:?}", sim.slot_error(1));
    assert!((sim.bodies[1].pos.z - 0.7).abs() < 0.05);
    // Ignored on the ground.
    let mut idle = Sim::new(exp3_graph(), AttitudeConvention::Crazyflie);
    idle.step(&[Event::Operator(OperatorCommand::GoTo {
        uav: 0,
        pos_mm: [0, 0, 1000],
        duration_ms: 1000,
    })]);
    assert!(idle.st.goto()[0].is_none());
}

/// Issue 15 item 4: a new formation offset moves one UAV's slot; consensus flies it there.
#[test]
fn r15_a_new_offset_moves_the_slot_and_consensus_flies_there() {
    let mut sim = Sim::new(exp3_graph(), AttitudeConvention::Crazyflie);
    sim.fly_to_consensus();
    sim.run_for(4.0);
    sim.step(&[Event::Operator(OperatorCommand::SetOffset {
        uav: 2,
        offset_mm: [-500, -900],
    })]);
    sim.slots[2] = Vector2::new(-0.5, -0.9);
    sim.run_for(12.0);
    for i in 0..3 {
        assert!(
            sim.slot_error(i).norm() < 0.05,
            "UAV {i}: {:?}",
            sim.slot_error(i)
        );
    }
}
