//! `fsw-xtce`: prints the XTCE 1.2 mission database of the fsw's CCSDS packets
//! (`deploy/ground/fluxpin.xtce.xml` is this output; a test compares the two).
#![deny(missing_docs)]

fn main() {
    print!("{}", fsw_linux::ccsds::xtce::render());
}
