//! Bit-reproducible telemetry: the SHA-256 of telemetry.csv of the canonical scenarios,
//! the manoeuvre and a seeded noisy run, pinned.
//!
//! Every refactor of the plant, the fsw or the launcher must leave these bytes as they
//! are: "behaviour unchanged" means this file passes. The hashes were pinned after the
//! switch of every machine-dependent float function in plant-sim and the fsw to
//! pure-Rust libm (the platform's libm may differ in the last bit between the machines
//! of a sharded campaign). That switch moved the telemetry by at most a few ulp; the
//! largest relative difference per scenario is in the commit message that pinned them.
//!
//! A hash mismatch prints the first differing line of telemetry.csv. A change that
//! means to alter the flight (a new default, a model fix) pins the new hash here and
//! says why in its commit; `sha256sum out/<scenario>/telemetry.csv` after `sil run` is
//! the same number.
//!
//! Also here: the source rule that keeps it so (no platform-libm method calls in
//! plant-sim/src, fsw/core/src or fsw/linux/src outside an inline test module).

use fluxpin_tests::{out_dir, repo_root, sil_run};
use sha2::{Digest, Sha256};
use std::path::Path;

/// (scenario file under the repo, SHA-256 of its telemetry.csv).
const PINNED: &[(&str, &str)] = &[
    (
        "deploy/scenarios/far-controlled.toml",
        "45f1b651b8f3ff1f9b548213914f74f400fc7d8564ee118ea8c3900620691463",
    ),
    (
        "deploy/scenarios/far-uncontrolled.toml",
        "361e0971f63e95f0936d052e47e22d32268ca8f8aea262f8e58090ccb814072b",
    ),
    (
        "deploy/scenarios/near-controlled.toml",
        "2cd6fad16d95ec1cddb1e3957f4ce3beed58465d045ac7592bc59d0daee821f8",
    ),
    (
        "deploy/scenarios/near-uncontrolled.toml",
        "e1ce60d2d4aa10a17f0553abb1b734233eb3d121603db9972f89c67ae432d0f9",
    ),
    (
        "deploy/scenarios/manoeuvre-near-far-near.toml",
        "03e40b5de064818e62611c912e91ea44ca4f677f5ba205b06d817046dcfc8e04",
    ),
    (
        "deploy/scenarios/far-noisy.toml",
        "37d16250a86ae905ac809355f818d419f1687b249cac57259d41f4e828a4c100",
    ),
];

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn check(rel: &str, want: &str) -> Result<(), String> {
    let scenario = repo_root().join(rel);
    let name = Path::new(rel)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("scenario");
    let out = out_dir(&format!("hash-{name}"));
    sil_run(&scenario, &out);
    let bytes = std::fs::read(out.join("telemetry.csv")).map_err(|e| format!("{rel}: {e}"))?;
    let got = sha256_hex(&bytes);
    let _ = std::fs::remove_dir_all(&out);
    if got == want {
        return Ok(());
    }
    let rows = bytes.iter().filter(|&&b| b == b'\n').count();
    Err(format!(
        "{rel}: telemetry.csv SHA-256 {got}, pinned {want} ({rows} lines). \
         Behaviour changed: find the first differing row against a run of the pinned commit."
    ))
}

#[test]
fn telemetry_of_pinned_scenarios_is_byte_identical() {
    // One scenario at a time: they share the machine with the rest of the suite and
    // each is a lockstep pair already.
    let failures: Vec<String> = PINNED
        .iter()
        .filter_map(|(rel, want)| check(rel, want).err())
        .collect();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_noisy_scenario_is_noisy() {
    // The seeded run must exercise every noise source, or its hash pins nothing.
    let text = std::fs::read_to_string(repo_root().join("deploy/scenarios/far-noisy.toml"))
        .expect("far-noisy.toml");
    let sc: interfaces::scenario::Scenario = toml::from_str(&text).expect("parses");
    assert!(sc.sensor.angle_noise_rad > 0.0 && sc.sensor.rho_noise_m > 0.0);
    assert!(sc.sensor.velocity_noise_m_s > 0.0 && sc.sensor.dipole_noise_am2 > 0.0);
    assert!(sc.coil.current_noise_a > 0.0 && sc.coil.current_quantum_a > 0.0);
    assert!(sc.truth.d0_m.is_some(), "a truth dispersion");
}

/// Method calls whose result may differ in the last bit between platforms' libm.
const PLATFORM_MATH: &[&str] = &[
    ".ln(",
    ".exp(",
    ".powf(",
    ".sin(",
    ".cos(",
    ".sin_cos(",
    ".tan(",
    ".atan2(",
    ".asin(",
    ".acos(",
    ".cbrt(",
    ".hypot(",
    ".exp_m1(",
    ".ln_1p(",
];

/// Lines of `text` with a platform-libm call, outside a trailing `#[cfg(test)] mod tests`.
fn platform_math_lines(text: &str) -> Vec<(usize, String)> {
    let mut hits = Vec::new();
    let mut lines = text.lines().enumerate().peekable();
    while let Some((i, line)) = lines.next() {
        let t = line.trim_start();
        if t.starts_with("#[cfg(test)]") {
            if let Some((_, next)) = lines.peek() {
                if next.trim_start().starts_with("mod tests") {
                    break; // the inline test module placed after the code
                }
            }
        }
        if PLATFORM_MATH.iter().any(|p| line.contains(p)) {
            hits.push((i + 1, line.trim().to_string()));
        }
    }
    hits
}

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn plant_and_fsw_call_no_platform_libm() {
    let mut files = Vec::new();
    for d in ["plant-sim/src", "fsw/core/src", "fsw/linux/src"] {
        rust_files(&repo_root().join(d), &mut files);
    }
    assert!(files.len() > 20, "found only {} sources", files.len());
    let mut bad = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).expect("source readable");
        for (n, l) in platform_math_lines(&text) {
            bad.push(format!("{}:{n}: {l}", f.display()));
        }
    }
    assert!(
        bad.is_empty(),
        "platform libm calls (write libm::cos(x) etc.):\n{}",
        bad.join("\n")
    );
}

#[test]
fn the_source_rule_catches_a_call_and_spares_the_test_module() {
    let code =
        "fn f(x: f64) -> f64 { x.cos() }\n#[cfg(test)]\nmod tests {\n  fn g() { 1f64.exp(); }\n}\n";
    let hits = platform_math_lines(code);
    assert_eq!(hits.len(), 1, "{hits:?}");
    assert_eq!(hits[0].0, 1);
    assert!(platform_math_lines("let y = libm::cos(x);").is_empty());
}
