//! The fake Tracker UDP object-stream sender: encodes bodies with [`crate::udp::wire::emit`]
//! (m → mm, quaternion → Euler XYZ) and sends each frame as one datagram per 13 bodies under one
//! frame number (the split is our assumption of Tracker's behaviour, mocap.md §1.3/§7: the unkind
//! case for a receiver, with no marker of the last part). Padding to 256/512/1024 like Tracker
//! is optional.

use crate::body::Bodies;
use crate::rot::euler_xyz_from_quat;
use crate::udp::wire::{emit, ObjectItem, MAX_DATAGRAM_LEN};
use crate::Error;
use std::net::{SocketAddr, UdpSocket};

/// Sends object-stream datagrams to one destination.
#[derive(Debug)]
pub struct UdpSender {
    socket: UdpSocket,
    dest: SocketAddr,
    buf: [u8; MAX_DATAGRAM_LEN],
    /// Pad each datagram to the smallest of 256/512/1024 that fits (as Tracker appears to).
    pub pad: bool,
}

/// Most objects one datagram carries (5 + 13 × 75 = 980 bytes ≤ 1024).
pub const OBJECTS_PER_DATAGRAM: usize = 13;

/// Encode bodies `from..` of `bodies` (at most [`OBJECTS_PER_DATAGRAM`]) as one datagram of
/// frame `frame_no` into `buf`; returns its length and the index after the last body encoded.
/// Occluded bodies are sent as all-zero items. A frame with more bodies is sent as several
/// datagrams under one frame number (call again from the returned index).
pub fn encode_part(
    frame_no: u32,
    bodies: &Bodies,
    from: usize,
    pad: bool,
    buf: &mut [u8],
) -> Result<(usize, usize), Error> {
    const EMPTY: ObjectItem<'static> = ObjectItem {
        name: "",
        trans_mm: [0.0; 3],
        rot_xyz_rad: [0.0; 3],
    };
    let mut items = [EMPTY; OBJECTS_PER_DATAGRAM];
    let part = bodies.as_slice().get(from..).unwrap_or(&[]);
    let n = part.len().min(OBJECTS_PER_DATAGRAM);
    for (slot, b) in items.iter_mut().zip(part) {
        *slot = ObjectItem {
            name: b.name.as_str(),
            trans_mm: if b.occluded {
                [0.0; 3]
            } else {
                [b.pos_m[0] * 1e3, b.pos_m[1] * 1e3, b.pos_m[2] * 1e3]
            },
            rot_xyz_rad: if b.occluded {
                [0.0; 3]
            } else {
                euler_xyz_from_quat(b.quat)
            },
        };
    }
    let items = items.get(..n).unwrap_or(&[]);
    let len = crate::udp::wire::buffer_len(n);
    let pad_to = pad.then(|| {
        [256, 512, 1024]
            .into_iter()
            .find(|p| *p >= len)
            .unwrap_or(len)
    });
    Ok((emit(frame_no, items, pad_to, buf)?, from + n))
}

/// Encode a frame of at most [`OBJECTS_PER_DATAGRAM`] bodies as one datagram; more is an error
/// (use [`encode_part`]).
pub fn encode(frame_no: u32, bodies: &Bodies, pad: bool, buf: &mut [u8]) -> Result<usize, Error> {
    if bodies.len() > OBJECTS_PER_DATAGRAM {
        return Err(Error::Config(
            "at most 13 bodies fit one UDP object-stream datagram",
        ));
    }
    Ok(encode_part(frame_no, bodies, 0, pad, buf)?.0)
}

impl UdpSender {
    /// Bind `bind` (port 0 = any) and send to `dest`.
    pub fn bind(bind: SocketAddr, dest: SocketAddr) -> Result<Self, Error> {
        Ok(UdpSender {
            socket: UdpSocket::bind(bind)?,
            dest,
            buf: [0; MAX_DATAGRAM_LEN],
            pad: false,
        })
    }

    /// Change the destination.
    pub fn set_dest(&mut self, dest: SocketAddr) {
        self.dest = dest;
    }

    /// The local address datagrams come from.
    pub fn local_addr(&self) -> Result<SocketAddr, Error> {
        Ok(self.socket.local_addr()?)
    }

    /// Send one frame: one datagram per [`OBJECTS_PER_DATAGRAM`] bodies, all under
    /// `frame_no`, back to back (an empty frame is one header-only datagram).
    pub fn send(&mut self, frame_no: u32, bodies: &Bodies) -> Result<(), Error> {
        let mut from = 0;
        loop {
            let (n, next) = encode_part(frame_no, bodies, from, self.pad, &mut self.buf)?;
            let data = self.buf.get(..n).unwrap_or(&[]);
            self.socket.send_to(data, self.dest)?;
            if next >= bodies.len() {
                return Ok(());
            }
            from = next;
        }
    }

    /// Send arbitrary bytes (fuzzing the receiver).
    pub fn send_raw(&self, bytes: &[u8]) -> Result<(), Error> {
        self.socket.send_to(bytes, self.dest)?;
        Ok(())
    }
}
