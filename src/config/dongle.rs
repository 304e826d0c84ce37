//! What the config knows about a dongle's firmware (`radio.dongles[].firmware`) and what follows
//! from it: the radio-budget protocol ([`DongleInfo::protocol`]) and the emulation profile
//! ([`DongleInfo::emulated_model`]). A dongle whose firmware is not declared gets the unkind case
//! of its kind: a Crazyradio PA is taken to be on release 0.53 (no broadcasts, poses unicast), a
//! Crazyradio 2.0 on 1.x unless `inline_mode` says 5.1+ (then 5.4). The facts are the radio
//! crate's (`radio::dongle::Capabilities`, protocol notes §0.1, §0.7, §1.2).

use radio::dongle::{DongleModel, FirmwareVersion};
use radio::link::budget::DongleProtocol;
use radio::uri::DongleSelector;

use super::raw::DongleKind;

/// What is known about one dongle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DongleInfo {
    /// Which dongle.
    pub selector: DongleSelector,
    /// Its model.
    pub kind: DongleKind,
    /// Crazyradio 2.0 inline-settings mode (firmware 5.1+).
    pub inline_mode: bool,
    /// Its firmware, when declared (`None`: the unkind case of the kind is assumed, see
    /// [`DongleInfo::firmware_or_assumed`]).
    pub firmware: Option<DongleFirmware>,
    /// This dongle is the spare of that one (same channel, same kind): it carries nothing until
    /// that one fails, then takes over its links.
    pub spare_for: Option<DongleSelector>,
}

/// The firmware a dongle runs, as declared in `radio.dongles[].firmware` (or detected at run).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DongleFirmware {
    /// Crazyradio PA release 0.53 (`"0.53"`; also any PA before 99.55): cannot broadcast.
    PaRelease053,
    /// Crazyradio PA master build 99.55 (`"99.55"`): broadcasts, two per USB transfer.
    PaMaster9955,
    /// Crazyradio 2.0 firmware 1.0–1.2 (`"1.x"`, `"1.0"`, `"1.1"`, `"1.2"`): legacy mode only,
    /// each broadcast sent ARC + 1 times.
    Cr2V1,
    /// Crazyradio 2.0 firmware 1.2.1 (`"1.2.1"`): legacy mode only, broadcasts sent once.
    Cr2V1Patched,
    /// Crazyradio 2.0 firmware 5.`minor` (`"5.0"` … `"5.9"`): inline mode from 5.1.
    Cr2V5 {
        /// Minor version.
        minor: u8,
    },
}

/// The values `radio.dongles[].firmware` accepts for a `crazyradio-pa`.
pub const PA_FIRMWARE_VALUES: &str = "\"0.53\" or \"99.55\"";
/// The values `radio.dongles[].firmware` accepts for a `crazyradio2`.
pub const CR2_FIRMWARE_VALUES: &str =
    "\"1.x\", \"1.0\", \"1.1\", \"1.2\", \"1.2.1\" or \"5.0\" to \"5.9\"";

impl DongleFirmware {
    /// The firmware a `kind` dongle declares with `text` (YAML numbers arrive as their text:
    /// `5.0` as "5"). `None` for anything else.
    pub fn parse(kind: DongleKind, text: &str) -> Option<Self> {
        let t = text.trim();
        match kind {
            DongleKind::CrazyradioPa => match t {
                "0.53" => Some(DongleFirmware::PaRelease053),
                "99.55" => Some(DongleFirmware::PaMaster9955),
                _ => None,
            },
            DongleKind::Crazyradio2 => match t {
                "1.x" | "1" | "1.0" | "1.1" | "1.2" => Some(DongleFirmware::Cr2V1),
                "1.2.1" => Some(DongleFirmware::Cr2V1Patched),
                "5" => Some(DongleFirmware::Cr2V5 { minor: 0 }),
                _ => {
                    let minor = t.strip_prefix("5.")?;
                    (minor.len() == 1)
                        .then(|| minor.parse::<u8>().ok())
                        .flatten()
                        .map(|minor| DongleFirmware::Cr2V5 { minor })
                }
            },
        }
    }

    /// The firmware behind a detected bcdDevice (a PA before 99.55 counts as 0.53).
    pub fn from_version(v: FirmwareVersion) -> Option<Self> {
        match v.major() {
            0x00 | 0x99 if v.is_supported() && v.capabilities().broadcast => {
                Some(DongleFirmware::PaMaster9955)
            }
            0x00 | 0x99 if v.is_supported() => Some(DongleFirmware::PaRelease053),
            0x03 => Some(DongleFirmware::Cr2V1),
            0x04 => Some(DongleFirmware::Cr2V1Patched),
            0x05 => Some(DongleFirmware::Cr2V5 { minor: v.minor() }),
            _ => None,
        }
    }

    /// The dongle kind this firmware runs on.
    pub const fn kind(self) -> DongleKind {
        match self {
            DongleFirmware::PaRelease053 | DongleFirmware::PaMaster9955 => DongleKind::CrazyradioPa,
            _ => DongleKind::Crazyradio2,
        }
    }

    /// Inline settings mode exists (Crazyradio 2.0 ≥ 5.1).
    pub const fn has_inline(self) -> bool {
        matches!(self, DongleFirmware::Cr2V5 { minor } if minor >= 1)
    }

    /// No-ack broadcasts reach the air (every firmware but PA 0.53).
    pub const fn can_broadcast(self) -> bool {
        !matches!(self, DongleFirmware::PaRelease053)
    }

    /// The emulated dongle that behaves like this firmware (5.x above 5.4 as 5.4).
    pub const fn emulated_model(self) -> DongleModel {
        match self {
            DongleFirmware::PaRelease053 => DongleModel::PaRelease053,
            DongleFirmware::PaMaster9955 => DongleModel::PaMaster9955,
            DongleFirmware::Cr2V1 => DongleModel::CR2_V1,
            DongleFirmware::Cr2V1Patched => DongleModel::Crazyradio2V1 { patched: true },
            DongleFirmware::Cr2V5 { minor } => DongleModel::Crazyradio2 {
                minor: if minor > 4 { 4 } else { minor },
            },
        }
    }
}

impl std::fmt::Display for DongleFirmware {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DongleFirmware::PaRelease053 => f.write_str("0.53"),
            DongleFirmware::PaMaster9955 => f.write_str("99.55"),
            DongleFirmware::Cr2V1 => f.write_str("1.x"),
            DongleFirmware::Cr2V1Patched => f.write_str("1.2.1"),
            DongleFirmware::Cr2V5 { minor } => write!(f, "5.{minor}"),
        }
    }
}

impl DongleInfo {
    /// The declared firmware, or the unkind case of the kind when none is declared: PA 0.53;
    /// Crazyradio 2.0 1.x, or 5.4 when `inline_mode` is on (inline needs 5.1+).
    pub fn firmware_or_assumed(&self) -> DongleFirmware {
        match (self.firmware, self.kind) {
            (Some(f), _) => f,
            (None, DongleKind::CrazyradioPa) => DongleFirmware::PaRelease053,
            (None, DongleKind::Crazyradio2) if self.inline_mode => {
                DongleFirmware::Cr2V5 { minor: 4 }
            }
            (None, DongleKind::Crazyradio2) => DongleFirmware::Cr2V1,
        }
    }

    /// The protocol the radio budget assumes for this dongle.
    pub fn protocol(&self) -> DongleProtocol {
        match self.firmware_or_assumed() {
            DongleFirmware::PaRelease053 => DongleProtocol::PaRelease,
            DongleFirmware::PaMaster9955 => DongleProtocol::PaMaster,
            f if self.inline_mode && f.has_inline() => DongleProtocol::Cr2Inline,
            _ => DongleProtocol::Cr2Legacy,
        }
    }

    /// The emulated dongle profile for this dongle (declared or assumed firmware).
    pub fn emulated_model(&self) -> DongleModel {
        self.firmware_or_assumed().emulated_model()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_every_accepted_value_and_refuse_the_rest() {
        use DongleFirmware as F;
        use DongleKind::{Crazyradio2 as Cr2, CrazyradioPa as Pa};
        assert_eq!(F::parse(Pa, "0.53"), Some(F::PaRelease053));
        assert_eq!(F::parse(Pa, "99.55"), Some(F::PaMaster9955));
        assert_eq!(F::parse(Pa, "5.4"), None);
        assert_eq!(F::parse(Cr2, "0.53"), None);
        assert_eq!(F::parse(Cr2, "1.x"), Some(F::Cr2V1));
        assert_eq!(F::parse(Cr2, "1.2.1"), Some(F::Cr2V1Patched));
        assert_eq!(F::parse(Cr2, "5"), Some(F::Cr2V5 { minor: 0 }));
        assert_eq!(F::parse(Cr2, "5.4"), Some(F::Cr2V5 { minor: 4 }));
        assert_eq!(F::parse(Cr2, "5.10"), None);
        assert_eq!(F::parse(Cr2, "3.2"), None);
        for f in [
            F::PaRelease053,
            F::PaMaster9955,
            F::Cr2V1,
            F::Cr2V1Patched,
            F::Cr2V5 { minor: 3 },
        ] {
            assert_eq!(F::parse(f.kind(), &f.to_string()), Some(f), "{f}");
        }
        let v = |b| F::from_version(FirmwareVersion::from_bcd(b));
        assert_eq!(v(0x0053), Some(F::PaRelease053));
        assert_eq!(v(0x9955), Some(F::PaMaster9955));
        assert_eq!(v(0x0302), Some(F::Cr2V1));
        assert_eq!(v(0x0402), Some(F::Cr2V1Patched));
        assert_eq!(v(0x0504), Some(F::Cr2V5 { minor: 4 }));
        assert_eq!(v(0x0040), None);
    }

    #[test]
    fn undeclared_firmware_is_the_unkind_case() {
        let info = |kind, inline_mode, firmware| DongleInfo {
            selector: "0".parse().unwrap(),
            kind,
            inline_mode,
            firmware,
            spare_for: None,
        };
        let pa = info(DongleKind::CrazyradioPa, false, None);
        assert_eq!(pa.firmware_or_assumed(), DongleFirmware::PaRelease053);
        assert_eq!(pa.protocol(), DongleProtocol::PaRelease);
        assert_eq!(pa.emulated_model(), DongleModel::PaRelease053);
        let pa99 = info(
            DongleKind::CrazyradioPa,
            false,
            Some(DongleFirmware::PaMaster9955),
        );
        assert_eq!(pa99.protocol(), DongleProtocol::PaMaster);
        let cr2 = info(DongleKind::Crazyradio2, false, None);
        assert_eq!(cr2.emulated_model(), DongleModel::CR2_V1);
        assert_eq!(cr2.protocol(), DongleProtocol::Cr2Legacy);
        let inline = info(DongleKind::Crazyradio2, true, None);
        assert_eq!(inline.protocol(), DongleProtocol::Cr2Inline);
        assert_eq!(inline.emulated_model(), DongleModel::CR2_LATEST);
        let v50 = info(
            DongleKind::Crazyradio2,
            true,
            Some(DongleFirmware::Cr2V5 { minor: 0 }),
        );
        assert_eq!(
            v50.protocol(),
            DongleProtocol::Cr2Legacy,
            "5.0 has no inline mode"
        );
    }
}
