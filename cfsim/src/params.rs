//! Parameter storage and the param port (2) services of the emulated Crazyflie (protocol notes
//! §5.2): read and write by id, set-by-name, read-only handling. Side effects of writes are
//! reported back to the caller as [`ParamEffect`]s; the TOC itself is in `toc.rs`.

use super::toc::{find_param, ParamDef, ParamEffect, PARAM_TOC};
use radio::crtp::param::{
    ParamReadReply, ParamSetByName, ParamSetByNameReply, ParamValue, ParamValueType, ParamWrite,
    RawValue,
};
use radio::crtp::FwStatus;

/// The current value of every parameter in [`PARAM_TOC`], as raw little-endian bytes.
#[derive(Debug, Clone)]
pub struct ParamStore {
    values: [RawValue; PARAM_TOC.len()],
}

/// Encode `v` in the parameter's type (saturating/rounding casts).
pub fn encode(ty: ParamValueType, v: f64) -> RawValue {
    let pv = match ty {
        ParamValueType::I8 => ParamValue::I8(v as i8),
        ParamValueType::I16 => ParamValue::I16(v as i16),
        ParamValueType::I32 => ParamValue::I32(v as i32),
        ParamValueType::U8 => ParamValue::U8(v as u8),
        ParamValueType::U16 => ParamValue::U16(v as u16),
        ParamValueType::U32 => ParamValue::U32(v as u32),
        ParamValueType::F64 => ParamValue::F64(v),
        _ => ParamValue::F32(v as f32),
    };
    RawValue::from_value(pv)
}

/// Decode raw bytes of type `ty` to f64 (NaN when they do not fit the type).
pub fn decode(ty: ParamValueType, raw: &RawValue) -> f64 {
    match raw.decode(ty) {
        Ok(ParamValue::I8(x)) => x.into(),
        Ok(ParamValue::I16(x)) => x.into(),
        Ok(ParamValue::I32(x)) => x.into(),
        Ok(ParamValue::I64(x)) => x as f64,
        Ok(ParamValue::U8(x)) => x.into(),
        Ok(ParamValue::U16(x)) => x.into(),
        Ok(ParamValue::U32(x)) => x.into(),
        Ok(ParamValue::U64(x)) => x as f64,
        Ok(ParamValue::F32(x)) => x.into(),
        Ok(ParamValue::F64(x)) => x,
        Ok(ParamValue::Fp16(x)) => radio::crtp::log::fp16_to_f32(x).into(),
        Err(_) => f64::NAN,
    }
}

impl ParamStore {
    /// Every parameter at its default, with the HL group mask taken from the firmware.
    pub fn new(group_mask: u8) -> Self {
        let mut values = [RawValue::from_value(ParamValue::U8(0)); PARAM_TOC.len()];
        for (v, d) in values.iter_mut().zip(PARAM_TOC) {
            let dflt = if d.effect == ParamEffect::GroupMask {
                f64::from(group_mask)
            } else {
                d.default
            };
            *v = encode(d.value_type(), dflt);
        }
        ParamStore { values }
    }

    fn def(id: u16) -> Option<&'static ParamDef> {
        PARAM_TOC.get(usize::from(id))
    }

    /// The value of parameter `id` as f64 (`None` for an unknown id).
    pub fn get(&self, id: u16) -> Option<f64> {
        let d = Self::def(id)?;
        self.values
            .get(usize::from(id))
            .map(|raw| decode(d.value_type(), raw))
    }

    /// Set a parameter from firmware code (no reply, no side effect).
    pub fn set_internal(&mut self, id: u16, v: f64) {
        if let (Some(d), Some(slot)) = (Self::def(id), self.values.get_mut(usize::from(id))) {
            *slot = encode(d.value_type(), v);
        }
    }

    /// Read by id (ch 1): `[id][0][value]` or `[id][ENOENT]`.
    pub fn read(&self, id: u16) -> ParamReadReply {
        match self.values.get(usize::from(id)) {
            Some(v) => ParamReadReply {
                id,
                status: FwStatus::Ok,
                value: *v,
            },
            None => ParamReadReply {
                id,
                status: FwStatus::NoEntry,
                value: empty_raw(),
            },
        }
    }

    /// Write by id (ch 2). Returns the reply (`None` for read-only: no reply at all) and the
    /// effect with the new value.
    pub fn write(&mut self, w: &ParamWrite) -> (Option<ParamWrite>, Option<(ParamEffect, f64)>) {
        let Some(d) = Self::def(w.id) else {
            let enoent = RawValue::from_value(ParamValue::U8(FwStatus::NoEntry.into()));
            return (
                Some(ParamWrite {
                    id: w.id,
                    value: enoent,
                }),
                None,
            );
        };
        if d.read_only() {
            return (None, None);
        }
        let size = 1usize << (d.type_byte & 0x03);
        let Some(bytes) = w.value.as_bytes().get(..size) else {
            return (None, None); // too short for the type: the firmware ignores it
        };
        let Ok(raw) = RawValue::new(bytes) else {
            return (None, None);
        };
        if let Some(slot) = self.values.get_mut(usize::from(w.id)) {
            *slot = raw;
        }
        let reply = ParamWrite {
            id: w.id,
            value: raw,
        };
        (Some(reply), Some((d.effect, decode(d.value_type(), &raw))))
    }

    /// Set by name (ch 3 misc 0). Returns the reply and the effect.
    pub fn set_by_name(
        &mut self,
        s: &ParamSetByName,
    ) -> (ParamSetByNameReply, Option<(ParamEffect, f64)>) {
        let reply = |status| ParamSetByNameReply {
            names: s.names,
            status,
        };
        let Some(id) = find_param(s.names.group(), s.names.name()) else {
            return (reply(FwStatus::NoEntry), None);
        };
        let Some(d) = PARAM_TOC.get(id) else {
            return (reply(FwStatus::NoEntry), None);
        };
        if d.read_only() {
            return (reply(FwStatus::Access), None);
        }
        let size = 1usize << (d.type_byte & 0x03);
        if s.type_byte.0 & 0x0F != d.type_byte & 0x0F || s.value.as_bytes().len() != size {
            return (reply(FwStatus::Invalid), None);
        }
        if let Some(slot) = self.values.get_mut(id) {
            *slot = s.value;
        }
        (
            reply(FwStatus::Ok),
            Some((d.effect, decode(d.value_type(), &s.value))),
        )
    }
}

/// An empty value (the ENOENT read reply carries none).
fn empty_raw() -> RawValue {
    RawValue::new(&[]).unwrap_or_else(|_| RawValue::from_value(ParamValue::U8(0)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use radio::crtp::param::ParamTypeByte;
    use radio::crtp::text::NamePair;

    #[test]
    fn defaults_round_trip() {
        let s = ParamStore::new(3);
        let ext = super::super::toc::find_param_full("locSrv.extPosStdDev").unwrap();
        assert!((s.get(ext).unwrap() - 0.01).abs() < 1e-9);
        let gm = super::super::toc::find_param_full("hlCommander.groupmask").unwrap();
        assert_eq!(s.get(gm), Some(3.0));
        assert_eq!(s.get(999), None);
    }

    #[test]
    fn set_by_name_checks_type_and_access() {
        let mut s = ParamStore::new(1);
        let names = NamePair::new(b"stabilizer", b"stop").unwrap();
        let ok = ParamSetByName {
            names,
            type_byte: ParamTypeByte(0x08),
            value: RawValue::new(&[1]).unwrap(),
        };
        let (r, e) = s.set_by_name(&ok);
        assert_eq!(r.status, FwStatus::Ok);
        assert_eq!(e, Some((ParamEffect::EmergencyStop, 1.0)));
        let bad = ParamSetByName {
            type_byte: ParamTypeByte(0x06),
            ..ok
        };
        assert_eq!(s.set_by_name(&bad).0.status, FwStatus::Invalid);
        let ro = ParamSetByName {
            names: NamePair::new(b"cpu", b"flash").unwrap(),
            type_byte: ParamTypeByte(0x09),
            value: RawValue::new(&[1, 0]).unwrap(),
        };
        assert_eq!(s.set_by_name(&ro).0.status, FwStatus::Access);
    }
}
