//! Wiring of the live daemon: [`Daemon::build`] turns a validated config plus injected seams (a
//! `Clock`, opened dongles over any `UsbBackend`, a `MocapSource`) into the thread cores — one
//! radio core per dongle, one UDP core for `udp://` robots, the control core, the mocap source and
//! the recorder feed — and checks the radio budget with the dongle kinds actually detected.
//! [`Daemon::spawn`] starts the named threads (each body under `catch_unwind`: a panicking control
//! thread kills, any other panicking thread lands the swarm) and [`DaemonHandle::shutdown`] stops
//! and joins them in order. The same cores run in lock-step under a `SimClock` in
//! [`super::lockstep`]. [`open_dongles`] and [`mocap_source`] build the real seams.

use std::panic::AssertUnwindSafe;
use std::path::PathBuf;
use std::sync::Arc;
use std::thread::JoinHandle;

use flocktime::Clock;
use radio::crtp::intent::ProtocolVersion;
use radio::dongle::{Crazyradio, DriverConfig, RadioTarget, RateCode, RusbBackend, UsbBackend};
use radio::link::budget::PoseMode;
use radio::link::scheduler::SchedulerConfig;
use radio::link::udp::UdpLink;
use radio::link::{LinkConfig, StatsConfig};
use radio::uri::{DongleSelector, Uri};

use super::control::{run_control_thread, ControlCore, ControlSettings, Route, Trigger};
use super::mocap::run_mocap_thread;
use super::radio::{run_radio_thread, LinkSpec, RadioCore};
use super::recorder::{record_channel, run_recorder_thread, template_frame, RecordReceiver};
use super::shared::{ExitReason, Shared};
use super::udp::{run_udp_thread, UdpCore, UdpPeer};
use super::RuntimeError;
use crate::config::{Config, DongleInfo, DongleKind, MocapSource as MocapKind, PoseStreaming};
use crate::record::run::RunMeta;

/// Options of a live run.
#[derive(Debug, Clone)]
pub struct DaemonOptions {
    /// How the control loop is woken.
    pub trigger: Trigger,
    /// Run folder to record into (`None`: no recording).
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
        }
    }
}

/// The pose-quality settings for a config (live: the default 200 Hz frame period, which the
/// stream's own rate overrides when the source reports one; frozen-tracker detection on).
pub fn quality_config(c: &Config) -> vicon::QualityConfig {
    crate::ground::quality_config(c, vicon::QualityConfig::default().frame_period, true)
}

/// The recorder's feed, run folder and edge list.
pub(crate) type RecorderParts = (RecordReceiver, PathBuf, RunMeta, String);

/// Every daemon thread's core, built and not yet running.
pub struct Daemon<B: UsbBackend> {
    pub(crate) shared: Arc<Shared>,
    pub(crate) control: ControlCore,
    pub(crate) radios: Vec<RadioCore<B>>,
    pub(crate) udp: Option<UdpCore>,
    pub(crate) mocap: Option<Box<dyn vicon::MocapSource + Send>>,
    pub(crate) recorder: Option<RecorderParts>,
    pub(crate) clock: Arc<dyn Clock>,
    pub(crate) trigger: Trigger,
}

impl<B: UsbBackend> std::fmt::Debug for Daemon<B> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Daemon")
            .field("radios", &self.radios.len())
            .field("udp", &self.udp.is_some())
            .finish()
    }
}

/// The radio budget with the dongles as detected, or the reason take-off is refused.
fn budget_refusal<B: UsbBackend>(
    c: &Config,
    dongles: &[(DongleSelector, Crazyradio<B>)],
) -> Option<String> {
    let mut radio_cfg = c.radio.clone();
    radio_cfg.dongles = dongles
        .iter()
        .map(|(sel, r)| DongleInfo {
            selector: *sel,
            kind: match r.kind() {
                radio::dongle::DongleKind::CrazyradioPa => DongleKind::CrazyradioPa,
                radio::dongle::DongleKind::Crazyradio2 => DongleKind::Crazyradio2,
            },
            inline_mode: r.inline_mode() != radio::dongle::InlineMode::Off,
        })
        .collect();
    let reports = crate::config::analysis::radio_budget(&radio_cfg, &c.robots);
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

impl<B: UsbBackend> Daemon<B> {
    /// Build every core for `c`. `dongles` are opened radios with the selector the config's
    /// URIs use; `mocap` is the pose source (`None`: frames are published into
    /// `shared().mocap` by someone else, e.g. a lock-step harness). `udp://` robots get UDP links.
    pub fn build(
        c: &Config,
        clock: Arc<dyn Clock>,
        dongles: Vec<(DongleSelector, Crazyradio<B>)>,
        mocap: Option<Box<dyn vicon::MocapSource + Send>>,
        opts: &DaemonOptions,
    ) -> Result<Self, RuntimeError> {
        let now = clock.now();
        let n = c.robots.len();
        let names: Vec<String> = c.robots.iter().map(|r| r.name.clone()).collect();
        let toc_cache = Arc::new(super::toc_cache::TocCache::new(opts.toc_cache_dir.clone()));
        let fw_params: Vec<Vec<(String, f64)>> =
            c.robots.iter().map(|r| r.firmware_params.clone()).collect();
        let takeoff_refusal = budget_refusal(c, &dongles);
        let udp_index = dongles.len();
        let mut routes = Vec::with_capacity(n);
        let mut per_radio: Vec<Vec<LinkSpec>> = vec![Vec::new(); dongles.len()];
        let mut udp_peers = Vec::new();
        let stats = StatsConfig {
            link_lost_after: c.radio.link_lost_timeout,
            arc: DriverConfig::default().arc,
            ..StatsConfig::default()
        };
        for (i, r) in c.robots.iter().enumerate() {
            match &r.uri {
                Uri::Radio(u) => {
                    let d = dongles
                        .iter()
                        .position(|(sel, _)| *sel == u.dongle)
                        .ok_or_else(|| RuntimeError::NoDongleFor {
                            robot: r.name.clone(),
                            dongle: u.dongle.to_string(),
                        })?;
                    let specs = per_radio
                        .get_mut(d)
                        .ok_or(RuntimeError::Internal("dongle index"))?;
                    routes.push(Route {
                        radio: d,
                        link: specs.len(),
                        cf_id: u.address.cf_id(),
                    });
                    specs.push(LinkSpec {
                        uav: i,
                        target: RadioTarget {
                            channel: u.channel.get(),
                            rate: RateCode::from(u.rate),
                            address: u.address.bytes(),
                        },
                        link: LinkConfig {
                            safelink: u.safelink,
                            stats,
                            ..LinkConfig::default()
                        },
                    });
                }
                Uri::Udp(u) => {
                    let link = UdpLink::connect(&format!("{}:{}", u.host, u.port))
                        .map_err(|e| RuntimeError::Udp(r.name.clone(), e))?;
                    routes.push(Route {
                        radio: udp_index,
                        link: udp_peers.len(),
                        cf_id: 0,
                    });
                    udp_peers.push(UdpPeer { uav: i, link });
                }
                other => {
                    return Err(RuntimeError::UnsupportedUri {
                        robot: r.name.clone(),
                        uri: format!("{other:?}"),
                    })
                }
            }
        }
        let n_threads = dongles.len() + usize::from(!udp_peers.is_empty());
        let shared = Arc::new(Shared::new(n, n_threads));
        let pose_mode = match c.radio.pose_streaming {
            PoseStreaming::PackedBroadcast => PoseMode::PackedPose,
            PoseStreaming::Unicast => PoseMode::None,
        };
        let mut radios = Vec::with_capacity(dongles.len());
        for (d, ((_, radio), specs)) in dongles.into_iter().zip(per_radio.iter()).enumerate() {
            let first = specs.first().map(|s| s.target);
            let sched = SchedulerConfig {
                max_links: specs.len().max(1),
                broadcast_repeats: c.radio.broadcast_repeats,
                pose_mode,
                broadcast_channel: first.map_or(80, |t| t.channel),
                broadcast_rate: first.map_or(RateCode::R2M, |t| t.rate),
                pair_broadcasts: radio.pairs_in_one_transfer(),
                ..SchedulerConfig::default()
            };
            radios.push(
                RadioCore::new(d, radio, specs, sched, opts.proto, &names, now)
                    .map_err(RuntimeError::Radio)?
                    .with_services(Arc::clone(&toc_cache), &fw_params),
            );
        }
        let udp = if udp_peers.is_empty() {
            None
        } else {
            Some(
                UdpCore::new(udp_index, udp_peers, opts.proto, c.radio.link_lost_timeout)
                    .map_err(RuntimeError::Radio)?
                    .with_services(Arc::clone(&toc_cache), &fw_params, &names),
            )
        };
        let mut links_per_radio: Vec<usize> = per_radio.iter().map(Vec::len).collect();
        if let Some(u) = &udp {
            let _ = u;
            links_per_radio.push(routes.iter().filter(|r| r.radio == udp_index).count());
        }
        let rate = u64::from(c.controller.rate_hz.get());
        let div = |hz: u32| rate.checked_div(u64::from(hz)).unwrap_or(1).max(1);
        let mut ground = crate::ground::ground_station(c, quality_config(c), now)
            .map_err(|e| RuntimeError::Ground(e.to_string()))?;
        let settings = ControlSettings {
            mocap_names: c.robots.iter().map(|r| r.mocap_name.clone()).collect(),
            names,
            routes,
            links_per_radio,
            link_lost_action: c.failsafe.link_lost_action,
            proto: opts.proto,
            setpoint_every: div(c.radio.setpoint_rate_hz.get()),
            pose_every: if pose_mode == PoseMode::None {
                0
            } else {
                div(c.radio.pose_rate_hz.get())
            },
            status_every: (rate / 10).max(1),
            period: c.controller.rate_hz.period(),
            takeoff_refusal,
        };
        let (sender, recorder) = match &opts.record_dir {
            Some(dir) => {
                let rec = ground.step(now, &[]).record.clone();
                let t = template_frame(&rec, ground.last_inputs());
                // A fresh pipeline: the probe step above must not count as the first tick.
                ground = crate::ground::ground_station(c, quality_config(c), now)
                    .map_err(|e| RuntimeError::Ground(e.to_string()))?;
                let (tx, rx) = record_channel(&t, opts.record_capacity);
                (Some(tx), Some((rx, dir.clone())))
            }
            None => (None, None),
        };
        let control = ControlCore::new(ground, settings, sender, now);
        let recorder = recorder.map(|(rx, dir)| {
            let leader = c.graph.leader_m();
            let meta = RunMeta {
                names: c.robots.iter().map(|r| r.name.clone()).collect(),
                edges: control.edges().to_vec(),
                offsets_xy_m: c
                    .robots
                    .iter()
                    .map(|r| [r.offset_m.x, r.offset_m.y])
                    .collect(),
                leader_xy_m: [leader.x, leader.y],
                push: None,
                title: "live".to_owned(),
                t0: now,
            };
            let text = opts.config_text.clone().unwrap_or_else(|| {
                "# the config text was not available to the daemon\n".to_owned()
            });
            (rx, dir, meta, text)
        });
        Ok(Daemon {
            shared,
            control,
            radios,
            udp,
            mocap,
            recorder,
            clock,
            trigger: opts.trigger,
        })
    }

    /// The shared state (commands, kill, status).
    pub fn shared(&self) -> Arc<Shared> {
        Arc::clone(&self.shared)
    }

    /// The radio cores (tests reach the emulated dongles through them).
    pub fn radios_mut(&mut self) -> &mut [RadioCore<B>] {
        &mut self.radios
    }
}

fn guarded(name: &str, shared: &Arc<Shared>, is_control: bool, body: impl FnOnce()) {
    if std::panic::catch_unwind(AssertUnwindSafe(body)).is_err() {
        shared.on_panic(name, is_control);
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

impl<B: UsbBackend + Send + 'static> Daemon<B> {
    /// Start the threads.
    pub fn spawn(self) -> Result<DaemonHandle, RuntimeError> {
        let shared = self.shared;
        let clock = self.clock;
        let mut threads = Vec::new();
        for core in self.radios {
            let (sh, ck) = (Arc::clone(&shared), Arc::clone(&clock));
            let name = format!("flockd-radio-{}", threads.len());
            let n2 = name.clone();
            threads.push(spawn_named(&name, move || {
                super::priority::raise_current(super::priority::RtThread::Radio);
                guarded(&n2, &sh, false, || {
                    run_radio_thread(core, &sh, ck.as_ref());
                })
            })?);
        }
        if let Some(core) = self.udp {
            let (sh, ck) = (Arc::clone(&shared), Arc::clone(&clock));
            threads.push(spawn_named("flockd-udp", move || {
                super::priority::raise_current(super::priority::RtThread::Radio);
                guarded("flockd-udp", &sh, false, || {
                    run_udp_thread(core, &sh, ck.as_ref())
                })
            })?);
        }
        if let Some(src) = self.mocap {
            let sh = Arc::clone(&shared);
            threads.push(spawn_named("flockd-mocap", move || {
                super::priority::raise_current(super::priority::RtThread::Mocap);
                guarded("flockd-mocap", &sh, false, || {
                    run_mocap_thread(src, &sh);
                })
            })?);
        }
        if let Some((rx, dir, meta, text)) = self.recorder {
            let sh = Arc::clone(&shared);
            threads.push(spawn_named("flockd-recorder", move || {
                guarded("flockd-recorder", &sh, false, || match run_recorder_thread(
                    rx, &dir, meta, &text,
                ) {
                    Ok(s) => {
                        tracing::info!(dir = %s.dir.display(), ticks = s.ticks, "run recorded")
                    }
                    Err(e) => {
                        tracing::error!(error = %e, "recorder failed; landing");
                        sh.command(crate::mission::OperatorCommand::Land);
                    }
                })
            })?);
        }
        let control_slot;
        {
            let (sh, ck) = (Arc::clone(&shared), Arc::clone(&clock));
            let control = self.control;
            let trigger = self.trigger;
            let (tx, rx) = crossbeam::channel::bounded(1);
            control_slot = Some(rx);
            threads.push(spawn_named("flockd-control", move || {
                super::priority::raise_current(super::priority::RtThread::Control);
                guarded("flockd-control", &sh, true, || {
                    let core = run_control_thread(control, &sh, ck.as_ref(), trigger);
                    let _ = tx.send(core.stats().summary());
                    drop(core); // hangs up the recorder feed
                })
            })?);
        }
        Ok(DaemonHandle {
            shared,
            threads,
            control_summary: control_slot,
        })
    }
}

/// A running daemon.
#[derive(Debug)]
pub struct DaemonHandle {
    shared: Arc<Shared>,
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
}

impl DaemonHandle {
    /// The shared state.
    pub fn shared(&self) -> &Arc<Shared> {
        &self.shared
    }

    /// Stop every thread and join them (control first, so the recorder sees the hang-up).
    pub fn shutdown(mut self) -> DaemonReport {
        let reason = if self.shared.panicked().is_some() {
            ExitReason::Panic
        } else if self.shared.exit_requested() {
            ExitReason::Quit
        } else {
            ExitReason::Stopped
        };
        self.shared.set_control_stalled(false);
        self.shared.request_stop();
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
            panicked: self.shared.panicked(),
        }
    }
}

/// Open the dongles the config's robots use (real USB). Fails with a clear error without USB.
pub fn open_dongles(
    c: &Config,
) -> Result<Vec<(DongleSelector, Crazyradio<RusbBackend>)>, RuntimeError> {
    let mut sels: Vec<DongleSelector> = Vec::new();
    for r in &c.robots {
        if let Uri::Radio(u) = &r.uri {
            if !sels.contains(&u.dongle) {
                sels.push(u.dongle);
            }
        }
    }
    let mut out = Vec::with_capacity(sels.len());
    for sel in sels {
        let backend = match &sel {
            DongleSelector::Index(i) => RusbBackend::open_nth(usize::from(*i)),
            DongleSelector::Serial(s) => RusbBackend::open_by_serial(s.as_str()),
        }
        .map_err(|e| RuntimeError::Dongle(sel.to_string(), e))?;
        let radio = Crazyradio::open(backend, DriverConfig::default())
            .map_err(|e| RuntimeError::Dongle(sel.to_string(), e))?;
        tracing::info!(dongle = %sel, kind = ?radio.kind(), version = %radio.version(), "dongle opened");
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
        } => {
            let cfg = vicon::udp::source::UdpSourceConfig {
                bind: *bind,
                sender_ip: allowed_sender.unwrap_or(bind.ip()),
                sender_port: None,
            };
            Ok(Box::new(
                vicon::udp::source::UdpObjectSource::bind(cfg, clock)
                    .map_err(|e| RuntimeError::Mocap(e.to_string()))?,
            ))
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
        MocapKind::Replay { file } => Err(RuntimeError::Mocap(format!(
            "mocap kind `replay` ({}) is for `flockd replay`",
            file.display()
        ))),
    }
}
