//! Unit tests of the nRF51 link layer against the firmware it follows
//! (`bitcraze/crazyflie2-nrf-firmware:src/esb.c`, `src/main.c`;
//! `bitcraze/crazyflie-firmware:src/hal/src/radiolink.c`), and of [`RecordingDevice`].

use super::*;

const ADDR: [u8; 5] = [0xE7, 0xE7, 0xE7, 0xE7, 0x01];
const T: Instant = Instant::ZERO;

fn frame(payload: &[u8]) -> AirFrame<'_> {
    AirFrame {
        channel: 80,
        rate: RateCode::R2M,
        address: ADDR,
        ack_requested: true,
        payload,
    }
}

fn broadcast(payload: &[u8]) -> AirFrame<'_> {
    AirFrame {
        address: BROADCAST_ADDRESS,
        ack_requested: false,
        ..frame(payload)
    }
}

fn nrf() -> Nrf51<RecordingDevice> {
    Nrf51::recording(80, RateCode::R2M, ADDR)
}

fn ack(n: &mut Nrf51<RecordingDevice>, payload: &[u8]) -> Vec<u8> {
    n.receive(T, &frame(payload)).unwrap().payload().to_vec()
}

/// Safelink on with the host's bits at (up 0, down 0).
fn handshaken() -> Nrf51<RecordingDevice> {
    let mut n = nrf();
    assert_eq!(ack(&mut n, &[0xFF, 0x05, 0x01]), [0xFF, 0x05, 0x01]);
    assert!(n.safelink());
    n
}

#[test]
fn handshake_sequence_duplicates_resends_and_pacing() {
    let mut n = nrf();
    n.device_mut().push_downlink(&[0x00, b'h', b'i']).unwrap();
    assert_eq!(ack(&mut n, &[0xFF, 0x05, 0x01]), [0xFF, 0x05, 0x01]);
    // Host (up 0, down 0): new uplink; nothing handed over yet, so an empty ack with bit 2 = 0.
    // The STM32 hands "hi" over on this packet (radiolink.c), after the ack was chosen.
    assert_eq!(ack(&mut n, &[0x30, 1]), [0xF3]);
    assert_eq!(n.tx_queue_len(), 1);
    // Host (1, 1) polls: "hi" goes out with bit 2 = 1.
    assert_eq!(ack(&mut n, &[0xFF]), [0x04, b'h', b'i']);
    // The ack was lost: the same bytes again, the same packet again.
    assert_eq!(ack(&mut n, &[0xFF]), [0x04, b'h', b'i']);
    assert_eq!(n.counters().downlink_resent, 1);
    // Host took it (0, 0): the queue advances, an empty ack.
    assert_eq!(ack(&mut n, &[0x30, 2]), [0xF3]);
    // Lost ack again: a duplicate, acked, not delivered.
    assert_eq!(ack(&mut n, &[0x30, 2]), [0xF3]);
    assert_eq!(n.counters().duplicates, 1);
    let up: Vec<&[u8]> = n.device().delivered().iter().map(|f| f.bytes()).collect();
    assert_eq!(
        up,
        [&[0x30, 1][..], &[0x30, 2][..]],
        "null packets never delivered"
    );
    assert_eq!(n.counters().downlink_dropped, 0);
}

#[test]
fn a_handshake_drops_the_offered_packet_and_the_next_ack_drops_the_queue_head() {
    let mut n = handshaken();
    for b in [b'A', b'B', b'C'] {
        n.device_mut().push_downlink(&[0x00, b]).unwrap();
    }
    assert_eq!(ack(&mut n, &[0x30, 1]), [0xF3]); // A handed over
    assert_eq!(ack(&mut n, &[0xFF]), [0x04, b'A']); // A offered, B handed over
                                                    // The host starts over before taking A: the handshake's fresh ack advances past A.
    assert_eq!(ack(&mut n, &[0xFF, 0x05, 0x01]), [0xFF, 0x05, 0x01]);
    // The next fresh ack advances again because the last ack was the echo: B is dropped unsent.
    assert_eq!(ack(&mut n, &[0x30, 2]), [0xF3]); // C handed over
    assert_eq!(n.counters().downlink_dropped, 1);
    assert_eq!(ack(&mut n, &[0xFF]), [0x04, b'C']);
}

#[test]
fn the_second_of_two_handshakes_in_a_row_is_not_echoed() {
    let mut n = nrf();
    assert_eq!(ack(&mut n, &[0xFF, 0x05, 0x01]), [0xFF, 0x05, 0x01]);
    // The service packet was the last ack, so the fresh ack clears it: an empty ack instead.
    assert_eq!(ack(&mut n, &[0xFF, 0x05, 0x01]), [0xF7]);
    assert_eq!(ack(&mut n, &[0xFF, 0x05, 0x01]), [0xFF, 0x05, 0x01]);
    assert_eq!(n.counters().handshakes, 3);
    // Any non-zero third byte turns safelink on (`has_safelink = pk->data[2]`); 0 turns it off.
    assert_eq!(ack(&mut n, &[0xF3, 0x05, 0x00]), [0xF7]);
    assert!(!n.safelink());
    assert_eq!(ack(&mut n, &[0xF7, 0x05, 0x02]), [0xF7, 0x05, 0x02]);
    assert!(n.safelink());
    // Four bytes are not a handshake.
    ack(&mut n, &[0xFF, 0x05, 0x01, 0x00]);
    assert_eq!(n.counters().handshakes, 5);
}

#[test]
fn a_full_tx_queue_loses_what_the_stm32_hands_over() {
    let mut n = handshaken();
    for i in 0..10 {
        n.device_mut().push_downlink(&[0x00, i]).unwrap();
    }
    // New uplinks (bit 3 alternating) while the host never flips bit 2: each hands one packet
    // over, none is taken.
    for i in 0..10u8 {
        let h = if i % 2 == 0 { 0x34 } else { 0x3C };
        ack(&mut n, &[h, i]);
    }
    assert_eq!(n.device().delivered().len(), 10);
    assert_eq!(n.tx_queue_len(), TX_QUEUE_LEN);
    assert_eq!(n.counters().downlink_dropped, 3);
}

#[test]
fn broadcasts_are_delivered_as_broadcasts_never_acked_and_hand_nothing_over() {
    let mut n = nrf();
    n.device_mut().push_downlink(&[0x00, 1]).unwrap();
    assert!(n
        .receive(T, &broadcast(&[0x6E, 1, 2, 3, 4, 5, 6, 7]))
        .is_none());
    assert!(n.receive(T, &broadcast(&[0xFF])).is_none());
    assert!(n.receive(T, &broadcast(&[0xFF, 0x05, 0x01])).is_none());
    let mut other = frame(&[0x6E, 1]);
    other.address = [0xE7, 0xE7, 0xE7, 0xE7, 0x02];
    assert!(n.receive(T, &other).is_none());
    assert_eq!(n.counters().broadcasts, 3);
    assert_eq!(
        n.counters().handshakes,
        0,
        "a broadcast handshake is no handshake"
    );
    assert_eq!(
        n.device().broadcasts().len(),
        1,
        "null broadcasts not delivered"
    );
    assert!(n.device().delivered().is_empty());
    assert_eq!(n.tx_queue_len(), 0);
    assert_eq!(n.device().downlink_pending(), 1);
}

#[test]
fn radio_control_retunes_with_the_firmware_quirks() {
    let mut n = nrf();
    ack(&mut n, &[0xFF, 0x03, 0x01, 42]);
    assert_eq!(n.tuning().0, 42);
    assert!(
        n.receive(T, &frame(&[0xFF])).is_none(),
        "not on 80 any more"
    );
    // esbSetChannel tests the old channel: 200 is taken, after that nothing is.
    let mut f = frame(&[0xFF, 0x03, 0x01, 200]);
    f.channel = 42;
    n.receive(T, &f);
    f.channel = 200;
    f.payload = &[0xFF, 0x03, 0x01, 10];
    n.receive(T, &f);
    assert_eq!(n.tuning().0, 200);
    // An unknown rate code leaves the rate; a known one is applied.
    f.payload = &[0xFF, 0x03, 0x02, 7];
    n.receive(T, &f);
    assert_eq!(n.tuning().1, RateCode::R2M);
    f.payload = &[0xFF, 0x03, 0x02, 1];
    n.receive(T, &f);
    assert_eq!(n.tuning().1, RateCode::R1M);
    // A broadcast radio command is carried out too (main.c does not look at the address).
    let mut b = broadcast(&[0xFF, 0x03, 0x02, 2]);
    b.channel = 200;
    b.rate = RateCode::R1M;
    n.receive(T, &b);
    assert_eq!(n.tuning().1, RateCode::R2M);
}

#[test]
fn with_safelink_a_radio_command_counts_only_when_new() {
    let mut n = handshaken();
    // curr_up is 1: a command with bit 3 set is a duplicate and never reaches the main loop.
    ack(&mut n, &[0xFF, 0x03, 0x01, 42]);
    assert_eq!(n.tuning().0, 80);
    ack(&mut n, &[0xF3, 0x03, 0x01, 42]);
    assert_eq!(n.tuning().0, 42);
    assert_eq!(n.counters().radio_commands, 1);
}

#[test]
fn p2p_gets_a_zero_length_ack_and_leaves_the_bits_alone() {
    let mut n = handshaken();
    assert_eq!(ack(&mut n, &[0x30, 1]), [0xF3]);
    assert_eq!(ack(&mut n, &[0xFF, 0x81, 9, 9]), [] as [u8; 0]);
    assert_eq!(n.counters().p2p, 1);
    // The P2P ack emptied the stored empty ack: a resend of it is now zero-length too.
    assert_eq!(ack(&mut n, &[0x30, 1]), [] as [u8; 0]);
    assert_eq!(n.counters().duplicates, 1);
    // The bits were untouched: (1, 1) is new.
    assert_eq!(ack(&mut n, &[0x3C, 2]), [0xF7]);
    assert_eq!(n.device().delivered().len(), 2);
}

#[test]
fn bootloader_packets_get_a_fresh_ack_without_touching_the_bits() {
    let mut n = handshaken();
    assert_eq!(ack(&mut n, &[0x30, 1]), [0xF3]);
    // Host (1, 1) sends a bootloader command: acked, nothing delivered, bits unchanged.
    assert_eq!(ack(&mut n, &[0xFF, 0xFE, 0x04]), [0xF3]);
    assert_eq!(n.counters().bootloader, 1);
    assert_eq!(ack(&mut n, &[0x3C, 2]), [0xF7]);
    assert_eq!(n.device().delivered().len(), 2);
}

#[test]
fn without_safelink_every_ack_takes_a_new_packet_unstamped() {
    let mut n = nrf();
    for b in [b'A', b'B'] {
        n.device_mut().push_downlink(&[0x5C, b]).unwrap();
    }
    // Every packet is new and flips both counters, so empty acks alternate F3/F7.
    assert_eq!(ack(&mut n, &[0x3C, 1]), [0xF3]); // A handed over
    assert_eq!(ack(&mut n, &[0x3C, 1]), [0x5C, b'A']); // B handed over
    assert_eq!(ack(&mut n, &[0x3C, 1]), [0x5C, b'B']);
    assert_eq!(ack(&mut n, &[0xFF]), [0xF7]);
    assert_eq!(ack(&mut n, &[0xFF]), [0xF3]);
    assert_eq!(n.device().delivered().len(), 3, "resends delivered again");
    assert_eq!(n.counters().duplicates, 0);
}

#[test]
fn recording_device_is_bounded_and_keeps_totals() {
    let mut d = RecordingDevice::new(4, 2);
    for i in 0..10u8 {
        d.uplink(Instant::from_millis(u64::from(i)), &[0x30, i]);
    }
    d.uplink_broadcast(T, &[0x6D, 1]);
    assert_eq!(d.delivered().len(), 4);
    assert_eq!(d.delivered().front().unwrap().bytes(), [0x30, 6]);
    assert_eq!(d.delivered().back().unwrap().at(), Instant::from_millis(9));
    assert_eq!(d.broadcasts().len(), 1);
    assert_eq!(d.counts().delivered, 10);
    assert_eq!(d.counts().broadcasts, 1);
    d.push_downlink(&[0x00, 1]).unwrap();
    d.push_downlink(&[0x00, 2]).unwrap();
    assert_eq!(
        d.push_downlink(&[0x00, 3]),
        Err(DownlinkRefused::Full { capacity: 2 })
    );
    assert!(matches!(
        d.push_downlink(&[]),
        Err(DownlinkRefused::Malformed(_))
    ));
    assert!(d.downlink().is_some());
    assert_eq!(d.counts().downlink_taken, 1);
    assert_eq!(d.downlink_pending(), 1);
}
