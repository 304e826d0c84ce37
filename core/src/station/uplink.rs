//! Step 5, the uplink: what goes to which radio lane this tick, as ready CRTP frames. Per UAV a
//! legacy RPYT setpoint on setpoint ticks; per lane the measured poses of the UAVs whose data is
//! fresh on pose ticks — packed two to a broadcast packet (localization port 6 ch 1, type 9), or
//! one external-pose packet (type 8) per link in unicast mode; and the emergency-stop frames the
//! radio lanes send on a kill. The simulator, the live control thread and replay all build their
//! radio batches here, so the bytes a simulation flies are the bytes a lab flies. Pure and
//! allocation-free after [`Uplink::new`].

use crtp::commander::RpytSetpoint;
use crtp::generic::{MilliVec3, NotifySetpointStop};
use crtp::intent::{HlIntent, ProtocolVersion, SafetyIntent, SetpointIntent};
use crtp::localization::{ExtPose, ExtPosePacked, LocGeneric, PackedPoseItem};
use crtp::quat::{CompressedQuat, Quat};
use crtp::supervisor::SupervisorState;
use crtp::{CrtpError, CrtpPacket, Frame};
use flocktime::Instant;

use crate::control::tick::{UavRecord, UavStatus};
use crate::control::Command;

/// Where one UAV's packets go.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Route {
    /// Radio lane (one per dongle, plus one for `udp://` links).
    pub lane: usize,
    /// Link index within that lane.
    pub link: usize,
    /// The Crazyflie's id in packed pose broadcasts (the last byte of its radio address).
    pub cf_id: u8,
}

/// How measured poses reach the Crazyflies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoseStream {
    /// Not at all.
    Off,
    /// Packed broadcasts, two poses per packet (cflib `send_extpose` packed form).
    PackedBroadcast,
    /// One external-pose packet per Crazyflie, acked.
    Unicast,
}

/// Fixed settings of the uplink.
#[derive(Debug, Clone, PartialEq)]
pub struct UplinkConfig {
    /// Per UAV (config order): where its packets go.
    pub routes: Vec<Route>,
    /// Links per lane.
    pub links_per_lane: Vec<usize>,
    /// The Crazyflies' CRTP protocol version (chooses wire forms).
    pub proto: ProtocolVersion,
    /// A setpoint every this many control ticks.
    pub setpoint_every: u64,
    /// Poses every this many control ticks.
    pub pose_every: u64,
    /// Pose streaming.
    pub pose: PoseStream,
    /// Per lane: it can send no-ack broadcasts (a Crazyradio PA before 99.55 and `udp://` peers
    /// cannot); packed poses go unicast (one external pose per Crazyflie) on a lane that cannot.
    pub lane_broadcast: Vec<bool>,
}

/// What one radio lane gets from one control tick. Indices are link indices of that lane.
#[derive(Debug, Default, PartialEq)]
pub struct RadioBatch {
    /// The control tick that built it (counts from 0).
    pub tick: u64,
    /// The tick's time.
    pub created: Instant,
    /// The kill epoch the control core had seen: a lane drops batches older than its newest kill.
    pub kill_epoch: u64,
    /// A new setpoint per link, if one is due this tick.
    pub setpoints: Vec<Option<Frame>>,
    /// A unicast pose packet per link, if due (unicast streaming).
    pub poses: Vec<Option<Frame>>,
    /// An acked one-off command per link (queued behind setpoints: an HL stop after a
    /// notify-setpoint-stop, an arm request at take-off).
    pub commands: Vec<Option<Frame>>,
    /// Pose broadcasts (packed streaming); empty when none are due.
    pub broadcasts: Vec<Frame>,
    /// Per link its will: the frames a radio node sends it if this ground station falls
    /// silent in flight (its onboard landing: the HL land, then the notify-setpoint-stop);
    /// `None` while it does not fly. State, not traffic: every batch carries the current ones,
    /// a local lane ignores them, and the run record does not keep them.
    pub wills: Vec<Option<[Frame; 2]>>,
}

/// `clone_from` reuses the target's vectors: the control thread publishes and each radio thread
/// reads a batch every tick through `clone_from`, which a derived `Clone` would turn into four
/// allocations per copy.
impl Clone for RadioBatch {
    fn clone(&self) -> Self {
        RadioBatch {
            tick: self.tick,
            created: self.created,
            kill_epoch: self.kill_epoch,
            setpoints: self.setpoints.clone(),
            poses: self.poses.clone(),
            commands: self.commands.clone(),
            broadcasts: self.broadcasts.clone(),
            wills: self.wills.clone(),
        }
    }

    fn clone_from(&mut self, source: &Self) {
        self.tick = source.tick;
        self.created = source.created;
        self.kill_epoch = source.kill_epoch;
        self.setpoints.clone_from(&source.setpoints);
        self.poses.clone_from(&source.poses);
        self.commands.clone_from(&source.commands);
        self.broadcasts.clone_from(&source.broadcasts);
        self.wills.clone_from(&source.wills);
    }
}

impl RadioBatch {
    /// An empty batch for `links` links, with room for every broadcast it can carry.
    pub fn with_links(links: usize) -> Self {
        RadioBatch {
            tick: 0,
            created: Instant::ZERO,
            kill_epoch: 0,
            setpoints: vec![None; links],
            poses: vec![None; links],
            commands: vec![None; links],
            wills: vec![None; links],
            // Pose packets, plus one group HL land per link (onboard landings).
            broadcasts: Vec::with_capacity(links.div_ceil(ExtPosePacked::MAX_ITEMS) + links),
        }
    }

    /// True when the batch carries nothing.
    pub fn is_empty(&self) -> bool {
        self.setpoints.iter().all(Option::is_none)
            && self.poses.iter().all(Option::is_none)
            && self.commands.iter().all(Option::is_none)
            && self.broadcasts.is_empty()
    }

    /// The batch's frames in a canonical byte form (for the run record and replay): per link a
    /// length byte and the setpoint, a length byte and the unicast pose, a length byte and the
    /// command, then the broadcast count and each broadcast with its length. Appends to `out`.
    pub fn encode_into(&self, out: &mut Vec<u8>) {
        let put = |out: &mut Vec<u8>, f: Option<&Frame>| match f {
            Some(f) => {
                out.push(f.len() as u8);
                out.extend_from_slice(f.bytes());
            }
            None => out.push(0),
        };
        out.extend_from_slice(&self.kill_epoch.to_le_bytes());
        out.push(u8::try_from(self.setpoints.len()).unwrap_or(u8::MAX));
        for ((sp, pose), cmd) in self.setpoints.iter().zip(&self.poses).zip(&self.commands) {
            put(out, sp.as_ref());
            put(out, pose.as_ref());
            put(out, cmd.as_ref());
        }
        out.push(u8::try_from(self.broadcasts.len()).unwrap_or(u8::MAX));
        for b in &self.broadcasts {
            put(out, Some(b));
        }
    }
}

/// Why the uplink could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum UplinkError {
    /// A route names a lane or link that does not exist.
    #[error("UAV {uav}: route to lane {lane} link {link} does not exist")]
    BadRoute {
        /// UAV index.
        uav: usize,
        /// Lane.
        lane: usize,
        /// Link.
        link: usize,
    },
    /// An emergency-stop frame does not encode (a bug).
    #[error("emergency stop does not encode: {0}")]
    Encode(CrtpError),
}

/// The emergency-stop frames for `proto`: the unicast in the firmware's own form and the
/// broadcast in the legacy localization form (port 6 type 3) that every firmware since 2020
/// accepts, so a kill stops a Crazyflie whatever protocol version it runs.
pub fn estop_frames(proto: ProtocolVersion) -> Result<(Frame, Frame), CrtpError> {
    let uni = SafetyIntent::EmergencyStop.encode(proto)?.to_frame()?;
    let legacy = SafetyIntent::EmergencyStop
        .encode(ProtocolVersion(11))?
        .to_frame()?;
    Ok((uni, legacy))
}

/// The frame that follows every e-stop to every link: a zero-thrust legacy RPYT setpoint (port 3,
/// obeyed by every protocol version). From 2023.06 the e-stop itself only takes effect at the
/// supervisor's next update, which runs at 25 Hz (bitcraze/crazyflie-firmware
/// src/modules/src/supervisor.c, `RATE_SUPERVISOR`), so the motors could run for up to 40 ms
/// more; a zero thrust reaches the motors at the next 1 kHz stabilizer step instead
/// (src/modules/src/controller/controller_pid.c: thrust 0 → all outputs 0; motors then at
/// `powerDist.idleThrust`, 0 on brushed builds). On a thrust-locked or e-stopped Crazyflie it
/// changes nothing.
pub fn motors_off_frame() -> Result<Frame, CrtpError> {
    setpoint_frame(&Command::default(), ProtocolVersion::LATEST)
}

/// True when `payload` (as a Crazyflie receives it, link bits as sent) is an emergency stop in
/// the form of `proto`.
pub fn is_estop(payload: &[u8], proto: ProtocolVersion) -> bool {
    let Ok((f, _)) = estop_frames(proto) else {
        return false;
    };
    match (payload.split_first(), f.bytes().split_first()) {
        (Some((h, rest)), Some((eh, erest))) => (h & 0xF3) == (eh & 0xF3) && rest == erest,
        _ => false,
    }
}

/// The legacy RPYT setpoint frame for a controller command (the codec applies the wire
/// negations).
pub fn setpoint_frame(c: &Command, proto: ProtocolVersion) -> Result<Frame, CrtpError> {
    let sp = RpytSetpoint {
        roll_deg: c.roll_deg as f32,
        pitch_deg: c.pitch_deg as f32,
        yaw_rate_dps: c.yaw_rate_dps as f32,
        thrust_pwm: c.thrust_pwm,
    };
    SetpointIntent::Rpyt(sp).encode(proto)?.to_frame()
}

fn crtp_quat(q: &vicon::Quat) -> Quat {
    Quat {
        x: q.x as f32,
        y: q.y as f32,
        z: q.z as f32,
        w: q.w as f32,
    }
}

fn mm(v: f64) -> i16 {
    (v * 1000.0).round().clamp(-32768.0, 32767.0) as i16
}

/// What the low-level setpoint stream carries this tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SetpointMode {
    /// The controller's commands (flying, or the zero-thrust unlock of a take-off).
    Commands,
    /// Notify-setpoint-stop, on every setpoint tick, for a while after a flight ends: it hands
    /// the Crazyflie to its high-level commander (whose output on the ground is motors off), so
    /// that the low-level setpoint stream can stop without the commander watchdog levelling it
    /// out and locking it while its supervisor still counts it as flying (2 s after the thrust
    /// drops): `crazyflie-firmware:src/modules/src/supervisor.c` ~l.278-300,
    /// `crtp_commander.c`/`commander.c` `commanderRelaxPriority` (crtp-crazyradio.md §0.3, §6.3).
    Handover,
    /// Nothing: on the ground before a flight, or killed.
    Silent,
}

/// One-off commands this tick, per UAV as its link status says.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct OneOff {
    /// A high-level-commander STOP to every group, right after the handover's first
    /// notify-setpoint-stop: firmware up to 2023.06 *disables* the HL planner on a low-level
    /// setpoint, so after the relax it has no setpoint source and the watchdog still locks it;
    /// a STOP restarts the planner's motors-off output (`crazyflie-firmware@2023.06:
    /// src/modules/src/commander.c` ~l.89; harmless on later releases, where the planner is
    /// merely stopped).
    pub hl_stop: bool,
    /// An arm request to every UAV whose build requires arming (supervisor bit 2, auto-armed,
    /// clear: brushless Crazyflie 2.1 / Bolt; crtp-crazyradio.md §0.9) or whose supervisor state
    /// is not known yet (its telemetry block may still be starting; an auto-armed build ignores
    /// the request), whatever its armed bit says (telemetry is up to 100 ms old, and a landed
    /// Crazyflie disarms itself 3 s after touchdown), in the form its protocol version takes
    /// (supervisor port from 12, platform port before).
    pub arm: bool,
}

/// The notify-setpoint-stop frame (port 7 ch 1, the same in every protocol version).
pub fn notify_stop_frame() -> Result<Frame, CrtpError> {
    CrtpPacket::from_message(&NotifySetpointStop { remain_valid_ms: 0 })?.to_frame()
}

/// How often the landing handover's pair (HL land, then notify-setpoint-stop) is queued again,
/// and how many times in all (a link that drops and relinks may lose its queue; duplicates are
/// harmless: the planner refuses a land while landing, and a second relax changes nothing).
pub const ONBOARD_REPEAT: flocktime::Duration = flocktime::Duration::from_millis(200);
/// See [`ONBOARD_REPEAT`].
pub const ONBOARD_REPEATS: u8 = 5;

/// The HL land is also broadcast to the handed-over Crazyflie's own group (no ack needed, so it
/// gets through a link too lossy for acked packets) this many times, one per control tick.
pub const GROUP_LAND_BROADCASTS: u8 = 20;

/// The HL group of the Crazyflie on link `link` of a lane with `links` links: its own bit when the
/// lane has at most 8 (so a group broadcast reaches it alone), else none (0 = no group; unicast
/// only, since a shared bit would start other Crazyflies' planners).
pub fn group_bit(link: usize, links: usize) -> u8 {
    if links <= 8 {
        u8::try_from(link).map_or(0, |l| 1u8.checked_shl(u32::from(l)).unwrap_or(0))
    } else {
        0
    }
}

/// One Crazyflie handed to its onboard high-level commander for a landing: no more low-level
/// setpoints (they outrank the HL commander), then, in the acked FIFO and so in this order, the
/// HL land and a notify-setpoint-stop that relaxes the commander's priority to the HL
/// commander (`commander.c` `commanderRelaxPriority`), which then lands the Crazyflie on its
/// own estimate and stops its motors when the trajectory ends (`planner.c`
/// `plan_current_goal`: a finished landing turns idle). Land first: a relax before the land
/// would hand it to an idle planner, whose setpoint is motors off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OnboardLanding {
    /// The HL land frame, in its protocol version's form (group mask 0: unicast).
    pub land: Frame,
    /// The same land to its group (broadcast), if it has one.
    pub group_land: Option<Frame>,
    /// Group broadcasts left.
    group_left: u8,
    /// The next queueing time.
    next: Instant,
    /// The next frame is the notify-setpoint-stop of the pair.
    notify_next: bool,
    /// Pairs queued so far.
    sent: u8,
}

impl OnboardLanding {
    /// A handover starting at `now` with this HL land frame (and its group form).
    pub fn new(land: Frame, group_land: Option<Frame>, now: Instant) -> Self {
        OnboardLanding {
            land,
            group_land,
            group_left: GROUP_LAND_BROADCASTS,
            next: now,
            notify_next: false,
            sent: 0,
        }
    }
}

/// Step 5.
#[derive(Debug, Clone)]
pub struct Uplink {
    cfg: UplinkConfig,
    /// Per UAV: handed to its onboard HL commander for a landing.
    onboard: Vec<Option<OnboardLanding>>,
    /// Per UAV: no setpoints for now (re-checking it after a stall).
    hold: Vec<bool>,
    /// Per UAV: its HL group mask still to be set (sent at take-off, acked).
    group_pending: Vec<u8>,
    /// Per UAV: its will (see [`RadioBatch::wills`]).
    wills: Vec<Option<[Frame; 2]>>,
    batches: Vec<RadioBatch>,
    /// Per lane: packed items waiting for a partner.
    pending: Vec<Option<PackedPoseItem>>,
    /// Frames that failed to encode (should stay 0).
    encode_errors: u64,
    notify_stop: Frame,
}

impl Uplink {
    /// The uplink for `cfg` (all storage allocated here).
    pub fn new(cfg: UplinkConfig) -> Result<Self, UplinkError> {
        for (uav, r) in cfg.routes.iter().enumerate() {
            if cfg
                .links_per_lane
                .get(r.lane)
                .map_or(true, |&n| r.link >= n)
            {
                return Err(UplinkError::BadRoute {
                    uav,
                    lane: r.lane,
                    link: r.link,
                });
            }
        }
        estop_frames(cfg.proto).map_err(UplinkError::Encode)?;
        let notify_stop = notify_stop_frame().map_err(UplinkError::Encode)?;
        Ok(Uplink {
            onboard: vec![None; cfg.routes.len()],
            hold: vec![false; cfg.routes.len()],
            group_pending: vec![0; cfg.routes.len()],
            wills: vec![None; cfg.routes.len()],
            notify_stop,
            batches: cfg
                .links_per_lane
                .iter()
                .map(|&n| RadioBatch::with_links(n))
                .collect(),
            pending: vec![None; cfg.links_per_lane.len()],
            encode_errors: 0,
            cfg,
        })
    }

    /// The settings.
    pub fn config(&self) -> &UplinkConfig {
        &self.cfg
    }

    /// Hand UAV `i` to its onboard HL commander for a landing (`Some`), or take it back
    /// (`None`: the next flight).
    pub fn set_onboard(&mut self, i: usize, o: Option<OnboardLanding>) {
        if let Some(slot) = self.onboard.get_mut(i) {
            *slot = o;
        }
    }

    /// UAV `i`'s will: its onboard landing's HL land frame (`land`, unicast form), sent by a
    /// radio node with the notify-setpoint-stop after it if this ground station falls silent;
    /// `None`: it has none (not flying, or already landing onboard).
    pub fn set_will(&mut self, i: usize, land: Option<Frame>) {
        let will = land.map(|f| [f, self.notify_stop]);
        if let Some(w) = self.wills.get_mut(i) {
            *w = will;
        }
    }

    /// Hold UAV `i`'s setpoints (`true`) until released: after a stall, nothing is commanded
    /// before its supervisor state has been read again.
    pub fn set_hold(&mut self, i: usize, hold: bool) {
        if let Some(h) = self.hold.get_mut(i) {
            *h = hold;
        }
    }

    /// Give every Crazyflie its HL group (its own bit on its lane, see [`group_bit`]) with the
    /// next free command slots: at take-off, so an onboard landing can also be broadcast to it.
    pub fn assign_groups(&mut self) {
        self.group_pending.fill(2);
    }

    /// True while UAV `i`'s setpoints are held.
    pub fn is_held(&self, i: usize) -> bool {
        self.hold.get(i).copied().unwrap_or(false)
    }

    /// True while UAV `i` is handed to its onboard HL commander.
    pub fn is_onboard(&self, i: usize) -> bool {
        self.onboard.get(i).is_some_and(Option::is_some)
    }

    /// The batches of the last [`Self::build`], one per lane.
    pub fn batches(&self) -> &[RadioBatch] {
        &self.batches
    }

    /// Frames that failed to encode so far (a bug if not 0).
    pub fn encode_errors(&self) -> u64 {
        self.encode_errors
    }

    /// Build tick `tick`'s batches at `now` from the controller's commands (as `mode` says),
    /// the tick record (the positions it used and each UAV's data health), each UAV's measured
    /// attitude, and the one-off commands due (each UAV's protocol version and supervisor bits
    /// from its link choose their forms and who needs them).
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        &mut self,
        tick: u64,
        now: Instant,
        kill_epoch: u64,
        mode: SetpointMode,
        one_off: OneOff,
        commands: &[Command],
        uavs: &[UavRecord],
        attitudes: &[vicon::Quat],
        links: &[super::LinkStatus],
    ) {
        let due_sp = tick % self.cfg.setpoint_every.max(1) == 0;
        let due_pose = self.cfg.pose != PoseStream::Off && tick % self.cfg.pose_every.max(1) == 0;
        for b in &mut self.batches {
            b.tick = tick;
            b.created = now;
            b.kill_epoch = kill_epoch;
            b.setpoints.fill(None);
            b.poses.fill(None);
            b.commands.fill(None);
            b.broadcasts.clear();
            b.wills.fill(None);
        }
        self.pending.fill(None);
        for (i, r) in self.cfg.routes.iter().enumerate() {
            let Some(b) = self.batches.get_mut(r.lane) else {
                continue;
            };
            // Only while commanding a flight: never in a kill's tick or on the ground.
            if let (Some(slot), Some(w), SetpointMode::Commands) =
                (b.wills.get_mut(r.link), self.wills.get(i), mode)
            {
                *slot = *w;
            }
            if let Some(o) = self.onboard.get_mut(i).and_then(Option::as_mut) {
                if let Some(g) = o.group_land.filter(|_| o.group_left > 0) {
                    let room = b.broadcasts.len() < b.broadcasts.capacity();
                    let can = self.cfg.lane_broadcast.get(r.lane).copied().unwrap_or(true);
                    if room && can {
                        b.broadcasts.push(g);
                        o.group_left -= 1;
                    }
                }
                // Only the handover pair (and its pose, below) from now on.
                if now >= o.next && o.sent < ONBOARD_REPEATS {
                    let f = if o.notify_next {
                        o.sent += 1;
                        o.next = now + ONBOARD_REPEAT;
                        self.notify_stop
                    } else {
                        o.land
                    };
                    o.notify_next = !o.notify_next;
                    if let Some(slot) = b.commands.get_mut(r.link) {
                        *slot = Some(f);
                    }
                }
            } else if due_sp && !self.hold.get(i).copied().unwrap_or(false) {
                if let (Some(slot), Some(c)) = (b.setpoints.get_mut(r.link), commands.get(i)) {
                    match mode {
                        SetpointMode::Commands => match setpoint_frame(c, self.cfg.proto) {
                            Ok(f) => *slot = Some(f),
                            Err(_) => self.encode_errors += 1,
                        },
                        SetpointMode::Handover => *slot = Some(self.notify_stop),
                        SetpointMode::Silent => {}
                    }
                }
            }
            let link = links.get(i).copied().unwrap_or_default();
            let proto = link.proto.map_or(self.cfg.proto, ProtocolVersion);
            let onboard = self.onboard.get(i).is_some_and(Option::is_some);
            let group = self.group_pending.get(i).copied().unwrap_or(0);
            let links_here = self.cfg.links_per_lane.get(r.lane).copied().unwrap_or(0);
            let cmd = if onboard {
                // Its HL commander is landing it: no stop (motors off in mid-air), no arming.
                None
            } else if one_off.hl_stop {
                HlIntent::Stop { group_mask: 0 }.encode(proto).ok()
            } else if one_off.arm
                && link
                    .supervisor
                    .map_or(true, |b| !SupervisorState::new(b).is_auto_armed())
            {
                SafetyIntent::Arm(true).encode(proto).ok()
            } else if group > 0 && b.commands.get(r.link).is_some_and(Option::is_none) {
                if let Some(g) = self.group_pending.get_mut(i) {
                    *g -= 1;
                }
                HlIntent::SetGroupMask {
                    group_mask: group_bit(r.link, links_here),
                }
                .encode(proto)
                .ok()
            } else {
                None
            };
            if let (Some(slot), Some(p)) = (b.commands.get_mut(r.link), cmd) {
                match p.to_frame() {
                    Ok(f) => *slot = Some(f),
                    Err(_) => self.encode_errors += 1,
                }
            }
            let Some(rec) = uavs.get(i).filter(|u| u.status == UavStatus::Fresh) else {
                continue;
            };
            if !due_pose {
                continue;
            }
            let q = attitudes.get(i).map_or(Quat::IDENTITY, crtp_quat);
            let broadcast_ok = self.cfg.lane_broadcast.get(r.lane).copied().unwrap_or(true);
            let mode = match self.cfg.pose {
                PoseStream::PackedBroadcast if !broadcast_ok => PoseStream::Unicast,
                m => m,
            };
            match mode {
                PoseStream::Off => {}
                PoseStream::Unicast => {
                    let p = LocGeneric::ExtPose(ExtPose {
                        x_m: rec.pos_m.x as f32,
                        y_m: rec.pos_m.y as f32,
                        z_m: rec.pos_m.z as f32,
                        quat: q,
                    });
                    match CrtpPacket::from_message(&p).and_then(|p| p.to_frame()) {
                        Ok(f) => {
                            if let Some(slot) = b.poses.get_mut(r.link) {
                                *slot = Some(f);
                            }
                        }
                        Err(_) => self.encode_errors += 1,
                    }
                }
                PoseStream::PackedBroadcast => {
                    let item = PackedPoseItem {
                        id: r.cf_id,
                        pos_mm: MilliVec3 {
                            x: mm(rec.pos_m.x),
                            y: mm(rec.pos_m.y),
                            z: mm(rec.pos_m.z),
                        },
                        quat: CompressedQuat::compress(q),
                    };
                    let Some(wait) = self.pending.get_mut(r.lane) else {
                        continue;
                    };
                    match wait.take() {
                        None => *wait = Some(item),
                        Some(first) => {
                            Self::push_packed(b, &[first, item], &mut self.encode_errors)
                        }
                    }
                }
            }
        }
        for (b, wait) in self.batches.iter_mut().zip(self.pending.iter_mut()) {
            if let Some(item) = wait.take() {
                Self::push_packed(b, &[item], &mut self.encode_errors);
            }
        }
    }

    fn push_packed(b: &mut RadioBatch, items: &[PackedPoseItem], errors: &mut u64) {
        let frame = ExtPosePacked::new(items)
            .map(LocGeneric::ExtPosePacked)
            .and_then(|m| CrtpPacket::from_message(&m))
            .and_then(|p| p.to_frame());
        match frame {
            // Capacity is ceil(links / 2) + links: never grows.
            Ok(f) if b.broadcasts.len() < b.broadcasts.capacity() => b.broadcasts.push(f),
            _ => *errors += 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn cfg(pose: PoseStream) -> UplinkConfig {
        UplinkConfig {
            routes: (0..3)
                .map(|i| Route {
                    lane: 0,
                    link: i,
                    cf_id: 0xE7 + i as u8,
                })
                .collect(),
            links_per_lane: vec![3],
            proto: ProtocolVersion::LATEST,
            setpoint_every: 2,
            pose_every: 1,
            pose,
            lane_broadcast: vec![true],
        }
    }

    fn rec(x: f64, status: UavStatus) -> UavRecord {
        UavRecord {
            status,
            pos_m: Vector3::new(x, 0.25, 0.7),
            ..UavRecord::default()
        }
    }

    #[test]
    fn a_batch_copied_with_clone_from_keeps_the_targets_buffers() {
        // The radio threads read each tick's batch with clone_from: it must not allocate.
        let f = Frame::new(&[0x3C, 1, 2]).unwrap();
        let mut src = RadioBatch::with_links(3);
        src.setpoints[1] = Some(f);
        src.broadcasts.push(f);
        src.tick = 7;
        let mut dst = RadioBatch::with_links(3);
        let ptrs = (
            dst.setpoints.as_ptr(),
            dst.poses.as_ptr(),
            dst.commands.as_ptr(),
            dst.broadcasts.as_ptr(),
        );
        dst.clone_from(&src);
        assert_eq!(dst, src);
        assert_eq!(
            ptrs,
            (
                dst.setpoints.as_ptr(),
                dst.poses.as_ptr(),
                dst.commands.as_ptr(),
                dst.broadcasts.as_ptr(),
            )
        );
        assert_eq!(src.clone(), src);
    }

    #[test]
    fn wills_ride_the_batches_only_while_a_flight_is_commanded() {
        let mut u = Uplink::new(cfg(PoseStream::Off)).unwrap();
        let cmds = [Command::default(); 3];
        let uavs = [rec(0.7, UavStatus::Fresh); 3];
        let q = [vicon::Quat::IDENTITY; 3];
        let land = Frame::new(&[0x8C, 0x07, 0x00]).unwrap();
        u.set_will(1, Some(land));
        let build = |u: &mut Uplink, mode| {
            u.build(
                0,
                Instant::ZERO,
                0,
                mode,
                OneOff::default(),
                &cmds,
                &uavs,
                &q,
                &[],
            );
            u.batches()[0].wills.clone()
        };
        let w = build(&mut u, SetpointMode::Commands);
        assert_eq!(
            w[1],
            Some([land, u.notify_stop]),
            "the land, then the relax"
        );
        assert_eq!((w[0], w[2]), (None, None));
        // On the ground, in a kill's tick, or handing over at the end: none.
        assert!(build(&mut u, SetpointMode::Silent)
            .iter()
            .all(Option::is_none));
        assert!(build(&mut u, SetpointMode::Handover)
            .iter()
            .all(Option::is_none));
        u.set_will(1, None);
        assert!(build(&mut u, SetpointMode::Commands)
            .iter()
            .all(Option::is_none));
    }

    #[test]
    fn setpoints_follow_the_rate_and_poses_pack_two_to_a_packet() {
        let mut u = Uplink::new(cfg(PoseStream::PackedBroadcast)).unwrap();
        let cmds = [Command::default(); 3];
        let uavs = [
            rec(0.1, UavStatus::Fresh),
            rec(0.2, UavStatus::Fresh),
            rec(0.3, UavStatus::Fresh),
        ];
        let q = [vicon::Quat::IDENTITY; 3];
        u.build(
            0,
            Instant::ZERO,
            0,
            SetpointMode::Commands,
            OneOff::default(),
            &cmds,
            &uavs,
            &q,
            &[],
        );
        let b = &u.batches()[0];
        assert!(b.setpoints.iter().all(Option::is_some));
        assert_eq!(b.broadcasts.len(), 2);
        // Header 0x6D (port 6 ch 1, link bits 11), type 9, then id, x, y, z (mm LE), quat.
        let f = b.broadcasts[0].bytes();
        assert_eq!(&f[..3], &[0x6D, 9, 0xE7]);
        assert_eq!(i16::from_le_bytes([f[3], f[4]]), 100);
        assert_eq!(f.len(), 2 + 2 * 11);
        assert_eq!(b.broadcasts[1].len(), 2 + 11);
        u.build(
            1,
            Instant::ZERO,
            0,
            SetpointMode::Commands,
            OneOff::default(),
            &cmds,
            &uavs,
            &q,
            &[],
        );
        assert!(u.batches()[0].setpoints.iter().all(Option::is_none));
        assert_eq!(u.batches()[0].broadcasts.len(), 2);
    }

    #[test]
    fn only_fresh_data_is_streamed_and_unicast_mode_sends_ext_pose() {
        let mut u = Uplink::new(cfg(PoseStream::Unicast)).unwrap();
        let uavs = [
            rec(0.1, UavStatus::Fresh),
            rec(0.2, UavStatus::Holding),
            rec(0.3, UavStatus::Lost),
        ];
        u.build(
            0,
            Instant::ZERO,
            0,
            SetpointMode::Commands,
            OneOff::default(),
            &[Command::default(); 3],
            &uavs,
            &[vicon::Quat::IDENTITY; 3],
            &[],
        );
        let b = &u.batches()[0];
        assert!(b.broadcasts.is_empty());
        let p = b.poses[0].unwrap();
        assert_eq!(&p.bytes()[..2], &[0x6D, 8]);
        assert_eq!(p.len(), 2 + 28);
        assert_eq!(f32::from_le_bytes(p.bytes()[2..6].try_into().unwrap()), 0.1);
        assert!(b.poses[1].is_none() && b.poses[2].is_none());
    }

    #[test]
    fn a_lane_that_cannot_broadcast_gets_unicast_poses() {
        let mut c = cfg(PoseStream::PackedBroadcast);
        c.lane_broadcast = vec![false];
        let mut u = Uplink::new(c).unwrap();
        let uavs = [rec(0.1, UavStatus::Fresh); 3];
        u.build(
            0,
            Instant::ZERO,
            0,
            SetpointMode::Commands,
            OneOff::default(),
            &[Command::default(); 3],
            &uavs,
            &[vicon::Quat::IDENTITY; 3],
            &[],
        );
        let b = &u.batches()[0];
        assert!(b.broadcasts.is_empty());
        assert!(b.poses.iter().all(|p| p.is_some_and(|f| f.bytes()[1] == 8)));
    }

    #[test]
    fn a_route_to_nowhere_is_refused() {
        let mut c = cfg(PoseStream::Off);
        c.routes[2].link = 3;
        assert!(matches!(
            Uplink::new(c),
            Err(UplinkError::BadRoute { uav: 2, .. })
        ));
    }

    #[test]
    fn a_handover_sends_notify_setpoint_stop_and_silence_sends_nothing() {
        let mut u = Uplink::new(cfg(PoseStream::Off)).unwrap();
        let cmds = [Command::default(); 3];
        let uavs = [rec(0.1, UavStatus::Fresh); 3];
        let q = [vicon::Quat::IDENTITY; 3];
        u.build(
            0,
            Instant::ZERO,
            0,
            SetpointMode::Handover,
            OneOff::default(),
            &cmds,
            &uavs,
            &q,
            &[],
        );
        for sp in &u.batches()[0].setpoints {
            // cflib's send_notify_setpoint_stop(0): 7D 00 00 00 00 00 (crtp-crazyradio.md §8 row 12).
            assert_eq!(sp.unwrap().bytes(), &[0x7D, 0, 0, 0, 0, 0]);
        }
        u.build(
            2,
            Instant::ZERO,
            0,
            SetpointMode::Silent,
            OneOff::default(),
            &cmds,
            &uavs,
            &q,
            &[],
        );
        assert!(u.batches()[0].is_empty());
    }

    #[test]
    fn one_offs_take_each_crazyflies_form_and_only_who_needs_them() {
        use super::super::LinkStatus;
        let mut u = Uplink::new(cfg(PoseStream::Off)).unwrap();
        let cmds = [Command::default(); 3];
        let uavs = [rec(0.1, UavStatus::Fresh); 3];
        let q = [vicon::Quat::IDENTITY; 3];
        let disarmed = SupervisorState::CAN_BE_ARMED;
        let auto = SupervisorState::CAN_BE_ARMED | SupervisorState::AUTO_ARMED;
        let links = [
            LinkStatus {
                proto: Some(12),
                supervisor: Some(disarmed),
                ..LinkStatus::default()
            },
            LinkStatus {
                proto: Some(10),
                supervisor: Some(disarmed),
                ..LinkStatus::default()
            },
            LinkStatus {
                proto: Some(12),
                supervisor: Some(auto),
                ..LinkStatus::default()
            },
        ];
        let arm = OneOff {
            arm: true,
            ..OneOff::default()
        };
        u.build(
            0,
            Instant::ZERO,
            0,
            SetpointMode::Commands,
            arm,
            &cmds,
            &uavs,
            &q,
            &links,
        );
        let c = &u.batches()[0].commands;
        // Supervisor port 9 ch 1 [01][01] from protocol 12, platform port 13 ch 0 below.
        assert_eq!(c[0].unwrap().bytes(), &[0x9D, 1, 1]);
        assert_eq!(c[1].unwrap().bytes(), &[0xDC, 1, 1]);
        assert!(c[2].is_none(), "an auto-armed Crazyflie needs no arming");
        // Already armed, but not auto-armed: asked again (its bit may be stale).
        let armed = SupervisorState::CAN_FLY | SupervisorState::IS_ARMED;
        let links2 = [LinkStatus {
            proto: Some(12),
            supervisor: Some(armed),
            ..LinkStatus::default()
        }; 3];
        u.build(
            0,
            Instant::ZERO,
            0,
            SetpointMode::Commands,
            arm,
            &cmds,
            &uavs,
            &q,
            &links2,
        );
        assert!(u.batches()[0].commands.iter().all(Option::is_some));
        let stop = OneOff {
            hl_stop: true,
            ..OneOff::default()
        };
        u.build(
            1,
            Instant::ZERO,
            0,
            SetpointMode::Handover,
            stop,
            &cmds,
            &uavs,
            &q,
            &links,
        );
        for c in &u.batches()[0].commands {
            // HL STOP to every group: port 8 [03][00].
            assert_eq!(c.unwrap().bytes(), &[0x8C, 3, 0]);
        }
    }

    #[test]
    fn estop_forms() {
        let (uni, legacy) = estop_frames(ProtocolVersion::LATEST).unwrap();
        assert!(is_estop(uni.bytes(), ProtocolVersion::LATEST));
        assert!(is_estop(legacy.bytes(), ProtocolVersion(11)));
    }
}
