//! The `UsbBackend` seam under the Crazyradio driver: vendor control transfers, bulk transfers on
//! EP 0x01/0x81 with timeouts, and the device descriptor. Owns the USB identifiers and vendor
//! request numbers (named once). The real implementation is `rusb_backend`, the fake is `emulated`.

use flocktime::Duration;

/// USB vendor id of every Crazyradio that speaks the legacy protocol (PA and 2.0).
pub const CRAZYRADIO_VID: u16 = 0x1915;
/// USB product id of the Crazyradio / Crazyradio PA / Crazyradio 2.0 (legacy USB protocol).
pub const CRAZYRADIO_PID: u16 = 0x7777;
/// Bulk OUT endpoint (host → dongle).
pub const EP_OUT: u8 = 0x01;
/// Bulk IN endpoint (dongle → host).
pub const EP_IN: u8 = 0x81;
/// bmRequestType of a host → device vendor request.
pub const REQUEST_TYPE_VENDOR_OUT: u8 = 0x40;
/// bmRequestType of a device → host vendor request.
pub const REQUEST_TYPE_VENDOR_IN: u8 = 0xC0;
/// Largest bulk transfer the driver ever reads or writes, in bytes.
pub const MAX_TRANSFER_LEN: usize = 64;

/// Vendor request numbers (bRequest), §1.3 of the protocol notes.
pub mod request {
    /// Set the radio channel (wValue 0-125; the 2.0 applies only 0-100).
    pub const SET_RADIO_CHANNEL: u8 = 0x01;
    /// Set the 5-byte radio address (data stage, most significant byte first).
    pub const SET_RADIO_ADDRESS: u8 = 0x02;
    /// Set the data rate (0 = 250K, 1 = 1M, 2 = 2M).
    pub const SET_DATA_RATE: u8 = 0x03;
    /// Set the nRF24 output power (0 = -18 dBm … 3 = 0 dBm).
    pub const SET_RADIO_POWER: u8 = 0x04;
    /// Set the auto-retransmit delay (raw step, or 0x80 | ack bytes).
    pub const SET_RADIO_ARD: u8 = 0x05;
    /// Set the auto-retransmit count (0-15).
    pub const SET_RADIO_ARC: u8 = 0x06;
    /// Enable (non-zero) or disable (0) auto-ack.
    pub const ACK_ENABLE: u8 = 0x10;
    /// Continuous carrier test mode on/off.
    pub const SET_CONT_CARRIER: u8 = 0x20;
    /// Start a firmware channel scan (OUT) / read the scan result (IN).
    pub const SCAN_CHANNELS: u8 = 0x21;
    /// PA master only: radio mode (legacy, command, PRX, modulated carrier).
    pub const SET_MODE: u8 = 0x22;
    /// Crazyradio 2.0 ≥ 5.1: inline settings mode (0 off, 1 on, 2 on with RSSI).
    pub const SET_INLINE_MODE: u8 = 0x23;
    /// Crazyradio 2.0 ≥ 5.0: packet-loss simulation; PA master: SHOCKBURST. Never send blindly.
    pub const CR2_PACKET_LOSS_SIM: u8 = 0x30;
    /// Reset into the bootloader.
    pub const LAUNCH_BOOTLOADER: u8 = 0xFF;
}

/// What the backend knows about the device it talks to (from the USB device descriptor).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeviceDescriptor {
    /// idVendor.
    pub vendor_id: u16,
    /// idProduct.
    pub product_id: u16,
    /// bcdDevice: the firmware version (see `dongle::version`).
    pub bcd_device: u16,
    /// Serial number string, when the device provides one.
    pub serial: Option<String>,
}

/// The class of a USB failure; retries and link-loss decisions branch on this.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum UsbErrorKind {
    /// The transfer did not complete within its timeout.
    Timeout,
    /// The device is gone (unplugged, reset, or the handle is stale).
    Disconnected,
    /// The device refused the request (STALL): an unsupported vendor request.
    Stall,
    /// No USB subsystem on this machine (no libusb backend, no /dev/bus/usb, …).
    Unavailable,
    /// No permission to open the device.
    Access,
    /// The device is claimed by another process or driver.
    Busy,
    /// The device sent more data than the buffer holds.
    Overflow,
    /// Any other I/O failure.
    Io,
}

impl std::fmt::Display for UsbErrorKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            UsbErrorKind::Timeout => "timed out",
            UsbErrorKind::Disconnected => "the device is gone (unplugged or reset)",
            UsbErrorKind::Stall => "the device refused the request (stall)",
            UsbErrorKind::Unavailable => "no USB subsystem on this machine",
            UsbErrorKind::Access => "permission denied (install the Crazyradio udev rule)",
            UsbErrorKind::Busy => "the device is in use by another process",
            UsbErrorKind::Overflow => "the device sent more than expected",
            UsbErrorKind::Io => "I/O error",
        })
    }
}

impl std::fmt::Display for UsbOp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            UsbOp::Enumerate => "device listing",
            UsbOp::Open => "open",
            UsbOp::ControlOut => "control OUT transfer",
            UsbOp::ControlIn => "control IN transfer",
            UsbOp::BulkOut => "bulk OUT transfer",
            UsbOp::BulkIn => "bulk IN transfer",
        })
    }
}

/// Which USB operation failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum UsbOp {
    /// Initialising the USB library / enumerating devices.
    Enumerate,
    /// Opening or claiming the device.
    Open,
    /// A vendor control transfer to the device.
    ControlOut,
    /// A vendor control transfer from the device.
    ControlIn,
    /// A bulk OUT transfer.
    BulkOut,
    /// A bulk IN transfer.
    BulkIn,
}

/// A USB failure: what was being done and what went wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("USB {op} failed: {kind}")]
pub struct UsbError {
    /// The operation that failed.
    pub op: UsbOp,
    /// The class of failure.
    pub kind: UsbErrorKind,
}

impl UsbError {
    /// An error of `kind` during `op`.
    pub const fn new(op: UsbOp, kind: UsbErrorKind) -> Self {
        UsbError { op, kind }
    }

    /// The class of failure.
    pub const fn kind(&self) -> UsbErrorKind {
        self.kind
    }

    /// True when a retry may succeed (timeouts); false when the device is gone or refused.
    pub const fn is_transient(&self) -> bool {
        matches!(self.kind, UsbErrorKind::Timeout | UsbErrorKind::Busy)
    }
}

/// The USB seam the Crazyradio driver runs over. Control transfers are vendor requests to the
/// device (bmRequestType 0x40 / 0xC0); bulk transfers use EP 0x01 / 0x81. Implementations are
/// synchronous and not shared between threads: one radio thread owns one backend.
pub trait UsbBackend {
    /// The device descriptor of the opened device.
    fn descriptor(&self) -> &DeviceDescriptor;

    /// A host → device vendor request with an optional data stage.
    fn control_out(
        &mut self,
        request: u8,
        value: u16,
        index: u16,
        data: &[u8],
        timeout: Duration,
    ) -> Result<(), UsbError>;

    /// A device → host vendor request; returns the number of bytes written into `buf`.
    fn control_in(
        &mut self,
        request: u8,
        value: u16,
        index: u16,
        buf: &mut [u8],
        timeout: Duration,
    ) -> Result<usize, UsbError>;

    /// Write `data` to EP 0x01; returns the number of bytes written.
    fn bulk_out(&mut self, data: &[u8], timeout: Duration) -> Result<usize, UsbError>;

    /// Read one transfer from EP 0x81 into `buf`; returns its length.
    fn bulk_in(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, UsbError>;
}
