//! The onboard state estimate the emulated firmware flies its own controllers by (the HL
//! commander's plans, the position controller). While external positions arrive, the estimate
//! is the true state: the Kalman filter fed by mocap is modelled as perfect. Once they stop,
//! the real estimate drifts: the Crazyflie's EKF has no accelerometer-bias states and, without
//! position updates (no flow, lighthouse or UWB deck), integrates the accelerometer and its
//! attitude error (bitcraze/crazyflie-firmware `src/modules/src/kalman_core/kalman_core.c`:
//! the state is position, velocity and attitude error only; `kalmanCorePredict` integrates the
//! IMU). The emulation takes the unkind, simple form of that: a constant acceleration error
//! from [`EXT_POS_TIMEOUT`] after the last external position, so the position error grows as
//! ½·b·t², and a new external position removes it (the filter's correction). The vertical part
//! makes the estimate read *low*, so a landing flown on it ends above the floor unless it aims
//! below it. With no external position ever fused (the complementary filter, the firmware's
//! default without a positioning deck, ignores them) it drifts from boot.

use flocktime::{Duration, Instant};
use nalgebra::Vector3;

use crate::plant::AirframeState;

/// The estimate starts drifting this long after the last external position (the EKF's
/// position variance needs a few updates' worth of time to matter).
pub const EXT_POS_TIMEOUT: Duration = Duration::from_millis(100);

/// The default acceleration error: 0.05 m/s² horizontally (about 0.3° of attitude error) and
/// 0.02 m/s² down. These magnitudes are an assumption of this emulation, not a measured
/// Crazyflie figure (no source gives one): larger real drift would end an onboard landing above
/// the floor sooner (`flockd_core::station::onboard::BELOW_GROUND_M`).
pub fn default_drift_mps2(id: u8) -> Vector3<f64> {
    // Each Crazyflie drifts its own way (golden-angle directions by id): deterministic.
    let a = f64::from(id) * 2.399_963;
    Vector3::new(0.05 * a.cos(), 0.05 * a.sin(), -0.02)
}

/// The estimate at `now` given the true state, the arrival time of the last external position
/// and the acceleration error `drift_mps2`.
pub fn estimate(
    now: Instant,
    truth: &AirframeState,
    last_ext_pos: Option<Instant>,
    drift_mps2: Vector3<f64>,
) -> AirframeState {
    let Some(at) = last_ext_pos else {
        return *truth;
    };
    let t_s = now
        .saturating_duration_since(at + EXT_POS_TIMEOUT)
        .as_secs_f64();
    if t_s <= 0.0 {
        return *truth;
    }
    let mut e = *truth;
    e.pos_m += drift_mps2 * (0.5 * t_s * t_s);
    e.vel_mps += drift_mps2 * t_s;
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_estimate_is_true_while_poses_arrive_and_drifts_quadratically_after() {
        let truth = AirframeState {
            pos_m: Vector3::new(0.0, 0.0, 0.7),
            ..AirframeState::resting_at(Vector3::zeros(), &Default::default())
        };
        let b = Vector3::new(0.0, 0.0, -0.02);
        let t0 = Instant::from_secs_f64(1.0);
        assert_eq!(estimate(t0, &truth, None, b).pos_m, truth.pos_m);
        let e = estimate(t0 + Duration::from_millis(50), &truth, Some(t0), b);
        assert_eq!(e.pos_m, truth.pos_m);
        // 2 s of drift: ½ · 0.02 · 4 = 4 cm low.
        let e = estimate(t0 + Duration::from_millis(2100), &truth, Some(t0), b);
        assert!((e.pos_m.z - 0.66).abs() < 1e-9, "{}", e.pos_m.z);
        assert!((e.vel_mps.z + 0.04).abs() < 1e-9);
    }
}
