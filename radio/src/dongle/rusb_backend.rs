//! The real [`UsbBackend`]: rusb (vendored libusb). This is the only file in flockd that imports
//! rusb. Opening claims interface 0 of a 0x1915:0x7777 device; on a machine without USB or
//! without a dongle every call returns an error, never a panic.

use super::usb::{
    DeviceDescriptor, UsbBackend, UsbError, UsbErrorKind, UsbOp, CRAZYRADIO_PID, CRAZYRADIO_VID,
    EP_IN, EP_OUT, REQUEST_TYPE_VENDOR_IN, REQUEST_TYPE_VENDOR_OUT,
};
use super::{Error, NotFoundReason};
use flocktime::Duration;
use rusb::UsbContext;

/// One Crazyradio found on the bus.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DongleInfo {
    /// Position in enumeration order (the `radio://<n>/…` index).
    pub index: usize,
    /// USB bus number.
    pub bus: u8,
    /// USB device address.
    pub address: u8,
    /// bcdDevice (firmware version).
    pub bcd_device: u16,
    /// Serial number, when it could be read.
    pub serial: Option<String>,
}

const SERIAL_TIMEOUT: Duration = Duration::from_millis(100);

fn kind_of(e: rusb::Error) -> UsbErrorKind {
    match e {
        rusb::Error::Timeout => UsbErrorKind::Timeout,
        rusb::Error::NoDevice | rusb::Error::NotFound => UsbErrorKind::Disconnected,
        rusb::Error::Pipe => UsbErrorKind::Stall,
        rusb::Error::Access => UsbErrorKind::Access,
        rusb::Error::Busy => UsbErrorKind::Busy,
        rusb::Error::Overflow => UsbErrorKind::Overflow,
        rusb::Error::NotSupported => UsbErrorKind::Unavailable,
        _ => UsbErrorKind::Io,
    }
}

fn err(op: UsbOp) -> impl Fn(rusb::Error) -> UsbError {
    move |e| UsbError::new(op, kind_of(e))
}

/// rusb reports bcdDevice as decimal-major/minor/sub nibbles; rebuild the raw field.
fn bcd_of(v: rusb::Version) -> u16 {
    let major = u16::from(v.major());
    ((major / 10) << 12)
        | ((major % 10) << 8)
        | (u16::from(v.minor()) << 4)
        | u16::from(v.sub_minor())
}

fn context() -> Result<rusb::Context, Error> {
    rusb::Context::new().map_err(|e| Error::NotFound(NotFoundReason::UsbUnavailable(kind_of(e))))
}

fn crazyradios(
    ctx: &rusb::Context,
) -> Result<Vec<(rusb::Device<rusb::Context>, rusb::DeviceDescriptor)>, Error> {
    let list = ctx
        .devices()
        .map_err(|e| Error::NotFound(NotFoundReason::UsbUnavailable(kind_of(e))))?;
    Ok(list
        .iter()
        .filter_map(|d| {
            let desc = d.device_descriptor().ok()?;
            (desc.vendor_id() == CRAZYRADIO_VID && desc.product_id() == CRAZYRADIO_PID)
                .then_some((d, desc))
        })
        .collect())
}

fn read_serial(
    h: &rusb::DeviceHandle<rusb::Context>,
    desc: &rusb::DeviceDescriptor,
) -> Option<String> {
    let lang = h.read_languages(SERIAL_TIMEOUT).ok()?.into_iter().next()?;
    h.read_serial_number_string(lang, desc, SERIAL_TIMEOUT).ok()
}

/// List the Crazyradios on the bus (for `flockd scan`). Without USB: `Error::NotFound`.
pub fn list_dongles() -> Result<Vec<DongleInfo>, Error> {
    let ctx = context()?;
    Ok(crazyradios(&ctx)?
        .into_iter()
        .enumerate()
        .map(|(index, (d, desc))| DongleInfo {
            index,
            bus: d.bus_number(),
            address: d.address(),
            bcd_device: bcd_of(desc.device_version()),
            serial: d.open().ok().and_then(|h| read_serial(&h, &desc)),
        })
        .collect())
}

/// A Crazyradio opened through libusb.
pub struct RusbBackend {
    handle: rusb::DeviceHandle<rusb::Context>,
    descriptor: DeviceDescriptor,
}

impl std::fmt::Debug for RusbBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RusbBackend")
            .field("descriptor", &self.descriptor)
            .finish_non_exhaustive()
    }
}

impl RusbBackend {
    fn open_device(
        d: &rusb::Device<rusb::Context>,
        desc: &rusb::DeviceDescriptor,
    ) -> Result<Self, Error> {
        let open = err(UsbOp::Open);
        let handle = d.open().map_err(&open)?;
        let _ = handle.set_auto_detach_kernel_driver(true); // unsupported on some platforms
        if handle.active_configuration().ok() != Some(1) {
            handle.set_active_configuration(1).map_err(&open)?;
        }
        handle.claim_interface(0).map_err(&open)?;
        let descriptor = DeviceDescriptor {
            vendor_id: desc.vendor_id(),
            product_id: desc.product_id(),
            bcd_device: bcd_of(desc.device_version()),
            serial: read_serial(&handle, desc),
        };
        Ok(RusbBackend { handle, descriptor })
    }

    /// Open the `index`-th Crazyradio in enumeration order.
    pub fn open_nth(index: usize) -> Result<Self, Error> {
        let ctx = context()?;
        let all = crazyradios(&ctx)?;
        if all.is_empty() {
            return Err(Error::NotFound(NotFoundReason::NoDevice));
        }
        let count = all.len();
        let (d, desc) = all
            .get(index)
            .ok_or(Error::NotFound(NotFoundReason::NoSuchIndex {
                index,
                count,
            }))?;
        Self::open_device(d, desc)
    }

    /// Open the Crazyradio whose serial number matches (case-insensitive).
    pub fn open_by_serial(serial: &str) -> Result<Self, Error> {
        let ctx = context()?;
        let all = crazyradios(&ctx)?;
        if all.is_empty() {
            return Err(Error::NotFound(NotFoundReason::NoDevice));
        }
        for (d, desc) in &all {
            let Ok(h) = d.open() else { continue };
            if read_serial(&h, desc).is_some_and(|s| s.eq_ignore_ascii_case(serial)) {
                drop(h);
                return Self::open_device(d, desc);
            }
        }
        Err(Error::NotFound(NotFoundReason::NoSuchSerial))
    }

    /// Open every Crazyradio on the bus (for scanning).
    pub fn open_all() -> Result<Vec<Self>, Error> {
        let ctx = context()?;
        let all = crazyradios(&ctx)?;
        if all.is_empty() {
            return Err(Error::NotFound(NotFoundReason::NoDevice));
        }
        all.iter()
            .map(|(d, desc)| Self::open_device(d, desc))
            .collect()
    }
}

impl UsbBackend for RusbBackend {
    fn descriptor(&self) -> &DeviceDescriptor {
        &self.descriptor
    }

    fn control_out(
        &mut self,
        request: u8,
        value: u16,
        index: u16,
        data: &[u8],
        timeout: Duration,
    ) -> Result<(), UsbError> {
        self.handle
            .write_control(
                REQUEST_TYPE_VENDOR_OUT,
                request,
                value,
                index,
                data,
                timeout,
            )
            .map(|_| ())
            .map_err(err(UsbOp::ControlOut))
    }

    fn control_in(
        &mut self,
        request: u8,
        value: u16,
        index: u16,
        buf: &mut [u8],
        timeout: Duration,
    ) -> Result<usize, UsbError> {
        self.handle
            .read_control(REQUEST_TYPE_VENDOR_IN, request, value, index, buf, timeout)
            .map_err(err(UsbOp::ControlIn))
    }

    fn bulk_out(&mut self, data: &[u8], timeout: Duration) -> Result<usize, UsbError> {
        self.handle
            .write_bulk(EP_OUT, data, timeout)
            .map_err(err(UsbOp::BulkOut))
    }

    fn bulk_in(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, UsbError> {
        self.handle
            .read_bulk(EP_IN, buf, timeout)
            .map_err(err(UsbOp::BulkIn))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bcd_round_trips_through_rusb_version() {
        for bcd in [0x0053u16, 0x9955, 0x0504, 0x0302] {
            assert_eq!(bcd_of(rusb::Version::from_bcd(bcd)), bcd);
        }
    }

    #[test]
    fn no_usb_is_an_error_not_a_panic() {
        // On a build machine without USB or a dongle this must be a clear NotFound error.
        match list_dongles() {
            Ok(list) => assert!(list.iter().all(|d| d.bcd_device != 0)),
            Err(e) => {
                eprintln!("list_dongles: {e}");
                assert!(e.to_string().starts_with("no Crazyradio found"), "{e}")
            }
        }
        if let Err(e) = RusbBackend::open_nth(0) {
            assert!(matches!(e, Error::NotFound(_) | Error::Usb(_)), "{e}");
        }
    }
}
