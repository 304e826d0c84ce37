//! When a Crazyflie is handed to its onboard high-level commander for a landing (issue 12,
//! "land the lost one, not drop it"): at the first sign of a failing link — silence well below
//! the firmware's 500 ms setpoint watchdog — or once its mocap poses are lost, while the
//! swarm flies. The HL land it gets: from where it is to [`BELOW_GROUND_M`] under its ground
//! level, slow enough that the real firmware's 7th-order landing polynomial (peak speed 35/16 of
//! the mean) stays under [`PEAK_MPS`]. Pure: the control core calls [`Trigger::check`] every
//! tick and gives the uplink an [`OnboardLanding`].

use crtp::intent::{HlIntent, ProtocolVersion, TakeoffLand};
use crtp::Frame;
use flocktime::Instant;

use super::uplink::OnboardLanding;
use super::LinkStatus;
use crate::control::tick::{UavRecord, UavStatus};

/// By default a link silent this long (no ack) is failing: hand its Crazyflie over while packets
/// may still get through (the firmware levels out at 500 ms and cuts the motors at 2 s).
/// `failsafe.onboard_landing_after_ms` sets it (20..=400).
pub const SILENCE_MS: u32 = 100;

/// The HL landing aims this far below the ground level: the onboard estimate drifts once the
/// external poses stop, and a landing that ends above the floor stops the motors in the air.
pub const BELOW_GROUND_M: f64 = 0.25;

/// The onboard landing's peak descent speed \[m/s\].
pub const PEAK_MPS: f64 = 0.45;

/// The firmware's landing polynomial's peak speed over its mean speed (7th order, rest to rest).
pub const POLY_PEAK_OVER_MEAN: f64 = 35.0 / 16.0;

/// Why a Crazyflie was handed over.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Why {
    /// Its link is failing (ms since its last ack, link quality).
    LinkFailing {
        /// Silence, ms.
        silent_ms: u32,
        /// Quality.
        quality: f32,
    },
    /// Its mocap poses are lost.
    MocapLost,
    /// The operator landed it alone.
    Operator,
}

/// A handover decided this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Handover {
    /// The UAV.
    pub uav: usize,
    /// Why.
    pub why: Why,
    /// The height it lands from \[m\].
    pub from_z_m: f64,
    /// The HL land's duration \[s\].
    pub duration_s: f64,
    /// What the uplink sends.
    pub landing: OnboardLanding,
}

/// The HL land's duration for a descent from `from_z_m` to `to_z_m`.
pub fn duration_s(from_z_m: f64, to_z_m: f64) -> f64 {
    let range = (from_z_m - to_z_m).max(0.0);
    (POLY_PEAK_OVER_MEAN * range / PEAK_MPS).clamp(1.0, 10.0)
}

/// The HL land frame for a Crazyflie of protocol `proto`, to `group_mask` (0: every group, for
/// a unicast; a bit: that group, for a broadcast).
pub fn land_frame(
    proto: ProtocolVersion,
    group_mask: u8,
    to_z_m: f64,
    duration_s: f64,
) -> Option<Frame> {
    HlIntent::Land(TakeoffLand {
        group_mask,
        height_m: to_z_m as f32,
        yaw_rad: None,
        duration_s: duration_s as f32,
    })
    .encode(proto)
    .ok()?
    .to_frame()
    .ok()
}

/// The HL land of a Crazyflie's will (`super::uplink::Uplink::set_will`): the landing it gets
/// from a radio node if the ground station falls silent, built as [`handover`] builds its own
/// (from its last recorded height to below its ground level, unicast form).
pub fn will_land(
    rec: Option<&UavRecord>,
    ground_z_m: f64,
    proto: ProtocolVersion,
) -> Option<Frame> {
    let from_z_m = rec.map_or(ground_z_m + 1.0, |r| r.pos_m.z);
    let to_z_m = ground_z_m - BELOW_GROUND_M;
    land_frame(proto, 0, to_z_m, duration_s(from_z_m, to_z_m))
}

/// UAV `i`'s handover (for `why`): an HL land from its last recorded height to below its ground
/// level, unicast and, when it has a group bit, as a group broadcast. The failsafe
/// ([`check`]) and the operator's one-UAV landing both build it here.
pub fn handover(
    now: Instant,
    i: usize,
    why: Why,
    rec: Option<&UavRecord>,
    ground_z_m: f64,
    proto: ProtocolVersion,
    group: u8,
) -> Option<Handover> {
    let from_z_m = rec.map_or(ground_z_m + 1.0, |r| r.pos_m.z);
    let to_z_m = ground_z_m - BELOW_GROUND_M;
    let duration_s = duration_s(from_z_m, to_z_m);
    let land = land_frame(proto, 0, to_z_m, duration_s)?;
    let group_land = (group != 0)
        .then(|| land_frame(proto, group, to_z_m, duration_s))
        .flatten();
    Some(Handover {
        uav: i,
        why,
        from_z_m,
        duration_s,
        landing: OnboardLanding::new(land, group_land, now),
    })
}

/// Should UAV `i` be handed over now? `airborne`: the swarm flies; `rec`: its record of the last
/// tick; `ground_z_m`: its ground level; `proto`: the wire form to use; `group`: its own HL
/// group bit (0: none, no group broadcast); `silence_ms`: how long without an ack is failing.
#[allow(clippy::too_many_arguments)]
pub fn check(
    now: Instant,
    i: usize,
    airborne: bool,
    link: &LinkStatus,
    rec: Option<&UavRecord>,
    ground_z_m: f64,
    proto: ProtocolVersion,
    group: u8,
    silence_ms: u32,
) -> Option<Handover> {
    if !airborne || !link.connected || link.radio_gone {
        // A gone radio reaches nothing: the failsafe watch records it as unreachable.
        return None;
    }
    let why = if link.silent_ms >= silence_ms || !link.link_ok {
        Why::LinkFailing {
            silent_ms: link.silent_ms,
            quality: link.quality,
        }
    } else if rec.is_some_and(|r| r.status == UavStatus::Lost) {
        Why::MocapLost
    } else {
        return None;
    };
    handover(now, i, why, rec, ground_z_m, proto, group)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_landing_is_slow_enough_for_the_firmware_polynomial() {
        // From 0.7 m to 0.25 m below the floor: 0.95 m.
        let d = duration_s(0.7, -0.25);
        assert!((d - 4.618).abs() < 0.01, "{d}");
        assert!(POLY_PEAK_OVER_MEAN * 0.95 / d <= PEAK_MPS + 1e-9);
        assert_eq!(duration_s(0.0, 0.0), 1.0);
    }

    #[test]
    fn a_silent_link_or_lost_poses_hand_it_over_only_in_flight() {
        let ok = LinkStatus {
            connected: true,
            link_ok: true,
            quality: 1.0,
            ..LinkStatus::default()
        };
        let fresh = UavRecord {
            status: UavStatus::Fresh,
            ..UavRecord::default()
        };
        let p = ProtocolVersion::LATEST;
        assert!(check(
            Instant::ZERO,
            0,
            true,
            &ok,
            Some(&fresh),
            0.0,
            p,
            1,
            SILENCE_MS
        )
        .is_none());
        let silent = LinkStatus {
            silent_ms: 120,
            ..ok
        };
        let h = check(
            Instant::ZERO,
            0,
            true,
            &silent,
            Some(&fresh),
            0.0,
            p,
            1,
            SILENCE_MS,
        )
        .unwrap();
        assert!(matches!(h.why, Why::LinkFailing { silent_ms: 120, .. }));
        assert!(check(
            Instant::ZERO,
            0,
            false,
            &silent,
            Some(&fresh),
            0.0,
            p,
            1,
            SILENCE_MS
        )
        .is_none());
        let lost = UavRecord {
            status: UavStatus::Lost,
            ..fresh
        };
        let h = check(
            Instant::ZERO,
            0,
            true,
            &ok,
            Some(&lost),
            0.0,
            p,
            1,
            SILENCE_MS,
        )
        .unwrap();
        assert_eq!(h.why, Why::MocapLost);
    }
}
