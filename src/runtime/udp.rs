//! The radio thread for `udp://host:port` Crazyflies (cflib's SITL wire format: one CRTP packet
//! per datagram, no acks). [`UdpCore`] sends each batch's setpoints as datagrams, acts on the kill
//! epoch directly (an emergency-stop datagram to every peer, three times), turns received
//! datagrams into liveness (the link is lost after `link_lost_after` without any datagram) and
//! hands console lines to the log. It uses one batch slot like a dongle's radio thread. The
//! Crazyflie services at connect ([`super::services`]) run per peer as on a radio link; their
//! requests go out as datagrams (no acks: a lost reply is retried) and the telemetry block
//! updates battery and supervisor state.

use flocktime::{Clock, Duration, Instant};
use radio::crtp::intent::ProtocolVersion;
use radio::crtp::{dispatch::Downlink, CrtpPacket};
use radio::link::udp::UdpLink;
use radio::link::Frame;

use std::sync::Arc;

use super::radio::{
    apply_telemetry, estop_frame, estop_legacy_frame, RadioBatch, RuntimeRadioError,
};
use super::services::LinkServices;
use super::shared::{Shared, UavLink};
use super::toc_cache::TocCache;

/// Send a null packet to each peer at least this often, so a peer that answers polls shows life.
const UDP_POLL_PERIOD: Duration = Duration::from_millis(10);

/// One `udp://` Crazyflie.
#[derive(Debug)]
pub struct UdpPeer {
    /// UAV index.
    pub uav: usize,
    /// The link.
    pub link: UdpLink,
}

/// The UDP radio loop state.
#[derive(Debug)]
pub struct UdpCore {
    index: usize,
    peers: Vec<UdpPeer>,
    last_rx: Vec<Option<Instant>>,
    last_poll: Vec<Option<Instant>>,
    batch_seen: u64,
    batch: RadioBatch,
    kill_seen: u64,
    estop: Frame,
    estop_legacy: Frame,
    link_lost_after: Duration,
    local: Vec<UavLink>,
    console: Vec<String>,
    services: Vec<LinkServices>,
    was_alive: Vec<bool>,
}

impl UdpCore {
    /// Batch slot `index`, serving `peers`.
    pub fn new(
        index: usize,
        peers: Vec<UdpPeer>,
        proto: ProtocolVersion,
        link_lost_after: Duration,
    ) -> Result<Self, RuntimeRadioError> {
        let n = peers.len();
        Ok(UdpCore {
            index,
            peers,
            last_rx: vec![None; n],
            last_poll: vec![None; n],
            batch_seen: 0,
            batch: RadioBatch::with_links(n),
            kill_seen: 0,
            estop: estop_frame(proto).map_err(RuntimeRadioError::Encode)?,
            estop_legacy: estop_legacy_frame().map_err(RuntimeRadioError::Encode)?,
            link_lost_after,
            local: vec![UavLink::default(); n],
            console: vec![String::new(); n],
            services: Vec::new(),
            was_alive: vec![false; n],
        })
    }

    /// Run the Crazyflie services at connect for every peer (`params` and `names` indexed by
    /// UAV); see [`super::radio::RadioCore::with_services`].
    pub fn with_services(
        mut self,
        cache: Arc<TocCache>,
        params: &[Vec<(String, f64)>],
        names: &[String],
    ) -> Self {
        self.services = self
            .peers
            .iter()
            .map(|p| {
                let name = names.get(p.uav).map_or("?", String::as_str);
                let fp = params.get(p.uav).cloned().unwrap_or_default();
                LinkServices::new(name, fp, Arc::clone(&cache))
            })
            .collect();
        self
    }

    /// The services of peer `k`, if running.
    pub fn services(&self, k: usize) -> Option<&LinkServices> {
        self.services.get(k)
    }

    /// The link status of peer `k` as last published.
    pub fn link(&self, k: usize) -> Option<&UavLink> {
        self.local.get(k)
    }

    /// One step: kill, batch, a null packet where due, drain what arrived, publish link status.
    pub fn service(&mut self, shared: &Shared, clock: &dyn Clock) {
        let epoch = shared.kill_epoch();
        if epoch != self.kill_seen {
            self.kill_seen = epoch;
            for _ in 0..3 {
                for p in &self.peers {
                    // Both forms: the running firmware's protocol version is not known here.
                    let _ = p.link.send(self.estop.bytes());
                    let _ = p.link.send(self.estop_legacy.bytes());
                }
            }
            tracing::warn!("emergency stop sent to every udp:// Crazyflie");
        }
        let now = clock.now();
        if let Some(slot) = shared.batches.get(self.index) {
            if slot.read_if_newer(&mut self.batch_seen, &mut self.batch)
                && self.batch.kill_epoch >= self.kill_seen
            {
                for (p, sp) in self.peers.iter().zip(self.batch.setpoints.iter()) {
                    if let Some(f) = sp {
                        // A failed send shows up as a silent link (no poll replies).
                        let _ = p.link.send(f.bytes());
                    }
                }
            }
        }
        for (p, s) in self.peers.iter().zip(self.services.iter_mut()) {
            if s.idle() {
                continue;
            }
            if let Some(pkt) = s.poll(now) {
                let mut buf = [0u8; 32];
                if let Ok(n) = pkt.emit(&mut buf) {
                    let _ = p.link.send(buf.get(..n).unwrap_or(&[]));
                }
            }
        }
        for (k, p) in self.peers.iter().enumerate() {
            // Poll on its own period: setpoints get no answer over UDP (no acks), so a peer that
            // is streamed setpoints faster than the poll period would otherwise never be polled
            // and its link would be declared lost.
            let due = self
                .last_poll
                .get(k)
                .copied()
                .flatten()
                .map_or(true, |t| now - t >= UDP_POLL_PERIOD);
            if due && p.link.send(&[0xFF]).is_ok() {
                if let Some(t) = self.last_poll.get_mut(k) {
                    *t = Some(now);
                }
            }
            while let Ok(Some(f)) = p.link.recv(Duration::from_micros(1)) {
                if let Some(t) = self.last_rx.get_mut(k) {
                    *t = Some(now);
                }
                let Ok(d) = CrtpPacket::parse(f.bytes()).and_then(|p| Downlink::decode(&p)) else {
                    continue;
                };
                if let Some(s) = self.services.get_mut(k) {
                    s.on_downlink(&d);
                }
                if let (Downlink::LogData(ld), Some(l)) = (&d, self.local.get_mut(k)) {
                    apply_telemetry(ld, l);
                }
                if let Some(buf) = self.console.get_mut(k) {
                    if let Downlink::Console(t) = d {
                        buf.push_str(&String::from_utf8_lossy(t.text.as_bytes()));
                        while let Some(pos) = buf.find('\n') {
                            let line: String = buf.drain(..=pos).collect();
                            tracing::info!(uav = p.uav, "console: {}", line.trim_end());
                        }
                        if buf.len() > 512 {
                            buf.clear();
                        }
                    }
                }
            }
        }
        for (k, l) in self.local.iter_mut().enumerate() {
            let rx = self.last_rx.get(k).copied().flatten();
            let alive = rx.is_some_and(|t| now - t < self.link_lost_after);
            l.connected = l.connected || rx.is_some();
            l.link_ok = alive;
            if let Some(w) = self.was_alive.get_mut(k) {
                if alive && !*w {
                    // Back after a loss (or first contact after the services gave up): set the
                    // Crazyflie up again.
                    if let Some(s) = self.services.get_mut(k).filter(|s| s.idle()) {
                        s.restart();
                    }
                }
                *w = alive;
            }
            l.quality = if alive { 1.0 } else { 0.0 };
        }
        let peers = &self.peers;
        let local = &self.local;
        shared.links.update(|all| {
            for (p, l) in peers.iter().zip(local.iter()) {
                if let Some(d) = all.get_mut(p.uav) {
                    *d = *l;
                }
            }
        });
    }
}

/// The UDP radio thread body.
pub fn run_udp_thread(mut core: UdpCore, shared: &Shared, clock: &dyn Clock) {
    while !shared.stopping() {
        core.service(shared, clock);
        if let Some(b) = shared.radio_bell(core.index) {
            b.wait(Duration::from_millis(1));
        }
    }
}
