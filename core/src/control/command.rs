//! The per-UAV attitude/thrust command ([`Command`]) and the maps that produce it: desired
//! horizontal acceleration → roll/pitch (63) in the chosen [`AttitudeConvention`] with tilt
//! saturation (controller-math §6), the altitude hold → thrust and the yaw hold → yaw rate (§7).
//! The CRTP encoding (and any wire negation) belongs to the radio crate.

use nalgebra::Vector2;

use super::exact::{cos_taylor_pair, rem_euclid_tau, round_u16, COS_TAYLOR_REL_TOL};
use super::params::{AttitudeConvention, HoldParams, GRAVITY_MPS2};

/// One legacy RPYT setpoint for one Crazyflie, in the **firmware's meaning**:
///
/// * `roll_deg`, `pitch_deg`: the values `cflib`'s `send_setpoint(roll, pitch, …)` takes. In the
///   VICON world frame (x forward, y left, z up) at yaw 0, a positive roll accelerates toward −y
///   and a positive pitch (nose up) toward −x. Clipped to the tilt limit.
/// * `yaw_rate_dps`: desired yaw rate, **counter-clockwise positive seen from above (z up)**. The
///   legacy commander negates its yaw input, so the CRTP encoder must send `−yaw_rate_dps` on the
///   wire; this struct does not pre-negate.
/// * `thrust_pwm`: 0..=65535; 0 means motors off (also releases the firmware's thrust lock when
///   sent first).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    /// Roll setpoint \[deg\] (see the type docs for the sign).
    pub roll_deg: f64,
    /// Pitch setpoint \[deg\] (see the type docs for the sign).
    pub pitch_deg: f64,
    /// Yaw-rate setpoint \[deg/s\], counter-clockwise positive (z up).
    pub yaw_rate_dps: f64,
    /// Thrust \[PWM, 0..=65535\].
    pub thrust_pwm: u16,
}

impl Command {
    /// Motors off, level.
    pub const OFF: Command = Command {
        roll_deg: 0.0,
        pitch_deg: 0.0,
        yaw_rate_dps: 0.0,
        thrust_pwm: 0,
    };
}

/// Rotates a world-frame horizontal vector into the heading frame of a UAV with yaw ψ
/// (counter-clockwise positive): a' = (cosψ a_x + sinψ a_y, −sinψ a_x + cosψ a_y).
#[inline]
pub fn to_heading_frame(a_world: Vector2<f64>, yaw_rad: f64) -> Vector2<f64> {
    let (s, c) = yaw_rad.sin_cos();
    Vector2::new(
        c * a_world.x + s * a_world.y,
        -s * a_world.x + c * a_world.y,
    )
}

#[inline]
fn clip(v: f64, lim: f64) -> f64 {
    if v.is_nan() {
        0.0
    } else {
        v.clamp(-lim, lim)
    }
}

/// (63) with the 3×4 translational B (controller-math correction 35): desired world-frame
/// acceleration → (roll_deg, pitch_deg), each clipped to ±`tilt_limit_deg` (NaN → 0).
///
/// Crazyflie: pitch = −a_x'/g, roll = −a_y'/g; Paper: pitch = −a_x'/g, roll = +a_y'/g.
#[inline]
pub fn attitude_from_accel(
    a_world_mps2: Vector2<f64>,
    yaw_rad: f64,
    convention: AttitudeConvention,
    tilt_limit_deg: f64,
) -> (f64, f64) {
    // Both components divided at once; −(x/g) is (−x)/g bit for bit (rounding is symmetric).
    let a_g = to_heading_frame(a_world_mps2, yaw_rad) / GRAVITY_MPS2;
    let pitch = -a_g.x;
    let roll = match convention {
        AttitudeConvention::Crazyflie => -a_g.y,
        AttitudeConvention::Paper => a_g.y,
    };
    (
        clip(roll.to_degrees(), tilt_limit_deg),
        clip(pitch.to_degrees(), tilt_limit_deg),
    )
}

/// Thrust for a desired vertical acceleration (§7):
/// clip(hover_pwm·(g + a_z)/(g cosφ cosθ), min_pwm, max_pwm), with |a_z| ≤ g/2. `hold` is the
/// UAV's own (its airframe's `hover_pwm`, see [`Tick::hold`](super::tick::Tick::hold)).
///
/// The result is an integer, so libm's two cosines are needed only when the thrust lies within
/// rounding distance of a half-integer or a clip: with Taylor cosines the thrust is within
/// [`COS_TAYLOR_REL_TOL`] (relative) of the libm one (the cosines are within < 3e-15, the five
/// roundings after them add < 6e-16), and when that whole interval clips and rounds to one
/// command (a monotone map) that command is the one libm's cosines give.
#[inline(always)]
pub fn thrust_pwm(hold: &HoldParams, a_z_mps2: f64, roll_deg: f64, pitch_deg: f64) -> u16 {
    let a_z = clip(a_z_mps2, GRAVITY_MPS2 / 2.0);
    let (roll_rad, pitch_rad) = (roll_deg.to_radians(), pitch_deg.to_radians());
    if let Some((cos_roll, cos_pitch)) = cos_taylor_pair(roll_rad, pitch_rad) {
        let pwm = raw_thrust(hold, a_z, cos_roll * cos_pitch);
        if pwm.is_finite() {
            let low = clip_round(hold, pwm * (1.0 - COS_TAYLOR_REL_TOL));
            if low == clip_round(hold, pwm * (1.0 + COS_TAYLOR_REL_TOL)) {
                return low;
            }
        }
    }
    clip_round(
        hold,
        raw_thrust(hold, a_z, roll_rad.cos() * pitch_rad.cos()),
    )
}

/// The thrust of (§7) before the clip, for the tilt factor cosφ cosθ.
#[inline]
fn raw_thrust(hold: &HoldParams, a_z_mps2: f64, tilt: f64) -> f64 {
    // Tilts are clipped to ≤ 45° by validation, so the cosines are ≥ 0.7.
    let tilt = if tilt.is_finite() { tilt.max(0.5) } else { 1.0 };
    let pwm = hold.hover_pwm * (GRAVITY_MPS2 + a_z_mps2) / (GRAVITY_MPS2 * tilt);
    if pwm.is_finite() {
        pwm
    } else {
        hold.hover_pwm
    }
}

/// The clip to `[min_pwm, max_pwm]` and the rounding to a command (monotone in `pwm`).
#[inline]
fn clip_round(hold: &HoldParams, pwm: f64) -> u16 {
    round_u16(pwm.clamp(hold.min_pwm, hold.max_pwm))
}

/// Wraps an angle to (−π, π].
#[inline]
pub fn wrap_pi(a: f64) -> f64 {
    let w = rem_euclid_tau(a);
    if w > std::f64::consts::PI {
        w - std::f64::consts::TAU
    } else {
        w
    }
}

/// Yaw hold (§7): ψ̇_cmd = −k_ψ wrap(ψ − ψ_ref), clipped to ±max \[deg/s\], counter-clockwise
/// positive.
#[inline]
pub fn yaw_rate_dps(hold: &HoldParams, yaw_rad: f64) -> f64 {
    let rate = -hold.kp_yaw * wrap_pi(yaw_rad - hold.yaw_ref_rad);
    clip(rate.to_degrees(), hold.max_yaw_rate_dps)
}

/// Altitude PD(+I) state for one UAV.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AltitudeHold {
    /// The integral term's contribution to a_z \[m/s²\] (already multiplied by k_iz, clamped).
    pub i_term_mps2: f64,
}

impl AltitudeHold {
    /// Desired vertical acceleration a_z = k_pz (z_ref − z) − k_dz ż + I \[m/s²\]; integrates the
    /// error over `dt_s` (clamped anti-windup) when `integrate` is set.
    #[inline]
    pub fn accel(
        &mut self,
        hold: &HoldParams,
        z_ref_m: f64,
        z_m: f64,
        vz_mps: f64,
        dt_s: f64,
        integrate: bool,
    ) -> f64 {
        let err = z_ref_m - z_m;
        if integrate {
            let i = self.i_term_mps2 + hold.ki_z * err * dt_s;
            self.i_term_mps2 = if i.is_finite() {
                i.clamp(-hold.i_limit_mps2, hold.i_limit_mps2)
            } else {
                0.0
            };
        }
        hold.kp_z * err - hold.kd_z * vz_mps + self.i_term_mps2
    }
}

/// Cosine ramp from `from` to `to` between `t0` and `t1` (held outside).
#[inline]
pub fn cosine_ramp(t: f64, t0: f64, t1: f64, from: f64, to: f64) -> f64 {
    if t <= t0 {
        from
    } else if t >= t1 {
        to
    } else {
        let s = (t - t0) / (t1 - t0);
        from + (to - from) * 0.5 * (1.0 - (std::f64::consts::PI * s).cos())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::params::UavThrust;

    const G: f64 = GRAVITY_MPS2;

    #[test]
    fn attitude_signs_crazyflie_and_paper() {
        // a = (+g·sin... ) small: a_x = 0.1 g → pitch = −0.1 rad = −5.7296°; a_y = 0.05 g →
        // roll_cf = −0.05 rad = −2.8648°, roll_paper = +2.8648°.
        let a = Vector2::new(0.1 * G, 0.05 * G);
        let (r, p) = attitude_from_accel(a, 0.0, AttitudeConvention::Crazyflie, 20.0);
        assert!((p + 0.1f64.to_degrees()).abs() < 1e-12);
        assert!((r + 0.05f64.to_degrees()).abs() < 1e-12);
        let (r, p) = attitude_from_accel(a, 0.0, AttitudeConvention::Paper, 20.0);
        assert!((p + 0.1f64.to_degrees()).abs() < 1e-12);
        assert!((r - 0.05f64.to_degrees()).abs() < 1e-12);
    }

    #[test]
    fn attitude_rotates_by_yaw_and_saturates() {
        // Yaw 90° (nose along +y): world a = (0, 0.1 g) is "forward" → a' = (0.1 g, 0):
        // pitch = −5.73°, roll = 0.
        let a = Vector2::new(0.0, 0.1 * G);
        let (r, p) = attitude_from_accel(
            a,
            std::f64::consts::FRAC_PI_2,
            AttitudeConvention::Crazyflie,
            20.0,
        );
        assert!(r.abs() < 1e-12);
        assert!((p + 0.1f64.to_degrees()).abs() < 1e-12);
        // 2 g along x → −114.6° → clipped to −20°.
        let (_, p) = attitude_from_accel(
            Vector2::new(2.0 * G, 0.0),
            0.0,
            AttitudeConvention::Crazyflie,
            20.0,
        );
        assert_eq!(p, -20.0);
        let (r, p) = attitude_from_accel(
            Vector2::new(f64::NAN, 0.0),
            0.0,
            AttitudeConvention::Crazyflie,
            20.0,
        );
        assert_eq!((r, p), (0.0, 0.0));
    }

    #[test]
    fn thrust_by_hand() {
        let h = HoldParams::default();
        // Level, a_z = 0 → hover 40000.
        assert_eq!(thrust_pwm(&h, 0.0, 0.0, 0.0), 40000);
        // a_z = 0.1 g → 40000·1.1 = 44000.
        assert_eq!(thrust_pwm(&h, 0.1 * G, 0.0, 0.0), 44000);
        // Tilted 20° roll and 10° pitch, a_z = 0 → 40000/(cos20° cos10°) = 43222.6 → 43223.
        let want = (40000.0 / (20f64.to_radians().cos() * 10f64.to_radians().cos())).round();
        assert_eq!(f64::from(thrust_pwm(&h, 0.0, 20.0, 10.0)), want);
        // a_z clipped to +g/2 → 60000 (= max); −g/2 → 20000; huge negative → also 20000.
        assert_eq!(thrust_pwm(&h, 100.0, 0.0, 0.0), 60000);
        assert_eq!(thrust_pwm(&h, -100.0, 0.0, 0.0), 20000);
        assert_eq!(thrust_pwm(&h, f64::NAN, 0.0, 0.0), 40000);
        // A heavier airframe's own hover: 52000 level, 52000·1.1 = 57200 at a_z = 0.1 g.
        let heavy = h.with_thrust(UavThrust::from_hover(52000.0));
        assert_eq!(thrust_pwm(&heavy, 0.0, 0.0, 0.0), 52000);
        assert_eq!(thrust_pwm(&heavy, 0.1 * G, 0.0, 0.0), 57200);
    }

    #[test]
    fn thrust_equals_the_libm_cosine_thrust() {
        // The reference: the thrust map with libm's cosines, as it was before the bracket.
        fn reference(hold: &HoldParams, a_z: f64, roll_deg: f64, pitch_deg: f64) -> u16 {
            let a_z = clip(a_z, G / 2.0);
            let tilt = roll_deg.to_radians().cos() * pitch_deg.to_radians().cos();
            let tilt = if tilt.is_finite() { tilt.max(0.5) } else { 1.0 };
            let pwm = hold.hover_pwm * (G + a_z) / (G * tilt);
            let pwm = if pwm.is_finite() { pwm } else { hold.hover_pwm };
            pwm.clamp(hold.min_pwm, hold.max_pwm).round() as u16
        }
        let mut seed = 7u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let h = HoldParams::default();
        let heavy = h.with_thrust(UavThrust::from_hover(52_345.6));
        let mut near_half = 0;
        for k in 0..300_000 {
            let hold = if k % 2 == 0 { &h } else { &heavy };
            let (roll, pitch) = (100.0 * next(), 100.0 * next());
            let (roll, pitch) = if k % 3 == 0 {
                (roll.clamp(-45.0, 45.0), pitch.clamp(-45.0, 45.0))
            } else {
                (roll, pitch)
            };
            let mut a_z = 12.0 * next();
            if k % 5 == 0 {
                // Aim at a thrust of n + 0.5 ± a few ulp, where the bracket must defer to libm.
                let tilt = roll.to_radians().cos() * pitch.to_radians().cos();
                let target = (40_000.0 + 1000.0 * next()).trunc() + 0.5;
                a_z = target * G * tilt.max(0.5) / hold.hover_pwm - G;
                for _ in 0..(k % 7) {
                    a_z = a_z.next_up();
                }
                near_half += 1;
            }
            assert_eq!(
                thrust_pwm(hold, a_z, roll, pitch),
                reference(hold, a_z, roll, pitch),
                "a_z {a_z} roll {roll} pitch {pitch}"
            );
        }
        assert!(near_half > 50_000);
    }

    #[test]
    fn yaw_hold_by_hand() {
        let h = HoldParams::default();
        // ψ = 0.1 rad → −2·0.1 rad/s = −11.459°/s (turn clockwise back to 0).
        assert!((yaw_rate_dps(&h, 0.1) + 0.2f64.to_degrees()).abs() < 1e-12);
        // ψ = 3 rad → −6 rad/s → clipped −90°/s; ψ = −3 → +90°/s.
        assert_eq!(yaw_rate_dps(&h, 3.0), -90.0);
        assert_eq!(yaw_rate_dps(&h, -3.0), 90.0);
        // Wrap: ψ = 2π − 0.1 is −0.1 → +11.459°/s.
        assert!((yaw_rate_dps(&h, std::f64::consts::TAU - 0.1) - 0.2f64.to_degrees()).abs() < 1e-9);
    }

    #[test]
    fn altitude_pd_i_by_hand() {
        let h = HoldParams::default();
        let mut a = AltitudeHold::default();
        // z_ref − z = 0.2, ż = 0.1: 6.25·0.2 − 5·0.1 = 0.75; I after 0.01 s: 1.5·0.2·0.01 = 0.003.
        let az = a.accel(&h, 0.7, 0.5, 0.1, 0.01, true);
        assert!((az - 0.753).abs() < 1e-12);
        // Windup clamp at ±2 m/s².
        for _ in 0..10_000 {
            a.accel(&h, 0.7, 0.0, 0.0, 0.01, true);
        }
        assert_eq!(a.i_term_mps2, 2.0);
    }

    #[test]
    fn ramp() {
        assert_eq!(cosine_ramp(0.0, 0.5, 3.0, 0.0, 0.7), 0.0);
        assert!((cosine_ramp(1.75, 0.5, 3.0, 0.0, 0.7) - 0.35).abs() < 1e-12);
        assert_eq!(cosine_ramp(4.0, 0.5, 3.0, 0.0, 0.7), 0.7);
    }
}
