//! `flockd scan`: list the Crazyradio dongles on USB (index, serial, kind, firmware, inline
//! capability) and, given channels and addresses, the Crazyflies that answer. Without USB or
//! without a dongle it returns a clear error (never a panic).

use std::fmt::Write as _;
use std::ops::RangeInclusive;

use radio::dongle::{self, FirmwareVersion, RateCode, RusbBackend};

/// What to probe for; no channels means "list dongles only".
#[derive(Debug, Clone)]
pub struct ScanRequest {
    /// Channels to probe (inclusive), if any.
    pub channels: Option<RangeInclusive<u8>>,
    /// Data rates to probe.
    pub rates: Vec<RateCode>,
    /// Addresses to probe.
    pub addresses: Vec<[u8; 5]>,
}

/// Parse a channel range `A-B` or a single channel `A` (0..=125).
pub fn parse_channels(s: &str) -> Result<RangeInclusive<u8>, String> {
    let parse = |t: &str| -> Result<u8, String> {
        let v: u8 = t
            .trim()
            .parse()
            .map_err(|_| format!("channel `{t}` is not a number"))?;
        if v > 125 {
            return Err(format!("channel {v} is out of 0..=125"));
        }
        Ok(v)
    };
    match s.split_once('-') {
        Some((a, b)) => {
            let (a, b) = (parse(a)?, parse(b)?);
            if a > b {
                return Err(format!("channel range {a}-{b} is empty"));
            }
            Ok(a..=b)
        }
        None => {
            let a = parse(s)?;
            Ok(a..=a)
        }
    }
}

/// Parse a data rate `250K`, `1M` or `2M`.
pub fn parse_rate(s: &str) -> Result<RateCode, String> {
    match s {
        "250K" => Ok(RateCode::R250K),
        "1M" => Ok(RateCode::R1M),
        "2M" => Ok(RateCode::R2M),
        _ => Err(format!("data rate `{s}` is not 250K, 1M or 2M")),
    }
}

/// Parse a radio address of up to 10 hex digits (left-padded with zeros).
pub fn parse_address(s: &str) -> Result<[u8; 5], String> {
    if s.is_empty() || s.len() > 10 || !s.chars().all(|c| c.is_ascii_hexdigit()) {
        return Err(format!("address `{s}` is not 1 to 10 hex digits"));
    }
    let v = u64::from_str_radix(s, 16).map_err(|e| format!("address `{s}`: {e}"))?;
    let b = v.to_be_bytes();
    Ok([b[3], b[4], b[5], b[6], b[7]])
}

/// Run the scan against real USB and return the printed report.
pub fn run(req: &ScanRequest) -> Result<String, dongle::Error> {
    let infos = dongle::list_dongles()?;
    let mut out = String::new();
    if infos.is_empty() {
        return Err(dongle::Error::NotFound(dongle::NotFoundReason::NoDevice));
    }
    let _ = writeln!(out, "{} Crazyradio dongle(s):", infos.len());
    for d in &infos {
        let v = FirmwareVersion::from_bcd(d.bcd_device);
        let _ = writeln!(
            out,
            "  [{}] serial {} bus {} addr {}: {} firmware {} (bcdDevice {:#06x}), inline mode {}",
            d.index,
            d.serial.as_deref().unwrap_or("?"),
            d.bus,
            d.address,
            match v.kind() {
                Some(k) => format!("{k:?}"),
                None => "unknown kind".to_owned(),
            },
            v,
            d.bcd_device,
            if v.has_inline() { "yes" } else { "no" }
        );
    }
    if let Some(channels) = &req.channels {
        let report = dongle::scan(
            || RusbBackend::open_nth(0).map(|b| vec![b]),
            channels.clone(),
            &req.rates,
            &req.addresses,
        )?;
        let _ = writeln!(out, "Crazyflies answering (dongle 0):");
        if report.hits.is_empty() {
            let _ = writeln!(out, "  none");
        }
        for h in &report.hits {
            let rate = match h.rate {
                RateCode::R250K => "250K",
                RateCode::R1M => "1M",
                _ => "2M",
            };
            let a = h.address;
            let _ = writeln!(
                out,
                "  radio://0/{}/{}/{:02X}{:02X}{:02X}{:02X}{:02X}",
                h.channel, rate, a[0], a[1], a[2], a[3], a[4]
            );
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arguments_parse_strictly() {
        assert_eq!(parse_channels("0-125").unwrap(), 0..=125);
        assert_eq!(parse_channels("80").unwrap(), 80..=80);
        assert_eq!(
            parse_channels("126").unwrap_err(),
            "channel 126 is out of 0..=125"
        );
        assert_eq!(
            parse_channels("9-3").unwrap_err(),
            "channel range 9-3 is empty"
        );
        assert_eq!(parse_rate("2M").unwrap(), RateCode::R2M);
        assert!(parse_rate("3M").is_err());
        assert_eq!(parse_address("E7E7E7E7E7").unwrap(), [0xE7; 5]);
        assert_eq!(parse_address("1").unwrap(), [0, 0, 0, 0, 1]);
        assert!(parse_address("E7E7E7E7E7E7").is_err());
    }
}
