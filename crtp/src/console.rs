//! Console text on port 0 channel 0 (§4.8): raw chunks of ≤ 30 bytes from the CF, not
//! NUL-terminated, possibly splitting lines and UTF-8 sequences. Line assembly is the caller's.

use super::text::Bytes30;
use super::wire::Writer;
use super::{CrtpError, CrtpPort, Payload};

/// One console chunk.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConsoleText {
    /// The bytes as sent.
    pub text: Bytes30,
}

impl Payload for ConsoleText {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        Ok(ConsoleText {
            text: Bytes30::new(payload)?,
        })
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, self.buffer_len())?;
        w.put(self.text.as_bytes())?;
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        self.text.len()
    }
}
impl_message!(ConsoleText, CrtpPort::Console, 0);
