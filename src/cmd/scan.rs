//! `flockd scan`: list Crazyradio dongles and the Crazyflies that answer, and write the listing
//! (the probing itself is `crate::scan`).

use std::io::Write;

use crate::scan::ScanRequest;

/// Why `flockd scan` failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// No USB, no dongle, or a dongle that failed.
    #[error("scan failed{advice}", advice = if .0.is_permission_denied() { format!(" — {}", radio::dongle::PERMISSION_ADVICE) } else { String::new() })]
    Scan(#[source] radio::dongle::Error),
    /// The listing could not be written.
    #[error("cannot write the listing")]
    Output(#[from] std::io::Error),
}

/// Probe what `req` asks for and write the listing to `out`.
pub fn run(req: &ScanRequest, out: &mut dyn Write) -> Result<(), Error> {
    let listing = crate::scan::run(req).map_err(Error::Scan)?;
    out.write_all(listing.as_bytes())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use radio::dongle::{UsbError, UsbErrorKind, UsbOp};

    #[test]
    fn a_permission_error_says_what_to_do() {
        let e = Error::Scan(radio::dongle::Error::Usb(UsbError::new(
            UsbOp::Open,
            UsbErrorKind::Access,
        )));
        assert!(e.to_string().contains("udev rule"), "{e}");
        let e = Error::Scan(radio::dongle::Error::Usb(UsbError::new(
            UsbOp::BulkOut,
            UsbErrorKind::Timeout,
        )));
        assert_eq!(e.to_string(), "scan failed");
    }
}
