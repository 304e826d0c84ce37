//! The Consensus fast path of [`Tick::fly`] (Consensus, not landing, no go-to running: the
//! steady state of a formation flight). The same arithmetic as the general loop, in the same
//! order per UAV, but as three short passes over one block of UAVs (see `BLOCK_UAVS`) instead
//! of one long dependent chain per UAV: (1) the holds of Holding/Lost UAVs, r, u and the altitude hold's a_z; (2) the
//! attitude (the yaw rotation, glibc `sincos`) and the yaw rate; (3) the thrust, with the
//! record's per-UAV fields written in the same walk. Each pass's body
//! is short, so the out-of-order core overlaps consecutive UAVs.

use std::ops::Range;

use super::part::{Part, Shared};
use super::{Tick, UavStatus, RESTING_TICKS};
use crate::control::command::{attitude_from_accel, thrust_pwm, yaw_rate_dps};
use crate::control::law::{control, sliding};

impl Part<'_> {
    /// Step 4 in Consensus while not landing and no UAV is on a go-to, for `rows` of this part;
    /// the consensus sums (`acc`) are already computed. Uses `a_z` as per-UAV scratch
    /// (`None`: not flown by pass 1, so passes 2 and 3 leave its command alone).
    pub(super) fn fly_consensus(&mut self, sh: &Shared<'_>, rows: Range<usize>) {
        let (dt, leader) = (sh.dt, &sh.leader);
        let cp = sh.cfg.controller;
        let hold = sh.cfg.hold;
        let local = self.local(&rows);
        let (
            Some(statuses),
            Some(cmds),
            Some(recs),
            Some(thrusts),
            Some(a_zs),
            Some(lasts),
            Some(meas),
            Some(kins),
            Some(accs),
            Some(alts),
            Some(restings),
        ) = (
            sh.status.get(rows.clone()),
            self.cmds.get_mut(local.clone()),
            self.recs.get_mut(local.clone()),
            sh.thrusts.get(rows.clone()),
            self.a_z.get_mut(local.clone()),
            self.lasts.get_mut(local.clone()),
            sh.meas.get(rows.clone()),
            sh.kin.get(rows),
            self.acc.get(local.clone()),
            self.alts.get_mut(local.clone()),
            self.restings.get_mut(local),
        )
        else {
            return;
        };
        // Pass 1: the holds, r (25), u (46), the altitude hold (integrating: not ramping).
        let uavs = statuses
            .iter()
            .zip(thrusts)
            .zip(lasts.iter())
            .zip(meas)
            .zip(kins);
        let outs = cmds.iter_mut().zip(recs.iter_mut()).zip(a_zs.iter_mut());
        let states = accs.iter().zip(alts.iter_mut()).zip(restings.iter_mut());
        for ((((((&status, &thrust), &last), m), kin), ((cmd, rec), a_z)), ((acc, alt), resting)) in
            uavs.zip(outs).zip(states)
        {
            // Set again below once this UAV is flown (passes 2 and 3 take only those).
            *a_z = None;
            if status != UavStatus::Fresh {
                let hold = hold.with_thrust(thrust);
                if let Some(c) = Tick::unflown_cmd(status, &hold, Some(last), rec) {
                    *cmd = c;
                }
                continue;
            }
            let Some(acc) = acc else {
                continue;
            };
            let r = sliding(acc, cp.lambda_per_s);
            let u = control(&cp.k, r, cp.lambda_per_s, kin.vel, leader);
            *a_z = Some(alt.accel(&hold, hold.altitude_m, m.pos_m.z, m.vel_mps.z, dt, true));
            // Not landing: never resting (a latched switch-off stays latched).
            if *resting < RESTING_TICKS {
                *resting = 0;
            }
            rec.e_m = acc.e;
            rec.r_mps = r;
            rec.u_mps2 = u;
        }
        // Pass 2: roll, pitch (63) and the yaw rate of the UAVs pass 1 flew.
        for ((cmd, rec), (m, a_z)) in cmds
            .iter_mut()
            .zip(recs.iter())
            .zip(meas.iter().zip(a_zs.iter()))
        {
            if a_z.is_none() {
                continue;
            }
            let (roll_deg, pitch_deg) =
                attitude_from_accel(rec.u_mps2, m.yaw_rad, cp.convention, cp.tilt_limit_deg);
            cmd.roll_deg = roll_deg;
            cmd.pitch_deg = pitch_deg;
            cmd.yaw_rate_dps = yaw_rate_dps(&hold, m.yaw_rad);
        }
        // Pass 3: the thrust from a_z and the tilt, then every UAV's record fields and last
        // command (`Tick::record_uavs`'s work, so the tick walks the records once less).
        let uavs = statuses.iter().zip(meas.iter());
        let records = recs.iter_mut().zip(lasts.iter_mut());
        let flown = thrusts.iter().zip(a_zs.iter());
        for (((cmd, (status, meas)), (rec, last)), (&thrust, a_z)) in
            cmds.iter_mut().zip(uavs).zip(records).zip(flown)
        {
            // Built in a register and stored once: writing the u16 into `cmd` and then reading the
            // whole command back stalled on store-to-load forwarding (16 % of the tick at N = 10,000).
            let mut c = *cmd;
            if let Some(a_z) = *a_z {
                c.thrust_pwm = thrust_pwm(&hold.with_thrust(thrust), a_z, c.roll_deg, c.pitch_deg);
            }
            *cmd = c;
            *last = c;
            rec.cmd = c;
            rec.status = *status;
            rec.pos_m = meas.pos_m;
            rec.vel_mps = meas.vel_mps;
        }
    }
}
