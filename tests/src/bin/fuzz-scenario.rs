//! `fuzz-scenario [--iterations N] [--seed S] [FILE...]`: a plain fuzz harness for the
//! scenario parser and validator (`Scenario::from_toml_str`) that builds on stable.
//!
//! Seeds its corpus with the shipped `deploy/scenarios/*.toml` and any FILEs, then
//! mutates (byte flips, token insertions, line splices, truncations) on a seeded
//! generator. A panic is caught, the input written to `fuzz-crash-<n>.toml` in the
//! current directory, and the exit code is 1; otherwise it prints the counts and
//! exits 0. The cargo-fuzz target in `tests/fuzz` (nightly) drives the same function.
#![deny(missing_docs)]

use interfaces::scenario::Scenario;
use std::path::PathBuf;

const TOKENS: [&str; 24] = [
    "[formation]",
    "[control]",
    "[run]",
    "[coil]",
    "[truth]",
    "[[events]]",
    " = ",
    "\n",
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1",
    "0",
    "\"far\"",
    "\"near\"",
    "true",
    "[1.0, 2.0]",
    "rate_hz",
    "mode = \"realtime\"",
    "duration_s",
    "d0_m",
    "s_max_m",
    "\"\u{1F680}\"",
];

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn mutate(rng: &mut Rng, input: &[u8], corpus: &[Vec<u8>]) -> Vec<u8> {
    let mut v = input.to_vec();
    for _ in 0..1 + rng.below(4) {
        match rng.below(5) {
            0 if !v.is_empty() => {
                let i = rng.below(v.len());
                v[i] ^= 1 << rng.below(8);
            }
            1 => {
                let i = rng.below(v.len() + 1);
                let t = TOKENS[rng.below(TOKENS.len())].as_bytes();
                v.splice(i..i, t.iter().copied());
            }
            2 if !v.is_empty() => {
                let i = rng.below(v.len());
                let j = (i + rng.below(32)).min(v.len());
                v.drain(i..j);
            }
            3 => {
                let other = &corpus[rng.below(corpus.len())];
                let cut = rng.below(other.len() + 1);
                let i = rng.below(v.len() + 1);
                v.splice(i..i, other[..cut].iter().copied());
            }
            _ => v.truncate(rng.below(v.len() + 1)),
        }
    }
    v
}

/// The target: parse and validate; never panics.
fn target(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(s) = Scenario::from_toml_str(text, "fuzz.toml") {
            assert!(s.validate().is_ok(), "accepted but invalid: {text}");
        }
    }
}

fn main() -> std::process::ExitCode {
    let mut iterations = 100_000u64;
    let mut seed = 1u64;
    let mut files = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut num = |name: &str| -> Option<u64> {
            let v = args.next().and_then(|v| v.parse().ok());
            if v.is_none() {
                eprintln!("fuzz-scenario: {name} needs a number");
            }
            v
        };
        match a.as_str() {
            "--iterations" => match num("--iterations") {
                Some(n) => iterations = n,
                None => return std::process::ExitCode::from(2),
            },
            "--seed" => match num("--seed") {
                Some(n) => seed = n,
                None => return std::process::ExitCode::from(2),
            },
            _ => files.push(PathBuf::from(a)),
        }
    }
    let shipped = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../deploy/scenarios");
    if let Ok(dir) = std::fs::read_dir(&shipped) {
        files.extend(dir.flatten().map(|e| e.path()));
    }
    let mut corpus: Vec<Vec<u8>> = files.iter().filter_map(|f| std::fs::read(f).ok()).collect();
    corpus.push(b"[run]\nduration_s = 10\n".to_vec());
    std::panic::set_hook(Box::new(|_| {}));
    let mut rng = Rng(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1);
    let (mut accepted, mut refused, mut crashes) = (0u64, 0u64, 0u64);
    for _ in 0..iterations {
        let base = &corpus[rng.below(corpus.len())];
        let input = mutate(&mut rng, base, &corpus);
        match std::panic::catch_unwind(|| target(&input)) {
            Ok(()) => {
                let ok = std::str::from_utf8(&input)
                    .ok()
                    .is_some_and(|t| Scenario::from_toml_str(t, "f").is_ok());
                if ok {
                    accepted += 1;
                } else {
                    refused += 1;
                }
            }
            Err(_) => {
                let path = format!("fuzz-crash-{crashes}.toml");
                let _ = std::fs::write(&path, &input);
                eprintln!("fuzz-scenario: PANIC on an input, written to {path}");
                crashes += 1;
            }
        }
    }
    println!(
        "fuzz-scenario: seed {seed}, {iterations} inputs: {accepted} accepted, {refused} refused, {crashes} panics"
    );
    if crashes > 0 {
        std::process::ExitCode::from(1)
    } else {
        std::process::ExitCode::SUCCESS
    }
}
