//! The emulated Crazyflie's param and log services over CRTP bytes: TOC v2 download and a
//! CRC that the host can recompute from the items and that is the same on every boot; param
//! read/write by id, read-only and unknown ids, set-by-name; log block create/append/start/
//! stop/delete/reset with the firmware's errnos and limits, and log data decoded with
//! `radio::crtp`'s log-data parser.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use cfsim::toc::{self, find_log, find_param_full};
use cfsim::{CfConfig, EmulatedCrazyflie};
use flocktime::Instant;
use nalgebra::Vector3;
use radio::crtp::dispatch::Downlink;
use radio::crtp::log::{LogCommand, LogControl, LogType, LogVar, LogVarList, LogVarSource};
use radio::crtp::param::{
    ParamReadRequest, ParamSetByName, ParamTypeByte, ParamValue, ParamValueType, ParamWrite,
    RawValue,
};
use radio::crtp::text::NamePair;
use radio::crtp::toc::{TocItem, TocPort, TocReply, TocRequest};
use radio::crtp::{CrtpPacket, FwStatus, Message};

fn boot() -> EmulatedCrazyflie {
    let mut cf = EmulatedCrazyflie::new(CfConfig::default(), Instant::ZERO);
    while cf.pop_downlink().is_some() {}
    cf
}

/// Send one packet at `t_ms` and return every reply it produced.
fn ask(cf: &mut EmulatedCrazyflie, t_ms: u64, p: &CrtpPacket) -> Vec<Downlink> {
    let mut b = [0u8; 32];
    let n = p.emit(&mut b).unwrap();
    let _ = cf.receive_crtp(Instant::from_millis(t_ms), &b[..n]);
    std::iter::from_fn(|| cf.pop_downlink())
        .map(|p| Downlink::decode(&p).unwrap())
        .collect()
}

fn fetch_toc(cf: &mut EmulatedCrazyflie, port: TocPort) -> (u16, u32, Vec<TocItem>) {
    let info = ask(cf, 0, &port.packet(&TocRequest::Info).unwrap());
    let (count, crc) = match info.as_slice() {
        [Downlink::Toc(p, TocReply::Info(i))] if *p == port => (i.count, i.crc32),
        other => panic!("{other:?}"),
    };
    let items = (0..count)
        .map(|index| {
            match ask(cf, 0, &port.packet(&TocRequest::Item { index }).unwrap()).as_slice() {
                [Downlink::Toc(_, TocReply::Item(it))] => {
                    assert_eq!(it.index, index);
                    *it
                }
                other => panic!("{other:?}"),
            }
        })
        .collect();
    let past = ask(
        cf,
        0,
        &port.packet(&TocRequest::Item { index: count }).unwrap(),
    );
    assert!(matches!(
        past.as_slice(),
        [Downlink::Toc(_, TocReply::ItemOutOfRange)]
    ));
    (count, crc, items)
}

fn host_crc(items: &[TocItem]) -> u32 {
    let owned: Vec<(String, String, u8)> = items
        .iter()
        .map(|it| {
            (
                String::from_utf8(it.names.group().to_vec()).unwrap(),
                String::from_utf8(it.names.name().to_vec()).unwrap(),
                it.type_byte,
            )
        })
        .collect();
    toc::toc_crc(owned.iter().map(|(g, n, t)| (g.as_str(), n.as_str(), *t)))
}

#[test]
fn toc_download_and_a_stable_crc_on_both_ports() {
    let mut cf = boot();
    let (n_log, crc_log, log_items) = fetch_toc(&mut cf, TocPort::Log);
    let (n_par, crc_par, par_items) = fetch_toc(&mut cf, TocPort::Param);
    assert_eq!(usize::from(n_log), toc::LOG_TOC.len());
    assert_eq!(usize::from(n_par), toc::PARAM_TOC.len());
    assert_eq!(host_crc(&log_items), crc_log);
    assert_eq!(host_crc(&par_items), crc_par);
    assert_ne!(crc_log, crc_par);
    // Same on every boot (cflib caches on the CRC alone).
    let mut again = EmulatedCrazyflie::new(CfConfig::default(), Instant::from_millis(5));
    while again.pop_downlink().is_some() {}
    assert_eq!(again.toc_crcs(), (crc_log, crc_par));
    assert_eq!(fetch_toc(&mut again, TocPort::Log).1, crc_log);
    // The log info carries the limits: 16 blocks, 128 ops.
    let info = ask(&mut cf, 0, &TocPort::Log.packet(&TocRequest::Info).unwrap());
    let Downlink::Toc(_, TocReply::Info(i)) = info[0] else {
        panic!()
    };
    let l = i.log_limits.unwrap();
    assert_eq!((l.max_blocks, l.max_ops), (16, 128));
    // Types: pm.vbat float (7), supervisor.info u16 (2); stabilizer.stop u8 param (0x08).
    let vbat = &log_items[usize::from(find_log("pm.vbat").unwrap())];
    assert_eq!((vbat.names.group(), vbat.type_byte), (&b"pm"[..], 7));
    let sup = &log_items[usize::from(find_log("supervisor.info").unwrap())];
    assert_eq!(sup.type_byte, 2);
    let stop = &par_items[usize::from(find_param_full("stabilizer.stop").unwrap())];
    assert_eq!(stop.type_byte, 0x08);
}

fn write(id: u16, bytes: &[u8]) -> CrtpPacket {
    ParamWrite {
        id,
        value: RawValue::new(bytes).unwrap(),
    }
    .to_packet()
    .unwrap()
}

#[test]
fn param_write_echo_read_back_read_only_and_unknown() {
    let mut cf = boot();
    let id = find_param_full("locSrv.extPosStdDev").unwrap();
    let v = 0.001f32.to_le_bytes();
    match ask(&mut cf, 0, &write(id, &v)).as_slice() {
        [Downlink::ParamWrite(w)] => assert_eq!((w.id, w.value.as_bytes()), (id, &v[..])),
        other => panic!("{other:?}"),
    }
    let read = ParamReadRequest { id }.to_packet().unwrap();
    match ask(&mut cf, 0, &read).as_slice() {
        [Downlink::ParamRead(r)] => {
            assert_eq!(r.status, FwStatus::Ok);
            assert_eq!(
                r.value.decode(ParamValueType::F32).unwrap(),
                ParamValue::F32(0.001)
            );
        }
        other => panic!("{other:?}"),
    }
    // Read-only: no reply at all, value unchanged.
    let ro = find_param_full("cpu.flash").unwrap();
    assert!(ask(&mut cf, 0, &write(ro, &[9, 9])).is_empty());
    assert_eq!(cf.param("cpu.flash"), Some(1024.0));
    // Unknown id: write → [id][ENOENT]; read → [id][ENOENT].
    match ask(&mut cf, 0, &write(500, &[1])).as_slice() {
        [Downlink::ParamWrite(w)] => assert_eq!(w.value.as_bytes(), &[2]),
        other => panic!("{other:?}"),
    }
    let r = ask(
        &mut cf,
        0,
        &ParamReadRequest { id: 500 }.to_packet().unwrap(),
    );
    assert!(matches!(r.as_slice(), [Downlink::ParamRead(r)] if r.status == FwStatus::NoEntry));
    // The HL group mask param drives the firmware's group mask.
    let gm = find_param_full("hlCommander.groupmask").unwrap();
    ask(&mut cf, 0, &write(gm, &[4]));
    assert_eq!(cf.param("hlCommander.groupmask"), Some(4.0));
}

#[test]
fn param_set_by_name() {
    let mut cf = boot();
    // Golden row 39's layout (set-by-name of commander.enHighLevel, u8), with value 0.
    let p = CrtpPacket::parse(&[
        0x2F, 0x00, b'c', b'o', b'm', b'm', b'a', b'n', b'd', b'e', b'r', 0x00, b'e', b'n', b'H',
        b'i', b'g', b'h', b'L', b'e', b'v', b'e', b'l', 0x00, 0x08, 0x00,
    ])
    .unwrap();
    match ask(&mut cf, 0, &p).as_slice() {
        [Downlink::ParamSetByName(r)] => assert_eq!(r.status, FwStatus::Ok),
        other => panic!("{other:?}"),
    }
    assert_eq!(cf.param("commander.enHighLevel"), Some(0.0));
    let unknown = ParamSetByName {
        names: NamePair::new(b"no", b"such").unwrap(),
        type_byte: ParamTypeByte(0x08),
        value: RawValue::new(&[1]).unwrap(),
    };
    match ask(&mut cf, 0, &unknown.to_packet().unwrap()).as_slice() {
        [Downlink::ParamSetByName(r)] => assert_eq!(r.status, FwStatus::NoEntry),
        other => panic!("{other:?}"),
    }
}

fn vars(names: &[(&str, LogType)]) -> LogVarList {
    let v: Vec<LogVar> = names
        .iter()
        .map(|(n, t)| LogVar::toc(find_log(n).unwrap(), *t))
        .collect();
    LogVarList::new(&v).unwrap()
}

fn control(cf: &mut EmulatedCrazyflie, t_ms: u64, c: LogControl) -> (LogCommand, u8, FwStatus) {
    match ask(cf, t_ms, &c.to_packet().unwrap()).as_slice() {
        [Downlink::LogControl(r)] => (r.command, r.block_id, r.status),
        other => panic!("{other:?}"),
    }
}

#[test]
fn log_block_lifecycle_errnos_and_limits() {
    use LogCommand as C;
    let mut cf = boot();
    let create = |id, v| LogControl::CreateV2 {
        block_id: id,
        vars: v,
    };
    let xyz = vars(&[
        ("stateEstimate.x", LogType::F32),
        ("stateEstimate.y", LogType::F32),
        ("stateEstimate.z", LogType::F32),
    ]);
    assert_eq!(
        control(&mut cf, 0, create(1, xyz)),
        (C::CreateV2, 1, FwStatus::Ok)
    );
    assert_eq!(
        control(&mut cf, 0, create(1, xyz)),
        (C::CreateV2, 1, FwStatus::Exists)
    );
    // 3 floats (12 B) + 3 more = 24 B; then + 4 = 28 > 26: E2BIG, and the block keeps 24 B.
    let more = vars(&[
        ("stateEstimate.vx", LogType::F32),
        ("stateEstimate.vy", LogType::F32),
        ("stateEstimate.vz", LogType::F32),
    ]);
    assert_eq!(
        control(
            &mut cf,
            0,
            LogControl::AppendV2 {
                block_id: 1,
                vars: more
            }
        ),
        (C::AppendV2, 1, FwStatus::Ok)
    );
    let one = vars(&[("pm.vbat", LogType::F32)]);
    assert_eq!(
        control(
            &mut cf,
            0,
            LogControl::AppendV2 {
                block_id: 1,
                vars: one
            }
        ),
        (C::AppendV2, 1, FwStatus::TooBig)
    );
    // Fetch-as u16 (2 bytes) still fits: 26 exactly.
    let small = vars(&[("pm.vbatMV", LogType::U16)]);
    assert_eq!(
        control(
            &mut cf,
            0,
            LogControl::AppendV2 {
                block_id: 1,
                vars: small
            }
        ),
        (C::AppendV2, 1, FwStatus::Ok)
    );
    assert_eq!(
        control(
            &mut cf,
            0,
            LogControl::AppendV2 {
                block_id: 9,
                vars: small
            }
        ),
        (C::AppendV2, 9, FwStatus::NoEntry)
    );
    // Unknown variable id and raw memory variables.
    let bad = LogVarList::new(&[LogVar::toc(999, LogType::U8)]).unwrap();
    assert_eq!(
        control(&mut cf, 0, create(2, bad)),
        (C::CreateV2, 2, FwStatus::NoEntry)
    );
    let mem = LogVarList::new(&[LogVar {
        storage: LogType::U8,
        fetch_as: LogType::U8,
        source: LogVarSource::Memory {
            address: 0x2000_0000,
        },
    }])
    .unwrap();
    assert_eq!(
        control(&mut cf, 0, create(2, mem)),
        (C::CreateV2, 2, FwStatus::NoEntry)
    );
    assert_eq!(cf.log_blocks(), (1, 0), "failed creates leave no block");
    // 16 blocks at most.
    for id in 2..=16 {
        assert_eq!(
            control(&mut cf, 0, create(id, one)).2,
            FwStatus::Ok,
            "block {id}"
        );
    }
    assert_eq!(
        control(&mut cf, 0, create(17, one)),
        (C::CreateV2, 17, FwStatus::NoMemory)
    );
    // Start/stop/delete of missing blocks.
    let start = |id| LogControl::Start {
        block_id: id,
        period_10ms: 1,
    };
    assert_eq!(
        control(&mut cf, 0, start(40)),
        (C::Start, 40, FwStatus::NoEntry)
    );
    assert_eq!(
        control(&mut cf, 0, LogControl::Stop { block_id: 40 }),
        (C::Stop, 40, FwStatus::NoEntry)
    );
    assert_eq!(
        control(&mut cf, 0, LogControl::Delete { block_id: 16 }),
        (C::Delete, 16, FwStatus::Ok)
    );
    assert_eq!(
        control(&mut cf, 0, LogControl::Delete { block_id: 16 }),
        (C::Delete, 16, FwStatus::NoEntry)
    );
    assert_eq!(control(&mut cf, 0, start(1)), (C::Start, 1, FwStatus::Ok));
    assert_eq!(cf.log_blocks(), (15, 1));
    assert_eq!(control(&mut cf, 0, LogControl::Reset).2, FwStatus::Ok);
    assert_eq!(cf.log_blocks(), (0, 0));
}

#[test]
fn log_data_at_the_block_period_with_ms_timestamps() {
    let mut cf = boot();
    let layout = [LogType::F32, LogType::U16, LogType::Fp16, LogType::U8];
    let v = vars(&[
        ("pm.vbat", LogType::F32),
        ("supervisor.info", LogType::U16),
        ("stateEstimate.z", LogType::Fp16),
        ("radio.isConnected", LogType::U8),
    ]);
    control(
        &mut cf,
        0,
        LogControl::CreateV2 {
            block_id: 7,
            vars: v,
        },
    );
    let s = LogControl::StartV2 {
        block_id: 7,
        period_ms: 25,
    };
    assert_eq!(control(&mut cf, 0, s).2, FwStatus::Ok);
    for ms in 1..=100 {
        cf.step(Instant::from_millis(ms), 0.001, Vector3::zeros());
    }
    let data: Vec<_> = std::iter::from_fn(|| cf.pop_downlink())
        .map(|p| match Downlink::decode(&p).unwrap() {
            Downlink::LogData(d) => d,
            other => panic!("{other:?}"),
        })
        .collect();
    assert_eq!(
        data.iter().map(|d| d.timestamp_ms).collect::<Vec<_>>(),
        vec![25, 50, 75, 100]
    );
    for d in &data {
        assert_eq!(d.block_id, 7);
        assert!(d.matches_layout(&layout));
        let vals: Vec<f64> = d.values(&layout).map(|v| v.unwrap().as_f64()).collect();
        assert!((vals[0] - 4.15).abs() < 0.01, "vbat {vals:?}");
        // The supervisor is still booting (ready at 120 ms): auto-arm bit set throughout.
        assert_ne!(vals[1] as u16 & 1 << 2, 0, "{vals:?}");
        assert_eq!(vals[2], 0.0);
        assert_eq!(vals[3], 1.0, "a packet arrived within the last second");
    }
    let last = data
        .last()
        .unwrap()
        .values(&layout)
        .nth(1)
        .unwrap()
        .unwrap();
    let now = Instant::from_millis(100);
    assert_eq!(last.as_f64(), f64::from(cf.firmware().state_bitfield(now)));
    // Stop: no more data.
    control(&mut cf, 100, LogControl::Stop { block_id: 7 });
    for ms in 101..=200 {
        cf.step(Instant::from_millis(ms), 0.001, Vector3::zeros());
    }
    assert_eq!(cf.downlink_len(), 0);
}

/// Issue 11 item 7: the packets cflib 0.1.34 builds for a block of ten 1-byte variables
/// (`fixtures/crtp/r11_log_create_cflib_ten_u8.hex` has the captured bytes; here the same
/// layout over the emulated TOC's 1-byte variables). The CREATE carries 9 records plus the
/// tenth variable's type byte, which the firmware ignores ((size − 2) / 3 records, log.c
/// @2026.04 ~l.339-342); the APPEND adds the tenth. The block then logs 10 bytes.
#[test]
fn r11_cflib_ten_variable_block_with_a_stray_byte_is_created_and_logs_ten_values() {
    let mut cf = boot();
    let one_byte = [
        ("pm.state", 0x44u8),
        ("pm.batteryLevel", 0x11),
        ("radio.rssi", 0x11),
        ("radio.isConnected", 0x11),
    ];
    let ten: Vec<(u16, u8)> = (0..10)
        .map(|k| {
            let (name, ty) = one_byte[k % one_byte.len()];
            (find_log(name).unwrap(), ty)
        })
        .collect();
    let record = |(id, ty): (u16, u8)| [ty, id.to_le_bytes()[0], id.to_le_bytes()[1]];
    let mut create = vec![0x5D, 0x06, 0x04];
    for &v in &ten[..9] {
        create.extend(record(v));
    }
    create.push(ten[9].1);
    assert_eq!(create.len() - 1, 30, "a full CRTP payload");
    let mut append = vec![0x5D, 0x07, 0x04];
    append.extend(record(ten[9]));
    for (frame, cmd) in [
        (&create, LogCommand::CreateV2),
        (&append, LogCommand::AppendV2),
    ] {
        let reply = ask(&mut cf, 0, &CrtpPacket::parse(frame).unwrap());
        match reply.as_slice() {
            [Downlink::LogControl(r)] => {
                assert_eq!((r.command, r.block_id, r.status), (cmd, 4, FwStatus::Ok))
            }
            other => panic!("{other:?}"),
        }
    }
    assert_eq!(cf.counters().rx_malformed, 0);
    let start = LogControl::Start {
        block_id: 4,
        period_10ms: 10,
    };
    assert_eq!(control(&mut cf, 0, start).2, FwStatus::Ok);
    for ms in 1..=100 {
        cf.step(Instant::from_millis(ms), 0.001, Vector3::zeros());
    }
    let data: Vec<_> = std::iter::from_fn(|| cf.pop_downlink())
        .filter_map(|p| match Downlink::decode(&p).unwrap() {
            Downlink::LogData(d) => Some(d),
            _ => None,
        })
        .collect();
    assert_eq!(data.len(), 1);
    assert_eq!(data[0].value_bytes().len(), 10, "ten 1-byte values");
}
