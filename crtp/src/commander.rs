//! The legacy roll/pitch/yaw-rate/thrust setpoint on port 3 channel 0 (§4.1, 14 bytes).
//! Thrust-lock and watchdog policy belong to the daemon, not here.

use super::wire::{neg_wire, Reader, Writer};
use super::{CrtpError, CrtpPort, Payload};

/// Legacy RPYT setpoint (port 3, ch 0): `f32 roll, f32 pitch, f32 yaw, u16 thrust`.
///
/// Conventions (see the module docs of [`crate`]):
/// - `roll_deg`, `pitch_deg`: the firmware's attitude setpoint, sent **unchanged**. cflib's
///   `send_setpoint(pitch=p)` sends `-p`, so cflib pitch `-2.25` is our `pitch_deg = 2.25`.
/// - `yaw_rate_dps`: counter-clockwise-positive (z up). The firmware negates this field
///   (`attitudeRate.yaw = -yaw`), so the **wire carries `-yaw_rate_dps`**; cflib's
///   `yawrate=10` is our `yaw_rate_dps = -10`. (With `flightmode.stabModeYaw = 1` the field is
///   an absolute angle instead; this type does not model that mode.)
/// - `thrust_pwm`: raw 0-65535; the firmware zeroes < 1000 and caps at 60000. Thrust 0 unlocks
///   the thrust lock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RpytSetpoint {
    /// Roll, degrees (or deg/s in rate mode), firmware sign.
    pub roll_deg: f32,
    /// Pitch, degrees (or deg/s in rate mode), firmware sign (wire unchanged).
    pub pitch_deg: f32,
    /// Yaw rate, deg/s, counter-clockwise-positive; wire = −this.
    pub yaw_rate_dps: f32,
    /// Raw thrust.
    pub thrust_pwm: u16,
}

impl RpytSetpoint {
    /// Payload length.
    pub const LEN: usize = 14;
    /// All zero: the packet that unlocks the thrust lock (`00` × 14 on the wire).
    pub const ZERO: RpytSetpoint = RpytSetpoint {
        roll_deg: 0.0,
        pitch_deg: 0.0,
        yaw_rate_dps: 0.0,
        thrust_pwm: 0,
    };
}

impl Payload for RpytSetpoint {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let v = RpytSetpoint {
            roll_deg: r.f32()?,
            pitch_deg: r.f32()?,
            yaw_rate_dps: neg_wire(r.f32()?),
            thrust_pwm: r.u16()?,
        };
        r.finish()?;
        Ok(v)
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, Self::LEN)?;
        w.f32(self.roll_deg)?;
        w.f32(self.pitch_deg)?;
        w.f32(neg_wire(self.yaw_rate_dps))?;
        w.u16(self.thrust_pwm)?;
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        Self::LEN
    }
}
impl_message!(RpytSetpoint, CrtpPort::Commander, 0);
