//! The Consensus fast path of [`Tick::fly`] (Consensus, not landing, no go-to running: the
//! steady state of a formation flight). The same arithmetic as the general loop, in the same
//! order per UAV, but as three short passes over all UAVs instead of one long dependent chain
//! per UAV: (1) the holds of Holding/Lost UAVs, r, u and the altitude hold's a_z; (2) the
//! attitude (the yaw rotation, glibc `sincos`) and the yaw rate; (3) the thrust, with the
//! record's per-UAV fields written in the same walk. Each pass's body
//! is short, so the out-of-order core overlaps consecutive UAVs.

use super::{Tick, TickState, UavStatus, RESTING_TICKS};
use crate::control::command::{attitude_from_accel, thrust_pwm, yaw_rate_dps};
use crate::control::law::{control, sliding, Leader};

impl Tick {
    /// Step 4 in Consensus while not landing and no UAV is on a go-to; the consensus sums
    /// (`consensus_acc`) are already computed. Uses `a_z` as per-UAV scratch
    /// (`None`: not flown by pass 1, so passes 2 and 3 leave its command alone).
    pub(super) fn fly_consensus(&mut self, dt: f64, leader: &Leader, st: &mut TickState) {
        let cp = self.cfg.controller;
        let hold = self.cfg.hold;
        // Pass 1: the holds, r (25), u (46), the altitude hold (integrating: not ramping).
        for i in 0..self.len() {
            let status = self.status.get(i).copied().unwrap_or(UavStatus::Lost);
            let (Some(cmd), Some(rec), Some(&thrust), Some(a_z)) = (
                self.commands.get_mut(i),
                self.record.uavs.get_mut(i),
                self.thrusts.get(i),
                self.a_z.get_mut(i),
            ) else {
                continue;
            };
            // Set again below once this UAV is flown (passes 2 and 3 take only those).
            *a_z = None;
            if status != UavStatus::Fresh {
                let last = st.last_cmd.get(i).copied();
                if let Some(c) = Self::unflown_cmd(status, &hold.with_thrust(thrust), last, rec) {
                    *cmd = c;
                }
                continue;
            }
            let (Some(m), Some(&v_i), Some(&Some(acc)), Some(alt)) = (
                st.last_meas.get(i),
                self.vel.get(i),
                self.consensus_acc.get(i),
                st.alt.get_mut(i),
            ) else {
                continue;
            };
            let r = sliding(&acc, cp.lambda_per_s);
            let u = control(&cp.k, r, cp.lambda_per_s, v_i, leader);
            *a_z = Some(alt.accel(&hold, hold.altitude_m, m.pos_m.z, m.vel_mps.z, dt, true));
            if let Some(resting) = st.resting.get_mut(i) {
                // Not landing: never resting (a latched switch-off stays latched).
                if *resting < RESTING_TICKS {
                    *resting = 0;
                }
            }
            rec.e_m = acc.e;
            rec.r_mps = r;
            rec.u_mps2 = u;
        }
        // Pass 2: roll, pitch (63) and the yaw rate of the UAVs pass 1 flew.
        for i in 0..self.len() {
            let (Some(cmd), Some(rec), Some(m), Some(Some(_))) = (
                self.commands.get_mut(i),
                self.record.uavs.get(i),
                st.last_meas.get(i),
                self.a_z.get(i),
            ) else {
                continue;
            };
            let (roll_deg, pitch_deg) =
                attitude_from_accel(rec.u_mps2, m.yaw_rad, cp.convention, cp.tilt_limit_deg);
            cmd.roll_deg = roll_deg;
            cmd.pitch_deg = pitch_deg;
            cmd.yaw_rate_dps = yaw_rate_dps(&hold, m.yaw_rad);
        }
        // Pass 3: the thrust from a_z and the tilt, then every UAV's record fields and last
        // command (`Tick::record_uavs`'s work, so the tick walks the records once less).
        let uavs = self.status.iter().zip(st.last_meas.iter());
        let records = self.record.uavs.iter_mut().zip(st.last_cmd.iter_mut());
        let flown = self.thrusts.iter().zip(self.a_z.iter());
        for (((cmd, (status, meas)), (rec, last)), (&thrust, a_z)) in
            self.commands.iter_mut().zip(uavs).zip(records).zip(flown)
        {
            if let Some(a_z) = *a_z {
                cmd.thrust_pwm =
                    thrust_pwm(&hold.with_thrust(thrust), a_z, cmd.roll_deg, cmd.pitch_deg);
            }
            *last = *cmd;
            rec.cmd = *cmd;
            rec.status = *status;
            rec.pos_m = meas.pos_m;
            rec.vel_mps = meas.vel_mps;
        }
    }
}
