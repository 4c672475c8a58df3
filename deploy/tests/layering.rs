//! No verb of `sil` imports a sibling verb: each folder of `deploy/src` other than
//! `core` is one verb (run, campaign, bench, cmd, ground, overlay) and may use
//! `crate::core` and itself, never `crate::<another verb>`. What two verbs share
//! belongs in `core`. The dispatch in `cli.rs`, `main.rs` and `lib.rs` sits above the
//! verbs and is not scanned.
//!
//! The scanner is tried on planted violations first, so this test can fail.

use std::path::{Path, PathBuf};

fn src_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// The verb folders of `deploy/src` (every folder but `core`), sorted.
fn verbs() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(src_dir())
        .expect("deploy/src")
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_dir())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != "core")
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

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir)
        .expect("readable source dir")
        .flatten()
    {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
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
        "use crate::run::report;\nuse crate::core::nav;",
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
        "a verb imports a sibling verb (move what they share into deploy/src/core):\n{}",
        bad.join("\n")
    );
}
