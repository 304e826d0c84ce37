//! Wiring of the daemon: [`Daemon::build`] turns a validated config plus injected seams (a
//! `Clock`, opened dongles over any `UsbBackend`, a `MocapSource`) into the thread shells — one
//! radio shell per dongle lane, one for the `udp://` lane, the control shell around the pure
//! control core, the mocap source and the recorder feed — connected by [`Wiring`], and checks
//! the radio budget with the dongle kinds actually detected. [`Daemon::spawn`] starts the named
//! threads (each body under `catch_unwind`: a panicking control thread kills, any other
//! panicking thread lands the swarm) and [`DaemonHandle::shutdown`] stops and joins them in
//! order. The simulator builds the very same daemon and steps its shells in simulated time
//! (`super::lockstep`). [`open_dongles`] and [`mocap_source`] build the real seams.

use std::panic::AssertUnwindSafe;
use std::path::PathBuf;
use std::sync::Arc;
use std::thread::JoinHandle;

use flockd_core::pipeline::ScriptTrigger;
use flockd_core::station::{
    ControlCore, LinkLostAction as CoreLinkLost, PoseStream, Route, StationConfig, UplinkConfig,
};
use flocktime::{Clock, Instant};
use radio::crtp::intent::ProtocolVersion;
use radio::dongle::{Crazyradio, DriverConfig, RadioTarget, RateCode, RusbBackend, UsbBackend};
use radio::link::budget::PoseMode;
use radio::link::remote::RemoteLane;
use radio::link::scheduler::{Scheduler, SchedulerConfig};
use radio::link::udp::UdpHub;
use radio::link::udp_lane::UdpLane;

use super::nodes::{BoxTransport, RemotePlan};
use radio::link::{CrtpLink, DongleLane, LinkConfig, StatsConfig};
use radio::uri::{DongleSelector, Uri};

use super::control::{ControlShell, Trigger};
use super::mocap::run_mocap_thread;
use super::radio::{RadioCore, RadioShell};
use super::recorder::{record_channel, run_recorder_thread, template_frame, RecordReceiver};
use super::shell::{run_thread, RealPacer};
use super::toc_cache::TocCache;
use super::wires::{ExitReason, Lifecycle, OperatorPort, Wiring};
use super::RuntimeError;
use crate::config::{
    Config, DongleInfo, DongleKind, LinkLostAction, MocapSource as MocapKind, PoseStreaming,
};
use crate::record::inputs::RunSetup;
use crate::record::run::{RunMeta, RunRecorder};

/// Options of a daemon.
#[derive(Debug, Clone)]
pub struct DaemonOptions {
    /// How the control loop is woken.
    pub trigger: Trigger,
    /// Run folder to record into (`None`: no recording thread).
    pub record_dir: Option<PathBuf>,
    /// The Crazyflies' CRTP protocol version.
    pub proto: ProtocolVersion,
    /// Frames in the recorder feed.
    pub record_capacity: usize,
    /// The config's YAML text, copied into the run folder.
    pub config_text: Option<String>,
    /// Where fetched Crazyflie TOCs are cached by CRC (`None`: in memory only; `flockd run`
    /// should pass [`super::toc_cache::default_cache_dir`]).
    pub toc_cache_dir: Option<PathBuf>,
    /// Pose-quality settings (default: the config's, for a live stream).
    pub quality: Option<vicon::QualityConfig>,
    /// The mission script's earliest start (default: when the daemon is built).
    pub script_start: Option<Instant>,
    /// What starts the mission script (default: the operator's take-off; the simulator and a
    /// `mission.start: auto` config start it when the swarm is ready).
    pub script_trigger: ScriptTrigger,
    /// Feed the live Foxglove view from the recorder (needs `record_dir`).
    pub live: Option<crate::record::mcap::LiveTx>,
    /// Opens the lanes of robots a radio node serves (`robots.<name>.node`; `None`: such a
    /// config is refused).
    pub nodes: Option<super::nodes::NodeConnector>,
}

impl Default for DaemonOptions {
    fn default() -> Self {
        DaemonOptions {
            trigger: Trigger::Deadline,
            record_dir: None,
            proto: ProtocolVersion::LATEST,
            record_capacity: 256,
            config_text: None,
            toc_cache_dir: None,
            quality: None,
            script_start: None,
            script_trigger: ScriptTrigger::OnTakeOff,
            live: None,
            nodes: None,
        }
    }
}

/// The pose-quality settings for a config (live: the default 200 Hz frame period, which the
/// stream's own rate overrides when the source reports one; frozen-tracker detection on).
pub fn quality_config(c: &Config) -> vicon::QualityConfig {
    let rate_hz = f64::from(c.mocap.rate_hz.max(1));
    crate::ground::quality_config(c, flocktime::Duration::from_secs_f64(1.0 / rate_hz))
}

/// The recorder's feed and its run folder, already created and writable.
pub(crate) type RecorderParts = (RecordReceiver, RunRecorder);

/// One opened dongle for [`Daemon::build_with_lane_clocks`]: its selector, the driver, and the
/// clock its lane reads transfer completion times from.
pub type DongleInput<B> = (DongleSelector, Crazyradio<B>, Arc<dyn Clock>);

/// Every daemon thread's shell, built and not yet running.
pub struct Daemon<B: UsbBackend> {
    pub(crate) wiring: Wiring,
    pub(crate) control: ControlShell,
    pub(crate) radios: Vec<RadioShell<DongleLane<B>>>,
    pub(crate) udp: Option<RadioShell<UdpLane>>,
    pub(crate) remote: Vec<RadioShell<RemoteLane<BoxTransport>>>,
    pub(crate) mocap: Option<Box<dyn vicon::MocapSource + Send>>,
    pub(crate) recorder: Option<RecorderParts>,
    pub(crate) clock: Arc<dyn Clock>,
    setup: RunSetup,
    meta: RunMeta,
}

impl<B: UsbBackend> std::fmt::Debug for Daemon<B> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Daemon")
            .field("radios", &self.radios.len())
            .field("udp", &self.udp.is_some())
            .field("remote", &self.remote.len())
            .finish()
    }
}

/// The radio budget with the dongles as detected, or the reason take-off is refused.
fn budget_refusal<B: UsbBackend>(c: &Config, dongles: &[DongleInput<B>]) -> Option<String> {
    let mut radio_cfg = c.radio.clone();
    radio_cfg.dongles = dongles
        .iter()
        .map(|(sel, r, _)| DongleInfo {
            selector: *sel,
            kind: match r.kind() {
                radio::dongle::DongleKind::CrazyradioPa => DongleKind::CrazyradioPa,
                radio::dongle::DongleKind::Crazyradio2 => DongleKind::Crazyradio2,
            },
            inline_mode: r.inline_mode() != radio::dongle::InlineMode::Off,
            firmware: crate::config::DongleFirmware::from_version(r.version()),
            spare_for: c.radio.dongle(sel).and_then(|d| d.spare_for),
        })
        .collect();
    // Dongles on radio nodes are not here: they count as the config declares them.
    for d in &c.radio.dongles {
        if !radio_cfg.dongles.iter().any(|l| l.selector == d.selector) {
            radio_cfg.dongles.push(*d);
        }
    }
    let reports =
        crate::config::analysis::radio_budget(&radio_cfg, &c.robots, c.controller.rate_hz.get());
    let bad: Vec<String> = reports
        .iter()
        .filter(|d| !d.report.fits())
        .map(|d| {
            format!(
                "radio budget of dongle {}: {}",
                d.selector, d.report.message
            )
        })
        .collect();
    (!bad.is_empty()).then(|| bad.join("; "))
}

/// The radio target and link settings of a `radio://` robot.
pub(crate) fn radio_link(
    u: &radio::uri::RadioUri,
    stats: StatsConfig,
) -> (RadioTarget, LinkConfig) {
    (
        RadioTarget {
            channel: u.channel.get(),
            rate: RateCode::from(u.rate),
            address: u.address.bytes(),
        },
        LinkConfig {
            safelink: u.safelink,
            stats,
            ..LinkConfig::default()
        },
    )
}

/// The link statistics settings of `c`'s radio links.
pub(crate) fn link_stats(c: &Config) -> StatsConfig {
    StatsConfig {
        link_lost_after: c.radio.link_lost_timeout,
        arc: DriverConfig::default().arc,
        ..StatsConfig::default()
    }
}

/// A dongle lane for `links` (robot index, target, settings) on `radio`: its scheduler as the
/// config says, each link added at `lane_clock`'s now.
pub(crate) fn dongle_lane<B: UsbBackend>(
    c: &Config,
    radio: Crazyradio<B>,
    links: &[(usize, RadioTarget, LinkConfig)],
    lane_clock: Arc<dyn Clock>,
) -> Result<DongleLane<B>, RuntimeError> {
    let first = links.first().map(|l| l.1);
    let mut sched = Scheduler::new(SchedulerConfig {
        max_links: links.len().max(1),
        broadcast_repeats: c.radio.broadcast_repeats,
        // Poses arrive packed by the core's uplink; the scheduler only sends them.
        pose_mode: PoseMode::PackedPose,
        broadcast_channel: first.map_or(80, |t| t.channel),
        broadcast_rate: first.map_or(RateCode::R2M, |t| t.rate),
        pair_broadcasts: radio.pairs_in_one_transfer(),
        ..SchedulerConfig::default()
    });
    for (_, target, cfg) in links {
        sched
            .add_link(*target, *cfg, lane_clock.now())
            .map_err(|e| RuntimeError::Radio(e.to_string()))?;
    }
    Ok(DongleLane::new(radio, sched, lane_clock))
}

/// The run folder's metadata for `c`.
fn run_meta(c: &Config, core: &ControlCore, title: &str, t0: Instant) -> RunMeta {
    let leader = c.graph.leader_m();
    RunMeta {
        names: c.robots.iter().map(|r| r.name.clone()).collect(),
        edges: super::status::edges_of(core),
        offsets_xy_m: c
            .robots
            .iter()
            .map(|r| [r.offset_m.x, r.offset_m.y])
            .collect(),
        leader_xy_m: [leader.x, leader.y],
        // A scenario push (`flockd sim --realtime`, or `flockd world` serving the scenario).
        push: crate::record::summary::push_window(c),
        title: title.to_owned(),
        t0,
        leader_z_m: leader.z,
        volume_m: [
            c.mocap.flight_volume.min_m.into(),
            c.mocap.flight_volume.max_m.into(),
        ],
        mcap: c.recording.mcap,
        live: None,
    }
}

/// Build the control core for `c` as `setup` says (the daemon, the simulator and replay all
/// build it here).
pub fn build_core(c: &Config, setup: &RunSetup) -> Result<ControlCore, RuntimeError> {
    let mut stages = crate::ground::stages(c).map_err(|e| RuntimeError::Ground(e.to_string()))?;
    stages.script = crate::mission::MissionScript::new(setup.script.clone())
        .map_err(|e| RuntimeError::Ground(e.to_string()))?;
    let mut ground = crate::ground::GroundStation::new(stages, setup.quality, setup.pipeline_start)
        .map_err(|e| RuntimeError::Ground(e.to_string()))?;
    ground.set_script_start(setup.script_start);
    ground.set_script_trigger(setup.script_trigger);
    let mut core = ControlCore::new(ground, setup.station.clone())
        .map_err(|e| RuntimeError::Ground(e.to_string()))?;
    if c.robots.len() >= flockd_core::control::tick::PARALLEL_MIN_UAVS {
        core.set_tick_fork(super::priority::tick_pool());
    }
    Ok(core)
}

impl<B: UsbBackend> Daemon<B> {
    /// Build every shell for `c`; every lane reads `clock`. See [`Self::build_with_lane_clocks`].
    pub fn build(
        c: &Config,
        clock: Arc<dyn Clock>,
        dongles: Vec<(DongleSelector, Crazyradio<B>)>,
        mocap: Option<Box<dyn vicon::MocapSource + Send>>,
        opts: &DaemonOptions,
    ) -> Result<Self, RuntimeError> {
        let dongles = dongles
            .into_iter()
            .map(|(s, r)| (s, r, Arc::clone(&clock)))
            .collect();
        Self::build_with_lane_clocks(c, clock, dongles, mocap, opts)
    }

    /// Build every shell for `c`. `dongles` are opened radios with the selector the config's
    /// URIs use and the clock of their lane; `mocap` is the pose source (`None`: frames are
    /// published into the mocap slot by someone else, e.g. the simulated world). `udp://`
    /// robots get UDP links.
    pub fn build_with_lane_clocks(
        c: &Config,
        clock: Arc<dyn Clock>,
        dongles: Vec<DongleInput<B>>,
        mocap: Option<Box<dyn vicon::MocapSource + Send>>,
        opts: &DaemonOptions,
    ) -> Result<Self, RuntimeError> {
        let now = clock.now();
        let n = c.robots.len();
        let toc_cache = Arc::new(TocCache::new(opts.toc_cache_dir.clone()));
        // Spare dongles are no lanes of their own: each waits inside its primary's lane.
        let (mut spares, dongles): (Vec<DongleInput<B>>, Vec<DongleInput<B>>) = dongles
            .into_iter()
            .partition(|(sel, _, _)| c.radio.dongle(sel).is_some_and(|d| d.spare_for.is_some()));
        let takeoff_refusal = budget_refusal(c, &dongles);
        let udp_lane = dongles.len();
        let mut routes = Vec::with_capacity(n);
        // Per dongle lane: (uav, target, link config) of each link.
        let mut per_lane: Vec<Vec<(usize, RadioTarget, LinkConfig)>> =
            vec![Vec::new(); dongles.len()];
        let mut udp_peers: Vec<usize> = Vec::new();
        let mut udp_hub = UdpHub::new();
        // Robots a radio node serves: their lanes come after the dongles' and the udp:// one.
        let plan = RemotePlan::of(c);
        let mut remote_routes: Vec<(usize, usize)> = Vec::new();
        let stats = link_stats(c);
        for (i, r) in c.robots.iter().enumerate() {
            if let Some((g, link)) = plan.route_of(i) {
                remote_routes.push((routes.len(), g));
                routes.push(Route {
                    lane: usize::MAX,
                    link,
                    cf_id: match &r.uri {
                        Uri::Radio(u) => u.address.cf_id(),
                        _ => 0,
                    },
                });
                continue;
            }
            match &r.uri {
                Uri::Radio(u) => {
                    let d = dongles
                        .iter()
                        .position(|(sel, _, _)| *sel == u.dongle)
                        .ok_or_else(|| RuntimeError::NoDongleFor {
                            robot: r.name.clone(),
                            dongle: u.dongle.to_string(),
                        })?;
                    let links = per_lane
                        .get_mut(d)
                        .ok_or(RuntimeError::Internal("dongle index"))?;
                    routes.push(Route {
                        lane: d,
                        link: links.len(),
                        cf_id: u.address.cf_id(),
                    });
                    let (target, cfg) = radio_link(u, stats);
                    links.push((i, target, cfg));
                }
                Uri::Udp(u) => {
                    udp_hub
                        .add_peer(&format!("{}:{}", u.host, u.port))
                        .map_err(|e| RuntimeError::Udp(r.name.clone(), e))?;
                    routes.push(Route {
                        lane: udp_lane,
                        link: udp_peers.len(),
                        cf_id: 0,
                    });
                    udp_peers.push(i);
                }
                other => {
                    return Err(RuntimeError::UnsupportedUri {
                        robot: r.name.clone(),
                        uri: format!("{other:?}"),
                    })
                }
            }
        }
        let mut links_per_lane: Vec<usize> = per_lane.iter().map(Vec::len).collect();
        if !udp_peers.is_empty() {
            links_per_lane.push(udp_peers.len());
        }
        let remote_base = links_per_lane.len();
        links_per_lane.extend(plan.groups.iter().map(|g| g.uavs.len()));
        for (r, g) in remote_routes {
            if let Some(route) = routes.get_mut(r) {
                route.lane = remote_base + g;
            }
        }
        let wiring = Wiring::new(&links_per_lane);
        let names_of = |uavs: &mut dyn Iterator<Item = usize>| -> Vec<String> {
            uavs.map(|u| {
                c.robots
                    .get(u)
                    .map_or_else(|| "?".into(), |r| r.name.clone())
            })
            .collect()
        };
        let params_of = |uavs: &mut dyn Iterator<Item = usize>| -> Vec<Vec<(String, f64)>> {
            uavs.map(|u| {
                c.robots
                    .get(u)
                    .map_or_else(Vec::new, |r| r.firmware_params.clone())
            })
            .collect()
        };
        let logging = c.robots.iter().any(|r| !r.firmware_logging.is_empty());
        type Blocks = (Vec<Vec<crate::config::fwlog::LogBlockSpec>>, Vec<u16>);
        let logging_of = |uavs: &mut dyn Iterator<Item = usize>| -> Option<Blocks> {
            logging.then(|| {
                uavs.map(|u| {
                    let b = c
                        .robots
                        .get(u)
                        .map_or_else(Vec::new, |r| r.firmware_logging.clone());
                    (b, u16::try_from(u).unwrap_or(u16::MAX))
                })
                .unzip()
            })
        };
        let mut radios = Vec::with_capacity(dongles.len());
        for (d, ((sel, radio, lane_clock), links)) in
            dongles.into_iter().zip(per_lane.iter()).enumerate()
        {
            let mut lane = dongle_lane(c, radio, links, Arc::clone(&lane_clock))?;
            if let Some(k) = spares
                .iter()
                .position(|(s, _, _)| c.radio.dongle(s).and_then(|i| i.spare_for) == Some(sel))
            {
                let (spare_sel, spare, _) = spares.swap_remove(k);
                tracing::info!(dongle = %sel, spare = %spare_sel, "spare dongle standing by");
                lane = lane.with_spare(spare);
            }
            let mut core = RadioCore::new(d, lane, names_of(&mut links.iter().map(|l| l.0)))
                .map_err(|e| RuntimeError::Radio(e.to_string()))?
                .with_services(
                    Arc::clone(&toc_cache),
                    params_of(&mut links.iter().map(|l| l.0)),
                );
            if let Some((blocks, ids)) = logging_of(&mut links.iter().map(|l| l.0)) {
                core = core.with_firmware_logging(blocks, ids, wiring.fwlog_tx());
            }
            let ports = wiring
                .radio(d)
                .ok_or(RuntimeError::Internal("radio ports"))?;
            radios.push(RadioShell::new(core, ports, lane_clock));
        }
        let udp = if udp_peers.is_empty() {
            None
        } else {
            let uavs = udp_peers;
            let lane = UdpLane::new(udp_hub, c.radio.link_lost_timeout);
            let mut core = RadioCore::new(udp_lane, lane, names_of(&mut uavs.iter().copied()))
                .map_err(|e| RuntimeError::Radio(e.to_string()))?
                .with_services(Arc::clone(&toc_cache), params_of(&mut uavs.iter().copied()));
            if let Some((blocks, ids)) = logging_of(&mut uavs.iter().copied()) {
                core = core.with_firmware_logging(blocks, ids, wiring.fwlog_tx());
            }
            let ports = wiring
                .radio(udp_lane)
                .ok_or(RuntimeError::Internal("udp ports"))?;
            Some(RadioShell::new(core, ports, Arc::clone(&clock)))
        };
        let mut remote = Vec::with_capacity(plan.groups.len());
        for (g, group) in plan.groups.iter().enumerate() {
            let lane_ix = remote_base + g;
            let connect = opts.nodes.as_ref().ok_or_else(|| RuntimeError::NoNodes {
                node: group.node.clone(),
            })?;
            let ports = wiring
                .radio(lane_ix)
                .ok_or(RuntimeError::Internal("node lane ports"))?;
            let bell = ports.bell.clone();
            let transport = connect
                .connect(&group.node, &group.lane, Box::new(move || bell.ring()))
                .map_err(|why| RuntimeError::NodeTransport {
                    node: group.node.clone(),
                    why,
                })?;
            let lane = RemoteLane::new(
                transport,
                group.uavs.len(),
                group.can_broadcast,
                c.radio.link_lost_timeout,
                group.lane_id,
            )
            .with_stamp(Box::new(super::nodes::wall_us));
            let mut core = RadioCore::new(lane_ix, lane, names_of(&mut group.uavs.iter().copied()))
                .map_err(|e| RuntimeError::Radio(e.to_string()))?
                .with_services(
                    Arc::clone(&toc_cache),
                    params_of(&mut group.uavs.iter().copied()),
                );
            if let Some((blocks, ids)) = logging_of(&mut group.uavs.iter().copied()) {
                core = core.with_firmware_logging(blocks, ids, wiring.fwlog_tx());
            }
            remote.push(RadioShell::new(core, ports, Arc::clone(&clock)));
        }
        let rate = u64::from(c.controller.rate_hz.get());
        let div = |hz: u32| rate.checked_div(u64::from(hz)).unwrap_or(1).max(1);
        // What each lane can broadcast, as its dongle's firmware says (udp:// cannot).
        let mut lane_broadcast: Vec<bool> = radios
            .iter()
            .map(|r: &RadioShell<DongleLane<B>>| r.core().lane().can_broadcast())
            .collect();
        if udp.is_some() {
            lane_broadcast.push(false);
        }
        lane_broadcast.extend(plan.groups.iter().map(|g| g.can_broadcast));
        let setup = RunSetup {
            t_zero: now,
            pipeline_start: now,
            script_start: opts.script_start.unwrap_or(now),
            script_trigger: opts.script_trigger,
            quality: opts.quality.unwrap_or_else(|| quality_config(c)),
            script: crate::ground::stages(c)
                .map_err(|e| RuntimeError::Ground(e.to_string()))?
                .script
                .entries()
                .to_vec(),
            station: StationConfig {
                names: c.robots.iter().map(|r| r.name.clone()).collect(),
                uplink: UplinkConfig {
                    routes,
                    links_per_lane,
                    proto: opts.proto,
                    setpoint_every: div(c.radio.setpoint_rate_hz.get()),
                    pose_every: div(c.radio.pose_rate_hz.get()),
                    pose: match c.radio.pose_streaming {
                        PoseStreaming::PackedBroadcast => PoseStream::PackedBroadcast,
                        PoseStreaming::Unicast => PoseStream::Unicast,
                    },
                    lane_broadcast,
                },
                link_lost_action: match c.failsafe.link_lost_action {
                    LinkLostAction::Swarm => CoreLinkLost::Swarm,
                    LinkLostAction::Uav => CoreLinkLost::Uav,
                },
                takeoff_refusal,
                overrun_limit: c.failsafe.loop_overrun_count,
                onboard_landing: c.failsafe.onboard_landing,
                onboard_silence_ms: c.failsafe.onboard_landing_after_ms,
            },
        };
        let core = build_core(c, &setup)?;
        let mut meta = run_meta(c, &core, "live", now);
        meta.live = opts.live.clone();
        let mut control = ControlShell::new(
            core,
            wiring.control(),
            Arc::clone(&clock),
            opts.trigger,
            c.controller.rate_hz.period(),
            now,
        );
        if let crate::config::types::MocapSource::ViconUdp {
            bind,
            allowed_sender: None,
            ..
        } = &c.mocap.source
        {
            control.add_notice(format!(
                "mocap accepts datagrams from ANY sender (mocap.accept_any_sender: true): any \
                 process that can reach {bind} steers the UAVs"
            ));
        }
        control.set_run_dir(opts.record_dir.as_ref().map(|d| d.display().to_string()));
        let recorder = match &opts.record_dir {
            Some(dir) => {
                let probe = build_core(c, &setup)?;
                let t = template_frame(probe.ground().last_output().record, n, n.max(1));
                let (tx, rx) = record_channel(&t, opts.record_capacity, wiring.counters());
                control = control.with_sink(Box::new(tx));
                let text = opts.config_text.clone().unwrap_or_else(|| {
                    "# the config text was not available to the daemon\n".to_owned()
                });
                // Created here, before any thread runs: a folder that cannot be written stops
                // the start with a clear error (nothing flies unrecorded by accident).
                let mut rec = RunRecorder::create(dir, &text, meta.clone(), &setup)
                    .map_err(RuntimeError::Record)?;
                rec.write_resolved(c).map_err(RuntimeError::Record)?;
                rec.event(0.0, "run", serde_json::json!({ "mode": "live" }))
                    .map_err(RuntimeError::Record)?;
                Some((rx, rec))
            }
            None => None,
        };
        Ok(Daemon {
            wiring,
            control,
            radios,
            udp,
            remote,
            mocap,
            recorder,
            clock,
            setup,
            meta,
        })
    }

    /// Where the radio threads' `firmware_logging` messages arrive (the recorder's side).
    pub fn fwlog_rx(&self) -> crossbeam::channel::Receiver<crate::runtime::fwlog::FwLogMsg> {
        self.wiring.fwlog_rx()
    }

    /// The operator's port (commands, kill, status).
    pub fn operator(&self) -> OperatorPort {
        self.wiring.operator()
    }

    /// How the control core was set up (kept in the run folder for replay).
    pub fn setup(&self) -> &RunSetup {
        &self.setup
    }

    /// The run folder's metadata.
    pub fn meta(&self) -> &RunMeta {
        &self.meta
    }

    /// The mocap ports (for a source other than the mocap thread, e.g. the simulated world).
    pub fn mocap_ports(&self) -> super::wires::MocapPorts {
        self.wiring.mocap()
    }

    /// The control shell.
    pub fn control_mut(&mut self) -> &mut ControlShell {
        &mut self.control
    }

    /// The dongle lanes' shells (tests reach the emulated dongles through them).
    pub fn radios_mut(&mut self) -> &mut [RadioShell<DongleLane<B>>] {
        &mut self.radios
    }
}

fn guarded(
    name: &str,
    life: &Arc<Lifecycle>,
    op: &OperatorPort,
    is_control: bool,
    body: impl FnOnce(),
) {
    if std::panic::catch_unwind(AssertUnwindSafe(body)).is_err() {
        life.note_panic(name);
        tracing::error!(thread = name, "thread panicked");
        // A control-thread panic kills (nobody can fly a closed-loop landing any more); any
        // other panic lands the swarm and then exits.
        if is_control {
            op.command(crate::mission::OperatorCommand::Kill);
        } else {
            op.command(crate::mission::OperatorCommand::Quit);
        }
    }
}

fn spawn_named(
    name: &str,
    f: impl FnOnce() + Send + 'static,
) -> Result<(String, JoinHandle<()>), RuntimeError> {
    std::thread::Builder::new()
        .name(name.to_owned())
        .spawn(f)
        .map(|h| (name.to_owned(), h))
        .map_err(|e| RuntimeError::Spawn(name.to_owned(), e.kind()))
}

/// A radio lane's thread: real-time priority, guarded (a panic lands the swarm), its shell run
/// until stop, then (`flush`) the last setpoints sent out.
fn spawn_radio<L: CrtpLink + Send + 'static>(
    name: String,
    mut shell: RadioShell<L>,
    life: &Arc<Lifecycle>,
    op: &OperatorPort,
    flush: bool,
) -> Result<(String, JoinHandle<()>), RuntimeError> {
    let (lf, o, n2) = (Arc::clone(life), op.clone(), name.clone());
    spawn_named(&name, move || {
        super::priority::raise_current(super::priority::RtThread::Radio);
        guarded(&n2, &lf, &o, false, || {
            let ck = Arc::clone(shell.clock());
            run_thread(&mut shell, &mut RealPacer::new(ck.as_ref(), &lf));
            if flush {
                shell.flush();
            }
        })
    })
}

impl<B: UsbBackend + Send + 'static> Daemon<B> {
    /// Start the threads.
    pub fn spawn(self) -> Result<DaemonHandle, RuntimeError> {
        let life = self.wiring.life();
        let op = self.wiring.operator();
        let clock = self.clock;
        let mut threads = Vec::new();
        for (k, shell) in self.radios.into_iter().enumerate() {
            threads.push(spawn_radio(
                format!("flockd-radio-{k}"),
                shell,
                &life,
                &op,
                true,
            )?);
        }
        if let Some(shell) = self.udp {
            threads.push(spawn_radio("flockd-udp".into(), shell, &life, &op, false)?);
        }
        for (k, shell) in self.remote.into_iter().enumerate() {
            threads.push(spawn_radio(
                format!("flockd-node-{k}"),
                shell,
                &life,
                &op,
                true,
            )?);
        }
        if let Some(src) = self.mocap {
            let (lf, o) = (Arc::clone(&life), op.clone());
            let ports = self.wiring.mocap();
            threads.push(spawn_named("flockd-mocap", move || {
                super::priority::raise_current(super::priority::RtThread::Mocap);
                guarded("flockd-mocap", &lf, &o, false, || {
                    run_mocap_thread(src, &ports);
                })
            })?);
        }
        if let Some((rx, rec)) = self.recorder {
            let (lf, o) = (Arc::clone(&life), op.clone());
            let fw_rx = self.wiring.fwlog_rx();
            let counters = self.wiring.counters();
            threads.push(spawn_named("flockd-recorder", move || {
                guarded("flockd-recorder", &lf, &o, false, || {
                    // A recorder that fails in flight (disk full) never lands the swarm: it
                    // counts what it could not write and says so (status view, log, report).
                    let s = run_recorder_thread(rx, rec, &counters, &fw_rx);
                    if s.unwritten > 0 {
                        tracing::error!(
                            dir = %s.dir.display(),
                            ticks = s.ticks,
                            unwritten = s.unwritten,
                            error = s.error.as_deref().unwrap_or(""),
                            "run recorded only in part"
                        );
                    } else {
                        tracing::info!(dir = %s.dir.display(), ticks = s.ticks, "run recorded");
                    }
                })
            })?);
        }
        let (tx, rx) = crossbeam::channel::bounded(1);
        {
            let (lf, o) = (Arc::clone(&life), op.clone());
            let mut control = self.control;
            threads.push(spawn_named("flockd-control", move || {
                super::priority::raise_current(super::priority::RtThread::Control);
                guarded("flockd-control", &lf, &o, true, || {
                    run_thread(&mut control, &mut RealPacer::new(clock.as_ref(), &lf));
                    let _ = tx.send(control.stats().summary());
                    drop(control); // hangs up the recorder feed
                })
            })?);
        }
        Ok(DaemonHandle {
            counters: self.wiring.counters(),
            life,
            operator: op,
            threads,
            control_summary: Some(rx),
        })
    }
}

/// The control shell and the dongle lanes' shells, as the threads hand them back.
pub type Shells<B> = (ControlShell, Vec<RadioShell<DongleLane<B>>>);

/// The daemon's threads running under virtual time ([`Daemon::spawn_virtual`]).
pub struct VirtualRun<B: UsbBackend> {
    control: JoinHandle<ControlShell>,
    radios: Vec<JoinHandle<RadioShell<DongleLane<B>>>>,
}

impl<B: UsbBackend> std::fmt::Debug for VirtualRun<B> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VirtualRun")
            .field("radios", &self.radios.len())
            .finish()
    }
}

impl<B: UsbBackend> VirtualRun<B> {
    /// Wait for the threads (after `VirtualTime::run` returned) and take their shells back.
    pub fn join(self) -> Result<Shells<B>, RuntimeError> {
        let control = self
            .control
            .join()
            .map_err(|_| RuntimeError::Internal("control thread panicked"))?;
        let mut radios = Vec::with_capacity(self.radios.len());
        for h in self.radios {
            radios.push(
                h.join()
                    .map_err(|_| RuntimeError::Internal("radio thread panicked"))?,
            );
        }
        Ok((control, radios))
    }
}

impl<B: UsbBackend + Send + 'static> Daemon<B> {
    /// Start the control and dongle-lane threads — the same thread bodies as [`Self::spawn`] —
    /// under virtual time: lane `i` reads `lane_clocks[i]`, the control thread the global clock
    /// of `vt`. Drive them with `VirtualTime::run`, then [`VirtualRun::join`]. `udp://` lanes, a
    /// mocap source and a recorder thread cannot run in virtual time.
    pub fn spawn_virtual(
        self,
        vt: &Arc<super::vtime::VirtualTime>,
        lane_clocks: Vec<flocktime::SimClock>,
    ) -> Result<VirtualRun<B>, RuntimeError> {
        if self.udp.is_some()
            || !self.remote.is_empty()
            || self.mocap.is_some()
            || self.recorder.is_some()
        {
            return Err(RuntimeError::Internal(
                "virtual time runs dongle lanes only (no udp:// links, mocap source or recorder thread)",
            ));
        }
        if lane_clocks.len() != self.radios.len() {
            return Err(RuntimeError::Internal(
                "one simulated clock per dongle lane",
            ));
        }
        let mut control = self.control;
        let mut pacer = vt.register(super::shell::Shell::bell(&control).clone(), None);
        let control = std::thread::Builder::new()
            .name("flockd-control".into())
            .spawn(move || {
                run_thread(&mut control, &mut pacer);
                control
            })
            .map_err(|e| RuntimeError::Spawn("flockd-control".into(), e.kind()))?;
        let mut radios = Vec::with_capacity(self.radios.len());
        for (i, (mut shell, clock)) in self.radios.into_iter().zip(lane_clocks).enumerate() {
            let mut pacer = vt.register(super::shell::Shell::bell(&shell).clone(), Some(clock));
            let name = format!("flockd-radio-{i}");
            radios.push(
                std::thread::Builder::new()
                    .name(name.clone())
                    .spawn(move || {
                        run_thread(&mut shell, &mut pacer);
                        shell
                    })
                    .map_err(|e| RuntimeError::Spawn(name, e.kind()))?,
            );
        }
        Ok(VirtualRun { control, radios })
    }
}

/// A running daemon.
#[derive(Debug)]
pub struct DaemonHandle {
    counters: Arc<super::wires::Counters>,
    life: Arc<Lifecycle>,
    operator: OperatorPort,
    threads: Vec<(String, JoinHandle<()>)>,
    control_summary: Option<crossbeam::channel::Receiver<super::stats::LoopSummary>>,
}

/// What a finished daemon reports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DaemonReport {
    /// Why it ended.
    pub reason: ExitReason,
    /// Control loop statistics at the end (absent if the control thread died).
    pub loop_stats: Option<super::stats::LoopSummary>,
    /// Threads that panicked.
    pub panicked: Option<String>,
    /// The run folder, if the flight was recorded.
    pub run_dir: Option<std::path::PathBuf>,
}

impl DaemonHandle {
    /// The operator's port.
    pub fn operator(&self) -> &OperatorPort {
        &self.operator
    }

    /// The shared counters (mocap frames, dropped records).
    pub fn counters(&self) -> &super::wires::Counters {
        &self.counters
    }

    /// Stop every thread and join them (control first, so the recorder sees the hang-up).
    pub fn shutdown(mut self) -> DaemonReport {
        let reason = if self.life.panicked().is_some() {
            ExitReason::Panic
        } else if self.life.exit_requested() {
            ExitReason::Quit
        } else {
            ExitReason::Stopped
        };
        self.life.set_control_stalled(false);
        self.life.request_stop();
        self.threads.sort_by_key(|(n, _)| n != "flockd-control");
        for (name, h) in self.threads {
            if h.join().is_err() {
                tracing::error!(thread = %name, "thread ended by a panic");
            }
        }
        let loop_stats = self.control_summary.and_then(|rx| rx.try_recv().ok());
        DaemonReport {
            reason,
            loop_stats,
            panicked: self.life.panicked(),
            run_dir: None,
        }
    }
}

/// The driver settings for dongle `sel`: inline mode only where the config allows it (a dongle
/// declared with `inline_mode: false` stays in legacy mode; an undeclared one uses inline mode
/// where its firmware has it).
pub fn driver_config(c: &Config, sel: &DongleSelector) -> DriverConfig {
    let declared = c.radio.dongles.iter().find(|d| d.selector == *sel);
    DriverConfig {
        use_inline: declared.map_or(DriverConfig::default().use_inline, |d| d.inline_mode),
        ..DriverConfig::default()
    }
}

/// Open the dongles the config's robots use (real USB). Fails with a clear error without USB.
pub fn open_dongles(
    c: &Config,
) -> Result<Vec<(DongleSelector, Crazyradio<RusbBackend>)>, RuntimeError> {
    let mut sels: Vec<DongleSelector> = Vec::new();
    // A radio node's robots have their dongles on that node.
    for r in c.robots.iter().filter(|r| r.node.is_none()) {
        if let Uri::Radio(u) = &r.uri {
            if !sels.contains(&u.dongle) {
                sels.push(u.dongle);
            }
        }
    }
    // Each used dongle's spare, if the config names one.
    let spares: Vec<DongleSelector> = c
        .radio
        .dongles
        .iter()
        .filter(|d| d.spare_for.is_some_and(|p| sels.contains(&p)))
        .map(|d| d.selector)
        .collect();
    sels.extend(spares);
    let mut out = Vec::with_capacity(sels.len());
    for sel in sels {
        let backend = match &sel {
            DongleSelector::Index(i) => RusbBackend::open_nth(usize::from(*i)),
            DongleSelector::Serial(s) => RusbBackend::open_by_serial(s.as_str()),
        }
        .map_err(|e| RuntimeError::Dongle(sel.to_string(), e))?;
        let radio = Crazyradio::open(backend, driver_config(c, &sel))
            .map_err(|e| RuntimeError::Dongle(sel.to_string(), e))?;
        tracing::info!(dongle = %sel, kind = ?radio.kind(), version = %radio.version(), inline = ?radio.inline_mode(), "dongle opened");
        out.push((sel, radio));
    }
    Ok(out)
}

/// The mocap source a config names, stamping with `clock`.
pub fn mocap_source(
    c: &Config,
    clock: flocktime::SystemClock,
) -> Result<Box<dyn vicon::MocapSource + Send>, RuntimeError> {
    match &c.mocap.source {
        MocapKind::ViconUdp {
            bind,
            allowed_sender,
            allowed_port,
        } => {
            if allowed_sender.is_none() {
                tracing::warn!(
                    bind = %bind,
                    "mocap.accept_any_sender: true -- datagrams from ANY sender are believed: any \
                     process that can reach this port steers the UAVs"
                );
            }
            let cfg = vicon::udp::source::UdpSourceConfig {
                bind: *bind,
                // Named in the config (never derived from the bind address); None only with
                // mocap.accept_any_sender: true.
                sender_ip: *allowed_sender,
                sender_port: *allowed_port,
                guard: vicon::integrity::GuardConfig {
                    frame_period: quality_config(c).frame_period,
                    ..Default::default()
                },
            };
            let mut src = vicon::udp::source::UdpObjectSource::bind(cfg, clock)
                .map_err(|e| RuntimeError::Mocap(bind_advice(*bind, &e)))?;
            // A frame split over several datagrams is complete once every UAV's body is in.
            let names: Vec<vicon::BodyName> = c
                .robots
                .iter()
                .filter_map(|r| vicon::BodyName::from_str(&r.mocap_name).ok())
                .collect();
            src.set_expected_bodies(&names);
            Ok(Box::new(src))
        }
        MocapKind::ViconDataStream { server } => {
            let cfg = vicon::ds::client::DataStreamConfig {
                server: *server,
                ..vicon::ds::client::DataStreamConfig::default()
            };
            Ok(Box::new(vicon::ds::client::DataStreamSource::new(cfg, clock)))
        }
        MocapKind::Sim => Err(RuntimeError::Mocap(
            "mocap kind `sim` is for `flockd sim`; `flockd run` needs vicon-udp or vicon-datastream"
                .into(),
        )),
        MocapKind::Replay { file } => Ok(Box::new(
            vicon::capture::PacedReplay::open(file, clock).map_err(|e| {
                RuntimeError::Mocap(format!("replay capture {}: {e}", file.display()))
            })?,
        )),
    }
}

/// Why the mocap socket could not be bound to `bind`, and what to do.
fn bind_advice(bind: std::net::SocketAddr, e: &vicon::Error) -> String {
    let advice = match e {
        vicon::Error::Io(io) => match io.kind() {
            std::io::ErrorKind::AddrInUse => format!(
                ": another program (another flockd, `flockd world`, a Vicon tool) already receives on UDP port {}; stop it or change mocap.bind",
                bind.port()
            ),
            std::io::ErrorKind::AddrNotAvailable => {
                ": this machine has no such address; use one of its own (e.g. 0.0.0.0 with mocap.allowed_sender) in mocap.bind".to_owned()
            }
            std::io::ErrorKind::PermissionDenied => {
                ": ports below 1024 need privileges; Tracker's default is 51001".to_owned()
            }
            _ => String::new(),
        },
        _ => String::new(),
    };
    format!("cannot receive on UDP {bind}: {e}{advice}")
}
