//! The status text (pure, laid out for a given terminal width): the swarm's state with the
//! current failsafe, the Crazyflies' armed count, the script timer and the run folder; loop
//! period and jitter, mocap rate, mocap → radio latency, dropped records; the mocap counters;
//! per UAV its state, supervisor state, data health, position, slot error, link quality, RSSI,
//! battery, commanded roll/pitch/thrust and trust in each neighbour (one row per UAV from
//! [`WIDE`] columns, two below); then refusals, warnings and failsafes, word-wrapped. The
//! terminal, the control socket's `status` and the headless log all show this text.

use std::fmt::Write as _;

use flockd_core::pipeline::ScriptStatus;
use radio::crtp::supervisor::SupervisorState;

use crate::runtime::status::UavStatusRow;
use crate::runtime::StatusView;

/// From this many columns each UAV takes one row; below, two.
pub const WIDE: usize = 120;
/// The width of the control socket's `status` and of the headless log.
pub const LOG_WIDTH: usize = 160;
/// Narrowest layout (narrower terminals get it cut at their edge).
const MIN_WIDTH: usize = 40;

/// Render `s` for a terminal `width` columns wide (no trailing newline on the last line).
pub fn render(s: &StatusView, width: usize) -> Vec<String> {
    let width = width.max(MIN_WIDTH);
    let mut out = header(s, width);
    let (head, rows) = table(s, width);
    out.push(head);
    out.extend(rows.into_iter().flatten());
    out.extend(messages(s, width));
    out
}

/// The whole screen for a `width` × `height` terminal: the status, the key help and the last
/// key's result; UAV rows that do not fit are left out and counted.
pub fn render_screen(
    s: &StatusView,
    width: usize,
    height: usize,
    help: &str,
    last_key: &str,
) -> Vec<String> {
    let width = width.max(MIN_WIDTH);
    let mut out = header(s, width);
    let (head, rows) = table(s, width);
    let msgs = messages(s, width);
    let mut foot = wrap(help, width);
    foot.extend(wrap(last_key, width));
    // Room for the UAV rows, below the column header.
    let room = height.saturating_sub(out.len() + msgs.len() + foot.len() + 1);
    out.push(head);
    let all: usize = rows.iter().map(Vec::len).sum();
    if all <= room {
        out.extend(rows.into_iter().flatten());
    } else {
        // As many UAVs as fit with a line saying how many were left out.
        let mut used = 1;
        let mut shown = 0;
        for r in rows {
            if used + r.len() > room {
                break;
            }
            used += r.len();
            shown += 1;
            out.extend(r);
        }
        let hidden = s.uavs.len().saturating_sub(shown);
        out.push(cut(
            &format!(
                "... {hidden} more UAVs not shown (terminal too short; `flockd ctl status` lists every one)"
            ),
            width,
        ));
    }
    out.extend(msgs);
    out.extend(foot);
    out
}

/// The state line's words for the swarm: its mission state, and the newest failsafe's cause
/// while one is unacknowledged.
fn state_words(s: &StatusView) -> String {
    let cause = s
        .failsafes
        .last()
        .and_then(|(_, m)| m.split([' ', ':']).next())
        .filter(|c| !c.is_empty());
    match cause {
        Some(c) => format!("state: {} after FAILSAFE {c}", s.state),
        None => format!("state: {}", s.state),
    }
}

/// The mission script's words; while the automatic start waits, for whom and why.
fn script_words(s: &StatusView) -> String {
    match s.script {
        ScriptStatus::WaitingForSwarm {
            waiting_for: Some(f),
        } if f.uav().is_some() => {
            let names: Vec<String> = s.uavs.iter().map(|u| u.name.clone()).collect();
            format!("mission: AUTO START: waiting for {}", f.describe(&names))
        }
        _ => format!("mission: {}", s.script),
    }
}

fn header(s: &StatusView, width: usize) -> Vec<String> {
    let known = s
        .uavs
        .iter()
        .filter(|u| u.link.supervisor.is_some())
        .count();
    let armed = s
        .uavs
        .iter()
        .filter(|u| {
            u.link
                .supervisor
                .is_some_and(|b| SupervisorState::new(b).is_armed())
        })
        .count();
    // What preflight looks at: known, not locked or crashed, past its pre-flight checks. Armed
    // alone is not enough (0x0007: armed and auto-armed, not yet able to fly).
    let ready = s
        .uavs
        .iter()
        .filter(|u| {
            u.link
                .supervisor
                .is_some_and(|b| !SupervisorState::new(b).blocks_flight())
        })
        .count();
    let l = &s.loop_stats;
    let lat = &s.latency;
    let mut first = vec![
        format!("flockd t={:.1}s", s.t_s),
        state_words(s),
        format!(
            "Crazyflies ready to fly {ready}/{n}, armed {armed}/{n} ({known} reporting)",
            n = s.uavs.len()
        ),
        script_words(s),
        match &s.run_dir {
            Some(d) => format!("run folder: {d}"),
            None => "run folder: NONE (this flight is not recorded)".to_owned(),
        },
    ];
    let mut timing = vec![
        format!(
            "loop period p50 {} p99 {} us, jitter p99 {} max {} us, misses {}",
            l.period.p50_us, l.period.p99_us, l.jitter.p99_us, l.jitter.max_us, l.deadline_misses
        ),
        format!("mocap {:.0} Hz", s.mocap_rate_hz),
        if lat.count > 0 {
            format!(
                "mocap->radio p50 {:.1} p99 {:.1} max {:.1} ms",
                ms(lat.p50_us),
                ms(lat.p99_us),
                ms(lat.max_us)
            )
        } else {
            "mocap->radio -".to_owned()
        },
        format!("dropped records {}", s.records_dropped),
    ];
    let (q, r) = (&s.mocap, &s.mocap_rx);
    let counters = vec![
        format!(
            "mocap: {} frames, {} gaps, {} duplicate, {} out of order, {} restarts",
            q.frames, q.gaps, q.duplicates, q.out_of_order, q.restarts
        ),
        format!(
            "rejected {} speed / {} volume / {} frozen",
            q.outlier_speed, q.outlier_volume, q.frozen
        ),
        format!(
            "receiver {} datagrams, {} bad sender, {} otherwise rejected",
            r.received,
            r.bad_sender,
            r.rejected().saturating_sub(r.bad_sender)
        ),
        format!(
            "{} conflicts ({} second sender, {} frame numbers, {} body)",
            r.integrity.conflicts(),
            r.integrity.second_sender,
            r.integrity.frame_jumps,
            r.integrity.body_conflicts
        ),
    ];
    let mut out = pack(&mut first, width);
    if let Some((rate, expected)) = s.mocap_rate_alert {
        out.extend(wrap(&format!(
            "MOCAP RATE {rate:.0} Hz, expected {expected:.0} Hz (check the Tracker's output rate, the network, or whether the stream stopped)"
        ), width));
    }
    out.extend(pack(&mut timing, width));
    let mut counters = counters;
    out.extend(pack(&mut counters, width));
    out
}

/// `x` with a value that prints as zero at one decimal printed without a sign (no `-0.0`).
fn d1(x: f64) -> f64 {
    if x.abs() < 0.05 {
        0.0
    } else {
        x
    }
}

fn ms(us: u64) -> f64 {
    us as f64 / 1000.0
}

/// The Crazyflie's own (supervisor) state in one word: what blocks flight in capitals.
pub fn supervisor_word(bits: Option<u16>) -> &'static str {
    let Some(b) = bits else { return "-" };
    let s = SupervisorState::new(b);
    if s.is_crashed() {
        "CRASHED"
    } else if s.is_locked() {
        "LOCKED"
    } else if s.is_tumbled() {
        "TUMBLED"
    } else if s.is_flying() {
        "flying"
    } else if s.blocks_flight() {
        // Not locked: pre-flight checks not passed, or between states (a take-off now is
        // refused; a moment later it may not be).
        "NO-FLY"
    } else if s.can_fly() {
        "armed"
    } else {
        // Can be armed (the take-off arms it).
        "ready"
    }
}

fn link_word(u: &UavStatusRow) -> &'static str {
    if u.link.link_ok {
        "ok"
    } else if u.link.connected {
        "LOST"
    } else {
        "none"
    }
}

fn opt(v: Option<f64>, prec: usize) -> String {
    v.map_or_else(|| "-".to_owned(), |x| format!("{x:.prec$}"))
}

fn trust_text(s: &StatusView, u: &UavStatusRow) -> String {
    let mut t = String::new();
    for (j, d) in &u.trust {
        let name = s.uavs.get(*j).map_or("?", |r| r.name.as_str());
        let _ = write!(t, "{name}:{d:.2} ");
    }
    t.truncate(t.trim_end().len());
    if t.is_empty() {
        t.push('-');
    }
    t
}

/// The column header and each UAV's rows.
fn table(s: &StatusView, width: usize) -> (String, Vec<Vec<String>>) {
    let nw = s
        .uavs
        .iter()
        .map(|u| u.name.chars().count())
        .max()
        .unwrap_or(3)
        .clamp(3, 12);
    let mut out = Vec::with_capacity(s.uavs.len());
    if width >= WIDE {
        let head = cut(
            &format!(
                "{:<nw$} {:<14} {:<7} {:<5} {:>7} {:>7} {:>7} {:>6} {:<4} {:>4} {:>4} {:>5} {:>6} {:>6} {:>6} {:>4}  trust d_ij",
                "uav", "state", "cf", "data", "x_m", "y_m", "z_m", "slot_m", "link", "qual", "rssi", "vbat", "roll", "pitch", "thrust", "crtp"
            ),
            width,
        );
        for u in &s.uavs {
            out.push(vec![cut(
                &format!(
                    "{:<nw$} {:<14} {:<7} {:<5} {:>7.3} {:>7.3} {:>7.3} {:>6} {:<4} {:>4.2} {:>4} {:>5} {:>6.1} {:>6.1} {:>6} {:>4}  {}",
                    u.name,
                    u.state,
                    supervisor_word(u.link.supervisor),
                    u.data,
                    u.pos_m[0],
                    u.pos_m[1],
                    u.pos_m[2],
                    opt(u.slot_err_m, 3),
                    link_word(u),
                    u.link.quality,
                    opt(u.link.rssi_dbm.map(f64::from), 0),
                    opt(u.link.battery_v, 2),
                    d1(u.cmd.roll_deg),
                    d1(u.cmd.pitch_deg),
                    u.cmd.thrust_pwm,
                    u.link.proto.map_or_else(|| "-".to_owned(), |v| v.to_string()),
                    trust_text(s, u)
                ),
                width,
            )]);
        }
        return (head, out);
    }
    let head = cut(
        &format!(
            "{:<nw$} {:<14} {:<7} {:<5} {:>6} {:>6} {:>6} {:>6} {:<4} {:>4} {:>5}",
            "uav", "state", "cf", "data", "x_m", "y_m", "z_m", "slot_m", "link", "qual", "vbat"
        ),
        width,
    );
    for u in &s.uavs {
        let mut rows = vec![cut(
            &format!(
                "{:<nw$} {:<14} {:<7} {:<5} {:>6.2} {:>6.2} {:>6.2} {:>6} {:<4} {:>4.2} {:>5}",
                u.name,
                u.state,
                supervisor_word(u.link.supervisor),
                u.data,
                u.pos_m[0],
                u.pos_m[1],
                u.pos_m[2],
                opt(u.slot_err_m, 3),
                link_word(u),
                u.link.quality,
                opt(u.link.battery_v, 2),
            ),
            width,
        )];
        let second = format!(
            "{:nw$} cmd roll {:+.1} pitch {:+.1} thrust {}  rssi {}  crtp {}",
            "",
            d1(u.cmd.roll_deg),
            d1(u.cmd.pitch_deg),
            u.cmd.thrust_pwm,
            opt(u.link.rssi_dbm.map(f64::from), 0),
            u.link
                .proto
                .map_or_else(|| "-".to_owned(), |v| v.to_string()),
        );
        let trust = format!("trust {}", trust_text(s, u));
        if second.chars().count() + 2 + trust.chars().count() <= width {
            rows.push(format!("{second}  {trust}"));
        } else {
            rows.push(cut(&second, width));
            rows.push(cut(&format!("{:nw$} {trust}", ""), width));
        }
        out.push(rows);
    }
    (head, out)
}

fn messages(s: &StatusView, width: usize) -> Vec<String> {
    let mut out = Vec::new();
    if !s.last_refusal.is_empty() {
        let ago = s.refused_at_s.map_or_else(String::new, |t| {
            format!(" {:.0} s ago", (s.t_s - t).max(0.0))
        });
        out.extend(wrap(
            &format!("take-off refused{ago}: {}", s.last_refusal.join("; ")),
            width,
        ));
    }
    for n in &s.notices {
        out.extend(wrap(&format!("WARNING {n}"), width));
    }
    if let Some(why) = &s.recording_error {
        out.extend(wrap(&format!(
            "RECORDING FAILED {why}: {} ticks not written so far (the flight goes on; land when you can)",
            s.records_unwritten
        ), width));
    }
    for (t_s, m) in &s.failsafes {
        out.extend(wrap(&format!("FAILSAFE t={t_s:.1}s {m}"), width));
    }
    if s.failsafes_dropped > 0 {
        out.extend(wrap(
            &format!(
                "FAILSAFE ... and {} older ones (see events.jsonl)",
                s.failsafes_dropped
            ),
            width,
        ));
    }
    if !s.failsafes.is_empty() {
        out.extend(wrap(
            "press a (or `flockd ctl ack`) to acknowledge the failsafes",
            width,
        ));
    }
    if let Some(p) = &s.panicked {
        out.extend(wrap(
            &format!("THREAD PANICKED: {p} (the others land or kill)"),
            width,
        ));
    }
    out
}

/// `text` cut to `width` characters (a cut line ends in `~`).
fn cut(text: &str, width: usize) -> String {
    if text.chars().count() <= width {
        return text.to_owned();
    }
    let mut s: String = text.chars().take(width.saturating_sub(1)).collect();
    s.push('~');
    s
}

/// `parts` joined by two spaces into lines of at most `width` characters (a part longer than
/// a line is word-wrapped).
fn pack(parts: &mut [String], width: usize) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut line = String::new();
    for p in parts.iter_mut() {
        let (ll, pl) = (line.chars().count(), p.chars().count());
        if !line.is_empty() && ll + 2 + pl <= width {
            line.push_str("  ");
            line.push_str(p);
            continue;
        }
        if !line.is_empty() {
            out.push(std::mem::take(&mut line));
        }
        if pl <= width {
            line = std::mem::take(p);
        } else {
            out.extend(wrap(p, width));
        }
    }
    if !line.is_empty() {
        out.push(line);
    }
    out
}

/// `text` word-wrapped to `width` characters; continuation lines are indented by two.
pub fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut out = Vec::new();
    let mut line = String::new();
    for word in text.split(' ') {
        let (ll, wl) = (line.chars().count(), word.chars().count());
        if ll > 0 && ll + 1 + wl > width {
            out.push(std::mem::take(&mut line));
            line.push_str("  ");
        }
        if !line.is_empty() && !line.chars().all(|c| c == ' ') {
            line.push(' ');
        }
        line.push_str(word);
        while line.chars().count() > width {
            let head: String = line.chars().take(width).collect();
            let rest: String = line.chars().skip(width).collect();
            out.push(head);
            line = format!("  {rest}");
        }
    }
    if !line.trim().is_empty() {
        out.push(line);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_and_pack_keep_every_word_within_the_width() {
        let text = "FAILSAFE t=3.0s mocap_lost: no pose of cf2 for 0.50 s -> the swarm lands; the others land";
        for w in [20, 40, 80] {
            let lines = wrap(text, w);
            assert!(lines.iter().all(|l| l.chars().count() <= w), "{lines:?}");
            let joined: Vec<&str> = lines.iter().flat_map(|l| l.split_whitespace()).collect();
            assert_eq!(joined, text.split(' ').collect::<Vec<_>>());
        }
        let mut parts = vec!["a".repeat(30), "b".repeat(30), "c".repeat(90)];
        let lines = pack(&mut parts, 80);
        assert_eq!(lines.first().map(String::len), Some(62));
        assert!(lines.iter().all(|l| l.chars().count() <= 80), "{lines:?}");
    }

    #[test]
    fn the_automatic_start_says_whom_it_waits_for_and_why() {
        use flockd_core::mission::PreflightFailure;
        let mut s = StatusView {
            uavs: ["cf1", "cf2"]
                .iter()
                .map(|n| UavStatusRow {
                    name: (*n).to_owned(),
                    ..UavStatusRow::default()
                })
                .collect(),
            ..StatusView::default()
        };
        s.script = ScriptStatus::WaitingForSwarm {
            waiting_for: Some(PreflightFailure::NoTelemetry(1)),
        };
        let w = script_words(&s);
        assert!(
            w.starts_with("mission: AUTO START: waiting for cf2: no battery reading yet"),
            "{w}"
        );
        s.script = ScriptStatus::WaitingForSwarm { waiting_for: None };
        assert_eq!(
            script_words(&s),
            "mission: AUTO START: script starts when every UAV is up"
        );
    }

    #[test]
    fn supervisor_words_name_what_blocks_flight() {
        assert_eq!(supervisor_word(None), "-");
        assert_eq!(
            supervisor_word(Some(
                SupervisorState::CAN_BE_ARMED | SupervisorState::IS_LOCKED
            )),
            "LOCKED"
        );
        let armed = SupervisorState::CAN_BE_ARMED | SupervisorState::IS_ARMED;
        assert_eq!(
            supervisor_word(Some(armed | SupervisorState::CAN_FLY)),
            "armed"
        );
        // Armed, auto-armed, not yet allowed to run the motors: a take-off is refused.
        assert_eq!(
            supervisor_word(Some(armed | SupervisorState::AUTO_ARMED)),
            "NO-FLY"
        );
        assert_eq!(
            supervisor_word(Some(SupervisorState::CAN_BE_ARMED)),
            "ready"
        );
    }
}
