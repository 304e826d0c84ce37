//! The status text (pure): per UAV state, data health, position, link quality and RSSI,
//! battery, trust in each neighbour; loop period and jitter, deadline misses, mocap rate, dropped
//! records, the last take-off refusal, the failsafes not yet acknowledged. The terminal, the control socket's `status` and the
//! headless log all show this text.

use std::fmt::Write as _;

use crate::runtime::StatusView;

/// Render `s` as lines (no trailing newline on the last).
pub fn render(s: &StatusView) -> Vec<String> {
    let mut out = Vec::with_capacity(s.uavs.len() + 8);
    let l = &s.loop_stats;
    out.push(format!(
        "flockd  t={:.1}s  state: {}  loop: period p50 {} us p99 {} us  jitter p99 {} us max {} us  misses {}  mocap {:.0} Hz  dropped records {}",
        s.t_s,
        s.state,
        l.period.p50_us,
        l.period.p99_us,
        l.jitter.p99_us,
        l.jitter.max_us,
        l.deadline_misses,
        s.mocap_rate_hz,
        s.records_dropped
    ));
    if let Some((rate, expected)) = s.mocap_rate_alert {
        out.push(format!(
            "MOCAP RATE {rate:.0} Hz, expected {expected:.0} Hz (check the Tracker's output rate, the network, or whether the stream stopped)"
        ));
    }
    out.push(format!("mission: {}", s.script));
    let (q, r) = (&s.mocap, &s.mocap_rx);
    out.push(format!(
        "mocap: {} frames, {} gaps, {} duplicate, {} out of order, {} restarts, rejected {} speed / {} volume / {} frozen; receiver {} datagrams, {} bad sender, {} otherwise rejected, {} conflicts ({} second sender, {} frame numbers, {} body)",
        q.frames,
        q.gaps,
        q.duplicates,
        q.out_of_order,
        q.restarts,
        q.outlier_speed,
        q.outlier_volume,
        q.frozen,
        r.received,
        r.bad_sender,
        r.rejected().saturating_sub(r.bad_sender),
        r.integrity.conflicts(),
        r.integrity.second_sender,
        r.integrity.frame_jumps,
        r.integrity.body_conflicts
    ));
    out.push(format!(
        "{:<8} {:<6} {:>7} {:>7} {:>7}  {:<5} {:>5} {:>6} {:>6} {:>4}  trust d_ij",
        "uav", "mocap", "x_m", "y_m", "z_m", "link", "qual", "rssi", "vbat", "crtp"
    ));
    for u in &s.uavs {
        let mut trust = String::new();
        for (j, d) in &u.trust {
            let name = s.uavs.get(*j).map_or("?", |r| r.name.as_str());
            let _ = write!(trust, "{name}:{d:.2} ");
        }
        out.push(format!(
            "{:<8} {:<6} {:>7.3} {:>7.3} {:>7.3}  {:<5} {:>5.2} {:>6} {:>6} {:>4}  {}",
            u.name,
            u.data,
            u.pos_m[0],
            u.pos_m[1],
            u.pos_m[2],
            if u.link.link_ok {
                "ok"
            } else if u.link.connected {
                "LOST"
            } else {
                "none"
            },
            u.link.quality,
            u.link
                .rssi_dbm
                .map_or_else(|| "-".to_owned(), |r| format!("{r:.0}")),
            u.link
                .battery_v
                .map_or_else(|| "-".to_owned(), |v| format!("{v:.2}")),
            u.link
                .proto
                .map_or_else(|| "-".to_owned(), |v| v.to_string()),
            trust.trim_end()
        ));
    }
    if !s.last_refusal.is_empty() {
        out.push(format!("take-off refused: {}", s.last_refusal.join("; ")));
    }
    for n in &s.notices {
        out.push(format!("WARNING {n}"));
    }
    if let Some(why) = &s.recording_error {
        out.push(format!(
            "RECORDING FAILED {why}: {} ticks not written so far (the flight goes on; land when you can)",
            s.records_unwritten
        ));
    }
    for (t_s, m) in &s.failsafes {
        out.push(format!("FAILSAFE t={t_s:.1}s {m}"));
    }
    if s.failsafes_dropped > 0 {
        out.push(format!(
            "FAILSAFE … and {} older ones (see events.jsonl)",
            s.failsafes_dropped
        ));
    }
    if !s.failsafes.is_empty() {
        out.push("press a (or `flockd ctl ack`) to acknowledge the failsafes".to_owned());
    }
    if let Some(p) = &s.panicked {
        out.push(format!("THREAD PANICKED: {p} (the others land or kill)"));
    }
    out
}
