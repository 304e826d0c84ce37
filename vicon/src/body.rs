//! The mocap data model shared by every source: [`BodyName`] (inline, fixed capacity), [`Quat`],
//! [`Body`], the fixed-capacity [`Bodies`] container and [`MocapFrame`]. No heap on the frame path.

use flocktime::{Duration, Instant};

/// Longest body name in bytes (the UDP object stream allows 23; DataStream names longer than this
/// are refused and counted by the DataStream state).
pub const MAX_NAME_LEN: usize = 31;

/// Most bodies one [`MocapFrame`] holds; more are dropped and counted by the source.
pub const MAX_BODIES: usize = 64;

/// A body (rigid object / subject) name: printable ASCII, 1..=[`MAX_NAME_LEN`] bytes, stored inline.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct BodyName {
    len: u8,
    bytes: [u8; MAX_NAME_LEN],
}

/// Why a name was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum NameError {
    /// Zero length.
    #[error("empty name")]
    Empty,
    /// More than [`MAX_NAME_LEN`] bytes.
    #[error("name is {len} bytes, at most {max} allowed")]
    TooLong {
        /// Bytes given.
        len: usize,
        /// Capacity.
        max: usize,
    },
    /// A byte outside printable ASCII (0x20..=0x7e).
    #[error("name byte 0x{byte:02x} at {at} is not printable ASCII")]
    BadByte {
        /// The byte.
        byte: u8,
        /// Its offset in the name.
        at: usize,
    },
}

impl BodyName {
    /// Build from raw bytes (printable ASCII only, so the name is always valid UTF-8).
    pub fn from_bytes(b: &[u8]) -> Result<Self, NameError> {
        if b.is_empty() {
            return Err(NameError::Empty);
        }
        if b.len() > MAX_NAME_LEN {
            return Err(NameError::TooLong {
                len: b.len(),
                max: MAX_NAME_LEN,
            });
        }
        if let Some((at, &byte)) = b
            .iter()
            .enumerate()
            .find(|(_, c)| !(0x20..=0x7e).contains(*c))
        {
            return Err(NameError::BadByte { byte, at });
        }
        let mut bytes = [0u8; MAX_NAME_LEN];
        for (d, s) in bytes.iter_mut().zip(b) {
            *d = *s;
        }
        Ok(BodyName {
            len: b.len() as u8,
            bytes,
        })
    }

    /// Build from a string (see [`BodyName::from_bytes`]).
    #[allow(clippy::should_implement_trait)]
    pub fn from_str(s: &str) -> Result<Self, NameError> {
        Self::from_bytes(s.as_bytes())
    }

    /// The name's bytes.
    pub fn as_bytes(&self) -> &[u8] {
        self.bytes.get(..usize::from(self.len)).unwrap_or(&[])
    }

    /// The name as text (always valid: construction admits printable ASCII only).
    pub fn as_str(&self) -> &str {
        std::str::from_utf8(self.as_bytes()).unwrap_or("")
    }
}

impl std::fmt::Debug for BodyName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:?}", self.as_str())
    }
}

impl std::fmt::Display for BodyName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A unit quaternion rotating body-frame vectors into the world frame (Vicon Z-up), Hamilton
/// convention, scalar first.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Quat {
    /// Scalar part.
    pub w: f64,
    /// x of the vector part.
    pub x: f64,
    /// y of the vector part.
    pub y: f64,
    /// z of the vector part.
    pub z: f64,
}

impl Quat {
    /// The identity rotation.
    pub const IDENTITY: Quat = Quat {
        w: 1.0,
        x: 0.0,
        y: 0.0,
        z: 0.0,
    };

    /// Hamilton product `self ⊗ o` (apply `o` first, then `self`, to vectors).
    pub fn compose(self, o: Quat) -> Quat {
        Quat {
            w: self.w * o.w - self.x * o.x - self.y * o.y - self.z * o.z,
            x: self.w * o.x + self.x * o.w + self.y * o.z - self.z * o.y,
            y: self.w * o.y - self.x * o.z + self.y * o.w + self.z * o.x,
            z: self.w * o.z + self.x * o.y - self.y * o.x + self.z * o.w,
        }
    }

    /// Euclidean norm.
    pub fn norm(self) -> f64 {
        (self.w * self.w + self.x * self.x + self.y * self.y + self.z * self.z).sqrt()
    }

    /// `self` scaled to unit norm, with a non-negative scalar part (q and −q are one rotation).
    pub fn normalized(self) -> Quat {
        let n = self.norm();
        let s = if self.w < 0.0 { -1.0 / n } else { 1.0 / n };
        Quat {
            w: self.w * s,
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }

    /// True when all four components are finite.
    pub fn is_finite(self) -> bool {
        self.w.is_finite() && self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }

    /// Angle (rad, 0..=π) between two rotations.
    pub fn angle_to(self, o: Quat) -> f64 {
        let d = (self.w * o.w + self.x * o.x + self.y * o.y + self.z * o.z).abs();
        2.0 * d.min(1.0).acos()
    }
}

/// One tracked body in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Body {
    /// Name as configured in the mocap software.
    pub name: BodyName,
    /// Position in the mocap world frame (Z up), metres.
    pub pos_m: [f64; 3],
    /// Orientation, world from body.
    pub quat: Quat,
    /// True when the mocap system says it did not track this body in this frame; `pos_m`/`quat`
    /// are then meaningless (zero) and must never be used.
    pub occluded: bool,
}

/// A fixed-capacity list of up to [`MAX_BODIES`] bodies (no heap; cleared and refilled per frame).
#[derive(Debug, Clone, Copy)]
pub struct Bodies {
    len: usize,
    items: [Body; MAX_BODIES],
}

impl Default for Bodies {
    fn default() -> Self {
        Bodies {
            len: 0,
            items: [Body::default(); MAX_BODIES],
        }
    }
}

impl PartialEq for Bodies {
    fn eq(&self, o: &Self) -> bool {
        self.as_slice() == o.as_slice()
    }
}

impl Bodies {
    /// An empty list.
    pub fn new() -> Self {
        Self::default()
    }

    /// Remove all bodies.
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Append; gives the body back when full.
    pub fn push(&mut self, b: Body) -> Result<(), Body> {
        match self.items.get_mut(self.len) {
            Some(slot) => {
                *slot = b;
                self.len += 1;
                Ok(())
            }
            None => Err(b),
        }
    }

    /// The bodies held.
    pub fn as_slice(&self) -> &[Body] {
        self.items.get(..self.len).unwrap_or(&[])
    }

    /// The bodies held, mutably.
    pub fn as_mut_slice(&mut self) -> &mut [Body] {
        self.items.get_mut(..self.len).unwrap_or(&mut [])
    }

    /// Number of bodies.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The body called `name`, if present.
    pub fn find(&self, name: &str) -> Option<&Body> {
        self.as_slice().iter().find(|b| b.name.as_str() == name)
    }
}

/// One decoded mocap frame as handed to the pose-quality stage.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MocapFrame {
    /// The mocap system's frame counter (wraps at `u32::MAX`); for DataStream the wire frame id.
    pub frame_no: u32,
    /// Host monotonic time when the datagram/packet was received.
    pub rx_time: Instant,
    /// Latency the server reports (DataStream LatencyInfo sum), if any.
    pub server_latency: Option<Duration>,
    /// Frame period the server reports (DataStream StreamInfo), if any.
    pub frame_period: Option<Duration>,
    /// The bodies in this frame (an occluded body may be listed with `occluded = true`).
    pub bodies: Bodies,
    /// Bit `i` set: `bodies[i]` conflicts with another sample of it under this frame number
    /// (two different poses of one body): it must not be used.
    pub conflicted: u64,
    /// The stream's integrity counters up to this frame (datagram sources; zero otherwise).
    pub integrity: crate::integrity::Integrity,
}
