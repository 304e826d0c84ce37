//! `flockd scan`: list Crazyradio dongles and the Crazyflies that answer, and write the listing
//! (the probing itself is `crate::scan`).

use std::io::Write;

use crate::scan::ScanRequest;

/// Why `flockd scan` failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// No USB, no dongle, or a dongle that failed.
    #[error("scan failed")]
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
