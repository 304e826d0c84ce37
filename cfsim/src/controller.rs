//! The onboard controller of the emulated Crazyflie: the [`Setpoint`] the commander holds, in
//! the firmware's meaning (`setpoint_t` reduced to the modes flockd uses), and the cascaded
//! position → velocity → attitude/thrust law that turns it into a [`MotorCommand`], with the
//! supervisor's level-out override and the idle-thrust floor of armed motors. The law is our
//! own (the firmware's PID/Mellinger controllers are not reproduced); who may set the setpoint
//! and when it is overridden is `firmware.rs` and `supervisor.rs`.

use crate::plant::{wrap_pi, AirframeState, MotorCommand, GRAVITY_MPS2};
use nalgebra::Vector3;

/// A setpoint in the firmware's meaning (`setpoint_t`, reduced to the modes flockd uses).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Setpoint {
    /// `nullSetpoint`: every mode disabled, thrust 0: motors off.
    Null,
    /// RPYT: roll/pitch absolute (deg), yaw rate (deg/s), z mode disabled with this thrust.
    Attitude {
        /// Roll, deg.
        roll_deg: f64,
        /// Pitch, deg.
        pitch_deg: f64,
        /// Yaw rate, deg/s.
        yaw_rate_dps: f64,
        /// Thrust after the lock and the 1000/60000 limits, PWM.
        thrust_pwm: f64,
    },
    /// Absolute position with a velocity feed-forward and an absolute yaw (generic position
    /// and full-state setpoints, HL plans).
    Position {
        /// Position, m (world).
        pos_m: Vector3<f64>,
        /// Velocity feed-forward, m/s.
        vel_mps: Vector3<f64>,
        /// Yaw, rad.
        yaw_rad: f64,
    },
    /// World-frame velocity and yaw rate.
    Velocity {
        /// Velocity, m/s (world).
        vel_mps: Vector3<f64>,
        /// Yaw rate, deg/s.
        yaw_rate_dps: f64,
    },
}

/// Controller gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Controller {
    /// Hover PWM the controller assumes.
    pub hover_pwm: f64,
    /// Position loop natural frequency, rad/s.
    pub pos_omega: f64,
}

impl Controller {
    /// The controller on a setpoint; `level_out` applies the level-out override: x/y disabled,
    /// roll/pitch 0 (absolute), yaw rate 0, the z mode kept (@2026.04:supervisor.c ~l.457-467,
    /// @2023.02:commander.c ~l.109-121). So an RPYT setpoint keeps its thrust (no altitude
    /// hold), a position setpoint holds its z, a velocity setpoint keeps its vz.
    pub fn control(&self, sp: &Setpoint, level_out: bool, truth: &AirframeState) -> MotorCommand {
        let mut c = match *sp {
            Setpoint::Null => return MotorCommand::default(),
            Setpoint::Attitude {
                roll_deg,
                pitch_deg,
                yaw_rate_dps,
                thrust_pwm,
            } => MotorCommand {
                roll_deg,
                pitch_deg,
                yaw_rate_dps,
                thrust_pwm,
            },
            Setpoint::Position {
                pos_m,
                vel_mps,
                yaw_rad,
            } => {
                if level_out {
                    let w = self.pos_omega;
                    let az = (pos_m.z - truth.pos_m.z) * w * w;
                    self.vertical_control(truth, vel_mps.z, az)
                } else {
                    self.position_control(truth, pos_m, vel_mps, yaw_rad)
                }
            }
            Setpoint::Velocity {
                vel_mps,
                yaw_rate_dps,
            } => {
                if level_out {
                    self.vertical_control(truth, vel_mps.z, 0.0)
                } else {
                    let mut c = self.velocity_control(truth, vel_mps, Vector3::zeros());
                    c.yaw_rate_dps = yaw_rate_dps;
                    c
                }
            }
        };
        if level_out {
            c.roll_deg = 0.0;
            c.pitch_deg = 0.0;
            c.yaw_rate_dps = 0.0;
        }
        c
    }

    /// Onboard cascaded position → acceleration → attitude/thrust controller.
    fn position_control(
        &self,
        truth: &AirframeState,
        pos_ref_m: Vector3<f64>,
        vel_ref_mps: Vector3<f64>,
        yaw_ref_rad: f64,
    ) -> MotorCommand {
        let w = self.pos_omega;
        let acc_ff = (pos_ref_m - truth.pos_m) * (w * w);
        let mut c = self.velocity_control(truth, vel_ref_mps, acc_ff);
        c.yaw_rate_dps = (-2.0 * wrap_pi(truth.yaw_rad - yaw_ref_rad))
            .to_degrees()
            .clamp(-90.0, 90.0);
        c
    }

    /// Thrust only, level attitude: z velocity tracking plus an extra vertical acceleration.
    fn vertical_control(&self, truth: &AirframeState, vz_ref: f64, az_extra: f64) -> MotorCommand {
        let a = Vector3::new(
            0.0,
            0.0,
            az_extra + (vz_ref - truth.vel_mps.z) * 2.0 * self.pos_omega,
        );
        let mut c = self.thrust_for(a, 0.0, 0.0);
        c.roll_deg = 0.0;
        c.pitch_deg = 0.0;
        c
    }

    fn velocity_control(
        &self,
        truth: &AirframeState,
        vel_ref_mps: Vector3<f64>,
        acc_extra_mps2: Vector3<f64>,
    ) -> MotorCommand {
        let kd = 2.0 * self.pos_omega;
        let a = acc_extra_mps2 + (vel_ref_mps - truth.vel_mps) * kd;
        let (sy, cy) = truth.yaw_rad.sin_cos();
        let ax_h = cy * a.x + sy * a.y;
        let ay_h = -sy * a.x + cy * a.y;
        let lim = 20.0;
        let pitch_deg = (-ax_h / GRAVITY_MPS2).to_degrees().clamp(-lim, lim);
        let roll_deg = (-ay_h / GRAVITY_MPS2).to_degrees().clamp(-lim, lim);
        self.thrust_for(a, roll_deg, pitch_deg)
    }

    fn thrust_for(&self, a: Vector3<f64>, roll_deg: f64, pitch_deg: f64) -> MotorCommand {
        let az = a.z.clamp(-GRAVITY_MPS2 / 2.0, GRAVITY_MPS2 / 2.0);
        let tilt = (roll_deg.to_radians().cos() * pitch_deg.to_radians().cos()).max(0.5);
        let thrust = (self.hover_pwm * (GRAVITY_MPS2 + az) / (GRAVITY_MPS2 * tilt))
            .clamp(10_000.0, 60_000.0);
        MotorCommand {
            roll_deg,
            pitch_deg,
            yaw_rate_dps: 0.0,
            thrust_pwm: thrust,
        }
    }
}

/// `capMinThrust`: armed motors never run below the idle thrust
/// (@2026.04:power_distribution_quadrotor.c ~l.76-82, 137).
pub(crate) fn with_idle(mut c: MotorCommand, idle_pwm: f64) -> MotorCommand {
    if c.thrust_pwm < idle_pwm {
        c.thrust_pwm = idle_pwm;
    }
    c
}
