//! Crazyflie link URIs: `radio://`, `radiobroadcast://`, `udp://` and `usb://`, parsed strictly into
//! typed values (`Channel`, `DataRate`, `RadioAddress`, `DongleSelector`). `Display` writes the
//! canonical form, and `parse(uri.to_string()) == uri` for every valid value.
//!
//! Dongle-specific limits (Crazyradio 2.0: channels 0..=100 only, no 250K) are not known from the
//! URI alone; [`Channel::fits_crazyradio2`] and [`DataRate::fits_crazyradio2`] let the config layer
//! check them once it knows the dongle kind.

use std::fmt;
use std::str::FromStr;

/// Highest channel a Crazyradio (PA) accepts; the radio tunes to 2400 + channel MHz.
pub const MAX_CHANNEL: u8 = 125;
/// Highest channel the Crazyradio 2.0 accepts.
pub const MAX_CHANNEL_CRAZYRADIO2: u8 = 100;
/// Longest dongle serial accepted in a URI (ASCII alphanumeric characters).
pub const MAX_SERIAL_LEN: usize = 32;
/// Number of hex digits in a full radio address (5 bytes).
pub const ADDRESS_HEX_DIGITS: usize = 10;

/// Why a URI did not parse. Each variant carries the offending value.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum UriError {
    /// No `scheme://` prefix.
    #[error("`{uri}` has no scheme (expected radio://, radiobroadcast://, udp:// or usb://)")]
    MissingScheme {
        /// The whole input.
        uri: String,
    },
    /// A scheme other than the four known ones.
    #[error("unknown URI scheme `{scheme}` (expected radio, radiobroadcast, udp or usb)")]
    UnknownScheme {
        /// The scheme as written.
        scheme: String,
    },
    /// The path has the wrong number of `/`-separated segments.
    #[error("{scheme}:// needs {expected} path segments ({layout}), got {got}")]
    SegmentCount {
        /// Which scheme.
        scheme: &'static str,
        /// The expected layout, e.g. `dongle/channel/rate/address`.
        layout: &'static str,
        /// How many segments are required.
        expected: usize,
        /// How many were found.
        got: usize,
    },
    /// The dongle segment is neither an index 0..=255 nor an alphanumeric serial.
    #[error("dongle `{value}` is neither an index 0..=255 nor an alphanumeric serial of at most 32 characters")]
    BadDongle {
        /// The segment as written.
        value: String,
    },
    /// The channel segment is not a decimal number.
    #[error("channel `{value}` is not a number")]
    ChannelNotNumber {
        /// The segment as written.
        value: String,
    },
    /// The channel is above [`MAX_CHANNEL`].
    #[error("channel {channel} is out of 0..=125")]
    ChannelOutOfRange {
        /// The channel number.
        channel: u64,
    },
    /// The data rate is not `250K`, `1M` or `2M`.
    #[error("data rate `{value}` is not one of 250K, 1M, 2M")]
    BadRate {
        /// The segment as written.
        value: String,
    },
    /// The address is empty, not hex, or longer than 10 hex digits.
    #[error("address `{value}` is not 1 to 10 hex digits")]
    BadAddress {
        /// The segment as written.
        value: String,
    },
    /// A query key this scheme does not know.
    #[error("unknown query key `{key}` (expected safelink, autoping or ackfilter)")]
    UnknownQueryKey {
        /// The key as written.
        key: String,
    },
    /// The same query key appears twice.
    #[error("query key `{key}` is given twice")]
    DuplicateQueryKey {
        /// The key as written.
        key: String,
    },
    /// A query value other than `0` or `1`, or a pair without `=`.
    #[error("query `{pair}`: expected key=0 or key=1")]
    BadQueryValue {
        /// The `key=value` pair as written.
        pair: String,
    },
    /// A query string on a scheme that takes none.
    #[error("{scheme}:// takes no query string, got `?{query}`")]
    QueryNotAllowed {
        /// Which scheme.
        scheme: &'static str,
        /// The query as written (without `?`).
        query: String,
    },
    /// `udp://` without a `host:port` pair, or an empty host.
    #[error("udp:// needs host:port, got `{value}`")]
    BadUdpTarget {
        /// The part after `udp://`.
        value: String,
    },
    /// The UDP port is not 1..=65535.
    #[error("UDP port `{value}` is not in 1..=65535")]
    BadPort {
        /// The port as written.
        value: String,
    },
    /// The `usb://` index is not 0..=255.
    #[error("USB index `{value}` is not in 0..=255")]
    BadUsbIndex {
        /// The segment as written.
        value: String,
    },
}

/// A radio channel 0..=125 (frequency 2400 + channel MHz). Once constructed, it is in range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Channel(u8);

impl Channel {
    /// The Crazyflie firmware's default channel.
    pub const FIRMWARE_DEFAULT: Channel = Channel(80);

    /// A channel, if `number` ≤ [`MAX_CHANNEL`].
    pub fn new(number: u8) -> Result<Self, UriError> {
        if number <= MAX_CHANNEL {
            Ok(Channel(number))
        } else {
            Err(UriError::ChannelOutOfRange {
                channel: u64::from(number),
            })
        }
    }

    /// The channel number.
    pub fn get(self) -> u8 {
        self.0
    }

    /// Whether a Crazyradio 2.0 can use this channel (0..=100).
    pub fn fits_crazyradio2(self) -> bool {
        self.0 <= MAX_CHANNEL_CRAZYRADIO2
    }
}

impl fmt::Display for Channel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

impl FromStr for Channel {
    type Err = UriError;
    fn from_str(s: &str) -> Result<Self, UriError> {
        if s.is_empty() || !s.bytes().all(|b| b.is_ascii_digit()) {
            return Err(UriError::ChannelNotNumber {
                value: s.to_owned(),
            });
        }
        match s.parse::<u64>() {
            Ok(n) => match u8::try_from(n) {
                Ok(small) => Channel::new(small),
                Err(_) => Err(UriError::ChannelOutOfRange { channel: n }),
            },
            Err(_) => Err(UriError::ChannelOutOfRange { channel: u64::MAX }),
        }
    }
}

/// Radio data rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DataRate {
    /// 250 kbit/s (not supported by the Crazyradio 2.0).
    Dr250K,
    /// 1 Mbit/s.
    Dr1M,
    /// 2 Mbit/s (the Crazyflie firmware default).
    Dr2M,
}

impl DataRate {
    /// The URI spelling: `250K`, `1M` or `2M`.
    pub fn as_str(self) -> &'static str {
        match self {
            DataRate::Dr250K => "250K",
            DataRate::Dr1M => "1M",
            DataRate::Dr2M => "2M",
        }
    }

    /// Whether a Crazyradio 2.0 supports this rate (it has no 250K).
    pub fn fits_crazyradio2(self) -> bool {
        self != DataRate::Dr250K
    }
}

impl fmt::Display for DataRate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for DataRate {
    type Err = UriError;
    fn from_str(s: &str) -> Result<Self, UriError> {
        match s {
            "250K" => Ok(DataRate::Dr250K),
            "1M" => Ok(DataRate::Dr1M),
            "2M" => Ok(DataRate::Dr2M),
            _ => Err(UriError::BadRate {
                value: s.to_owned(),
            }),
        }
    }
}

/// A 5-byte radio address, bytes in written order (`E7E7E7E7E1` → `[0xE7, …, 0xE1]`). The last
/// byte is the Crazyflie's id in packed broadcasts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct RadioAddress(pub [u8; 5]);

impl RadioAddress {
    /// The firmware's default address, 0xE7E7E7E7E7.
    pub const DEFAULT: RadioAddress = RadioAddress([0xE7; 5]);
    /// The broadcast address every Crazyflie also listens on, 0xFFE7E7E7E7.
    pub const BROADCAST: RadioAddress = RadioAddress([0xFF, 0xE7, 0xE7, 0xE7, 0xE7]);

    /// The address bytes in written (and on-air) order.
    pub fn bytes(self) -> [u8; 5] {
        self.0
    }

    /// The Crazyflie id used in packed broadcasts: the last address byte.
    pub fn cf_id(self) -> u8 {
        let [.., last] = self.0;
        last
    }

    /// The address as a 40-bit number (first written byte most significant).
    pub fn to_u64(self) -> u64 {
        self.0
            .iter()
            .fold(0u64, |acc, &b| (acc << 8) | u64::from(b))
    }
}

impl fmt::Display for RadioAddress {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for b in self.0 {
            write!(f, "{b:02X}")?;
        }
        Ok(())
    }
}

impl FromStr for RadioAddress {
    type Err = UriError;
    /// 1 to 10 hex digits, left-padded with zeros to 5 bytes; an optional `0x` prefix is accepted.
    fn from_str(s: &str) -> Result<Self, UriError> {
        let bad = || UriError::BadAddress {
            value: s.to_owned(),
        };
        let digits = s
            .strip_prefix("0x")
            .or_else(|| s.strip_prefix("0X"))
            .unwrap_or(s);
        if digits.is_empty()
            || digits.len() > ADDRESS_HEX_DIGITS
            || !digits.bytes().all(|b| b.is_ascii_hexdigit())
        {
            return Err(bad());
        }
        let value = u64::from_str_radix(digits, 16).map_err(|_| bad())?;
        let be = value.to_be_bytes();
        let [_, _, _, a, b, c, d, e] = be;
        Ok(RadioAddress([a, b, c, d, e]))
    }
}

/// A dongle serial: 1..=32 ASCII alphanumerics, stored upper-case without allocation. A serial
/// that is all digits has at least 10 characters (shorter digit strings are indices).
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct DongleSerial {
    bytes: [u8; MAX_SERIAL_LEN],
    len: u8,
}

impl DongleSerial {
    /// A serial from its text; `None` if it is empty, too long, not alphanumeric, or would read
    /// as an index (all digits and shorter than 10 characters).
    pub fn new(text: &str) -> Option<Self> {
        let len = text.len();
        if len == 0 || len > MAX_SERIAL_LEN || !text.bytes().all(|b| b.is_ascii_alphanumeric()) {
            return None;
        }
        if len < 10 && text.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        let mut bytes = [0u8; MAX_SERIAL_LEN];
        for (dst, src) in bytes.iter_mut().zip(text.bytes()) {
            *dst = src.to_ascii_uppercase();
        }
        Some(DongleSerial {
            bytes,
            len: u8::try_from(len).ok()?,
        })
    }

    /// The serial text (upper-case).
    pub fn as_str(&self) -> &str {
        let used = self.bytes.get(..usize::from(self.len)).unwrap_or(&[]);
        std::str::from_utf8(used).unwrap_or("")
    }
}

impl fmt::Debug for DongleSerial {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "DongleSerial({:?})", self.as_str())
    }
}

impl fmt::Display for DongleSerial {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Which Crazyradio a URI means: the n-th one found, or the one with this serial.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DongleSelector {
    /// Enumeration index.
    Index(u8),
    /// USB serial number.
    Serial(DongleSerial),
}

impl fmt::Display for DongleSelector {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DongleSelector::Index(i) => write!(f, "{i}"),
            DongleSelector::Serial(s) => write!(f, "{s}"),
        }
    }
}

impl FromStr for DongleSelector {
    type Err = UriError;
    /// Digits shorter than 10 characters are an index; anything else alphanumeric is a serial.
    fn from_str(s: &str) -> Result<Self, UriError> {
        let bad = || UriError::BadDongle {
            value: s.to_owned(),
        };
        if !s.is_empty() && s.len() < 10 && s.bytes().all(|b| b.is_ascii_digit()) {
            return s
                .parse::<u8>()
                .map(DongleSelector::Index)
                .map_err(|_| bad());
        }
        DongleSerial::new(s)
            .map(DongleSelector::Serial)
            .ok_or_else(bad)
    }
}

/// A unicast radio link to one Crazyflie.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RadioUri {
    /// Which dongle.
    pub dongle: DongleSelector,
    /// Radio channel.
    pub channel: Channel,
    /// Data rate.
    pub rate: DataRate,
    /// The Crazyflie's address.
    pub address: RadioAddress,
    /// Use the safelink sequence bits (default on).
    pub safelink: bool,
    /// Send empty packets to poll the downlink when idle (default on).
    pub autoping: bool,
    /// Drop empty ack payloads before they reach the link layer (default on).
    pub ackfilter: bool,
}

/// A no-ack broadcast to every Crazyflie on a channel, at [`RadioAddress::BROADCAST`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct BroadcastUri {
    /// Which dongle.
    pub dongle: DongleSelector,
    /// Radio channel.
    pub channel: Channel,
    /// Data rate.
    pub rate: DataRate,
}

impl BroadcastUri {
    /// The address broadcasts go to.
    pub fn address(&self) -> RadioAddress {
        RadioAddress::BROADCAST
    }
}

/// One CRTP packet per datagram to `host:port` (cflib's simulator wire format).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct UdpUri {
    /// Host name or IP address as written.
    pub host: String,
    /// UDP port, 1..=65535.
    pub port: u16,
}

/// A Crazyflie on USB, by enumeration index.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct UsbUri {
    /// Enumeration index.
    pub index: u8,
}

/// Any link URI flockd understands.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Uri {
    /// `radio://dongle/channel/rate/address[?safelink=&autoping=&ackfilter=]`
    Radio(RadioUri),
    /// `radiobroadcast://dongle/channel/rate`
    RadioBroadcast(BroadcastUri),
    /// `udp://host:port`
    Udp(UdpUri),
    /// `usb://index`
    Usb(UsbUri),
}

impl Uri {
    /// Parse a URI strictly: unknown keys, duplicate keys and malformed segments are errors.
    pub fn parse(text: &str) -> Result<Uri, UriError> {
        let (scheme, rest) = text
            .split_once("://")
            .ok_or_else(|| UriError::MissingScheme {
                uri: text.to_owned(),
            })?;
        let (path, query) = match rest.split_once('?') {
            Some((p, q)) => (p, Some(q)),
            None => (rest, None),
        };
        match scheme {
            "radio" => parse_radio(path, query).map(Uri::Radio),
            "radiobroadcast" => {
                no_query("radiobroadcast", query)?;
                parse_broadcast(path).map(Uri::RadioBroadcast)
            }
            "udp" => {
                no_query("udp", query)?;
                parse_udp(path).map(Uri::Udp)
            }
            "usb" => {
                no_query("usb", query)?;
                let index = path.parse::<u8>().map_err(|_| UriError::BadUsbIndex {
                    value: path.to_owned(),
                })?;
                if !path.bytes().all(|b| b.is_ascii_digit()) {
                    return Err(UriError::BadUsbIndex {
                        value: path.to_owned(),
                    });
                }
                Ok(Uri::Usb(UsbUri { index }))
            }
            _ => Err(UriError::UnknownScheme {
                scheme: scheme.to_owned(),
            }),
        }
    }

    /// The channel and rate, for radio URIs.
    pub fn radio_channel(&self) -> Option<(Channel, DataRate)> {
        match self {
            Uri::Radio(r) => Some((r.channel, r.rate)),
            Uri::RadioBroadcast(b) => Some((b.channel, b.rate)),
            Uri::Udp(_) | Uri::Usb(_) => None,
        }
    }
}

impl FromStr for Uri {
    type Err = UriError;
    fn from_str(s: &str) -> Result<Self, UriError> {
        Uri::parse(s)
    }
}

fn no_query(scheme: &'static str, query: Option<&str>) -> Result<(), UriError> {
    match query {
        None => Ok(()),
        Some(q) => Err(UriError::QueryNotAllowed {
            scheme,
            query: q.to_owned(),
        }),
    }
}

fn segments<'a, const N: usize>(
    path: &'a str,
    scheme: &'static str,
    layout: &'static str,
) -> Result<[&'a str; N], UriError> {
    let parts: Vec<&str> = path.split('/').collect();
    let got = parts.len();
    parts.try_into().map_err(|_| UriError::SegmentCount {
        scheme,
        layout,
        expected: N,
        got,
    })
}

fn parse_radio(path: &str, query: Option<&str>) -> Result<RadioUri, UriError> {
    let [dongle, channel, rate, address] =
        segments::<4>(path, "radio", "dongle/channel/rate/address")?;
    let mut uri = RadioUri {
        dongle: dongle.parse()?,
        channel: channel.parse()?,
        rate: rate.parse()?,
        address: address.parse()?,
        safelink: true,
        autoping: true,
        ackfilter: true,
    };
    if let Some(query) = query {
        let mut seen = [false; 3];
        for pair in query.split('&') {
            let (key, value) = pair
                .split_once('=')
                .ok_or_else(|| UriError::BadQueryValue {
                    pair: pair.to_owned(),
                })?;
            let (slot, field) = match key {
                "safelink" => (0, &mut uri.safelink),
                "autoping" => (1, &mut uri.autoping),
                "ackfilter" => (2, &mut uri.ackfilter),
                _ => {
                    return Err(UriError::UnknownQueryKey {
                        key: key.to_owned(),
                    })
                }
            };
            if let Some(s) = seen.get_mut(slot) {
                if *s {
                    return Err(UriError::DuplicateQueryKey {
                        key: key.to_owned(),
                    });
                }
                *s = true;
            }
            *field = match value {
                "0" => false,
                "1" => true,
                _ => {
                    return Err(UriError::BadQueryValue {
                        pair: pair.to_owned(),
                    })
                }
            };
        }
    }
    Ok(uri)
}

fn parse_broadcast(path: &str) -> Result<BroadcastUri, UriError> {
    let [dongle, channel, rate] = segments::<3>(path, "radiobroadcast", "dongle/channel/rate")?;
    Ok(BroadcastUri {
        dongle: dongle.parse()?,
        channel: channel.parse()?,
        rate: rate.parse()?,
    })
}

fn parse_udp(target: &str) -> Result<UdpUri, UriError> {
    let bad = || UriError::BadUdpTarget {
        value: target.to_owned(),
    };
    let (host, port) = target.rsplit_once(':').ok_or_else(bad)?;
    let host_ok = !host.is_empty()
        && !host.contains('/')
        && host
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"-._[]:".contains(&b));
    if !host_ok {
        return Err(bad());
    }
    let bad_port = || UriError::BadPort {
        value: port.to_owned(),
    };
    if port.is_empty() || !port.bytes().all(|b| b.is_ascii_digit()) {
        return Err(bad_port());
    }
    let port_num = port.parse::<u16>().map_err(|_| bad_port())?;
    if port_num == 0 || (port.len() > 1 && port.starts_with('0')) {
        return Err(bad_port());
    }
    Ok(UdpUri {
        host: host.to_owned(),
        port: port_num,
    })
}

impl fmt::Display for RadioUri {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "radio://{}/{}/{}/{}",
            self.dongle, self.channel, self.rate, self.address
        )?;
        let mut sep = '?';
        for (key, on) in [
            ("safelink", self.safelink),
            ("autoping", self.autoping),
            ("ackfilter", self.ackfilter),
        ] {
            if !on {
                write!(f, "{sep}{key}=0")?;
                sep = '&';
            }
        }
        Ok(())
    }
}

impl fmt::Display for BroadcastUri {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "radiobroadcast://{}/{}/{}",
            self.dongle, self.channel, self.rate
        )
    }
}

impl fmt::Display for Uri {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Uri::Radio(r) => r.fmt(f),
            Uri::RadioBroadcast(b) => b.fmt(f),
            Uri::Udp(u) => write!(f, "udp://{}:{}", u.host, u.port),
            Uri::Usb(u) => write!(f, "usb://{}", u.index),
        }
    }
}
