//! `scan`: find Crazyflies by sending a poll packet (`FF`) with ack on every channel × rate ×
//! address, through the first dongle a factory opens (for `flockd scan`). Listing of dongles is
//! `list_dongles`; this module only probes the air.

use super::driver::{Crazyradio, DriverConfig};
use super::usb::UsbBackend;
use super::version::FirmwareVersion;
use super::wire::RateCode;
use super::{Error, NotFoundReason};
use std::ops::RangeInclusive;

/// The probe packet: a CRTP null packet (poll), never delivered to the Crazyflie's STM32.
pub const SCAN_PROBE: [u8; 1] = [0xFF];

/// One Crazyflie that acked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScanHit {
    /// Channel it acked on.
    pub channel: u8,
    /// Data rate.
    pub rate: RateCode,
    /// Address probed.
    pub address: [u8; 5],
}

/// The result of a scan.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScanReport {
    /// Every dongle the factory opened: firmware and serial.
    pub dongles: Vec<(FirmwareVersion, Option<String>)>,
    /// What acked, in (address, rate, channel) order.
    pub hits: Vec<ScanHit>,
}

/// Open dongles with `factory`, then probe `channels` × `rates` × `addresses` with the first one.
/// Rates or channels the dongle cannot do are skipped.
pub fn scan<B, F>(
    factory: F,
    channels: RangeInclusive<u8>,
    rates: &[RateCode],
    addresses: &[[u8; 5]],
) -> Result<ScanReport, Error>
where
    B: UsbBackend,
    F: FnOnce() -> Result<Vec<B>, Error>,
{
    let mut radios = factory()?
        .into_iter()
        .map(|b| Crazyradio::open(b, DriverConfig::default()))
        .collect::<Result<Vec<_>, _>>()?;
    let dongles = radios
        .iter()
        .map(|r| (r.version(), r.serial().map(str::to_owned)))
        .collect();
    let radio = radios
        .first_mut()
        .ok_or(Error::NotFound(NotFoundReason::NoDevice))?;
    let mut hits = Vec::new();
    for &address in addresses {
        for &rate in rates {
            let found = match radio.scan_channels(rate, address, channels.clone(), &SCAN_PROBE) {
                Ok(f) => f,
                Err(Error::Unsupported { .. }) => continue,
                Err(e) => return Err(e),
            };
            hits.extend(found.iter().map(|channel| ScanHit {
                channel,
                rate,
                address,
            }));
        }
    }
    Ok(ScanReport { dongles, hits })
}
