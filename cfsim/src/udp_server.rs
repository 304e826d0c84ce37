//! The simulator's UDP server: one emulated Crazyflie per UDP port in cflib's SITL format
//! (protocol notes §2: one datagram = one CRTP packet, header plus 0-30 bytes, no framing).
//! A 1-byte null probe (`FF`, what cflib's scan sends) is answered with a null packet `F3`;
//! every other datagram goes to the device; downlink packets go as datagrams to the last client
//! address. This is the only module of the simulator that touches sockets. It never steps the
//! physics: the caller owns the loop, paces it and calls [`UdpCfServer::pump`] with `now`.

use crate::CrtpDevice;
use flocktime::Instant;
use std::io;
use std::net::{IpAddr, Ipv4Addr, SocketAddr, UdpSocket};

/// Default first port (cflib scans 19850-19859).
pub const DEFAULT_BASE_PORT: u16 = 19850;
/// Largest valid datagram: CRTP header plus 30 bytes.
pub const MAX_DATAGRAM: usize = 31;
/// Datagrams handled per device and direction in one pump, so one chatty client cannot starve
/// the others.
const MAX_PER_PUMP: usize = 256;

/// Where the server listens.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UdpServerConfig {
    /// Bind address (default loopback).
    pub bind_ip: IpAddr,
    /// Device `i` listens on `base_port + i`; 0 gives every device an ephemeral port.
    pub base_port: u16,
}

impl Default for UdpServerConfig {
    fn default() -> Self {
        UdpServerConfig {
            bind_ip: IpAddr::V4(Ipv4Addr::LOCALHOST),
            base_port: DEFAULT_BASE_PORT,
        }
    }
}

/// Server errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum UdpServerError {
    /// Binding a device's port failed.
    #[error("cannot bind UDP {addr}: {kind} (another `flockd world` or a cflib SITL may hold it: stop it, or pick another --port)")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// Why.
        kind: io::ErrorKind,
    },
    /// `base_port + i` overflows.
    #[error("port range overflows at device {0}")]
    PortRange(usize),
    /// A socket call failed.
    #[error("UDP socket error: {0}")]
    Socket(io::ErrorKind),
}

/// Per-port counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct UdpPortStats {
    /// Datagrams received.
    pub rx_datagrams: u64,
    /// Datagrams that are not a CRTP frame (empty or longer than 31 bytes), dropped.
    pub malformed: u64,
    /// Null probes answered.
    pub probes: u64,
    /// Datagrams sent.
    pub tx_datagrams: u64,
    /// Sends that failed (the packet is lost, as on a lossy link).
    pub send_errors: u64,
}

/// What one pump moved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PumpReport {
    /// Datagrams received over all ports.
    pub received: usize,
    /// Datagrams sent over all ports.
    pub sent: usize,
}

struct Port<D> {
    socket: UdpSocket,
    device: D,
    client: Option<SocketAddr>,
    stats: UdpPortStats,
}

/// One UDP port per device.
pub struct UdpCfServer<D> {
    ports: Vec<Port<D>>,
}

impl<D> std::fmt::Debug for UdpCfServer<D> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("UdpCfServer")
            .field(
                "ports",
                &self
                    .ports
                    .iter()
                    .filter_map(|p| p.socket.local_addr().ok())
                    .collect::<Vec<_>>(),
            )
            .finish_non_exhaustive()
    }
}

impl<D: CrtpDevice> UdpCfServer<D> {
    /// Bind one non-blocking socket per device.
    pub fn bind(cfg: UdpServerConfig, devices: Vec<D>) -> Result<Self, UdpServerError> {
        let mut ports = Vec::with_capacity(devices.len());
        for (i, device) in devices.into_iter().enumerate() {
            let port = if cfg.base_port == 0 {
                0
            } else {
                u16::try_from(i)
                    .ok()
                    .and_then(|i| cfg.base_port.checked_add(i))
                    .ok_or(UdpServerError::PortRange(i))?
            };
            let addr = SocketAddr::new(cfg.bind_ip, port);
            let socket = UdpSocket::bind(addr).map_err(|e| UdpServerError::Bind {
                addr,
                kind: e.kind(),
            })?;
            socket
                .set_nonblocking(true)
                .map_err(|e| UdpServerError::Socket(e.kind()))?;
            ports.push(Port {
                socket,
                device,
                client: None,
                stats: UdpPortStats::default(),
            });
        }
        Ok(UdpCfServer { ports })
    }

    /// The bound address of every device, in order.
    pub fn local_addrs(&self) -> Vec<SocketAddr> {
        self.ports
            .iter()
            .filter_map(|p| p.socket.local_addr().ok())
            .collect()
    }

    /// Number of devices.
    pub fn len(&self) -> usize {
        self.ports.len()
    }

    /// True when serving no device.
    pub fn is_empty(&self) -> bool {
        self.ports.is_empty()
    }

    /// Device `i`.
    pub fn device(&self, i: usize) -> Option<&D> {
        self.ports.get(i).map(|p| &p.device)
    }

    /// Device `i`, mutably.
    pub fn device_mut(&mut self, i: usize) -> Option<&mut D> {
        self.ports.get_mut(i).map(|p| &mut p.device)
    }

    /// Counters of port `i`.
    pub fn stats(&self, i: usize) -> Option<UdpPortStats> {
        self.ports.get(i).map(|p| p.stats)
    }

    /// The last client address seen on port `i`.
    pub fn client(&self, i: usize) -> Option<SocketAddr> {
        self.ports.get(i).and_then(|p| p.client)
    }

    /// Move datagrams without blocking: deliver what arrived (stamped `now`), then send every
    /// queued downlink packet to the last client. Without a client, downlink stays queued in the
    /// device.
    pub fn pump(&mut self, now: Instant) -> PumpReport {
        let mut report = PumpReport::default();
        for p in &mut self.ports {
            report.received += p.receive(now);
            report.sent += p.send();
        }
        report
    }
}

impl<D: CrtpDevice> Port<D> {
    fn receive(&mut self, now: Instant) -> usize {
        let mut buf = [0u8; 64];
        let mut n_rx = 0;
        for _ in 0..MAX_PER_PUMP {
            let (n, from) = match self.socket.recv_from(&mut buf) {
                Ok(r) => r,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                // ICMP "port unreachable" from an earlier send to a client that went away.
                Err(_) => continue,
            };
            n_rx += 1;
            self.stats.rx_datagrams += 1;
            self.client = Some(from);
            let frame = buf.get(..n).unwrap_or(&[]);
            match frame {
                [] => self.stats.malformed += 1,
                _ if n > MAX_DATAGRAM => self.stats.malformed += 1,
                [h] if h & 0xF3 == 0xF3 => {
                    self.stats.probes += 1;
                    match self.socket.send_to(&[0xF3], from) {
                        Ok(_) => self.stats.tx_datagrams += 1,
                        Err(_) => self.stats.send_errors += 1,
                    }
                }
                _ => self.device.uplink(now, frame),
            }
        }
        n_rx
    }

    fn send(&mut self) -> usize {
        let Some(to) = self.client else {
            return 0;
        };
        let mut buf = [0u8; MAX_DATAGRAM];
        let mut n_tx = 0;
        for _ in 0..MAX_PER_PUMP {
            let Some(p) = self.device.downlink() else {
                break;
            };
            let Ok(n) = p.emit(&mut buf) else {
                continue;
            };
            match self.socket.send_to(buf.get(..n).unwrap_or(&[]), to) {
                Ok(_) => {
                    self.stats.tx_datagrams += 1;
                    n_tx += 1;
                }
                Err(_) => self.stats.send_errors += 1,
            }
        }
        n_tx
    }
}
