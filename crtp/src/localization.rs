//! Localization port 6 (§4.6): external position (ch 0), the generic channel 1 (emergency
//! stop 3, e-stop watchdog 4, ext pose 8, packed ext pose 9) and packed external positions
//! (ch 2). Positions are metres (or mm in packed items), world frame, z up.

use super::generic::MilliVec3;
use super::quat::{CompressedQuat, Quat};
use super::wire::{Reader, Writer};
use super::{CrtpError, CrtpPort, Payload};

/// External position (port 6 ch 0): `f32 x, y, z` in m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExtPosition {
    /// World x, m.
    pub x_m: f32,
    /// World y, m.
    pub y_m: f32,
    /// World z (up), m.
    pub z_m: f32,
}

impl Payload for ExtPosition {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let v = ExtPosition {
            x_m: r.f32()?,
            y_m: r.f32()?,
            z_m: r.f32()?,
        };
        r.finish()?;
        Ok(v)
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, 12)?;
        for v in [self.x_m, self.y_m, self.z_m] {
            w.f32(v)?;
        }
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        12
    }
}
impl_message!(ExtPosition, CrtpPort::Localization, 0);

total_enum! {
    /// Byte 0 on port 6 ch 1.
    pub enum LocType {
        /// 0: range stream (CF→host, not modelled).
        RangeStreamFloat = 0,
        /// 1: range stream fp16 (not modelled).
        RangeStreamFp16 = 1,
        /// 2: LPP short packet (not modelled).
        LppShortPacket = 2,
        /// 3: emergency stop (deprecated path; protocol < 12).
        EmergencyStop = 3,
        /// 4: emergency-stop watchdog (deprecated path; protocol < 12).
        EmergencyStopWatchdog = 4,
        /// 8: external pose.
        ExtPose = 8,
        /// 9: packed external poses.
        ExtPosePacked = 9,
        /// 10: lighthouse angle stream (not modelled).
        LhAngleStream = 10,
        /// 11: lighthouse persist (not modelled).
        LhPersistData = 11,
    }
}

/// External pose (type 8): position in m and attitude quaternion (x, y, z, w).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExtPose {
    /// World x, m.
    pub x_m: f32,
    /// World y, m.
    pub y_m: f32,
    /// World z (up), m.
    pub z_m: f32,
    /// Attitude (body → world).
    pub quat: Quat,
}

/// One packed-pose item: `u8 id, i16 x, y, z (mm), u32 packed quaternion` (11 bytes).
/// `id` is the target CF's radio address & 0xFF.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct PackedPoseItem {
    /// CF id (last address byte).
    pub id: u8,
    /// Position, mm.
    pub pos_mm: MilliVec3,
    /// Attitude, compressed.
    pub quat: CompressedQuat,
}

/// Packed poses (type 9): 1-2 items per packet (the firmware's limit).
#[derive(Debug, Clone, Copy)]
pub struct ExtPosePacked {
    len: u8,
    items: [PackedPoseItem; ExtPosePacked::MAX_ITEMS],
}

impl ExtPosePacked {
    /// Items per packet.
    pub const MAX_ITEMS: usize = 2;
    /// Bytes per item.
    pub const ITEM_LEN: usize = 11;

    /// From 0-2 items.
    pub fn new(items: &[PackedPoseItem]) -> Result<Self, CrtpError> {
        let mut a = [PackedPoseItem::default(); Self::MAX_ITEMS];
        let too_many = CrtpError::TooManyItems {
            max: Self::MAX_ITEMS,
            got: items.len(),
        };
        a.get_mut(..items.len())
            .ok_or(too_many)?
            .copy_from_slice(items);
        Ok(ExtPosePacked {
            len: items.len() as u8,
            items: a,
        })
    }
    /// The items.
    pub fn items(&self) -> &[PackedPoseItem] {
        self.items.get(..usize::from(self.len)).unwrap_or(&[])
    }
}

impl PartialEq for ExtPosePacked {
    fn eq(&self, o: &Self) -> bool {
        self.items() == o.items()
    }
}
impl Eq for ExtPosePacked {}

/// Every modelled host→CF message on port 6 ch 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LocGeneric {
    /// Type 3: emergency stop (latches until reboot).
    EmergencyStop,
    /// Type 4: arm/feed the 1000 ms emergency-stop watchdog.
    EmergencyStopWatchdog,
    /// Type 8.
    ExtPose(ExtPose),
    /// Type 9.
    ExtPosePacked(ExtPosePacked),
}

impl LocGeneric {
    /// The type byte.
    pub fn code(&self) -> LocType {
        match self {
            Self::EmergencyStop => LocType::EmergencyStop,
            Self::EmergencyStopWatchdog => LocType::EmergencyStopWatchdog,
            Self::ExtPose(_) => LocType::ExtPose,
            Self::ExtPosePacked(_) => LocType::ExtPosePacked,
        }
    }
}

fn read_mm(r: &mut Reader<'_>) -> Result<MilliVec3, CrtpError> {
    Ok(MilliVec3 {
        x: r.i16()?,
        y: r.i16()?,
        z: r.i16()?,
    })
}
fn write_mm(w: &mut Writer<'_>, v: MilliVec3) -> Result<(), CrtpError> {
    w.i16(v.x)?;
    w.i16(v.y)?;
    w.i16(v.z)
}

impl Payload for LocGeneric {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        let mut r = Reader::new(payload);
        let code = r.u8()?;
        let v = match LocType::from(code) {
            LocType::EmergencyStop => Self::EmergencyStop,
            LocType::EmergencyStopWatchdog => Self::EmergencyStopWatchdog,
            LocType::ExtPose => Self::ExtPose(ExtPose {
                x_m: r.f32()?,
                y_m: r.f32()?,
                z_m: r.f32()?,
                quat: Quat {
                    x: r.f32()?,
                    y: r.f32()?,
                    z: r.f32()?,
                    w: r.f32()?,
                },
            }),
            LocType::ExtPosePacked => {
                let n = r.remaining();
                if n % ExtPosePacked::ITEM_LEN != 0 {
                    return Err(CrtpError::BadLength { len: payload.len() });
                }
                let count = n / ExtPosePacked::ITEM_LEN;
                let mut items = [PackedPoseItem::default(); ExtPosePacked::MAX_ITEMS];
                if count > ExtPosePacked::MAX_ITEMS {
                    return Err(CrtpError::TooManyItems {
                        max: ExtPosePacked::MAX_ITEMS,
                        got: count,
                    });
                }
                for it in items.iter_mut().take(count) {
                    *it = PackedPoseItem {
                        id: r.u8()?,
                        pos_mm: read_mm(&mut r)?,
                        quat: CompressedQuat(r.u32()?),
                    };
                }
                Self::ExtPosePacked(ExtPosePacked {
                    len: count as u8,
                    items,
                })
            }
            _ => return Err(CrtpError::UnexpectedCode { code }),
        };
        r.finish()?;
        Ok(v)
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, self.buffer_len())?;
        w.u8(self.code().into())?;
        match self {
            Self::EmergencyStop | Self::EmergencyStopWatchdog => {}
            Self::ExtPose(p) => {
                let q = p.quat;
                for v in [p.x_m, p.y_m, p.z_m, q.x, q.y, q.z, q.w] {
                    w.f32(v)?;
                }
            }
            Self::ExtPosePacked(p) => {
                for it in p.items() {
                    w.u8(it.id)?;
                    write_mm(&mut w, it.pos_mm)?;
                    w.u32(it.quat.0)?;
                }
            }
        }
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        match self {
            Self::EmergencyStop | Self::EmergencyStopWatchdog => 1,
            Self::ExtPose(_) => 29,
            Self::ExtPosePacked(p) => 1 + ExtPosePacked::ITEM_LEN * p.items().len(),
        }
    }
}
impl_message!(LocGeneric, CrtpPort::Localization, 1);

/// One packed-position item: `u8 id, i16 x, y, z (mm)` (7 bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct PackedPositionItem {
    /// CF id (last address byte).
    pub id: u8,
    /// Position, mm.
    pub pos_mm: MilliVec3,
}

/// Packed external positions (port 6 ch 2, no type byte): 0-4 items.
#[derive(Debug, Clone, Copy)]
pub struct ExtPositionPacked {
    len: u8,
    items: [PackedPositionItem; ExtPositionPacked::MAX_ITEMS],
}

impl ExtPositionPacked {
    /// Items per packet.
    pub const MAX_ITEMS: usize = 4;
    /// Bytes per item.
    pub const ITEM_LEN: usize = 7;

    /// From 0-4 items.
    pub fn new(items: &[PackedPositionItem]) -> Result<Self, CrtpError> {
        let mut a = [PackedPositionItem::default(); Self::MAX_ITEMS];
        let too_many = CrtpError::TooManyItems {
            max: Self::MAX_ITEMS,
            got: items.len(),
        };
        a.get_mut(..items.len())
            .ok_or(too_many)?
            .copy_from_slice(items);
        Ok(ExtPositionPacked {
            len: items.len() as u8,
            items: a,
        })
    }
    /// The items.
    pub fn items(&self) -> &[PackedPositionItem] {
        self.items.get(..usize::from(self.len)).unwrap_or(&[])
    }
}

impl PartialEq for ExtPositionPacked {
    fn eq(&self, o: &Self) -> bool {
        self.items() == o.items()
    }
}
impl Eq for ExtPositionPacked {}

impl Payload for ExtPositionPacked {
    fn parse(payload: &[u8]) -> Result<Self, CrtpError> {
        if payload.len() % Self::ITEM_LEN != 0 {
            return Err(CrtpError::BadLength { len: payload.len() });
        }
        let count = payload.len() / Self::ITEM_LEN;
        if count > Self::MAX_ITEMS {
            return Err(CrtpError::TooManyItems {
                max: Self::MAX_ITEMS,
                got: count,
            });
        }
        let mut r = Reader::new(payload);
        let mut items = [PackedPositionItem::default(); Self::MAX_ITEMS];
        for it in items.iter_mut().take(count) {
            *it = PackedPositionItem {
                id: r.u8()?,
                pos_mm: read_mm(&mut r)?,
            };
        }
        r.finish()?;
        Ok(ExtPositionPacked {
            len: count as u8,
            items,
        })
    }
    fn emit(&self, buf: &mut [u8]) -> Result<usize, CrtpError> {
        let mut w = Writer::new(buf, self.buffer_len())?;
        for it in self.items() {
            w.u8(it.id)?;
            write_mm(&mut w, it.pos_mm)?;
        }
        Ok(w.done())
    }
    fn buffer_len(&self) -> usize {
        Self::ITEM_LEN * self.items().len()
    }
}
impl_message!(ExtPositionPacked, CrtpPort::Localization, 2);
