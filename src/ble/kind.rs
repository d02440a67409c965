//! Sensor kinds: where in GATT a kind of sensor serves its data, and how
//! its bytes are laid out (`docs/ble.md`). A places file may declare kinds
//! under `sensor_kinds:`; a sensor without `kind` is of [`DEFAULT_KIND`].
//!
//! Everything here is bytes in, values out. Nothing a sensor sends is
//! trusted: every declared length is checked against the buffer and the
//! kind's maximum before a byte is read, and bad input is an `Err`, never
//! a panic.

use serde::{Deserialize, Serialize};

/// The kind of a sensor that names none: rover's own layout (docs/ble.md).
pub const DEFAULT_KIND: &str = "rover-vib-v1";
/// No kind may declare a bigger payload: bounds what a sensor can make
/// rover buffer (a notify stream that never ends, a huge count).
pub const MAX_PAYLOAD_BYTES: usize = 65_536;
/// The most a single GATT read returns (the ATT attribute value limit).
pub const GATT_READ_MAX_BYTES: usize = 512;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Access {
    /// One GATT read of the characteristic (at most 512 bytes).
    #[default]
    Read,
    /// Subscribe, and join the notifications until the payload is whole.
    Notify,
}

/// How one sample is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SampleFormat {
    I16le,
    U16le,
    I32le,
    F32le,
}

impl SampleFormat {
    pub fn size_bytes(self) -> usize {
        match self {
            SampleFormat::I16le | SampleFormat::U16le => 2,
            SampleFormat::I32le | SampleFormat::F32le => 4,
        }
    }
}

/// An unsigned little-endian integer in the header.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum IntFormat {
    U8,
    U16le,
    U32le,
}

impl IntFormat {
    pub fn size_bytes(self) -> usize {
        match self {
            IntFormat::U8 => 1,
            IntFormat::U16le => 2,
            IntFormat::U32le => 4,
        }
    }
}

/// A header field: `offset` bytes from the start; its value is the
/// integer times `scale`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Field {
    pub offset: usize,
    #[serde(rename = "type")]
    pub format: IntFormat,
    #[serde(default = "one")]
    pub scale: f64,
}

fn one() -> f64 {
    1.0
}

fn default_max_payload_bytes() -> usize {
    GATT_READ_MAX_BYTES
}

/// One kind of sensor (a `sensor_kinds:` entry of the places file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorKind {
    pub service_uuid: String,
    pub characteristic_uuid: String,
    #[serde(default)]
    pub access: Access,
    /// What the values are and their unit, as readings carry them.
    pub quantity: String,
    pub unit: String,
    pub sample: SampleFormat,
    /// value = sample × `scale` + `offset`.
    #[serde(default = "one")]
    pub scale: f64,
    #[serde(default)]
    pub offset: f64,
    /// Bytes the payload must start with (hex), e.g. a format version.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub magic_hex: Option<String>,
    /// Bytes before the first sample.
    #[serde(default)]
    pub header_bytes: usize,
    /// The sample count in the header; without one the samples fill the
    /// rest of the payload (not allowed with `notify`: the end is unknown).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub count_field: Option<Field>,
    /// The sample rate in the header (Hz after its scale) ...
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sample_rate_field: Option<Field>,
    /// ... or a fixed one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sample_rate_hz: Option<f64>,
    /// The biggest payload accepted (at most 65,536; a `read` at most 512).
    #[serde(default = "default_max_payload_bytes")]
    pub max_payload_bytes: usize,
}

impl SensorKind {
    /// rover's own layout (docs/ble.md), the kind of every sensor that
    /// names none, and what the simulator's radio sends.
    pub fn default_kind() -> SensorKind {
        SensorKind {
            service_uuid: "8e2f0001-7d3c-4b8e-9a51-526f76657231".into(),
            characteristic_uuid: "8e2f0002-7d3c-4b8e-9a51-526f76657231".into(),
            access: Access::Read,
            quantity: "velocity_rms".into(),
            unit: "mm/s".into(),
            sample: SampleFormat::I16le,
            scale: 0.01,
            offset: 0.0,
            magic_hex: Some("01".into()),
            header_bytes: 8,
            count_field: Some(Field {
                offset: 2,
                format: IntFormat::U16le,
                scale: 1.0,
            }),
            sample_rate_field: Some(Field {
                offset: 4,
                format: IntFormat::U32le,
                scale: 0.001,
            }),
            sample_rate_hz: None,
            max_payload_bytes: GATT_READ_MAX_BYTES,
        }
    }

    /// Whether the kind is one rover can decode safely; the message says
    /// what is wrong.
    pub fn check(&self) -> Result<(), String> {
        for (what, u) in [
            ("service_uuid", &self.service_uuid),
            ("characteristic_uuid", &self.characteristic_uuid),
        ] {
            if uuid::Uuid::try_parse(u).is_err() {
                return Err(format!(
                    "`{what}` `{u}` is not a UUID like 8e2f0001-7d3c-4b8e-9a51-526f76657231"
                ));
            }
        }
        if self.quantity.trim().is_empty() || self.unit.trim().is_empty() {
            return Err("`quantity` and `unit` must not be empty".into());
        }
        if !(self.scale.is_finite() && self.scale != 0.0 && self.offset.is_finite()) {
            return Err("`scale` must be a finite non-zero number, `offset` finite".into());
        }
        let magic = self.magic()?;
        if magic.len() > self.header_bytes {
            return Err(format!(
                "`magic_hex` is {} bytes, longer than the {}-byte header",
                magic.len(),
                self.header_bytes
            ));
        }
        for (what, f) in [
            ("count_field", &self.count_field),
            ("sample_rate_field", &self.sample_rate_field),
        ] {
            if let Some(f) = f {
                if f.offset.saturating_add(f.format.size_bytes()) > self.header_bytes {
                    return Err(format!(
                        "`{what}` at offset {} does not fit the {}-byte header",
                        f.offset, self.header_bytes
                    ));
                }
                if !(f.scale.is_finite() && f.scale > 0.0) {
                    return Err(format!("`{what}`'s scale must be positive"));
                }
            }
        }
        match (&self.sample_rate_field, self.sample_rate_hz) {
            (Some(_), None) => {}
            (None, Some(r)) if r.is_finite() && r > 0.0 => {}
            (None, Some(_)) => return Err("`sample_rate_hz` must be positive".into()),
            _ => {
                return Err("give exactly one of `sample_rate_field` and `sample_rate_hz`".into());
            }
        }
        let max = match self.access {
            Access::Read => GATT_READ_MAX_BYTES,
            Access::Notify => MAX_PAYLOAD_BYTES,
        };
        if self.max_payload_bytes <= self.header_bytes || self.max_payload_bytes > max {
            return Err(format!(
                "`max_payload_bytes` must be above the header ({} bytes) and at most {max} for `{}`",
                self.header_bytes,
                if self.access == Access::Read {
                    "read"
                } else {
                    "notify"
                }
            ));
        }
        if self.access == Access::Notify && self.count_field.is_none() {
            return Err("`notify` needs a `count_field`: else the payload's end is unknown".into());
        }
        Ok(())
    }

    fn magic(&self) -> Result<Vec<u8>, String> {
        match &self.magic_hex {
            None => Ok(Vec::new()),
            Some(h) => decode_hex(h).ok_or_else(|| format!("`magic_hex` `{h}` is not hex bytes")),
        }
    }
}

/// What a payload says.
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    pub sample_rate_hz: f64,
    pub values: Vec<f64>,
}

fn read_int(bytes: &[u8], f: &Field) -> Option<u64> {
    let b = bytes.get(f.offset..f.offset.checked_add(f.format.size_bytes())?)?;
    Some(match f.format {
        IntFormat::U8 => u64::from(b[0]),
        IntFormat::U16le => u64::from(u16::from_le_bytes([b[0], b[1]])),
        IntFormat::U32le => u64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
    })
}

/// `raw × scale`, divided instead where the scale is a decimal step (0.01):
/// 210 / 100 is exactly the nearest double to 2.1, 210 × 0.01 is not.
fn scaled(raw: f64, scale: f64) -> f64 {
    let inverse = 1.0 / scale;
    if scale.abs() < 1.0 && (inverse - inverse.round()).abs() < 1e-9 * inverse.abs() {
        raw / inverse.round()
    } else {
        raw * scale
    }
}

/// The length the whole payload will have, once its header is in:
/// `Ok(None)` while the header is still short. For joining notifications.
pub fn expected_len(kind: &SensorKind, head: &[u8]) -> Result<Option<usize>, String> {
    if head.len() < kind.header_bytes {
        return Ok(None);
    }
    let Some(f) = &kind.count_field else {
        return Ok(Some(head.len()));
    };
    let n = read_int(head, f).ok_or("the header is too short for its count")?;
    let total = usize::try_from(n)
        .ok()
        .and_then(|n| n.checked_mul(kind.sample.size_bytes()))
        .and_then(|b| b.checked_add(kind.header_bytes))
        .filter(|&t| t <= kind.max_payload_bytes)
        .ok_or_else(|| {
            format!(
                "the payload declares {n} samples, more than the kind's {}-byte maximum holds",
                kind.max_payload_bytes
            )
        })?;
    Ok(Some(total))
}

/// Decode a whole payload of `kind`.
pub fn decode(kind: &SensorKind, bytes: &[u8]) -> Result<Decoded, String> {
    if bytes.len() > kind.max_payload_bytes {
        return Err(format!(
            "payload of {} bytes is over the kind's maximum of {}",
            bytes.len(),
            kind.max_payload_bytes
        ));
    }
    if bytes.len() < kind.header_bytes {
        return Err(format!(
            "payload of {} bytes is shorter than its {}-byte header",
            bytes.len(),
            kind.header_bytes
        ));
    }
    let magic = kind.magic()?;
    if !bytes.starts_with(&magic) {
        return Err(format!(
            "payload starts with {}, not this kind's {}",
            hex(&bytes[..magic.len()]),
            hex(&magic)
        ));
    }
    let size = kind.sample.size_bytes();
    let body = bytes.len() - kind.header_bytes;
    let n = match &kind.count_field {
        Some(f) => {
            let n = read_int(bytes, f).ok_or("the header is too short for its count")?;
            let need = usize::try_from(n).ok().and_then(|n| n.checked_mul(size));
            if need != Some(body) {
                return Err(format!(
                    "payload declares {n} samples ({} bytes) but carries {body} bytes of samples",
                    need.map_or("too many".into(), |b| b.to_string())
                ));
            }
            body / size
        }
        None if body % size != 0 => {
            return Err(format!(
                "{body} bytes of samples is not a whole number of {size}-byte samples"
            ));
        }
        None => body / size,
    };
    if n == 0 {
        return Err("payload holds no samples".into());
    }
    let sample_rate_hz = match (&kind.sample_rate_field, kind.sample_rate_hz) {
        (Some(f), _) => {
            let raw = read_int(bytes, f).ok_or("the header is too short for its sample rate")?;
            scaled(raw as f64, f.scale)
        }
        (None, Some(r)) => r,
        (None, None) => return Err("the kind gives no sample rate".into()),
    };
    if !(sample_rate_hz.is_finite() && sample_rate_hz > 0.0) {
        return Err(format!(
            "payload gives a sample rate of {sample_rate_hz} Hz"
        ));
    }
    let mut values = Vec::with_capacity(n);
    for (i, s) in bytes[kind.header_bytes..].chunks_exact(size).enumerate() {
        let raw = match kind.sample {
            SampleFormat::I16le => f64::from(i16::from_le_bytes([s[0], s[1]])),
            SampleFormat::U16le => f64::from(u16::from_le_bytes([s[0], s[1]])),
            SampleFormat::I32le => f64::from(i32::from_le_bytes([s[0], s[1], s[2], s[3]])),
            SampleFormat::F32le => f64::from(f32::from_le_bytes([s[0], s[1], s[2], s[3]])),
        };
        if !raw.is_finite() {
            return Err(format!("sample {} is not a finite number", i + 1));
        }
        values.push(scaled(raw, kind.scale) + kind.offset);
    }
    Ok(Decoded {
        sample_rate_hz,
        values,
    })
}

/// The payload a sensor of `kind` sends for these values (the simulator's
/// radio, and test fixtures). Values the format cannot carry are an error.
pub fn encode(kind: &SensorKind, sample_rate_hz: f64, values: &[f64]) -> Result<Vec<u8>, String> {
    let mut out = vec![0u8; kind.header_bytes];
    let magic = kind.magic()?;
    out.get_mut(..magic.len())
        .ok_or("the magic is longer than the header")?
        .copy_from_slice(&magic);
    let mut put = |f: &Field, v: f64| -> Result<(), String> {
        let raw = (v / f.scale).round();
        let max = match f.format {
            IntFormat::U8 => f64::from(u8::MAX),
            IntFormat::U16le => f64::from(u16::MAX),
            IntFormat::U32le => f64::from(u32::MAX),
        };
        if !(0.0..=max).contains(&raw) {
            return Err(format!("{v} does not fit the header field at {}", f.offset));
        }
        let le = (raw as u64).to_le_bytes();
        let n = f.format.size_bytes();
        out.get_mut(f.offset..f.offset + n)
            .ok_or("a header field is outside the header")?
            .copy_from_slice(&le[..n]);
        Ok(())
    };
    if let Some(f) = &kind.count_field {
        put(f, values.len() as f64)?;
    }
    if let Some(f) = &kind.sample_rate_field {
        put(f, sample_rate_hz)?;
    }
    for v in values {
        let raw = (v - kind.offset) / kind.scale;
        let fits = |lo: f64, hi: f64| raw.is_finite() && (lo..=hi).contains(&raw.round());
        let bytes: Vec<u8> = match kind.sample {
            SampleFormat::I16le if fits(f64::from(i16::MIN), f64::from(i16::MAX)) => {
                (raw.round() as i16).to_le_bytes().to_vec()
            }
            SampleFormat::U16le if fits(0.0, f64::from(u16::MAX)) => {
                (raw.round() as u16).to_le_bytes().to_vec()
            }
            SampleFormat::I32le if fits(f64::from(i32::MIN), f64::from(i32::MAX)) => {
                (raw.round() as i32).to_le_bytes().to_vec()
            }
            SampleFormat::F32le if raw.is_finite() => (raw as f32).to_le_bytes().to_vec(),
            _ => {
                return Err(format!(
                    "{v} {} does not fit a {:?} sample",
                    kind.unit, kind.sample
                ));
            }
        };
        out.extend_from_slice(&bytes);
    }
    if out.len() > kind.max_payload_bytes {
        return Err(format!(
            "{} samples make {} bytes, over the kind's maximum of {}",
            values.len(),
            out.len(),
            kind.max_payload_bytes
        ));
    }
    Ok(out)
}

/// Notifications joined into one payload, bounded by the kind's maximum.
#[derive(Debug, Default)]
pub struct Assembly {
    bytes: Vec<u8>,
}

impl Assembly {
    /// Add a notification; `Ok(Some(payload))` once whole.
    pub fn push(&mut self, kind: &SensorKind, chunk: &[u8]) -> Result<Option<Vec<u8>>, String> {
        if self.bytes.len().saturating_add(chunk.len()) > kind.max_payload_bytes {
            return Err(format!(
                "notifications run past the kind's maximum of {} bytes",
                kind.max_payload_bytes
            ));
        }
        self.bytes.extend_from_slice(chunk);
        match expected_len(kind, &self.bytes)? {
            Some(n) if self.bytes.len() == n => Ok(Some(std::mem::take(&mut self.bytes))),
            Some(n) if self.bytes.len() > n => Err(format!(
                "notifications carry {} bytes, more than the {n} the header declares",
                self.bytes.len()
            )),
            _ => Ok(None),
        }
    }
}

pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Hex digits (spaces allowed between bytes) to bytes.
pub fn decode_hex(s: &str) -> Option<Vec<u8>> {
    let digits: Vec<u8> = s.bytes().filter(|b| !b.is_ascii_whitespace()).collect();
    if digits.len() % 2 != 0 {
        return None;
    }
    digits
        .chunks(2)
        .map(|p| u8::from_str_radix(std::str::from_utf8(p).ok()?, 16).ok())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The second kind of docs/ble.md: a notifying accelerometer.
    pub(crate) fn accel_kind() -> SensorKind {
        SensorKind {
            service_uuid: "0000a000-0000-1000-8000-00805f9b34fb".into(),
            characteristic_uuid: "0000a001-0000-1000-8000-00805f9b34fb".into(),
            access: Access::Notify,
            quantity: "acceleration".into(),
            unit: "g".into(),
            sample: SampleFormat::F32le,
            scale: 1.0,
            offset: 0.0,
            magic_hex: Some("a55a".into()),
            header_bytes: 6,
            count_field: Some(Field {
                offset: 2,
                format: IntFormat::U16le,
                scale: 1.0,
            }),
            sample_rate_field: Some(Field {
                offset: 4,
                format: IntFormat::U16le,
                scale: 1.0,
            }),
            sample_rate_hz: None,
            max_payload_bytes: 4096,
        }
    }

    #[test]
    fn the_kinds_check() {
        SensorKind::default_kind().check().unwrap();
        accel_kind().check().unwrap();
        let mut k = accel_kind();
        k.count_field = None;
        assert!(k.check().unwrap_err().contains("count_field"));
        let mut k = SensorKind::default_kind();
        k.max_payload_bytes = 100_000;
        assert!(k.check().is_err());
        k = SensorKind::default_kind();
        k.service_uuid = "pump".into();
        assert!(k.check().unwrap_err().contains("UUID"));
        k = SensorKind::default_kind();
        k.count_field.as_mut().unwrap().offset = 7;
        assert!(k.check().unwrap_err().contains("does not fit"));
    }

    #[test]
    fn the_default_layout_round_trips_exactly() {
        let k = SensorKind::default_kind();
        let v = [2.1, 2.3, 2.2, 2.6, 2.4, 2.5];
        let raw = encode(&k, 1.0, &v).unwrap();
        assert_eq!(hex(&raw), "01000600e8030000d200e600dc000401f000fa00");
        let d = decode(&k, &raw).unwrap();
        assert_eq!(d.values, v);
        assert_eq!(d.sample_rate_hz, 1.0);
        assert!(encode(&k, 1.0, &[400.0]).is_err(), "over i16 at 0.01");
        assert!(encode(&k, 1.0, &[0.0; 300]).is_err(), "over 512 bytes");
    }

    #[test]
    fn notifications_join_and_stop_at_the_declared_length() {
        let k = accel_kind();
        let raw = encode(&k, 3200.0, &[0.5, -1.25, 0.0]).unwrap();
        assert_eq!(raw.len(), 6 + 12);
        let mut a = Assembly::default();
        assert_eq!(a.push(&k, &raw[..4]).unwrap(), None);
        assert_eq!(a.push(&k, &raw[4..10]).unwrap(), None);
        let whole = a.push(&k, &raw[10..]).unwrap().unwrap();
        let d = decode(&k, &whole).unwrap();
        assert_eq!(
            (d.sample_rate_hz, d.values),
            (3200.0, vec![0.5, -1.25, 0.0])
        );
        // One byte too many, and a count past the maximum.
        let mut a = Assembly::default();
        let mut long = raw.clone();
        long.push(0);
        assert!(a.push(&k, &long).is_err());
        let mut a = Assembly::default();
        assert!(a.push(&k, &[0xa5, 0x5a, 0xff, 0xff, 0, 0]).is_err());
    }

    /// Truncated, oversized and random payloads: an error, never a panic.
    #[test]
    fn garbage_never_panics() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(15);
        let kinds = [SensorKind::default_kind(), accel_kind()];
        for k in &kinds {
            let good = encode(k, 100.0, &[1.0, 2.0, 3.0]).unwrap();
            for n in 0..good.len() {
                assert!(decode(k, &good[..n]).is_err(), "truncated to {n}");
            }
            assert!(decode(k, &vec![0u8; k.max_payload_bytes + 1]).is_err());
            for _ in 0..20_000 {
                let len = rng.random_range(0..600);
                let mut b: Vec<u8> = (0..len).map(|_| rng.random()).collect();
                if rng.random_bool(0.5) && b.len() >= 2 {
                    b[..2].copy_from_slice(&good[..2]);
                }
                let _ = decode(k, &b);
                let mut a = Assembly::default();
                for c in b.chunks(rng.random_range(1..40)) {
                    if a.push(k, c).is_err() {
                        break;
                    }
                }
            }
        }
        let mut k = SensorKind::default_kind();
        k.count_field.as_mut().unwrap().format = IntFormat::U32le;
        k.header_bytes = 10;
        assert!(decode(&k, &[1, 0, 0xff, 0xff, 0xff, 0xff, 0, 0, 0, 0, 1, 2]).is_err());
    }
}
