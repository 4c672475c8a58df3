//! The core's CCSDS packets on Linux: the links that move their bytes ([`link`]:
//! `tm.ccsds`, UDP telemetry and telecommands) and the XTCE mission database rendered
//! from the core's packet table ([`xtce`]). The packets themselves are `fsw_core::ccsds`.

pub mod link;
pub mod xtce;
