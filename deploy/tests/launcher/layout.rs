//! The house's layout, read from the sources and manifests: which crate may depend on
//! which, and no import circle between the modules of any crate.
//!
//! - **Crate rules.** The flight core depends only on `no_std` crates from an allow list
//!   and enables no `std` feature; `interfaces` (the contracts) depends on no crate of
//!   ours but none; the runtime on no fsw, plant or launcher crate; plant-sim on no fsw
//!   crate; the Linux fsw on no plant or launcher crate; the firmware on the core alone
//!   (of ours; the no_std link check may also name interfaces). Read from each `Cargo.toml`'s `[dependencies]` (and the firmware's
//!   `[build-dependencies]`), workspace keys resolved to package names.
//! - **No circles.** Within each crate, a module's code (comments and the inline test
//!   module excluded) that names a sibling module (`crate::a`, `super::a`, `self::a`,
//!   `use crate::{a, b}`) is an edge between the two siblings; a circle among siblings
//!   fails, with its members named. Parent and child may refer to each other freely
//!   (a folder's `mod.rs` declares its children and they use what it holds).
//!
//! Each rule is tried on planted violations first, so it can fail.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

// ---- Crate rules ----

/// Our packages, by the name each Cargo.toml gives.
const OURS: &[&str] = &[
    "fluxpin-interfaces",
    "fluxpin-runtime",
    "fluxpin-fsw-core",
    "fluxpin-fsw-linux",
    "fluxpin-plant-sim",
    "fluxpin-deploy",
    "fluxpin-tests",
];

/// The only crates the flight core may depend on: each builds without std (and is
/// used without its std feature).
const CORE_ALLOWED: &[&str] = &["fluxpin-interfaces", "nalgebra", "libm", "heapless"];

/// (manifest, packages of ours it must not depend on).
fn forbidden() -> Vec<(&'static str, Vec<&'static str>)> {
    let except = |keep: &[&str]| -> Vec<&'static str> {
        OURS.iter().copied().filter(|p| !keep.contains(p)).collect()
    };
    vec![
        ("interfaces/Cargo.toml", except(&[])),
        (
            "interfaces/runtime/Cargo.toml",
            except(&["fluxpin-interfaces"]),
        ),
        ("fsw/core/Cargo.toml", except(&["fluxpin-interfaces"])),
        (
            "fsw/linux/Cargo.toml",
            except(&["fluxpin-interfaces", "fluxpin-runtime", "fluxpin-fsw-core"]),
        ),
        (
            "plant-sim/Cargo.toml",
            except(&["fluxpin-interfaces", "fluxpin-runtime"]),
        ),
        ("deploy/Cargo.toml", vec!["fluxpin-tests"]),
        (
            "deploy/embedded/firmware/Cargo.toml",
            except(&["fluxpin-fsw-core"]),
        ),
        (
            "fsw/nostd-check/Cargo.toml",
            except(&["fluxpin-fsw-core", "fluxpin-interfaces"]),
        ),
    ]
}

/// One normal (or build) dependency: its package name and the features it enables.
#[derive(Debug)]
struct Dep {
    package: String,
    features: Vec<String>,
    default_features: bool,
}

fn workspace_deps(root_manifest: &toml::Table) -> BTreeMap<String, toml::Value> {
    root_manifest
        .get("workspace")
        .and_then(|w| w.get("dependencies"))
        .and_then(|d| d.as_table())
        .map(|t| t.iter().map(|(k, v)| (k.clone(), v.clone())).collect())
        .unwrap_or_default()
}

/// The `[dependencies]` and `[build-dependencies]` of `manifest`, workspace entries
/// resolved through `ws`.
fn deps_of(manifest: &toml::Table, ws: &BTreeMap<String, toml::Value>) -> Vec<Dep> {
    let mut out = Vec::new();
    for section in ["dependencies", "build-dependencies"] {
        let Some(t) = manifest.get(section).and_then(|d| d.as_table()) else {
            continue;
        };
        for (key, v) in t {
            let mut entry = v.clone();
            let uses_ws = entry
                .get("workspace")
                .and_then(|w| w.as_bool())
                .unwrap_or(false);
            let strings = |v: Option<&toml::Value>| -> Vec<String> {
                v.and_then(|f| f.as_array())
                    .map(|a| {
                        a.iter()
                            .filter_map(|x| x.as_str().map(String::from))
                            .collect()
                    })
                    .unwrap_or_default()
            };
            let mut features = strings(entry.get("features"));
            if uses_ws {
                if let Some(w) = ws.get(key) {
                    features.extend(strings(w.get("features")));
                    entry = w.clone();
                }
            }
            let package = entry
                .get("package")
                .and_then(|p| p.as_str())
                .unwrap_or(key)
                .to_string();
            let default_features = entry
                .get("default-features")
                .and_then(|d| d.as_bool())
                .unwrap_or(true);
            out.push(Dep {
                package,
                features,
                default_features,
            });
        }
    }
    out
}

/// What is wrong with `manifest` (the file `name`) under the crate rules.
fn crate_violations(
    name: &str,
    manifest: &toml::Table,
    ws: &BTreeMap<String, toml::Value>,
    forbidden: &[&str],
) -> Vec<String> {
    let mut bad = Vec::new();
    let deps = deps_of(manifest, ws);
    for d in &deps {
        if forbidden.contains(&d.package.as_str()) {
            bad.push(format!("{name} depends on {}", d.package));
        }
    }
    if name == "fsw/core/Cargo.toml" {
        for d in &deps {
            if !CORE_ALLOWED.contains(&d.package.as_str()) {
                bad.push(format!(
                    "{name}: the no_std core depends on {}, which is not on the no_std allow list {CORE_ALLOWED:?}",
                    d.package
                ));
            }
            if d.features.iter().any(|f| f == "std" || f == "alloc") {
                bad.push(format!(
                    "{name}: the core enables feature {:?} of {}",
                    d.features, d.package
                ));
            }
            if d.package == "fluxpin-interfaces" && (d.default_features || !d.features.is_empty()) {
                // interfaces' default feature set is empty today; the core still asks
                // for none explicitly, so that a default added later cannot reach it.
                bad.push(format!(
                    "{name}: interfaces must be taken with default-features = false and no features"
                ));
            }
        }
    }
    bad
}

fn read_manifest(rel: &str) -> toml::Table {
    let p = repo_root().join(rel);
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    text.parse::<toml::Table>()
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn the_crate_rules_catch_planted_dependencies() {
    let ws: BTreeMap<String, toml::Value> = [
        (
            "runtime",
            r#"{ path = "interfaces/runtime", package = "fluxpin-runtime" }"#,
        ),
        (
            "interfaces",
            r#"{ path = "interfaces", package = "fluxpin-interfaces", default-features = false }"#,
        ),
        ("serde", r#"{ version = "1", default-features = false }"#),
    ]
    .into_iter()
    .map(|(k, v)| {
        let t: toml::Table = format!("x = {v}").parse().unwrap();
        (k.to_string(), t["x"].clone())
    })
    .collect();
    let m = |text: &str| text.parse::<toml::Table>().unwrap();
    let interfaces_on_runtime = m("[dependencies]\nruntime.workspace = true\n");
    assert_eq!(
        crate_violations(
            "interfaces/Cargo.toml",
            &interfaces_on_runtime,
            &ws,
            &["fluxpin-runtime"]
        )
        .len(),
        1
    );
    let core_on_serde = m("[dependencies]\ninterfaces.workspace = true\nserde = { workspace = true, features = [\"std\"] }\n");
    let v = crate_violations("fsw/core/Cargo.toml", &core_on_serde, &ws, &[]);
    assert_eq!(v.len(), 2, "{v:?}");
    let core_with_std_interfaces =
        m("[dependencies]\ninterfaces = { workspace = true, features = [\"std\"] }\n");
    assert_eq!(
        crate_violations("fsw/core/Cargo.toml", &core_with_std_interfaces, &ws, &[]).len(),
        2
    );
    let core_fine = m("[dependencies]\ninterfaces.workspace = true\n");
    assert!(crate_violations("fsw/core/Cargo.toml", &core_fine, &ws, &[]).is_empty());
}

#[test]
fn each_crate_depends_only_on_what_it_may() {
    let ws = workspace_deps(&read_manifest("Cargo.toml"));
    let mut bad = Vec::new();
    for (rel, forbidden) in forbidden() {
        let m = read_manifest(rel);
        let deps = deps_of(&m, &ws);
        assert!(!deps.is_empty(), "{rel}: no dependencies read");
        bad.extend(crate_violations(rel, &m, &ws, &forbidden));
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

// ---- No import circles ----

/// A crate's source files by module path (`a/b.rs` and `a/b/mod.rs` are `a::b`; the
/// crate root is the empty path). Binaries under `src/bin` are crates of their own.
fn modules(src: &Path) -> BTreeMap<Vec<String>, PathBuf> {
    fn walk(dir: &Path, at: &[String], out: &mut BTreeMap<Vec<String>, PathBuf>) {
        let Ok(rd) = std::fs::read_dir(dir) else {
            return;
        };
        for e in rd.flatten() {
            let p = e.path();
            let name = e.file_name().to_string_lossy().into_owned();
            if p.is_dir() {
                if at.is_empty() && name == "bin" {
                    continue;
                }
                let mut next = at.to_vec();
                next.push(name);
                walk(&p, &next, out);
            } else if let Some(stem) = name.strip_suffix(".rs") {
                let mut path = at.to_vec();
                match stem {
                    "mod" => {}
                    "lib" | "main" if at.is_empty() => {}
                    _ => path.push(stem.to_string()),
                }
                // lib.rs wins over main.rs as the root of a package with both.
                if path.is_empty() && stem == "main" && out.contains_key(&path) {
                    continue;
                }
                out.insert(path, p);
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(src, &[], &mut out);
    out
}

/// The code of a source file: comment lines dropped, and the inline test module at its
/// end (from `#[cfg(test)]` followed by `mod tests` or `pub(crate) mod tests`) cut off.
fn code_of(text: &str) -> String {
    let cut = [
        "#[cfg(test)]\nmod tests",
        "#[cfg(test)]\npub(crate) mod tests",
    ]
    .iter()
    .filter_map(|marker| text.find(marker))
    .min()
    .unwrap_or(text.len());
    text[..cut]
        .lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n")
}

fn ident_at(s: &str) -> String {
    s.chars()
        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
        .collect()
}

/// Module paths named by `code`, the file of module `own`.
fn references(code: &str, own: &[String]) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    /// `rest` is what follows `crate::` (or `super::`, `self::`): `a::b::c`, or a group
    /// `a::{b::c, d}` (one level of braces is enough for module paths).
    fn push_path(base: Vec<String>, rest: &str, out: &mut Vec<Vec<String>>) {
        let mut p = base;
        let mut t = rest;
        loop {
            if let Some(inner) = t.strip_prefix('{') {
                let body: String = inner.chars().take_while(|c| *c != '}').collect();
                for item in body.split(',') {
                    let mut q = p.clone();
                    for seg in item.trim().split("::") {
                        let id = ident_at(seg.trim());
                        if id.is_empty() || id == "self" {
                            break;
                        }
                        q.push(id);
                    }
                    out.push(q);
                }
                return;
            }
            let id = ident_at(t);
            if id.is_empty() {
                break;
            }
            t = &t[id.len()..];
            p.push(id);
            match t.strip_prefix("::") {
                Some(next) => t = next,
                None => break,
            }
        }
        out.push(p);
    }
    // `self` is the file's own module and `super` its parent, for a mod.rs too (whose
    // module path is its folder's).
    for (kw, base) in [
        ("crate::", Vec::new()),
        ("super::", own[..own.len().saturating_sub(1)].to_vec()),
        ("self::", own.to_vec()),
    ] {
        let mut rest = code;
        while let Some(at) = rest.find(kw) {
            let before = rest[..at].chars().last();
            let tail = &rest[at + kw.len()..];
            rest = tail;
            if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == ':') {
                continue;
            }
            // super::super:: climbs once more per repeat.
            let mut base = base.clone();
            let mut t = tail;
            if kw == "super::" {
                while let Some(next) = t.strip_prefix("super::") {
                    base.pop();
                    t = next;
                }
            }
            push_path(base, t, &mut out);
        }
    }
    out
}

/// The longest module of `mods` that `path` lies in.
fn resolve(path: &[String], mods: &BTreeMap<Vec<String>, PathBuf>) -> Option<Vec<String>> {
    (0..=path.len())
        .rev()
        .map(|n| path[..n].to_vec())
        .find(|p| mods.contains_key(p))
}

/// Circles among sibling modules, as lists of module paths, for the files given as
/// (module path, text).
fn circles(files: &[(Vec<String>, String)]) -> Vec<Vec<String>> {
    let mods: BTreeMap<Vec<String>, PathBuf> = files
        .iter()
        .map(|(m, _)| (m.clone(), PathBuf::new()))
        .collect();
    // Edges between siblings: parent -> (from child -> to children).
    let mut graph: BTreeMap<Vec<String>, BTreeMap<String, BTreeSet<String>>> = BTreeMap::new();
    for (own, text) in files {
        for r in references(&code_of(text), own) {
            let Some(target) = resolve(&r, &mods) else {
                continue;
            };
            let common = own
                .iter()
                .zip(target.iter())
                .take_while(|(a, b)| a == b)
                .count();
            if common == own.len() || common == target.len() {
                continue; // the same module, an ancestor or a descendant
            }
            graph
                .entry(own[..common].to_vec())
                .or_default()
                .entry(own[common].clone())
                .or_default()
                .insert(target[common].clone());
        }
    }
    let mut found = Vec::new();
    for (parent, edges) in &graph {
        // Depth-first search for a back edge; each circle reported once by its members.
        let mut seen_sets: BTreeSet<BTreeSet<String>> = BTreeSet::new();
        for start in edges.keys() {
            let mut stack = vec![(start.clone(), vec![start.clone()])];
            while let Some((node, path)) = stack.pop() {
                for next in edges.get(&node).into_iter().flatten() {
                    if next == start {
                        let set: BTreeSet<String> = path.iter().cloned().collect();
                        if seen_sets.insert(set) {
                            let prefix = parent.join("::");
                            found.push(
                                path.iter()
                                    .map(|m| {
                                        if prefix.is_empty() {
                                            m.clone()
                                        } else {
                                            format!("{prefix}::{m}")
                                        }
                                    })
                                    .collect(),
                            );
                        }
                    } else if !path.contains(next) && path.len() < 8 {
                        let mut p = path.clone();
                        p.push(next.clone());
                        stack.push((next.clone(), p));
                    }
                }
            }
        }
    }
    found
}

fn m(path: &str) -> Vec<String> {
    path.split("::")
        .filter(|s| !s.is_empty())
        .map(String::from)
        .collect()
}

#[test]
fn the_circle_finder_catches_planted_circles() {
    let f = |p: &str, t: &str| (m(p), t.to_string());
    // params -> ranges -> params.
    let two = [
        f("", "pub mod params;\npub mod ranges;\n"),
        f("params", "use crate::ranges::Range;\n"),
        f("ranges", "use crate::params::ParamError;\n"),
    ];
    assert_eq!(circles(&two).len(), 1, "{:?}", circles(&two));
    // core::error -> core::launch -> core::programs -> core::error, through super:: and braces.
    let three = [
        f(
            "core",
            "pub mod error;\npub mod launch;\npub mod programs;\npub mod progress;\n",
        ),
        f("core::error", "Launch(super::launch::LaunchError),\n"),
        f(
            "core::launch",
            "use crate::core::{programs::find, progress};\n",
        ),
        f("core::programs", "use super::error::Error;\n"),
        f("core::progress", "pub struct Lines;\n"),
    ];
    let c = circles(&three);
    assert_eq!(c.len(), 1, "{c:?}");
    assert_eq!(c[0].len(), 3, "{c:?}");
    // A comment, a test module and parent <-> child are no circles.
    let none = [
        f("", "pub mod a;\npub mod b;\nuse crate::a::X;\n"),
        f("a", "use crate::b::Y;\npub struct X;\n"),
        f(
            "b",
            "// see crate::a\npub struct Y;\n#[cfg(test)]\nmod tests {\n    use crate::a::X;\n}\n",
        ),
    ];
    assert!(circles(&none).is_empty(), "{:?}", circles(&none));
}

#[test]
fn no_crate_has_an_import_circle() {
    let crates = [
        "interfaces/src",
        "interfaces/runtime/src",
        "fsw/core/src",
        "fsw/linux/src",
        "plant-sim/src",
        "deploy/src",
        "tests/src",
        "deploy/embedded/firmware/src",
    ];
    let mut bad = Vec::new();
    for c in crates {
        let mods = modules(&repo_root().join(c));
        assert!(!mods.is_empty(), "{c}: no modules found");
        let files: Vec<(Vec<String>, String)> = mods
            .iter()
            .map(|(path, file)| {
                (
                    path.clone(),
                    std::fs::read_to_string(file).unwrap_or_default(),
                )
            })
            .collect();
        for circle in circles(&files) {
            bad.push(format!("{c}: {}", circle.join(" -> ")));
        }
    }
    assert!(bad.is_empty(), "import circles:\n{}", bad.join("\n"));
}

/// The modules of `crate_src` that module `module` names (crate::, super::, self::
/// paths; its unit tests excluded).
fn imports_of(crate_src: &str, module: &str) -> Vec<Vec<String>> {
    let mods = modules(&repo_root().join(crate_src));
    let file = mods
        .get(&m(module))
        .unwrap_or_else(|| panic!("{crate_src}: no module {module}"));
    let code = code_of(&std::fs::read_to_string(file).unwrap());
    references(&code, &m(module))
        .into_iter()
        .filter_map(|p| resolve(&p, &mods))
        .collect()
}

#[test]
fn the_board_frame_codec_does_not_import_the_filter() {
    let used = imports_of("fsw/core/src", "frame");
    // The check sees the codec's imports: it carries the filter's configuration and record.
    assert!(used.contains(&m("nav_config")), "{used:?}");
    assert!(
        !used.contains(&m("nav")),
        "fsw_core::frame imports the navigation filter (fsw_core::nav): {used:?}"
    );
}
