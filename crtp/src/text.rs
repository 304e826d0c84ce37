//! Fixed-capacity byte strings ([`Bytes30`]) and the `group\0name\0` pair ([`NamePair`])
//! used by console, link, platform, TOC and param messages. No heap, no UTF-8 assumption.

use super::wire::{Reader, Writer};
use super::CrtpError;

/// Up to 30 raw bytes (console chunks, echo data, version strings). Not NUL-terminated and
/// not necessarily UTF-8.
#[derive(Debug, Clone, Copy)]
pub struct Bytes30 {
    len: u8,
    buf: [u8; 30],
}

impl Bytes30 {
    /// Capacity in bytes.
    pub const CAPACITY: usize = 30;

    /// Copy `bytes` (≤ 30).
    pub fn new(bytes: &[u8]) -> Result<Self, CrtpError> {
        let mut buf = [0u8; 30];
        let dst = buf
            .get_mut(..bytes.len())
            .ok_or(CrtpError::PayloadTooLong {
                len: bytes.len(),
                max: Self::CAPACITY,
            })?;
        dst.copy_from_slice(bytes);
        Ok(Bytes30 {
            len: bytes.len() as u8,
            buf,
        })
    }
    /// The bytes.
    pub fn as_bytes(&self) -> &[u8] {
        self.buf.get(..usize::from(self.len)).unwrap_or(&[])
    }
    /// The bytes as UTF-8, if they are.
    pub fn to_str(&self) -> Option<&str> {
        core::str::from_utf8(self.as_bytes()).ok()
    }
    /// The bytes up to the first NUL (for zero-padded firmware strings).
    pub fn until_nul(&self) -> &[u8] {
        let b = self.as_bytes();
        let n = b.iter().position(|&c| c == 0).unwrap_or(b.len());
        b.get(..n).unwrap_or(b)
    }
    /// Length in bytes.
    pub fn len(&self) -> usize {
        usize::from(self.len)
    }
    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

impl PartialEq for Bytes30 {
    fn eq(&self, o: &Self) -> bool {
        self.as_bytes() == o.as_bytes()
    }
}
impl Eq for Bytes30 {}

/// A parameter/log variable name: `group` and `name`, each without NUL bytes, together at
/// most [`NamePair::CAPACITY`] bytes (on the wire each is followed by a NUL).
#[derive(Debug, Clone, Copy)]
pub struct NamePair {
    group_len: u8,
    name_len: u8,
    buf: [u8; NamePair::CAPACITY],
}

impl NamePair {
    /// Bytes of group + name (excluding the NULs). The firmware's limit for a TOC item is
    /// 26 including both NULs; set-by-name allows a little more, so we keep 26 here.
    pub const CAPACITY: usize = 26;

    /// Build from group and name; errors on a NUL inside either or if too long.
    pub fn new(group: &[u8], name: &[u8]) -> Result<Self, CrtpError> {
        if group.contains(&0) || name.contains(&0) {
            return Err(CrtpError::InvalidField {
                field: "name contains NUL",
            });
        }
        let total = group.len() + name.len();
        let mut buf = [0u8; Self::CAPACITY];
        let too_long = CrtpError::TooManyItems {
            max: Self::CAPACITY,
            got: total,
        };
        buf.get_mut(..group.len())
            .ok_or(too_long)?
            .copy_from_slice(group);
        buf.get_mut(group.len()..total)
            .ok_or(too_long)?
            .copy_from_slice(name);
        Ok(NamePair {
            group_len: group.len() as u8,
            name_len: name.len() as u8,
            buf,
        })
    }
    /// The group bytes.
    pub fn group(&self) -> &[u8] {
        self.buf.get(..usize::from(self.group_len)).unwrap_or(&[])
    }
    /// The name bytes.
    pub fn name(&self) -> &[u8] {
        let g = usize::from(self.group_len);
        self.buf
            .get(g..g + usize::from(self.name_len))
            .unwrap_or(&[])
    }
    /// Wire length: group + NUL + name + NUL.
    pub fn wire_len(&self) -> usize {
        usize::from(self.group_len) + usize::from(self.name_len) + 2
    }
    pub(crate) fn read(r: &mut Reader<'_>) -> Result<Self, CrtpError> {
        let g = r.cstr()?;
        let n = r.cstr()?;
        Self::new(g, n)
    }
    pub(crate) fn write(&self, w: &mut Writer<'_>) -> Result<(), CrtpError> {
        w.cstr(self.group())?;
        w.cstr(self.name())
    }
}

impl PartialEq for NamePair {
    fn eq(&self, o: &Self) -> bool {
        self.group() == o.group() && self.name() == o.name()
    }
}
impl Eq for NamePair {}
