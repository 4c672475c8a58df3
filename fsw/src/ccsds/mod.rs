//! CCSDS space packets: the fsw's telemetry and telecommands as a ground system sees them.
//!
//! This module owns the packet table ([`table`]), the bytes of each packet and their
//! CRC ([`codec`]), when telemetry is due and what it carries ([`tm`]), the checks a
//! telecommand passes ([`tc`]), and, with `std`, the XTCE mission database rendered from
//! the table ([`xtce`]) and the links that move the bytes ([`link`]: `tm.ccsds`, UDP
//! telemetry and telecommands). Everything but `xtce` and `link` is `no_std` and
//! allocation-free, so a board builds the same packets.
//!
//! ```
//! use fsw::ccsds::codec::{decode, encode, Value};
//! use fsw::ccsds::table::{Direction, TC_SET_TARGET};
//! let mut buf = [0u8; 64];
//! let n = encode(&TC_SET_TARGET, 7, &[Value::F64(0.72), Value::F64(0.0)], &mut buf)?;
//! let p = decode::<2>(Direction::Tc, &buf[..n])?;
//! assert_eq!((p.def.apid, p.seq_count, p.get("rho_m")), (201, 7, Some(Value::F64(0.72))));
//! # Ok::<(), fsw::ccsds::codec::PacketError>(())
//! ```

pub mod codec;
#[cfg(feature = "std")]
pub mod link;
pub mod table;
pub mod tc;
pub mod tm;
#[cfg(feature = "std")]
pub mod xtce;
