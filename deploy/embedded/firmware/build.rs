//! Build script of the firmware: the linker script, the formation the firmware is built
//! for, and the golden figures of the on-target tests.
//!
//! - `memory.x` goes where cortex-m-rt's `link.x` looks for it.
//! - `FLUXPIN_BOARD_FORMATION` (optional): the 11 fields of `FormationParams` in
//!   declaration order, comma-separated (`{:?}` of each f64: round-trip exact). Unset:
//!   Table 1 of the paper. `sil run --fsw-target qemu` sets it from the scenario; the
//!   firmware announces the hash at boot and the host refuses another.
//! - The golden bits: `src/cases.rs` flown here, on the host, with the same fsw core the
//!   firmware links. The on-target tests fly the same cases on the board and compare
//!   bit for bit.
use std::fmt::Write as _;
use std::path::PathBuf;

#[path = "src/cases.rs"]
#[allow(dead_code)]
mod cases;

/// Precedes the formation hash in the ELF (deploy/src/launcher/board.rs looks for it).
const MARK_MAGIC: &[u8; 24] = b"FLUXPIN-FORMATION-HASH::";

fn formation() -> fsw_core::interfaces::FormationParams {
    let mut p = fsw_core::interfaces::FormationParams::default();
    let Ok(text) = std::env::var("FLUXPIN_BOARD_FORMATION") else {
        return p;
    };
    let v: Vec<f64> = text
        .split(',')
        .map(|s| {
            s.trim()
                .parse::<f64>()
                .unwrap_or_else(|e| panic!("FLUXPIN_BOARD_FORMATION: {s:?}: {e}"))
        })
        .collect();
    assert!(
        v.len() == 11,
        "FLUXPIN_BOARD_FORMATION needs 11 numbers (m1_kg, m2_kg, delta1_m, delta2_m, d0_m, mu_bar_am2, damping_n_s_m, altitude_m, mu_central_m3_s2, r_central_m, s_max_m), got {}",
        v.len()
    );
    [
        p.m1_kg,
        p.m2_kg,
        p.delta1_m,
        p.delta2_m,
        p.d0_m,
        p.mu_bar_am2,
        p.damping_n_s_m,
        p.altitude_m,
        p.mu_central_m3_s2,
        p.r_central_m,
        p.s_max_m,
    ] = [
        v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9], v[10],
    ];
    p
}

fn main() {
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("OUT_DIR"));
    std::fs::copy("memory.x", out.join("memory.x")).expect("copy memory.x");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=src/cases.rs");
    println!("cargo:rerun-if-env-changed=FLUXPIN_BOARD_FORMATION");

    let p = formation();
    let b = |v: f64| format!("f64::from_bits({:#018x})", v.to_bits());
    let mut s = String::new();
    writeln!(
        s,
        "/// The formation this firmware was built for (FLUXPIN_BOARD_FORMATION at build time).\n\
         pub const FORMATION: fsw_core::interfaces::FormationParams = fsw_core::interfaces::FormationParams {{\n\
         m1_kg: {}, m2_kg: {}, delta1_m: {}, delta2_m: {}, d0_m: {}, mu_bar_am2: {},\n\
         damping_n_s_m: {}, altitude_m: {}, mu_central_m3_s2: {}, r_central_m: {}, s_max_m: {} }};",
        b(p.m1_kg),
        b(p.m2_kg),
        b(p.delta1_m),
        b(p.delta2_m),
        b(p.d0_m),
        b(p.mu_bar_am2),
        b(p.damping_n_s_m),
        b(p.altitude_m),
        b(p.mu_central_m3_s2),
        b(p.r_central_m),
        b(p.s_max_m)
    )
    .unwrap();
    let mut mark = MARK_MAGIC.to_vec();
    mark.extend_from_slice(&p.hash().to_le_bytes());
    writeln!(
        s,
        "/// The formation's hash after a magic, so that the host can read it from the ELF\n\
         /// before it starts anything (`sil`, deploy/src/launcher/board.rs).\n\
         #[used]\n#[no_mangle]\npub static FLUXPIN_FORMATION_MARK: [u8; 32] = {mark:?};"
    )
    .unwrap();
    std::fs::write(out.join("formation.rs"), s).expect("write formation.rs");

    // Golden bits, host side, of the paper's formation (the tests' cases are fixed).
    let mut g = String::new();
    for case in cases::CASES {
        let mut mu = [0u64; cases::CYCLES];
        let k = cases::fly(&case, &mut mu).unwrap_or_else(|e| panic!("{}: {e}", case.name));
        let name = case.name.to_uppercase();
        writeln!(
            g,
            "/// Case `{}`: the gain K, as f64 bits.\npub const {name}_K: [u64; 6] = {k:#x?};",
            case.name
        )
        .unwrap();
        writeln!(
            g,
            "/// Case `{}`: the commanded dipole of each cycle, as f64 bits.\npub const {name}_MU: [u64; {}] = {mu:#x?};",
            case.name,
            cases::CYCLES
        )
        .unwrap();
    }
    std::fs::write(out.join("golden.rs"), g).expect("write golden.rs");
}
