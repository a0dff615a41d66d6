//! Telemetry samples through a layout descriptor: which fields a firmware's
//! sample struct holds, in what types, and how raw values become physical
//! ones. Layouts are data (`fixtures/telemetry/*.toml`) because firmware
//! variants differ from lab to lab; `octoroach-v1` and `taylroach-v1` ship
//! built in.

use serde::Deserialize;
use std::ops::Range;
use thiserror::Error;

/// The shipped layouts, by name.
const BUILTIN: &[(&str, &str)] = &[
    (
        "octoroach-v1",
        include_str!("../../../fixtures/telemetry/octoroach-v1.toml"),
    ),
    (
        "taylroach-v1",
        include_str!("../../../fixtures/telemetry/taylroach-v1.toml"),
    ),
];

/// A field's type in the packed struct.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FieldType {
    /// Unsigned byte.
    U8,
    /// Signed byte.
    I8,
    /// Unsigned 16-bit.
    U16,
    /// Signed 16-bit.
    I16,
    /// Unsigned 32-bit.
    U32,
    /// Signed 32-bit.
    I32,
    /// IEEE-754 single.
    F32,
}

impl FieldType {
    /// Bytes the type takes.
    pub fn size(self) -> usize {
        match self {
            FieldType::U8 | FieldType::I8 => 1,
            FieldType::U16 | FieldType::I16 => 2,
            FieldType::U32 | FieldType::I32 | FieldType::F32 => 4,
        }
    }

    fn read(self, b: &[u8]) -> f64 {
        match self {
            FieldType::U8 => f64::from(b[0]),
            FieldType::I8 => f64::from(b[0] as i8),
            FieldType::U16 => f64::from(u16::from_le_bytes([b[0], b[1]])),
            FieldType::I16 => f64::from(i16::from_le_bytes([b[0], b[1]])),
            FieldType::U32 => f64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            FieldType::I32 => f64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            FieldType::F32 => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
        }
    }

    /// Write `raw` (rounded and saturated to the type's range).
    fn write(self, raw: f64, out: &mut Vec<u8>) {
        let r = raw.round();
        match self {
            FieldType::U8 => out.push(r.clamp(0.0, 255.0) as u8),
            FieldType::I8 => out.push(r.clamp(-128.0, 127.0) as i8 as u8),
            FieldType::U16 => out.extend((r.clamp(0.0, 65535.0) as u16).to_le_bytes()),
            FieldType::I16 => out.extend((r.clamp(-32768.0, 32767.0) as i16).to_le_bytes()),
            FieldType::U32 => out.extend((r.clamp(0.0, 4_294_967_295.0) as u32).to_le_bytes()),
            FieldType::I32 => {
                out.extend((r.clamp(-2_147_483_648.0, 2_147_483_647.0) as i32).to_le_bytes())
            }
            FieldType::F32 => out.extend((raw as f32).to_le_bytes()),
        }
    }
}

/// One field of a layout.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// Name, as in the firmware's struct.
    pub name: String,
    /// Type on the wire.
    pub kind: FieldType,
    /// Physical value per raw unit.
    pub scale: f64,
    /// Unit of the physical value ("" for counts).
    pub unit: String,
    /// What the field holds, from the descriptor.
    pub note: String,
    /// The physical values it can hold, `[lowest, highest]` in `unit`, when
    /// the descriptor states them: a value outside is a damaged sample.
    pub range: Option<[f64; 2]>,
}

/// A telemetry layout.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// The layout's name, e.g. `taylroach-v1`.
    pub name: String,
    /// Fields in struct order.
    pub fields: Vec<Field>,
    /// Index of the sample-index field.
    pub index_field: usize,
    /// Index of the timestamp field.
    pub time_field: usize,
    size: usize,
}

/// A decoded sample: physical values in the layout's field order.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// One value per field, in its unit.
    pub values: Vec<f64>,
}

/// A layout file that cannot be used.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{message}")]
pub struct LayoutError {
    /// What is wrong and what would be valid.
    pub message: String,
    /// Byte span in the file, when known.
    pub span: Option<Range<usize>>,
}

/// A sample that does not match its layout.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("telemetry sample of {got} bytes does not match layout {layout} ({expected} bytes)")]
pub struct SampleError {
    /// The layout.
    pub layout: String,
    /// Its size.
    pub expected: usize,
    /// What came.
    pub got: usize,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLayout {
    name: String,
    size_bytes: Option<toml::Spanned<usize>>,
    index_field: toml::Spanned<String>,
    time_field: toml::Spanned<String>,
    field: Vec<RawField>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawField {
    name: toml::Spanned<String>,
    #[serde(rename = "type")]
    kind: FieldType,
    #[serde(default = "one")]
    scale: toml::Spanned<f64>,
    #[serde(default)]
    unit: String,
    #[serde(default)]
    note: String,
    range: Option<toml::Spanned<[f64; 2]>>,
}

fn one() -> toml::Spanned<f64> {
    toml::Spanned::new(0..0, 1.0)
}

impl Layout {
    /// A shipped layout by name (`octoroach-v1`, `taylroach-v1`).
    pub fn builtin(name: &str) -> Option<Layout> {
        BUILTIN
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, text)| Layout::from_toml(text).expect("shipped layouts are valid"))
    }

    /// The descriptor text of a shipped layout.
    pub fn builtin_text(name: &str) -> Option<&'static str> {
        BUILTIN.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
    }

    /// Names of the shipped layouts.
    pub fn builtin_names() -> Vec<&'static str> {
        BUILTIN.iter().map(|(n, _)| *n).collect()
    }

    /// Parse a layout descriptor.
    pub fn from_toml(text: &str) -> Result<Layout, LayoutError> {
        let raw: RawLayout = toml::from_str(text).map_err(|e| LayoutError {
            message: e.message().trim().replace('\n', " "),
            span: e.span(),
        })?;
        let mut fields: Vec<Field> = Vec::with_capacity(raw.field.len());
        for f in &raw.field {
            let name = f.name.get_ref().clone();
            if fields.iter().any(|g| g.name == name) {
                return Err(LayoutError {
                    message: format!(
                        "field.name = \"{name}\" appears twice: field names must be unique"
                    ),
                    span: Some(f.name.span()),
                });
            }
            let scale = *f.scale.get_ref();
            if !(scale.is_finite() && scale != 0.0) {
                return Err(LayoutError {
                    message: format!(
                        "field {name}: scale = {scale} must be a finite non-zero number"
                    ),
                    span: Some(f.scale.span()),
                });
            }
            let range = match &f.range {
                None => None,
                Some(r) => {
                    let [lo, hi] = *r.get_ref();
                    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                        return Err(LayoutError {
                            message: format!(
                                "field {name}: range = [{lo}, {hi}] must be two finite numbers, the lower first"
                            ),
                            span: Some(r.span()),
                        });
                    }
                    Some([lo, hi])
                }
            };
            fields.push(Field {
                name,
                kind: f.kind,
                scale,
                unit: f.unit.clone(),
                note: f.note.clone(),
                range,
            });
        }
        let find = |key: &str, wanted: &toml::Spanned<String>| {
            fields
                .iter()
                .position(|f| &f.name == wanted.get_ref())
                .ok_or_else(|| LayoutError {
                    message: format!(
                        "{key} = \"{}\" names no field of the layout",
                        wanted.get_ref()
                    ),
                    span: Some(wanted.span()),
                })
        };
        let index_field = find("index_field", &raw.index_field)?;
        let time_field = find("time_field", &raw.time_field)?;
        if !matches!(fields[index_field].kind, FieldType::U16 | FieldType::U32) {
            return Err(LayoutError {
                message: "index_field must name a u16 or u32 field".into(),
                span: Some(raw.index_field.span()),
            });
        }
        let size = fields.iter().map(|f| f.kind.size()).sum();
        if let Some(declared) = &raw.size_bytes
            && *declared.get_ref() != size
        {
            return Err(LayoutError {
                message: format!(
                    "size_bytes = {} but the fields add up to {size} bytes",
                    declared.get_ref()
                ),
                span: Some(declared.span()),
            });
        }
        if size > crate::payload::MAX_DATA {
            return Err(LayoutError {
                message: format!(
                    "the fields add up to {size} bytes, more than one packet carries ({})",
                    crate::payload::MAX_DATA
                ),
                span: None,
            });
        }
        Ok(Layout {
            name: raw.name,
            fields,
            index_field,
            time_field,
            size,
        })
    }

    /// Bytes per sample.
    pub fn size(&self) -> usize {
        self.size
    }

    /// Position of the field called `name`.
    pub fn position(&self, name: &str) -> Option<usize> {
        self.fields.iter().position(|f| f.name == name)
    }

    /// Decode one sample.
    pub fn decode(&self, bytes: &[u8]) -> Result<Sample, SampleError> {
        if bytes.len() != self.size {
            return Err(SampleError {
                layout: self.name.clone(),
                expected: self.size,
                got: bytes.len(),
            });
        }
        let mut at = 0;
        let values = self
            .fields
            .iter()
            .map(|f| {
                let v = f.kind.read(&bytes[at..at + f.kind.size()]) * f.scale;
                at += f.kind.size();
                v
            })
            .collect();
        Ok(Sample { values })
    }

    /// Encode physical `values` (one per field; missing ones are zero).
    pub fn encode(&self, values: &[f64]) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.size);
        for (i, f) in self.fields.iter().enumerate() {
            let v = values.get(i).copied().unwrap_or(0.0);
            f.kind.write(v / f.scale, &mut out);
        }
        out
    }

    /// Why a decoded sample cannot be what the firmware saved, if it cannot:
    /// a float that is not finite, or a value outside its field's stated
    /// range. A sample that passes may still be damaged; read-back compares
    /// copies for that.
    pub fn implausible(&self, s: &Sample) -> Option<String> {
        self.fields.iter().zip(&s.values).find_map(|(f, &v)| {
            if !v.is_finite() {
                return Some(format!("{} is {v}", f.name));
            }
            let [lo, hi] = f.range?;
            (!(lo..=hi).contains(&v))
                .then(|| format!("{} = {v} {} is outside [{lo}, {hi}]", f.name, f.unit))
        })
    }

    /// The sample index of a decoded sample.
    pub fn index_of(&self, s: &Sample) -> u32 {
        s.values[self.index_field] as u32
    }
}

impl Sample {
    /// The value of field `name` under `layout`.
    pub fn get(&self, layout: &Layout, name: &str) -> Option<f64> {
        layout.position(name).map(|i| self.values[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_layouts_have_the_reference_sizes() {
        assert_eq!(Layout::builtin("octoroach-v1").unwrap().size(), 52);
        let t = Layout::builtin("taylroach-v1").unwrap();
        assert_eq!(t.size(), 56);
        assert_eq!(t.fields[0].name, "sampleIndex");
        assert_eq!(t.fields.last().unwrap().name, "tailCmd");
        assert!(Layout::builtin("nope").is_none());
    }

    #[test]
    fn octoroach_fields_sit_where_the_reference_puts_them() {
        let l = Layout::builtin("octoroach-v1").unwrap();
        let mut bytes = vec![0u8; 52];
        bytes[0..4].copy_from_slice(&7u32.to_le_bytes());
        bytes[4..8].copy_from_slice(&1_500_000u32.to_le_bytes());
        // gyroZ is the 7th i16 after the two u32s: offset 8 + 6 * 2.
        bytes[20..22].copy_from_slice(&1438i16.to_le_bytes());
        bytes[48..52].copy_from_slice(&12.5f32.to_le_bytes());
        let s = l.decode(&bytes).unwrap();
        assert_eq!(l.index_of(&s), 7);
        assert!((s.get(&l, "timestamp").unwrap() - 1.5).abs() < 1e-12);
        assert!((s.get(&l, "gyroZ").unwrap() - 1438.0 / 14.375).abs() < 1e-9);
        assert_eq!(s.get(&l, "yawAngle"), Some(12.5));
    }

    #[test]
    fn encode_then_decode_keeps_values_to_their_resolution() {
        let l = Layout::builtin("taylroach-v1").unwrap();
        let mut values = vec![0.0; l.fields.len()];
        values[0] = 41.0;
        values[l.position("gyroZ").unwrap()] = -400.0;
        values[l.position("tailAngle").unwrap()] = 120.0;
        values[l.position("yawAngle").unwrap()] = -89.75;
        let s = l.decode(&l.encode(&values)).unwrap();
        assert_eq!(s.values[0], 41.0);
        assert!((s.get(&l, "gyroZ").unwrap() + 400.0).abs() <= 0.5 / 14.375);
        assert!((s.get(&l, "tailAngle").unwrap() - 120.0).abs() <= 360.0 / 16384.0);
        assert_eq!(s.get(&l, "yawAngle"), Some(-89.75));
    }

    #[test]
    fn wrong_size_is_an_error() {
        let l = Layout::builtin("octoroach-v1").unwrap();
        let e = l.decode(&[0; 51]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "telemetry sample of 51 bytes does not match layout octoroach-v1 (52 bytes)"
        );
    }

    #[test]
    fn bad_descriptors_say_what_is_wrong() {
        let base = "name = \"x\"\nindex_field = \"i\"\ntime_field = \"i\"\n[[field]]\nname = \"i\"\ntype = \"u32\"\n";
        assert!(Layout::from_toml(base).is_ok());
        let e = Layout::from_toml(&base.replace("time_field = \"i\"", "time_field = \"t\""))
            .unwrap_err();
        assert!(
            e.message.contains("time_field = \"t\" names no field"),
            "{}",
            e.message
        );
        let e = Layout::from_toml(&base.replace("name = \"x\"", "name = \"x\"\nsize_bytes = 8"))
            .unwrap_err();
        assert!(
            e.message
                .contains("size_bytes = 8 but the fields add up to 4"),
            "{}",
            e.message
        );
        let e = Layout::from_toml(&base.replace("u32", "u64")).unwrap_err();
        assert!(e.message.contains("unknown variant `u64`"), "{}", e.message);
    }
}
