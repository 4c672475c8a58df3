//! Bytes of a packet from the table's field list, and back.
//!
//! The packets are CCSDS space packets (CCSDS 133.0-B-2): the six-byte primary header
//! (version 0, no secondary header, unsegmented), the fields in table order, big-endian,
//! and a CRC-16/CCITT-FALSE over everything before it. Both are a few lines here; a
//! packet crate would bring a derive stack into every build of the core for them. No
//! allocation, no panic: every failure is a [`PacketError`] that names what was wrong.

use super::table::{by_apid, Direction, Kind, PacketDef, CRC_LEN, HEADER_LEN};
use core::fmt;

/// One field value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value<'a> {
    /// For [`Kind::U8`] and [`Kind::Enum`].
    U8(u8),
    /// For [`Kind::U16`].
    U16(u16),
    /// For [`Kind::U32`].
    U32(u32),
    /// For [`Kind::U64`].
    U64(u64),
    /// For [`Kind::F64`].
    F64(f64),
    /// For [`Kind::Bool`].
    Bool(bool),
    /// For [`Kind::Text`] (truncated at a char boundary to fit).
    Text(&'a str),
}

impl Value<'_> {
    /// The value as an f64 (integers converted, text NaN): for comparisons in tests and tools.
    pub fn as_f64(&self) -> f64 {
        match *self {
            Value::U8(v) => f64::from(v),
            Value::U16(v) => f64::from(v),
            Value::U32(v) => f64::from(v),
            Value::U64(v) => v as f64,
            Value::F64(v) => v,
            Value::Bool(v) => f64::from(u8::from(v)),
            Value::Text(_) => f64::NAN,
        }
    }

    /// The value as a u64 (floats: their bits; text 0).
    pub fn as_u64(&self) -> u64 {
        match *self {
            Value::U8(v) => u64::from(v),
            Value::U16(v) => u64::from(v),
            Value::U32(v) => u64::from(v),
            Value::U64(v) => v,
            Value::F64(v) => v.to_bits(),
            Value::Bool(v) => u64::from(v),
            Value::Text(_) => 0,
        }
    }
}

/// Why a packet could not be built or read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PacketError {
    /// Fewer bytes than a CCSDS primary header, or than the header's length field says.
    Truncated {
        /// Bytes needed.
        need: usize,
        /// Bytes there.
        got: usize,
    },
    /// More bytes than the header's length field says (a datagram holds one packet).
    Oversized {
        /// Bytes the header announces.
        want: usize,
        /// Bytes there.
        got: usize,
    },
    /// CCSDS version not 0, or a packet of the other direction.
    NotCcsds {
        /// The first 16 bits of the header.
        word: u16,
        /// The direction expected.
        want: Direction,
    },
    /// No packet of that direction has this APID.
    UnknownApid {
        /// The APID.
        apid: u16,
        /// The direction.
        dir: Direction,
    },
    /// The length differs from the table's for that APID.
    WrongLength {
        /// Packet name.
        packet: &'static str,
        /// Its length in the table.
        want: usize,
        /// Its length on the wire.
        got: usize,
    },
    /// The CRC over the preceding bytes differs from the last two bytes.
    BadCrc {
        /// The CRC carried.
        carried: u16,
        /// The CRC computed.
        computed: u16,
    },
    /// Encoding: a value list that does not match the table (count or type).
    FieldMismatch {
        /// Packet name.
        packet: &'static str,
        /// Index of the first mismatching field (or the count given).
        index: usize,
    },
    /// Encoding: the buffer is smaller than the packet.
    BufferTooSmall {
        /// Bytes needed.
        need: usize,
    },
    /// A field value outside what its type allows (unknown enum value, bool not 0/1,
    /// text not UTF-8).
    BadValue {
        /// Packet name.
        packet: &'static str,
        /// Field name.
        field: &'static str,
        /// The raw value (text: 0).
        raw: u64,
    },
}

fn dir_name(d: Direction) -> &'static str {
    match d {
        Direction::Tm => "telemetry",
        Direction::Tc => "telecommand",
    }
}

impl fmt::Display for PacketError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            PacketError::Truncated { need, got } => {
                write!(f, "truncated: {got} bytes, the header needs {need}")
            }
            PacketError::Oversized { want, got } => {
                write!(f, "oversized: {got} bytes, the header says {want}")
            }
            PacketError::NotCcsds { word, want } => write!(
                f,
                "not a CCSDS {} packet (first word {word:#06x})",
                dir_name(want)
            ),
            PacketError::UnknownApid { apid, dir } => {
                write!(f, "no {} has APID {apid}", dir_name(dir))
            }
            PacketError::WrongLength { packet, want, got } => {
                write!(f, "{packet}: {got} bytes, its definition has {want}")
            }
            PacketError::BadCrc { carried, computed } => write!(
                f,
                "bad CRC: carried {carried:#06x}, computed {computed:#06x}"
            ),
            PacketError::FieldMismatch { packet, index } => {
                write!(f, "{packet}: value {index} does not match the packet table")
            }
            PacketError::BufferTooSmall { need } => write!(f, "buffer smaller than {need} bytes"),
            PacketError::BadValue { packet, field, raw } => {
                write!(f, "{packet}.{field}: value {raw} is not allowed")
            }
        }
    }
}

impl core::error::Error for PacketError {}

/// CRC-16/CCITT-FALSE of every byte value as the top byte of the register: one table
/// lookup a byte instead of eight shifts.
const CRC_TABLE: [u16; 256] = {
    let mut table = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = (i as u16) << 8;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x1021
            } else {
                crc << 1
            };
            bit += 1;
        }
        table[i] = crc;
        i += 1;
    }
    table
};

/// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, not reflected, no final XOR) of `bytes`.
pub fn crc16(bytes: &[u8]) -> u16 {
    bytes.iter().fold(0xFFFF, |crc, &b| {
        (crc << 8) ^ CRC_TABLE[usize::from((crc >> 8) as u8 ^ b)]
    })
}

/// The primary header: version 0, packet type (TC 1), no secondary header, `apid`
/// (11 bits), unsegmented (0b11), `seq_count` (14 bits), and the data length field
/// (the octets after the header, less one).
fn primary_header(dir: Direction, apid: u16, seq_count: u16, data_len: usize) -> [u8; HEADER_LEN] {
    let ptype: u16 = match dir {
        Direction::Tm => 0,
        Direction::Tc => 1,
    };
    let id = (ptype << 12) | (apid & 0x7FF);
    let seq = 0xC000 | (seq_count & 0x3FFF);
    // At most a table packet's length (a few hundred octets): the field holds it.
    let len = u16::try_from(data_len.saturating_sub(1)).unwrap_or(u16::MAX);
    let [a, b] = id.to_be_bytes();
    let [c, d] = seq.to_be_bytes();
    let [e, f] = len.to_be_bytes();
    [a, b, c, d, e, f]
}

fn kind_matches(k: Kind, v: &Value<'_>) -> bool {
    matches!(
        (k, v),
        (Kind::U8, Value::U8(_))
            | (Kind::Enum(_), Value::U8(_))
            | (Kind::U16, Value::U16(_))
            | (Kind::U32, Value::U32(_))
            | (Kind::U64, Value::U64(_))
            | (Kind::F64, Value::F64(_))
            | (Kind::Bool, Value::Bool(_))
            | (Kind::Text(_), Value::Text(_))
    )
}

/// Writes packet `def` with CCSDS sequence count `seq_count` (mod 2^14) and `values` (one
/// per field, in table order) into `buf`; returns its length.
pub fn encode(
    def: &PacketDef,
    seq_count: u16,
    values: &[Value<'_>],
    buf: &mut [u8],
) -> Result<usize, PacketError> {
    if values.len() != def.fields.len() {
        return Err(PacketError::FieldMismatch {
            packet: def.name,
            index: values.len(),
        });
    }
    let need = def.packet_len();
    let Some(packet) = buf.get_mut(..need) else {
        return Err(PacketError::BufferTooSmall { need });
    };
    let (header, rest) = packet.split_at_mut(HEADER_LEN);
    header.copy_from_slice(&primary_header(
        def.dir,
        def.apid,
        seq_count,
        def.fields_len() + CRC_LEN,
    ));
    let (data, _crc) = rest.split_at_mut(def.fields_len());
    let mut at = 0;
    for (i, (field, v)) in def.fields.iter().zip(values).enumerate() {
        if !kind_matches(field.kind, v) {
            return Err(PacketError::FieldMismatch {
                packet: def.name,
                index: i,
            });
        }
        let n = field.kind.size();
        let out = &mut data[at..at + n];
        match *v {
            Value::U8(x) => out[0] = x,
            Value::U16(x) => out.copy_from_slice(&x.to_be_bytes()),
            Value::U32(x) => out.copy_from_slice(&x.to_be_bytes()),
            Value::U64(x) => out.copy_from_slice(&x.to_be_bytes()),
            Value::F64(x) => out.copy_from_slice(&x.to_bits().to_be_bytes()),
            Value::Bool(x) => out[0] = u8::from(x),
            Value::Text(s) => {
                let mut len = s.len().min(n);
                while !s.is_char_boundary(len) {
                    len -= 1;
                }
                out[..len].copy_from_slice(&s.as_bytes()[..len]);
                out[len..].fill(0);
            }
        }
        at += n;
    }
    let crc = crc16(&packet[..need - CRC_LEN]);
    packet[need - CRC_LEN..].copy_from_slice(&crc.to_be_bytes());
    Ok(need)
}

/// A packet read back: its definition, header fields and values.
#[derive(Debug, Clone, Copy)]
pub struct Decoded<'a, const N: usize> {
    /// Its definition in the table.
    pub def: &'static PacketDef,
    /// CCSDS sequence count.
    pub seq_count: u16,
    /// The values, `def.fields.len()` of them.
    pub values: [Value<'a>; N],
}

impl<'a, const N: usize> Decoded<'a, N> {
    /// The value of field `name`.
    pub fn get(&self, name: &str) -> Option<Value<'a>> {
        self.def.field_index(name).map(|i| self.values[i])
    }
}

/// Reads exactly one packet of direction `dir` from `bytes` (a whole datagram, or one
/// packet cut from a stream): header, APID against the table, length, CRC, then every
/// field. `N` must be at least the packet's field count.
pub fn decode<const N: usize>(dir: Direction, bytes: &[u8]) -> Result<Decoded<'_, N>, PacketError> {
    if bytes.len() < HEADER_LEN {
        return Err(PacketError::Truncated {
            need: HEADER_LEN,
            got: bytes.len(),
        });
    }
    let word = u16::from_be_bytes([bytes[0], bytes[1]]);
    let want_type = match dir {
        Direction::Tm => 0,
        Direction::Tc => 1,
    };
    if word >> 13 != 0 || (word >> 12) & 1 != want_type {
        return Err(PacketError::NotCcsds { word, want: dir });
    }
    let announced = usize::from(u16::from_be_bytes([bytes[4], bytes[5]])) + HEADER_LEN + 1;
    if bytes.len() < announced {
        return Err(PacketError::Truncated {
            need: announced,
            got: bytes.len(),
        });
    }
    if bytes.len() > announced {
        return Err(PacketError::Oversized {
            want: announced,
            got: bytes.len(),
        });
    }
    let apid = word & 0x7FF;
    let def = by_apid(dir, apid).ok_or(PacketError::UnknownApid { apid, dir })?;
    if announced != def.packet_len() {
        return Err(PacketError::WrongLength {
            packet: def.name,
            want: def.packet_len(),
            got: announced,
        });
    }
    // `bytes` is the packet exactly (its length checked against the header and the
    // table above), so the split below leaves the header, the fields and the CRC.
    let (covered, carried) = bytes.split_at(announced - CRC_LEN);
    let carried = u16::from_be_bytes([carried[0], carried[1]]);
    let computed = crc16(covered);
    if carried != computed {
        return Err(PacketError::BadCrc { carried, computed });
    }
    if N < def.fields.len() {
        return Err(PacketError::FieldMismatch {
            packet: def.name,
            index: N,
        });
    }
    let seq_count = u16::from_be_bytes([bytes[2], bytes[3]]) & 0x3FFF;
    let data = &covered[HEADER_LEN..];
    let mut values = [Value::U8(0); N];
    let mut at = 0;
    for (i, field) in def.fields.iter().enumerate() {
        let n = field.kind.size();
        let b = &data[at..at + n];
        let be8 = |b: &[u8]| {
            let mut a = [0u8; 8];
            a.copy_from_slice(b);
            u64::from_be_bytes(a)
        };
        let bad = |raw: u64| PacketError::BadValue {
            packet: def.name,
            field: field.name,
            raw,
        };
        values[i] = match field.kind {
            Kind::U8 => Value::U8(b[0]),
            Kind::U16 => Value::U16(u16::from_be_bytes([b[0], b[1]])),
            Kind::U32 => Value::U32(u32::from_be_bytes([b[0], b[1], b[2], b[3]])),
            Kind::U64 => Value::U64(be8(b)),
            Kind::F64 => Value::F64(f64::from_bits(be8(b))),
            Kind::Bool => match b[0] {
                0 => Value::Bool(false),
                1 => Value::Bool(true),
                x => return Err(bad(u64::from(x))),
            },
            Kind::Enum(list) => {
                if !list.iter().any(|(v, _)| *v == b[0]) {
                    return Err(bad(u64::from(b[0])));
                }
                Value::U8(b[0])
            }
            Kind::Text(_) => {
                let end = b.iter().position(|c| *c == 0).unwrap_or(n);
                Value::Text(core::str::from_utf8(&b[..end]).map_err(|_| bad(0))?)
            }
        };
        at += n;
    }
    Ok(Decoded {
        def,
        seq_count,
        values,
    })
}

/// Splits a concatenation of whole packets (a `tm.ccsds` file) at the header length
/// fields: yields each packet's bytes, or the error at the first incomplete one.
pub fn split_packets(mut bytes: &[u8]) -> impl Iterator<Item = Result<&[u8], PacketError>> {
    core::iter::from_fn(move || {
        if bytes.is_empty() {
            return None;
        }
        if bytes.len() < HEADER_LEN {
            let got = bytes.len();
            bytes = &[];
            return Some(Err(PacketError::Truncated {
                need: HEADER_LEN,
                got,
            }));
        }
        let n = usize::from(u16::from_be_bytes([bytes[4], bytes[5]])) + HEADER_LEN + 1;
        if bytes.len() < n {
            let got = bytes.len();
            bytes = &[];
            return Some(Err(PacketError::Truncated { need: n, got }));
        }
        let (p, rest) = bytes.split_at(n);
        bytes = rest;
        Some(Ok(p))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ccsds::table::{EVENT, FSW_STATE, PACKETS, TC_SET_TARGET};
    use std::prelude::rust_2021::*;

    /// Bit-by-bit CRC-16/CCITT-FALSE, straight from its definition: an independent check
    /// of the table-driven one the crate uses.
    fn crc_by_definition(bytes: &[u8]) -> u16 {
        let mut crc: u16 = 0xFFFF;
        for b in bytes {
            crc ^= u16::from(*b) << 8;
            for _ in 0..8 {
                crc = if crc & 0x8000 != 0 {
                    (crc << 1) ^ 0x1021
                } else {
                    crc << 1
                };
            }
        }
        crc
    }

    #[test]
    fn crc_is_ccitt_false() {
        // The catalogue check value of CRC-16/CCITT-FALSE ("123456789").
        assert_eq!(crc16(b"123456789"), 0x29B1);
        let mut x: u32 = 12345;
        for len in [0usize, 1, 2, 7, 69, 200] {
            let data: Vec<u8> = (0..len)
                .map(|_| {
                    x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
                    (x >> 16) as u8
                })
                .collect();
            assert_eq!(crc16(&data), crc_by_definition(&data), "len {len}");
        }
    }

    fn sample_values(def: &PacketDef) -> Vec<Value<'static>> {
        def.fields
            .iter()
            .enumerate()
            .map(|(i, f)| match f.kind {
                Kind::U8 => Value::U8(i as u8),
                Kind::Enum(l) => Value::U8(l[i % l.len()].0),
                Kind::U16 => Value::U16(0xA000 + i as u16),
                Kind::U32 => Value::U32(0xDEAD_0000 + i as u32),
                Kind::U64 => Value::U64(u64::MAX - i as u64),
                Kind::F64 => {
                    Value::F64([-0.0, 5e-324, f64::MAX, 0.731_234_567_890_123, f64::NAN][i % 5])
                }
                Kind::Bool => Value::Bool(i % 2 == 1),
                Kind::Text(_) => Value::Text("target rho = 0.7 m at 0.0005 m/s: é"),
            })
            .collect()
    }

    #[test]
    fn every_packet_round_trips_bit_for_bit_with_its_header_and_crc() {
        for def in PACKETS {
            let vals = sample_values(def);
            let mut buf = [0u8; 512];
            let n = encode(def, 0x3FFF + 5, &vals, &mut buf).unwrap();
            assert_eq!(n, def.packet_len());
            let p = &buf[..n];
            // Header by hand: version 0, type, no secondary header, APID, unsegmented, count.
            let t = u16::from(def.dir == Direction::Tc);
            assert_eq!(u16::from_be_bytes([p[0], p[1]]), (t << 12) | def.apid);
            assert_eq!(u16::from_be_bytes([p[2], p[3]]), 0xC000 | 4);
            assert_eq!(usize::from(u16::from_be_bytes([p[4], p[5]])), n - 7);
            assert_eq!(
                u16::from_be_bytes([p[n - 2], p[n - 1]]),
                crc_by_definition(&p[..n - 2])
            );
            let d = decode::<{ crate::ccsds::table::MAX_TM_FIELDS }>(def.dir, p).unwrap();
            assert_eq!(d.def.name, def.name);
            assert_eq!(d.seq_count, 4);
            for (i, (a, b)) in vals.iter().zip(&d.values).enumerate() {
                assert_eq!(
                    a.as_u64(),
                    b.as_u64(),
                    "{}.{}",
                    def.name,
                    def.fields[i].name
                );
                if let (Value::Text(_), Value::Text(s)) = (a, b) {
                    assert_eq!(*s, "target rho = 0.7 m at 0.0005 m/s: é");
                }
            }
        }
    }

    #[test]
    fn floats_are_raw_big_endian_at_the_table_offsets() {
        let mut vals = sample_values(&FSW_STATE);
        let i = FSW_STATE.field_index("rho_m").unwrap();
        vals[i] = Value::F64(0.7);
        let mut buf = [0u8; 128];
        let n = encode(&FSW_STATE, 0, &vals, &mut buf).unwrap();
        let at = FSW_STATE.offset_of(i);
        assert_eq!(&buf[at..at + 8], &0.7f64.to_be_bytes());
        assert_eq!(n, 101);
    }

    #[test]
    fn bad_bytes_are_refused_with_the_reason() {
        let vals = sample_values(&TC_SET_TARGET);
        let mut buf = [0u8; 64];
        let n = encode(&TC_SET_TARGET, 9, &vals, &mut buf).unwrap();
        let good = &buf[..n];
        let d = |b: &[u8]| decode::<16>(Direction::Tc, b).map(|_| ()).unwrap_err();
        assert!(matches!(
            d(&good[..3]),
            PacketError::Truncated { need: 6, got: 3 }
        ));
        assert!(matches!(d(&good[..n - 1]), PacketError::Truncated { .. }));
        let mut long = good.to_vec();
        long.push(0);
        assert!(matches!(d(&long), PacketError::Oversized { .. }));
        let mut crc = good.to_vec();
        crc[10] ^= 1;
        assert!(matches!(d(&crc), PacketError::BadCrc { .. }));
        assert!(d(&crc).to_string().starts_with("bad CRC"));
        let mut apid = good.to_vec();
        apid[1] = 0x55;
        assert!(matches!(
            d(&apid),
            PacketError::UnknownApid { apid: 0x55, .. }
        ));
        assert!(matches!(
            decode::<16>(Direction::Tm, good).map(|_| ()).unwrap_err(),
            PacketError::NotCcsds { .. }
        ));
        let mut version = good.to_vec();
        version[0] |= 0x20;
        assert!(matches!(d(&version), PacketError::NotCcsds { .. }));
        // A known APID with another length: the length field is checked against the table.
        let mut short = good[..n - 8].to_vec();
        short[5] -= 8;
        assert!(matches!(
            d(&short),
            PacketError::WrongLength {
                packet: "set_target",
                ..
            }
        ));
        assert!(matches!(
            encode(&EVENT, 0, &vals, &mut [0u8; 512]),
            Err(PacketError::FieldMismatch { .. })
        ));
        assert!(matches!(
            encode(&TC_SET_TARGET, 0, &vals, &mut [0u8; 10]),
            Err(PacketError::BufferTooSmall { .. })
        ));
    }

    #[test]
    fn a_stream_splits_into_whole_packets() {
        let mut stream = Vec::new();
        let mut buf = [0u8; 512];
        for (k, def) in PACKETS.iter().enumerate() {
            let n = encode(def, k as u16, &sample_values(def), &mut buf).unwrap();
            stream.extend_from_slice(&buf[..n]);
        }
        let parts: Vec<_> = split_packets(&stream).collect::<Result<_, _>>().unwrap();
        assert_eq!(parts.len(), PACKETS.len());
        let cut = &stream[..stream.len() - 1];
        assert!(split_packets(cut).last().unwrap().is_err());
    }
}
