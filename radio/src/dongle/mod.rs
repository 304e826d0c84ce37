//! The Crazyradio dongle: the [`UsbBackend`] seam, its rusb implementation (the only module that
//! imports rusb), the pure wire codec of the USB data path, firmware-version gating, the
//! [`Crazyradio`] driver, a channel/address [`scan`], and an emulated Crazyradio with one firmware
//! profile per [`DongleModel`] (PA 0.53, PA 99.55, Crazyradio 2.0 1.x legacy, 5.x legacy and
//! inline) whose air side reaches emulated Crazyflies through [`AirPeer`].
//!
//! This module is hardware access only. Sequence bits, resends, polling and link statistics are
//! the link layer's (`radio::link`); which Crazyflie to talk to when is the scheduler's.

mod driver;
mod emulated;
mod emulated_air;
mod emulated_control;
mod emulated_model;
mod rusb_backend;
mod scan;
pub mod usb;
pub mod version;
pub mod wire;

pub use driver::{
    Ack, ChannelSet, Crazyradio, DriverConfig, RadioTarget, BROADCAST_ADDRESS, DEFAULT_ADDRESS,
};
pub use emulated::EmulatedCrazyradio;
pub use emulated_air::{AirFrame, AirPeer, AirReply, LinkModel, ScriptedPeer};
pub use emulated_control::{EmulatedControl, TransferLog};
pub use emulated_model::{DongleModel, TimingModel};
pub use rusb_backend::{list_dongles, DongleInfo, RusbBackend};
pub use scan::{scan, ScanHit, ScanReport};
pub use usb::{DeviceDescriptor, UsbBackend, UsbError, UsbErrorKind, UsbOp};
pub use version::{Capabilities, DongleKind, FirmwareVersion};
pub use wire::{AckStatus, InlineMode, RateCode, WireError};

/// Why no dongle could be opened.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NotFoundReason {
    /// The USB subsystem itself could not be used.
    UsbUnavailable(UsbErrorKind),
    /// USB works but no 0x1915:0x7777 device is attached.
    NoDevice,
    /// Fewer dongles than the requested index.
    NoSuchIndex {
        /// Index asked for.
        index: usize,
        /// Dongles present.
        count: usize,
    },
    /// No dongle has the requested serial number.
    NoSuchSerial,
}

impl std::fmt::Display for NotFoundReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            NotFoundReason::UsbUnavailable(k) => {
                let (what, todo) = match k {
                    UsbErrorKind::Access => (
                        "no permission to use USB",
                        "install the udev rules (README \"USB permissions\") or run as a user in the plugdev group",
                    ),
                    UsbErrorKind::Busy => (
                        "the USB device is claimed by another process",
                        "close cfclient/cflib or another flockd",
                    ),
                    _ => (
                        "USB is not available on this machine (no USB subsystem or no /dev/bus/usb)",
                        "plug in a Crazyradio on a machine with USB, or fly the simulator: `flockd sim CONFIG`, or `flockd run CONFIG --emulated`",
                    ),
                };
                write!(f, "{what}; {todo}")
            }
            NotFoundReason::NoDevice => write!(f, "no 1915:7777 device on the bus"),
            NotFoundReason::NoSuchIndex { index, count } => {
                write!(f, "index {index} asked, {count} dongle(s) present")
            }
            NotFoundReason::NoSuchSerial => write!(f, "no dongle with that serial number"),
        }
    }
}

/// A feature the opened dongle may lack.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Feature {
    /// Inline settings mode (CR2 ≥ 5.1).
    Inline,
    /// Inline mode with RSSI (CR2 ≥ 5.3).
    InlineRssi,
    /// Packet-loss simulation (CR2 ≥ 5.0).
    LossSimulation,
    /// 250 kbit/s (PA only).
    Rate250K,
    /// No-ack (broadcast) packets (PA ≥ 99.55, every Crazyradio 2.0).
    Broadcast,
}

/// A setting the driver refuses before touching USB, or the dongle reported as invalid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InvalidSetting {
    /// Channel above what this dongle applies (125 on PA, 100 on CR2).
    Channel {
        /// Requested channel.
        channel: u8,
        /// Highest valid channel.
        max: u8,
    },
    /// Data-rate code that does not exist or is unsupported on this dongle.
    DataRate(RateCode),
    /// Power code above 3.
    Power(u8),
    /// ARC above 15.
    Arc(u8),
    /// ARD step above 15 or ack bytes above 32.
    Ard(u8),
    /// Payload length outside 1-32 bytes.
    PayloadLength(usize),
    /// The dongle answered with the invalid-settings bit.
    RejectedByDongle,
}

impl std::fmt::Display for Feature {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Feature::Inline => "inline settings mode",
            Feature::InlineRssi => "inline mode with RSSI",
            Feature::LossSimulation => "packet-loss simulation",
            Feature::Rate250K => "250 kbit/s",
            Feature::Broadcast => "broadcast (no-ack) packets",
        })
    }
}

impl std::fmt::Display for InvalidSetting {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            InvalidSetting::Channel { channel, max } => {
                write!(f, "channel {channel} (this dongle's highest is {max})")
            }
            InvalidSetting::DataRate(r) => write!(f, "data rate {r}"),
            InvalidSetting::Power(p) => write!(f, "power code {p} (0-3)"),
            InvalidSetting::Arc(a) => write!(f, "retry count {a} (0-15)"),
            InvalidSetting::Ard(a) => {
                write!(f, "retry delay / ack size {a} (0-15 steps, 32 bytes)")
            }
            InvalidSetting::PayloadLength(n) => write!(f, "payload of {n} bytes (1-32)"),
            InvalidSetting::RejectedByDongle => f.write_str("the dongle rejected the settings"),
        }
    }
}

/// Errors of the dongle module.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Error {
    /// No dongle could be opened.
    #[error("no Crazyradio found ({0})")]
    NotFound(NotFoundReason),
    /// A USB transfer failed.
    #[error(transparent)]
    Usb(#[from] UsbError),
    /// The device is not a Crazyradio.
    #[error("not a Crazyradio: {vid:04x}:{pid:04x}")]
    NotACrazyradio {
        /// idVendor.
        vid: u16,
        /// idProduct.
        pid: u16,
    },
    /// The firmware is too old or unknown.
    #[error("Crazyradio firmware {0} (bcdDevice {bcd:#06x}) is not supported", bcd = .0.bcd())]
    UnsupportedFirmware(FirmwareVersion),
    /// The dongle lacks a feature.
    #[error("{feature} is not available on firmware {version}")]
    Unsupported {
        /// What was asked for.
        feature: Feature,
        /// The dongle's firmware.
        version: FirmwareVersion,
    },
    /// Crazyradio 2.0 inline mode cannot reach this data rate: the firmware (5.1-5.4) passes the
    /// header's rate code to `esb_set_bitrate`, so 1M goes out at 2M (protocol notes §0.5).
    #[error(
        "Crazyradio 2.0 firmware {version} cannot send at {rate} in inline mode (it sets the wrong \
         data rate); use legacy mode for this dongle (DriverConfig::inline_fallback) or 2M"
    )]
    InlineRate {
        /// The rate asked for.
        rate: RateCode,
        /// The dongle's firmware.
        version: FirmwareVersion,
    },
    /// A setting is out of range for this dongle.
    #[error("invalid radio setting: {0}")]
    InvalidSetting(InvalidSetting),
    /// The dongle's reply did not decode.
    #[error("bad reply from the dongle: {0}")]
    BadReply(#[from] WireError),
    /// Stale IN packets kept arriving while draining.
    #[error("dongle kept sending stale IN packets ({0} drained)")]
    DrainFailed(usize),
}

/// The class of a dongle error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ErrorKind {
    /// No dongle (or USB) available.
    NotFound,
    /// The dongle went away: the link is lost.
    Disconnected,
    /// A transfer timed out: count as not acked, try again.
    Timeout,
    /// Firmware or dongle lacks what was asked.
    Unsupported,
    /// A caller-side mistake (setting out of range).
    InvalidSetting,
    /// The dongle sent bytes that make no sense, or refused a request.
    Protocol,
    /// Another USB failure.
    Io,
}

impl Error {
    /// The class of this error.
    pub fn kind(&self) -> ErrorKind {
        match self {
            Error::NotFound(_) => ErrorKind::NotFound,
            Error::Usb(e) => match e.kind() {
                UsbErrorKind::Timeout => ErrorKind::Timeout,
                UsbErrorKind::Disconnected => ErrorKind::Disconnected,
                UsbErrorKind::Stall | UsbErrorKind::Overflow => ErrorKind::Protocol,
                UsbErrorKind::Unavailable => ErrorKind::NotFound,
                UsbErrorKind::Access | UsbErrorKind::Busy | UsbErrorKind::Io => ErrorKind::Io,
            },
            Error::NotACrazyradio { .. }
            | Error::UnsupportedFirmware(_)
            | Error::Unsupported { .. }
            | Error::InlineRate { .. } => ErrorKind::Unsupported,
            Error::InvalidSetting(_) => ErrorKind::InvalidSetting,
            Error::BadReply(_) | Error::DrainFailed(_) => ErrorKind::Protocol,
        }
    }

    /// True when trying the same transfer again may succeed.
    pub fn is_transient(&self) -> bool {
        matches!(self.kind(), ErrorKind::Timeout | ErrorKind::Protocol)
    }

    /// True when the operating system refused to open the dongle (on Linux: no udev rule for
    /// 1915:7777, so only root may open it; crtp-crazyradio.md §0.8).
    pub fn is_permission_denied(&self) -> bool {
        matches!(self, Error::Usb(e) if e.kind() == UsbErrorKind::Access)
            || matches!(
                self,
                Error::NotFound(NotFoundReason::UsbUnavailable(UsbErrorKind::Access))
            )
    }
}

/// What to do when [`Error::is_permission_denied`]: shown by `flockd run` and `flockd scan`.
pub const PERMISSION_ADVICE: &str = "the operating system refused to open the Crazyradio (USB 1915:7777): as root, install the udev rule in README \"USB permissions\" (cflib's 99-bitcraze.rules), re-plug the dongle, and make sure your user is in the plugdev group";
