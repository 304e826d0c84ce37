//! Tests for `radio::uri`: accepted forms, one test per rejected form (pinning the message), and
//! a proptest that `Display` round-trips through `parse`.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use proptest::prelude::*;
use radio::uri::{
    BroadcastUri, Channel, DataRate, DongleSelector, DongleSerial, RadioAddress, RadioUri, UdpUri,
    Uri, UriError, UsbUri,
};

fn radio(text: &str) -> RadioUri {
    match Uri::parse(text).unwrap() {
        Uri::Radio(r) => r,
        other => panic!("not a radio URI: {other:?}"),
    }
}

fn err(text: &str) -> String {
    Uri::parse(text).unwrap_err().to_string()
}

#[test]
fn uri_radio_defaults() {
    let r = radio("radio://0/80/2M/E7E7E7E7E7");
    assert_eq!(r.dongle, DongleSelector::Index(0));
    assert_eq!(r.channel.get(), 80);
    assert_eq!(r.rate, DataRate::Dr2M);
    assert_eq!(r.address, RadioAddress::DEFAULT);
    assert!(r.safelink && r.autoping && r.ackfilter);
}

#[test]
fn uri_address_is_left_padded_and_in_written_order() {
    let r = radio("radio://1/0/250K/E1");
    assert_eq!(r.address.bytes(), [0, 0, 0, 0, 0xE1]);
    let r = radio("radio://1/125/1M/e7e7e7e7e1");
    assert_eq!(r.address.bytes(), [0xE7, 0xE7, 0xE7, 0xE7, 0xE1]);
    assert_eq!(r.address.cf_id(), 0xE1);
    assert_eq!(r.address.to_u64(), 0xE7_E7E7_E7E1);
    assert_eq!(r.to_string(), "radio://1/125/1M/E7E7E7E7E1");
}

#[test]
fn uri_query_keys() {
    let r = radio("radio://0/80/2M/E7E7E7E7E7?safelink=0&autoping=1&ackfilter=0");
    assert!(!r.safelink && r.autoping && !r.ackfilter);
    assert_eq!(
        r.to_string(),
        "radio://0/80/2M/E7E7E7E7E7?safelink=0&ackfilter=0"
    );
}

#[test]
fn uri_dongle_serial() {
    let r = radio("radio://abcdef0123/80/2M/E7E7E7E7E7");
    match r.dongle {
        DongleSelector::Serial(s) => assert_eq!(s.as_str(), "ABCDEF0123"),
        other => panic!("{other:?}"),
    }
    let r = radio("radio://0123456789/80/2M/E7E7E7E7E7");
    assert!(matches!(r.dongle, DongleSelector::Serial(_)));
}

#[test]
fn uri_broadcast_udp_usb() {
    let b = Uri::parse("radiobroadcast://0/80/2M").unwrap();
    match &b {
        Uri::RadioBroadcast(bc) => assert_eq!(bc.address(), RadioAddress::BROADCAST),
        other => panic!("{other:?}"),
    }
    assert_eq!(
        RadioAddress::BROADCAST.to_string(),
        "FFE7E7E7E7",
        "broadcast address"
    );
    assert_eq!(
        Uri::parse("udp://127.0.0.1:19850").unwrap(),
        Uri::Udp(UdpUri {
            host: "127.0.0.1".into(),
            port: 19850
        })
    );
    assert_eq!(
        Uri::parse("usb://2").unwrap(),
        Uri::Usb(UsbUri { index: 2 })
    );
}

#[test]
fn uri_rejections_name_the_problem() {
    let cases: &[(&str, &str)] = &[
        ("radio://0/130/2M/E7E7E7E7E7", "channel 130 is out of 0..=125"),
        ("radio://0/999999/2M/E7E7E7E7E7", "channel 999999 is out of 0..=125"),
        ("radio://0/x/2M/E7E7E7E7E7", "channel `x` is not a number"),
        ("radio://0/80/3M/E7E7E7E7E7", "data rate `3M` is not one of 250K, 1M, 2M"),
        ("radio://0/80/2m/E7E7E7E7E7", "data rate `2m` is not one of 250K, 1M, 2M"),
        ("radio://0/80/2M/E7E7E7E7E7E7", "address `E7E7E7E7E7E7` is not 1 to 10 hex digits"),
        ("radio://0/80/2M/XYZ", "address `XYZ` is not 1 to 10 hex digits"),
        ("radio://0/80/2M/", "address `` is not 1 to 10 hex digits"),
        ("radio://0/80/2M", "radio:// needs 4 path segments (dongle/channel/rate/address), got 3"),
        ("radio://300/80/2M/E7", "dongle `300` is neither an index 0..=255 nor an alphanumeric serial of at most 32 characters"),
        ("radio://0/80/2M/E7?rate_limit=5", "unknown query key `rate_limit` (expected safelink, autoping or ackfilter)"),
        ("radio://0/80/2M/E7?safelink=0&safelink=1", "query key `safelink` is given twice"),
        ("radio://0/80/2M/E7?safelink=2", "query `safelink=2`: expected key=0 or key=1"),
        ("radio://0/80/2M/E7?safelink", "query `safelink`: expected key=0 or key=1"),
        ("radiobroadcast://0/80/2M/E7", "radiobroadcast:// needs 3 path segments (dongle/channel/rate), got 4"),
        ("radiobroadcast://0/80/2M?safelink=0", "radiobroadcast:// takes no query string, got `?safelink=0`"),
        ("tcp://1.2.3.4:5", "unknown URI scheme `tcp` (expected radio, radiobroadcast, udp or usb)"),
        ("E7E7E7E7E7", "`E7E7E7E7E7` has no scheme (expected radio://, radiobroadcast://, udp:// or usb://)"),
        ("udp://localhost", "udp:// needs host:port, got `localhost`"),
        ("udp://localhost:0", "UDP port `0` is not in 1..=65535"),
        ("udp://localhost:70000", "UDP port `70000` is not in 1..=65535"),
        ("usb://x", "USB index `x` is not in 0..=255"),
    ];
    for (input, expected) in cases {
        assert_eq!(&err(input), expected, "input {input}");
    }
}

#[test]
fn uri_error_carries_the_value() {
    assert_eq!(
        Uri::parse("radio://0/130/2M/E7").unwrap_err(),
        UriError::ChannelOutOfRange { channel: 130 }
    );
}

#[test]
fn uri_crazyradio2_limits() {
    assert!(Channel::new(100).unwrap().fits_crazyradio2());
    assert!(!Channel::new(101).unwrap().fits_crazyradio2());
    assert!(Channel::new(126).is_err());
    assert!(!DataRate::Dr250K.fits_crazyradio2());
    assert!(DataRate::Dr2M.fits_crazyradio2());
}

#[test]
fn uri_serial_rules() {
    assert!(DongleSerial::new("").is_none());
    assert!(
        DongleSerial::new("123").is_none(),
        "short digits are an index"
    );
    assert!(DongleSerial::new("ab-cd").is_none());
    assert!(DongleSerial::new(&"A".repeat(33)).is_none());
    assert_eq!(DongleSerial::new("ab12").unwrap().as_str(), "AB12");
}

fn arb_dongle() -> impl Strategy<Value = DongleSelector> {
    prop_oneof![
        any::<u8>().prop_map(DongleSelector::Index),
        "[A-Z][A-Z0-9]{0,31}".prop_map(|s| DongleSelector::Serial(DongleSerial::new(&s).unwrap())),
        "[0-9]{10,32}".prop_map(|s| DongleSelector::Serial(DongleSerial::new(&s).unwrap())),
    ]
}

fn arb_rate() -> impl Strategy<Value = DataRate> {
    prop_oneof![
        Just(DataRate::Dr250K),
        Just(DataRate::Dr1M),
        Just(DataRate::Dr2M)
    ]
}

fn arb_uri() -> impl Strategy<Value = Uri> {
    let channel = (0u8..=125).prop_map(|c| Channel::new(c).unwrap());
    let radio = (
        arb_dongle(),
        channel.clone(),
        arb_rate(),
        any::<[u8; 5]>(),
        any::<[bool; 3]>(),
    )
        .prop_map(|(dongle, channel, rate, addr, [s, a, f])| {
            Uri::Radio(RadioUri {
                dongle,
                channel,
                rate,
                address: RadioAddress(addr),
                safelink: s,
                autoping: a,
                ackfilter: f,
            })
        });
    let broadcast = (arb_dongle(), channel, arb_rate()).prop_map(|(dongle, channel, rate)| {
        Uri::RadioBroadcast(BroadcastUri {
            dongle,
            channel,
            rate,
        })
    });
    let udp = ("[a-z][a-z0-9.-]{0,20}", 1u16..=u16::MAX)
        .prop_map(|(host, port)| Uri::Udp(UdpUri { host, port }));
    let usb = any::<u8>().prop_map(|index| Uri::Usb(UsbUri { index }));
    prop_oneof![radio, broadcast, udp, usb]
}

proptest! {
    #[test]
    fn uri_display_round_trips(uri in arb_uri()) {
        let text = uri.to_string();
        prop_assert_eq!(Uri::parse(&text), Ok(uri), "text {}", text);
    }

    #[test]
    fn uri_parse_never_panics(text in "\\PC{0,60}") {
        let _ = Uri::parse(&text);
    }

    #[test]
    fn uri_parse_never_panics_near_valid(text in "(radio|udp|usb|radiobroadcast)://[0-9A-Za-z/?&=:.]{0,40}") {
        if let Ok(uri) = Uri::parse(&text) {
            prop_assert_eq!(Uri::parse(&uri.to_string()), Ok(uri));
        }
    }
}
