//! The simulated airframe: one Crazyflie 2.x as the paper's linearised model (6) made physical —
//! first-order attitude and thrust response, gravity, thrust along the body axis, linear drag,
//! ground contact, battery sag and scripted external forces. Integrates internally at ≥ 1 kHz.
//!
//! Frames: world is the Vicon frame, x forward, y left, **z up** (ENU-like), metres. Attitude
//! inputs use the **Crazyflie firmware convention** (controller-math.md §6): a positive roll setpoint
//! accelerates toward −y, a positive pitch setpoint accelerates toward −x (both at yaw 0), and yaw
//! rate is counter-clockwise positive seen from above.
//!
//! What it does not own: CRTP, the firmware's locks and watchdogs (see `firmware.rs`).

use nalgebra::Vector3;

/// Standard gravity, m/s².
pub const GRAVITY_MPS2: f64 = 9.81;

/// Physical constants of the simulated airframe. All documented defaults are for a stock
/// Crazyflie 2.1 with a 250 mAh battery.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AirframeParams {
    /// Take-off mass, kg (27 g stock Crazyflie 2.x plus markers).
    pub mass_kg: f64,
    /// PWM (0..65535) that exactly balances gravity with a full battery (`battery_full_v`).
    pub hover_pwm_full: f64,
    /// Attitude response time constant of the onboard attitude loop, s (controller-math §2: 0.1 s).
    pub attitude_tau_s: f64,
    /// Thrust response time constant (motor + propeller), s (controller-math §7: 50 ms).
    pub thrust_tau_s: f64,
    /// Linear drag coefficient per axis, N per m/s.
    pub drag_n_per_mps: f64,
    /// Battery voltage when full, V.
    pub battery_full_v: f64,
    /// Battery voltage under which the Crazyflie browns out, V.
    pub battery_empty_v: f64,
    /// Voltage lost per second of flight at hover thrust, V/s (a linear sag model: about 0.8 V
    /// over a 7-minute flight).
    pub battery_sag_v_per_s: f64,
    /// Maximum tilt the attitude controller will reach, degrees.
    pub max_tilt_deg: f64,
}

impl Default for AirframeParams {
    fn default() -> Self {
        AirframeParams {
            mass_kg: 0.033,
            hover_pwm_full: 40_000.0,
            attitude_tau_s: 0.1,
            thrust_tau_s: 0.05,
            drag_n_per_mps: 0.01,
            battery_full_v: 4.15,
            battery_empty_v: 3.0,
            battery_sag_v_per_s: 0.8 / 420.0,
            max_tilt_deg: 30.0,
        }
    }
}

/// What the firmware hands the motors each step: an attitude and a collective thrust.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotorCommand {
    /// Roll setpoint, degrees, Crazyflie convention (positive → accelerate toward −y).
    pub roll_deg: f64,
    /// Pitch setpoint, degrees, Crazyflie convention (positive → accelerate toward −x).
    pub pitch_deg: f64,
    /// Yaw rate setpoint, deg/s, counter-clockwise positive (z up).
    pub yaw_rate_dps: f64,
    /// Collective thrust, PWM 0..=65535. Zero means motors stopped.
    pub thrust_pwm: f64,
}

/// True physical state of one airframe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AirframeState {
    /// Position, m, world frame.
    pub pos_m: Vector3<f64>,
    /// Velocity, m/s, world frame.
    pub vel_mps: Vector3<f64>,
    /// Roll, rad (Crazyflie convention as above).
    pub roll_rad: f64,
    /// Pitch, rad (Crazyflie convention as above).
    pub pitch_rad: f64,
    /// Yaw, rad, counter-clockwise positive.
    pub yaw_rad: f64,
    /// Thrust currently produced by the motors, N.
    pub thrust_n: f64,
    /// Battery voltage, V.
    pub battery_v: f64,
    /// True while the airframe rests on the floor.
    pub on_ground: bool,
}

impl AirframeState {
    /// An airframe resting on the floor at `pos_m` (z is clamped to the floor).
    pub fn resting_at(pos_m: Vector3<f64>, params: &AirframeParams) -> Self {
        AirframeState {
            pos_m: Vector3::new(pos_m.x, pos_m.y, pos_m.z.max(0.0)),
            vel_mps: Vector3::zeros(),
            roll_rad: 0.0,
            pitch_rad: 0.0,
            yaw_rad: 0.0,
            thrust_n: 0.0,
            battery_v: params.battery_full_v,
            on_ground: pos_m.z <= 0.0,
        }
    }
}

/// One simulated airframe, integrated with a fixed internal step.
#[derive(Debug, Clone)]
pub struct Airframe {
    params: AirframeParams,
    state: AirframeState,
    /// Internal integration step, s (1 ms → 1 kHz).
    step_s: f64,
}

/// Internal integration rate of the plant, Hz.
pub const PLANT_RATE_HZ: f64 = 1000.0;

impl Airframe {
    /// A new airframe at rest at `pos_m`.
    pub fn new(params: AirframeParams, pos_m: Vector3<f64>) -> Self {
        Airframe {
            state: AirframeState::resting_at(pos_m, &params),
            params,
            step_s: 1.0 / PLANT_RATE_HZ,
        }
    }

    /// The true state.
    pub fn state(&self) -> &AirframeState {
        &self.state
    }

    /// The airframe's constants.
    pub fn params(&self) -> &AirframeParams {
        &self.params
    }

    /// Force (N) that `pwm` produces at the present battery voltage: linear in PWM, scaled by the
    /// battery voltage relative to full (so a sagging battery needs more PWM to hover).
    pub fn thrust_force_n(&self, pwm: f64) -> f64 {
        let p = &self.params;
        let per_pwm = p.mass_kg * GRAVITY_MPS2 / p.hover_pwm_full;
        let volt_scale = (self.state.battery_v / p.battery_full_v).clamp(0.0, 1.0);
        pwm.clamp(0.0, 65_535.0) * per_pwm * volt_scale
    }

    /// Advance by `dt_s` with the motor command held and an external world-frame force `ext_n`.
    /// Non-finite inputs are treated as zero (motors off), never propagated.
    pub fn advance(&mut self, dt_s: f64, cmd: &MotorCommand, ext_n: Vector3<f64>) {
        let cmd = sanitize(cmd);
        let ext_n = if ext_n.iter().all(|v| v.is_finite()) {
            ext_n
        } else {
            Vector3::zeros()
        };
        let mut left_s = dt_s.max(0.0);
        while left_s > 1e-12 {
            let h = left_s.min(self.step_s);
            self.substep(h, &cmd, ext_n);
            left_s -= h;
        }
    }

    fn substep(&mut self, h: f64, cmd: &MotorCommand, ext_n: Vector3<f64>) {
        let p = self.params;
        let s = &mut self.state;
        let max_tilt = p.max_tilt_deg.to_radians();
        let roll_cmd = cmd.roll_deg.to_radians().clamp(-max_tilt, max_tilt);
        let pitch_cmd = cmd.pitch_deg.to_radians().clamp(-max_tilt, max_tilt);
        // Exact discretisation of the first-order lags, so any step size is stable.
        let a_att = 1.0 - (-h / p.attitude_tau_s).exp();
        let a_thr = 1.0 - (-h / p.thrust_tau_s).exp();
        let motors_on = cmd.thrust_pwm > 0.0;
        if s.on_ground && !motors_on {
            s.roll_rad = 0.0;
            s.pitch_rad = 0.0;
        } else {
            s.roll_rad += a_att * (roll_cmd - s.roll_rad);
            s.pitch_rad += a_att * (pitch_cmd - s.pitch_rad);
            s.yaw_rad = wrap_pi(s.yaw_rad + cmd.yaw_rate_dps.to_radians() * h);
        }
        let per_pwm = p.mass_kg * GRAVITY_MPS2 / p.hover_pwm_full;
        let volt_scale = (s.battery_v / p.battery_full_v).clamp(0.0, 1.0);
        let target_n = cmd.thrust_pwm.clamp(0.0, 65_535.0) * per_pwm * volt_scale;
        s.thrust_n += a_thr * (target_n - s.thrust_n);

        // Thrust along the body z axis. Crazyflie convention: +pitch tips the thrust toward −x,
        // +roll toward −y (heading frame), then rotate by yaw into the world frame.
        let (sr, cr) = s.roll_rad.sin_cos();
        let (sp, cp) = s.pitch_rad.sin_cos();
        let fx_h = -s.thrust_n * sp * cr;
        let fy_h = -s.thrust_n * sr;
        let fz = s.thrust_n * cr * cp;
        let (sy, cy) = s.yaw_rad.sin_cos();
        let f_thrust = Vector3::new(cy * fx_h - sy * fy_h, sy * fx_h + cy * fy_h, fz);
        let f_gravity = Vector3::new(0.0, 0.0, -p.mass_kg * GRAVITY_MPS2);
        let f_drag = -p.drag_n_per_mps * s.vel_mps;
        let mut acc = (f_thrust + f_gravity + f_drag + ext_n) / p.mass_kg;

        if s.on_ground {
            // Resting on the floor: the floor carries the weight until the net force lifts off.
            if acc.z <= 0.0 {
                acc = Vector3::zeros();
                s.vel_mps = Vector3::zeros();
            } else {
                s.on_ground = false;
            }
        }
        s.vel_mps += acc * h;
        s.pos_m += s.vel_mps * h;
        if s.pos_m.z <= 0.0 {
            s.pos_m.z = 0.0;
            if s.vel_mps.z <= 0.0 {
                s.vel_mps = Vector3::zeros();
                s.on_ground = true;
            }
        }
        // Battery sag proportional to the thrust delivered.
        let load = (s.thrust_n / (p.mass_kg * GRAVITY_MPS2)).max(0.0);
        s.battery_v = (s.battery_v - p.battery_sag_v_per_s * load * h).max(p.battery_empty_v);
    }

    /// Hold the airframe at `pos_m`, level and at rest, its yaw, thrust and battery as they are:
    /// an airframe clamped to a test stand (the daemon's `--emulated` mode). Non-finite
    /// positions are ignored.
    pub fn hold_at(&mut self, pos_m: Vector3<f64>) {
        if !pos_m.iter().all(|v| v.is_finite()) {
            return;
        }
        let s = &mut self.state;
        s.pos_m = pos_m;
        s.vel_mps = Vector3::zeros();
        s.roll_rad = 0.0;
        s.pitch_rad = 0.0;
        s.on_ground = pos_m.z <= 0.0;
    }

    /// Move the airframe (for scripted "push to an offset" disturbances and tests).
    pub fn set_position(&mut self, pos_m: Vector3<f64>) {
        if pos_m.iter().all(|v| v.is_finite()) {
            self.state.pos_m = pos_m;
        }
    }
}

fn sanitize(cmd: &MotorCommand) -> MotorCommand {
    let f = |v: f64| if v.is_finite() { v } else { 0.0 };
    MotorCommand {
        roll_deg: f(cmd.roll_deg),
        pitch_deg: f(cmd.pitch_deg),
        yaw_rate_dps: f(cmd.yaw_rate_dps),
        thrust_pwm: f(cmd.thrust_pwm),
    }
}

/// Wrap an angle to (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut x = a % two_pi;
    if x > std::f64::consts::PI {
        x -= two_pi;
    } else if x <= -std::f64::consts::PI {
        x += two_pi;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hover_cmd() -> MotorCommand {
        MotorCommand {
            thrust_pwm: 40_000.0,
            ..Default::default()
        }
    }

    #[test]
    fn stays_on_the_floor_without_thrust() {
        let mut a = Airframe::new(AirframeParams::default(), Vector3::new(1.0, 2.0, 0.0));
        a.advance(1.0, &MotorCommand::default(), Vector3::zeros());
        assert_eq!(a.state().pos_m, Vector3::new(1.0, 2.0, 0.0));
        assert!(a.state().on_ground);
    }

    #[test]
    fn hover_pwm_balances_gravity() {
        let mut a = Airframe::new(AirframeParams::default(), Vector3::new(0.0, 0.0, 0.5));
        a.state.on_ground = false;
        a.state.thrust_n = a.params.mass_kg * GRAVITY_MPS2;
        a.advance(0.5, &hover_cmd(), Vector3::zeros());
        // Battery sag over 0.5 s is tiny: the airframe barely moves.
        assert!(
            (a.state().pos_m.z - 0.5).abs() < 1e-3,
            "{}",
            a.state().pos_m.z
        );
    }

    #[test]
    fn positive_roll_goes_minus_y_positive_pitch_goes_minus_x() {
        for (roll, pitch, axis, sign) in [(5.0, 0.0, 1, -1.0), (0.0, 5.0, 0, -1.0)] {
            let mut a = Airframe::new(AirframeParams::default(), Vector3::new(0.0, 0.0, 1.0));
            a.state.on_ground = false;
            a.state.thrust_n = a.params.mass_kg * GRAVITY_MPS2;
            let cmd = MotorCommand {
                roll_deg: roll,
                pitch_deg: pitch,
                ..hover_cmd()
            };
            a.advance(0.5, &cmd, Vector3::zeros());
            assert!(
                sign * a.state().vel_mps[axis] > 0.05,
                "{:?}",
                a.state().vel_mps
            );
        }
    }

    #[test]
    fn yaw_rotates_the_tilt_direction() {
        let mut a = Airframe::new(AirframeParams::default(), Vector3::new(0.0, 0.0, 1.0));
        a.state.on_ground = false;
        a.state.yaw_rad = std::f64::consts::FRAC_PI_2;
        a.state.thrust_n = a.params.mass_kg * GRAVITY_MPS2;
        let cmd = MotorCommand {
            pitch_deg: 5.0,
            ..hover_cmd()
        };
        a.advance(0.5, &cmd, Vector3::zeros());
        // Facing +y, a nose-up pitch accelerates toward −y.
        assert!(a.state().vel_mps.y < -0.05, "{:?}", a.state().vel_mps);
    }

    #[test]
    fn non_finite_input_is_motors_off() {
        let mut a = Airframe::new(AirframeParams::default(), Vector3::new(0.0, 0.0, 0.0));
        let cmd = MotorCommand {
            thrust_pwm: f64::NAN,
            roll_deg: f64::INFINITY,
            ..Default::default()
        };
        a.advance(0.1, &cmd, Vector3::new(f64::NAN, 0.0, 0.0));
        assert!(a.state().pos_m.iter().all(|v| v.is_finite()));
        assert!(a.state().on_ground);
    }

    #[test]
    fn full_thrust_lifts_off_and_the_floor_catches_a_fall() {
        let mut a = Airframe::new(AirframeParams::default(), Vector3::zeros());
        let cmd = MotorCommand {
            thrust_pwm: 50_000.0,
            ..Default::default()
        };
        a.advance(0.5, &cmd, Vector3::zeros());
        assert!(a.state().pos_m.z > 0.05);
        a.advance(3.0, &MotorCommand::default(), Vector3::zeros());
        assert_eq!(a.state().pos_m.z, 0.0);
        assert!(a.state().on_ground);
    }

    #[test]
    fn wrap_pi_stays_in_range() {
        for k in -20..20 {
            let w = wrap_pi(k as f64 * 0.9);
            assert!(w > -std::f64::consts::PI && w <= std::f64::consts::PI);
        }
    }
}
