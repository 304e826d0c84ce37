#!/usr/bin/env python3
"""cflib acceptance check against flockd's emulated Crazyflie UDP server (dev/test tool only).

Connects with cflib to udp://HOST:PORT, downloads the log and param TOCs (and every param
value), sets a parameter and reads it back, reads a log variable, does a high-level take-off
to 0.5 m and checks stateEstimate.z, then lands. Exit status 0 when every check passes.

    pip install cflib
    cargo run --example sim_cf_server -- --port 19850 &
    python3 tests/cflib/cflib_smoke.py --uri udp://127.0.0.1:19850
"""
import argparse
import sys
import threading
import time

import cflib.crtp
from cflib.crazyflie import Crazyflie
from cflib.crazyflie.log import LogConfig
from cflib.crazyflie.syncCrazyflie import SyncCrazyflie
from cflib.crazyflie.syncLogger import SyncLogger


def check(ok, what):
    print(('PASS ' if ok else 'FAIL ') + what, flush=True)
    if not ok:
        sys.exit(1)


def toc_names(toc):
    return ['%s.%s' % (g, n) for g in toc.toc for n in toc.toc[g]]


def set_and_wait(cf, name, value, timeout_s=2.0):
    """Set a param and wait for the Crazyflie's write echo to update cflib's value."""
    done = threading.Event()
    group, pname = name.split('.')

    def cb(full, val):
        done.set()

    cf.param.add_update_callback(group=group, name=pname, cb=cb)
    cf.param.set_value(name, value)
    got = done.wait(timeout_s)
    cf.param.remove_update_callback(group=group, name=pname, cb=cb)
    return got


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--uri', default='udp://127.0.0.1:19850')
    ap.add_argument('--height', type=float, default=0.5)
    args = ap.parse_args()

    cflib.crtp.init_drivers()
    cf = Crazyflie(rw_cache=None)
    t0 = time.time()
    with SyncCrazyflie(args.uri, cf=cf) as scf:
        print('connected to %s in %.2f s, protocol version %d' %
              (args.uri, time.time() - t0, cf.platform.get_protocol_version()), flush=True)
        check(cf.platform.get_protocol_version() == 12, 'protocol version 12')

        log_vars = toc_names(cf.log.toc)
        params = toc_names(cf.param.toc)
        print('log TOC: %d variables, param TOC: %d parameters' % (len(log_vars), len(params)))
        for v in ('pm.vbat', 'stateEstimate.z', 'supervisor.info', 'radio.rssi'):
            check(v in log_vars, 'log TOC has %s' % v)
        for p in ('commander.enHighLevel', 'stabilizer.stop', 'locSrv.extPosStdDev'):
            check(p in params, 'param TOC has %s' % p)

        scf.wait_for_params()
        check(True, 'all %d param values fetched' % len(params))
        before = float(cf.param.get_value('locSrv.extPosStdDev'))
        check(set_and_wait(cf, 'locSrv.extPosStdDev', '0.005'), 'param write echoed')
        after = float(cf.param.get_value('locSrv.extPosStdDev'))
        print('locSrv.extPosStdDev: %.4f -> %.4f' % (before, after))
        check(abs(after - 0.005) < 1e-6, 'param read back')
        check(set_and_wait(cf, 'commander.enHighLevel', '1'), 'commander.enHighLevel = 1')

        bat = LogConfig(name='bat', period_in_ms=100)
        bat.add_variable('pm.vbat', 'float')
        with SyncLogger(scf, bat) as logger:
            for ts, data, _ in logger:
                vbat = data['pm.vbat']
                print('pm.vbat = %.3f V at t = %d ms' % (vbat, ts))
                check(3.0 < vbat < 4.3, 'pm.vbat plausible')
                break

        z_log = LogConfig(name='z', period_in_ms=100)
        z_log.add_variable('stateEstimate.z', 'float')
        z_log.add_variable('supervisor.info', 'uint16_t')
        hl = cf.high_level_commander
        hl.takeoff(args.height, 2.0)
        z_max = 0.0
        z_last = 0.0
        with SyncLogger(scf, z_log) as logger:
            start = time.time()
            for ts, data, _ in logger:
                z_last = data['stateEstimate.z']
                z_max = max(z_max, z_last)
                if int((time.time() - start) * 10) % 5 == 0:
                    print('t=%5d ms  z=%.3f m  supervisor.info=0x%04X' %
                          (ts, z_last, data['supervisor.info']), flush=True)
                if time.time() - start > 3.5:
                    break
        print('after take-off: z = %.3f m (max %.3f m)' % (z_last, z_max))
        check(abs(z_last - args.height) < 0.05, 'stateEstimate.z within 5 cm of %.2f m' % args.height)
        hl.land(0.0, 2.0)
        time.sleep(2.5)
        hl.stop()
    print('ALL CHECKS PASSED')


if __name__ == '__main__':
    main()
