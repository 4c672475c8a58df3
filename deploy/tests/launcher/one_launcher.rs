//! The shape of the house, read from the sources: no plant-sim, fsw or firmware
//! child is spawned outside the one launcher (`deploy/src/launcher/launch/program.rs`), tests
//! included; and no verb of `sil` imports a sibling verb (below).
//!
//! Scans every Rust source of the workspace (and the firmware workspace under
//! `deploy/embedded`) for the ways a process is started (`Command::new(`,
//! `.to_command(`, `fork(`, `posix_spawn`, `execv`); each one outside the
//! launcher must be on [`ALLOWED`], which names the file, the program it starts
//! and why that program is none of the three. An allowed entry that no longer
//! occurs fails too, so the list cannot rot. A spawn that looks like one of the
//! three (QEMU with the firmware included) fails wherever it is. The scanner is tried
//! on planted violations first, so this test can fail.

use std::path::{Path, PathBuf};

/// The launcher: the one file that starts children (`launch::spawn`).
const LAUNCHER: &str = "deploy/src/launcher/launch/program.rs";

/// Spawns outside the launcher: (file, the text inside `Command::new(..)`, why it is allowed).
const ALLOWED: &[(&str, &str, &str)] = &[
    (
        "interfaces/src/child_args.rs",
        "program",
        "ChildArgs::to_command writes the child command line; only the launcher calls it",
    ),
    (
        "deploy/src/launcher/programs.rs",
        "cargo",
        "cargo builds plant-sim and fsw on a first `cargo run` of sil",
    ),
    (
        "deploy/src/bench/python.rs",
        "\"python3\"",
        "the scipy baseline script",
    ),
    (
        "deploy/src/bench/floor.rs",
        "\"cyclictest\"",
        "rt-tests' cyclictest, the kernel's latency floor",
    ),
    ("deploy/tests/launcher/sil.rs", "SIL", "sil itself, the front door"),
    (
        "deploy/tests/launcher/campaign.rs",
        "SIL",
        "sil itself, the front door",
    ),
    (
        "deploy/tests/launcher/bench_smoke.rs",
        "SIL",
        "sil itself, the front door",
    ),
    (
        "deploy/tests/launcher/campaign_slurm.rs",
        "prog",
        "sil or the Slurm tools (sbatch, squeue) that run sil",
    ),
    (
        "tests/tests/system/yamcs.rs",
        "fluxpin_tests::bin(\"sil\")",
        "sil itself (`sil ground procedure`), the front door",
    ),
    (
        "tests/src/lib.rs",
        "bin(\"sil\")",
        "sil itself, the front door",
    ),
    (
        "tests/tests/system/replay.rs",
        "bin(\"sil\")",
        "sil itself, the front door (sil run, sil replay)",
    ),
    (
        "fsw/linux/src/flight_log/mod.rs",
        "\"git\"",
        "git describe, once per process: the build id in the flight log's header",
    ),
    (
        "deploy/src/ground/mod.rs",
        "\"bash\"",
        "deploy/ground/yamcs-ctl.sh, which starts and stops Yamcs (a ground server, no child of a pair)",
    ),
    (
        "tests/src/ground.rs",
        "\"bash\"",
        "deploy/ground/yamcs-ctl.sh: its venv's python (the XTCE decoder, yamcs-client)",
    ),
    (
        "tests/src/ground.rs",
        "\"java\"",
        "java -version: is Java there for Yamcs",
    ),
    (
        "tests/tests/system/ground.rs",
        "fluxpin_tests::bin(\"sil\")",
        "sil itself, the front door (sil cmd)",
    ),
    (
        "tests/tests/system/yamcs.rs",
        "\"bash\"",
        "deploy/ground/yamcs-ctl.sh up|down: the test's own Yamcs",
    ),
    (
        "tests/tests/system/ipc.rs",
        "std::env::current_exe().unwrap()",
        "the test binary itself as a second iceoryx2 process",
    ),
    (
        "deploy/src/launcher/board.rs",
        "\"/usr/bin/cargo\"",
        "Debian's cargo builds the firmware for the scenario's formation (a build run to \
         completion before the pair starts; QEMU itself is the pair's helper)",
    ),
    (
        "tests/tests/system/python_client.rs",
        "&py",
        "the iceoryx2 Python binding's venv python: is the binding importable",
    ),
    (
        "tests/tests/system/python_client.rs",
        "py",
        "the outside iceoryx2 client example (docs/iceoryx2-clients.md), not a child of a pair",
    ),
    (
        "tests/tests/system/board_pil.rs",
        "bin(\"sil\")",
        "sil itself, the front door",
    ),
    (
        "tests/tests/system/embedded_port.rs",
        "cargo",
        "cargo builds the no_std port example",
    ),
    (
        "tests/tests/system/embedded_port.rs",
        "bin",
        "the no_std port example (a host program printing a cycle trace), not a child of a pair",
    ),
];

/// Names that mark a plant-sim, fsw or firmware program in a spawn's argument.
const CHILD_MARKS: [&str; 5] = ["plant", "fsw", "firmware", "qemu", "CARGO_BIN_EXE"];

/// The ways a process is started, besides `Command::new(`.
const OTHER_SPAWNS: [&str; 4] = [".to_command(", "fork(", "posix_spawn", "execv"];

/// One spawn site: (line, the argument text or the pattern found).
fn spawn_sites(src: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (n, line) in src.lines().enumerate() {
        let code = line.split("//").next().unwrap_or("");
        let mut rest = code;
        while let Some(i) = rest.find("Command::new(") {
            let after = &rest[i + "Command::new(".len()..];
            let mut depth = 1;
            let mut end = after.len();
            for (j, c) in after.char_indices() {
                match c {
                    '(' => depth += 1,
                    ')' => {
                        depth -= 1;
                        if depth == 0 {
                            end = j;
                            break;
                        }
                    }
                    _ => {}
                }
            }
            out.push((n + 1, after[..end].trim().to_string()));
            rest = &after[end.min(after.len())..];
        }
        for pat in OTHER_SPAWNS {
            if code.contains(pat) {
                out.push((n + 1, pat.to_string()));
            }
        }
    }
    out
}

/// What is wrong with the spawns of `rel` (`src` its text); `used` collects the allowed entries seen.
fn violations(rel: &str, src: &str, used: &mut Vec<usize>) -> Vec<String> {
    // The launcher spawns; this file only names the patterns it looks for.
    if rel == LAUNCHER || rel == "deploy/tests/launcher/one_launcher.rs" {
        return Vec::new();
    }
    let mut bad = Vec::new();
    for (line, arg) in spawn_sites(src) {
        if arg == ".to_command(" && rel == "interfaces/src/child_args.rs" {
            continue; // its own unit test of the command line
        }
        let lower = arg.to_lowercase();
        if let Some(m) = CHILD_MARKS
            .iter()
            .find(|m| lower.contains(&m.to_lowercase()))
        {
            bad.push(format!(
                "{rel}:{line}: spawns `{arg}` (looks like a {m} child) outside {LAUNCHER}"
            ));
            continue;
        }
        match ALLOWED.iter().position(|(f, a, _)| *f == rel && *a == arg) {
            Some(i) => used.push(i),
            None => bad.push(format!(
                "{rel}:{line}: starts a process (`{arg}`) outside {LAUNCHER}; go through \
                 fluxpin_deploy::launcher::launch, or add it to ALLOWED with the reason it is no \
                 plant-sim, fsw or firmware child"
            )),
        }
    }
    bad
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for e in rd.flatten() {
        let p = e.path();
        let name = e.file_name().to_string_lossy().into_owned();
        if p.is_dir() {
            if !(name == "target" || name.starts_with('.')) {
                rust_files(&p, out);
            }
        } else if name.ends_with(".rs") {
            out.push(p);
        }
    }
}

#[test]
fn the_scanner_catches_planted_spawns() {
    let mut used = Vec::new();
    let planted = [
        "let c = Command::new(env!(\"CARGO_BIN_EXE_plant-sim\")).spawn();",
        "let c = std::process::Command::new(bin(\"fsw\"));",
        "let c = Command::new(&qemu_path);",
        "let c = Command::new(\"sh\"); // not allowed here",
        "let c = args.to_command(&exe);",
        "unsafe { libc::fork() };",
    ];
    for src in planted {
        let v = violations("tests/tests/x.rs", src, &mut used);
        assert_eq!(v.len(), 1, "{src}: {v:?}");
    }
    // Comments are not code; the launcher itself may spawn.
    assert!(violations("tests/tests/x.rs", "// Command::new(fsw)", &mut used).is_empty());
    assert!(violations(LAUNCHER, "Command::new(&p.exe)", &mut used).is_empty());
    // An allowed spawn is allowed where it is listed, and nowhere else.
    assert!(violations(
        "deploy/src/bench/python.rs",
        "Command::new(\"python3\")",
        &mut used
    )
    .is_empty());
    assert_eq!(
        violations(
            "deploy/src/run/mod.rs",
            "Command::new(\"python3\")",
            &mut used
        )
        .len(),
        1
    );
    // QEMU is a firmware child: the pair's helper, started by the launcher, nowhere else.
    assert_eq!(
        violations(
            "fsw/linux/src/bin/fsw-board.rs",
            "let mut cmd = Command::new(qemu);",
            &mut used
        )
        .len(),
        1
    );
    assert_eq!(
        violations(
            "fsw/linux/src/bin/fsw-board.rs",
            "Command::new(bin(\"plant-sim\"))",
            &mut used
        )
        .len(),
        1
    );
}

#[test]
fn no_child_is_spawned_outside_the_launcher() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut files = Vec::new();
    for top in ["interfaces", "fsw", "plant-sim", "tests", "deploy"] {
        rust_files(&root.join(top), &mut files);
    }
    assert!(files.len() > 50, "found only {} Rust files", files.len());
    let mut bad = Vec::new();
    let mut used = Vec::new();
    let mut launcher_seen = false;
    for f in &files {
        let rel = f
            .strip_prefix(&root)
            .unwrap_or(f)
            .to_string_lossy()
            .replace('\\', "/");
        let src = std::fs::read_to_string(f).unwrap_or_default();
        launcher_seen |= rel == LAUNCHER && src.contains("Command::new(");
        bad.extend(violations(&rel, &src, &mut used));
    }
    assert!(
        launcher_seen,
        "{LAUNCHER} does not start processes any more?"
    );
    for (i, (f, a, why)) in ALLOWED.iter().enumerate() {
        if !used.contains(&i) {
            bad.push(format!(
                "ALLOWED lists {f}: Command::new({a}) ({why}), which no longer occurs: remove it"
            ));
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

// ---- No verb of `sil` imports a sibling verb ----
//
// Each folder of `deploy/src` other than `launcher` and `report` is one verb (run,
// campaign, bench, cmd, ground, overlay) and may use those two and itself, never
// `crate::<another verb>`: what two verbs share belongs in `launcher` (or `report`). The dispatch in
// `cli.rs`, `main.rs` and `lib.rs` sits above the verbs and is not scanned. The
// scanner is tried on planted violations first, so this check can fail too.

fn src_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// The verb folders of `deploy/src` (every folder but `launcher` and `report`), sorted.
fn verbs() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(src_dir())
        .expect("deploy/src")
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_dir())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != "launcher" && n != "report")
        .collect();
    v.sort();
    v
}

/// `crate::<verb>` paths in `src` (comments included: a doc link to a sibling is a
/// dependency of the reader too) naming a verb other than `own`, with their lines.
fn sibling_uses(own: &str, src: &str, verbs: &[String]) -> Vec<String> {
    let mut found = Vec::new();
    for (i, line) in src.lines().enumerate() {
        let mut rest = line;
        while let Some(at) = rest.find("crate::") {
            let tail = &rest[at + "crate::".len()..];
            let name: String = tail
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            if name != own && verbs.contains(&name) {
                found.push(format!("line {}: crate::{name} ({})", i + 1, line.trim()));
            }
            rest = tail;
        }
    }
    found
}

#[test]
fn the_scanner_catches_planted_sibling_imports() {
    let verbs: Vec<String> = ["bench", "campaign", "run"].map(String::from).to_vec();
    assert_eq!(
        sibling_uses("campaign", "use crate::run::nav;\n", &verbs).len(),
        1
    );
    assert_eq!(
        sibling_uses("bench", "let x = crate::campaign::f();", &verbs).len(),
        1
    );
    assert!(sibling_uses(
        "run",
        "use crate::run::report;\nuse crate::report::nav;",
        &verbs
    )
    .is_empty());
    // A prefix of a verb's name is another module.
    assert!(sibling_uses("run", "use crate::running::x;", &verbs).is_empty());
}

#[test]
fn no_verb_imports_a_sibling_verb() {
    let verbs = verbs();
    for want in ["bench", "campaign", "run"] {
        assert!(
            verbs.iter().any(|v| v == want),
            "deploy/src/{want}/ is a verb folder: {verbs:?}"
        );
    }
    let mut bad = Vec::new();
    let mut scanned = 0;
    for verb in &verbs {
        let mut files = Vec::new();
        rust_files(&src_dir().join(verb), &mut files);
        for f in files {
            let src = std::fs::read_to_string(&f).expect("readable source");
            scanned += 1;
            for hit in sibling_uses(verb, &src, &verbs) {
                bad.push(format!("{}: {hit}", f.display()));
            }
        }
    }
    assert!(scanned >= 10, "only {scanned} files under the verb folders");
    assert!(
        bad.is_empty(),
        "a verb imports a sibling verb (move what they share into deploy/src/launcher or deploy/src/report):\n{}",
        bad.join("\n")
    );
}
