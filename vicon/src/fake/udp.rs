//! The fake Tracker UDP object-stream sender: encodes bodies with [`crate::udp::wire::emit`]
//! (m → mm, quaternion → Euler XYZ) and sends one datagram per frame. Padding to 256/512/1024
//! like Tracker is optional.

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

/// Encode `bodies` as frame `frame_no` into `buf`; returns the length. Occluded bodies are sent
/// as all-zero items. At most 13 bodies fit 1024 bytes.
pub fn encode(frame_no: u32, bodies: &Bodies, pad: bool, buf: &mut [u8]) -> Result<usize, Error> {
    const EMPTY: ObjectItem<'static> = ObjectItem {
        name: "",
        trans_mm: [0.0; 3],
        rot_xyz_rad: [0.0; 3],
    };
    let mut items = [EMPTY; 13];
    let n = bodies.len();
    if n > items.len() {
        return Err(Error::Config(
            "at most 13 bodies fit one UDP object-stream datagram",
        ));
    }
    for (slot, b) in items.iter_mut().zip(bodies.as_slice()) {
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
    Ok(emit(frame_no, items, pad_to, buf)?)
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

    /// Send one frame.
    pub fn send(&mut self, frame_no: u32, bodies: &Bodies) -> Result<(), Error> {
        let n = encode(frame_no, bodies, self.pad, &mut self.buf)?;
        let data = self.buf.get(..n).unwrap_or(&[]);
        self.socket.send_to(data, self.dest)?;
        Ok(())
    }

    /// Send arbitrary bytes (fuzzing the receiver).
    pub fn send_raw(&self, bytes: &[u8]) -> Result<(), Error> {
        self.socket.send_to(bytes, self.dest)?;
        Ok(())
    }
}
