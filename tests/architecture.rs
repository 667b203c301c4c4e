//! The rules the import arrows follow (docs/architecture.md, "The rules of
//! the arrows"), checked on the source: every crate-level module a room's
//! code names (`use crate::…`, inline `crate::…` paths, `super::` paths that
//! reach the crate root, and the root's re-exports and macros, mapped to
//! their home) must be one the room may use. Comments are not code.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Each room (a file or a folder under `src/`) and the crate-level modules it
/// may use besides itself.
const MAY_USE: &[(&str, &[&str])] = &[
    ("types.rs", &[]),
    ("error.rs", &[]),
    ("rng.rs", &[]),
    ("metrics.rs", &[]),
    ("fit.rs", &[]),
    ("markdown.rs", &["error"]),
    ("tire", &["error"]),
    ("road.rs", &["error"]),
    ("maneuver", &["error", "road", "types"]),
    ("sensor", &["error", "rng", "tire", "types"]),
    ("vehicle", &["error", "road", "tire", "types"]),
    ("control", &["rng", "types"]),
    ("rig.rs", &["error", "rng", "sensor", "tire", "types"]),
    ("estimator", &["error", "rig", "types"]),
    ("trends.rs", &["error", "fit", "rig", "types"]),
    ("node.rs", &["error", "estimator", "sensor", "trends", "types"]),
    ("scoring.rs", &["error", "estimator", "metrics", "node", "tire", "types"]),
];

/// Rooms higher up and what they must not use: the FMU's host and the
/// replayed simulator are the car, so neither knows the built-in one.
const FORBIDDEN: &[(&str, &[&str])] = &[("fmu", &["vehicle"]), ("replay", &["vehicle"])];

/// Names the crate root re-exports or defines, by the module they come from.
const ROOT_NAMES: &[(&str, &str)] = &[
    ("Error", "error"),
    ("InputError", "error"),
    ("Result", "error"),
    ("out", "error"),
    ("outln", "error"),
    ("Estimate", "types"),
    ("Feature", "types"),
    ("Features", "types"),
    ("Quality", "types"),
    ("Quantity", "types"),
    ("TireState", "types"),
    ("Wheel", "types"),
];

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

fn rust_files(path: &Path, out: &mut Vec<PathBuf>) {
    if path.is_dir() {
        let mut entries: Vec<_> = std::fs::read_dir(path).unwrap().map(|e| e.unwrap().path()).collect();
        entries.sort();
        for e in entries {
            rust_files(&e, out);
        }
    } else if path.extension().is_some_and(|e| e == "rs") {
        out.push(path.to_path_buf());
    }
}

/// The line's code: without its `//` comment and without the contents of
/// its string literals (a `"` char literal is no string).
fn code_of(line: &str) -> String {
    let b = line.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut in_str = false;
    let mut i = 0;
    while i < b.len() {
        let next = b.get(i + 1).copied();
        match b[i] {
            b'\\' if in_str => i += 1,
            b'\'' if !in_str && next == Some(b'"') && b.get(i + 2) == Some(&b'\'') => i += 2,
            b'"' => {
                in_str = !in_str;
                out.push(b'"');
            }
            b'/' if !in_str && next == Some(b'/') => break,
            c if !in_str => out.push(c),
            _ => {}
        }
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

fn ident_at(s: &str) -> &str {
    let end = s.find(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).unwrap_or(s.len());
    &s[..end]
}

/// The crate-level names one file's code uses: after `crate::` (and each
/// item of a `crate::{…}` group), and after as many `super::` as lead from
/// the file's module to the root (`supers`) when the name is one of the
/// crate's modules (`modules`; inside an inline `mod tests` the same chain
/// ends one level lower, at a sibling).
fn crate_names(text: &str, supers: usize, modules: &BTreeSet<String>) -> BTreeSet<String> {
    let code: String = text.lines().map(code_of).collect::<Vec<_>>().join("\n");
    let mut names = BTreeSet::new();
    let root_super = "super::".repeat(supers);
    for prefix in ["crate::", root_super.as_str()] {
        if prefix.is_empty() {
            continue;
        }
        let mut rest = code.as_str();
        while let Some(i) = rest.find(prefix) {
            // `super::super::x` from one module deeper is not a root path.
            let before_ok = prefix != root_super || !rest[..i].ends_with("super::");
            rest = &rest[i + prefix.len()..];
            if !before_ok {
                continue;
            }
            if let Some(group) = rest.strip_prefix('{') {
                let mut depth = 0usize;
                let mut item_start = true;
                for (k, c) in group.char_indices() {
                    match c {
                        '{' => depth += 1,
                        '}' if depth == 0 => break,
                        '}' => depth -= 1,
                        ',' if depth == 0 => item_start = true,
                        c if item_start && !c.is_whitespace() => {
                            let id = ident_at(&group[k..]);
                            if !id.is_empty() {
                                names.insert(id.to_string());
                            }
                            item_start = false;
                        }
                        _ => {}
                    }
                }
            } else {
                let id = ident_at(rest);
                let known = prefix == "crate::" || modules.contains(id);
                if !id.is_empty() && id != "super" && known {
                    names.insert(id.to_string());
                }
            }
        }
    }
    names
}

/// The module a crate-level name belongs to.
fn module_of(name: &str) -> String {
    ROOT_NAMES.iter().find(|(n, _)| *n == name).map_or(name, |(_, m)| m).to_string()
}

/// The crate's top-level modules (`pub mod NAME;` in `src/lib.rs`).
fn crate_modules() -> BTreeSet<String> {
    let lib = std::fs::read_to_string(src().join("lib.rs")).unwrap();
    let modules: BTreeSet<String> = lib
        .lines()
        .filter_map(|l| l.trim().strip_prefix("pub mod ").and_then(|m| m.strip_suffix(';')))
        .map(str::to_string)
        .collect();
    assert!(modules.contains("types") && modules.contains("vehicle"), "src/lib.rs lists no modules");
    modules
}

/// Every (file, module) pair of a room's code.
fn uses_of(room: &str) -> Vec<(String, String)> {
    let root = src();
    let modules = crate_modules();
    let path = root.join(room);
    let mut files = Vec::new();
    rust_files(&path, &mut files);
    assert!(!files.is_empty(), "room src/{room} has no Rust file: the rules name rooms that are gone");
    let own = room.trim_end_matches(".rs");
    let mut out = Vec::new();
    for f in files {
        let rel = f.strip_prefix(&root).unwrap();
        let depth = rel.components().count() - 1;
        let supers = if f.file_name().is_some_and(|n| n == "mod.rs") { depth } else { depth + 1 };
        let text = std::fs::read_to_string(&f).unwrap();
        for name in crate_names(&text, supers, &modules) {
            let module = module_of(&name);
            if module != own {
                out.push((format!("src/{}", rel.display()), module));
            }
        }
    }
    out
}

#[test]
fn the_lower_rooms_use_only_what_is_below_them() {
    let mut broken = Vec::new();
    for (room, allowed) in MAY_USE {
        for (file, module) in uses_of(room) {
            if !allowed.contains(&module.as_str()) {
                broken.push(format!("{file} uses crate::{module} (src/{room} may use: {allowed:?})"));
            }
        }
    }
    assert!(broken.is_empty(), "arrows that run up:\n  {}", broken.join("\n  "));
}

#[test]
fn the_fmu_and_the_replay_know_no_vehicle() {
    let mut broken = Vec::new();
    for (room, forbidden) in FORBIDDEN {
        for (file, module) in uses_of(room) {
            if forbidden.contains(&module.as_str()) {
                broken.push(format!("{file} uses crate::{module}"));
            }
        }
    }
    assert!(broken.is_empty(), "arrows that must not be:\n  {}", broken.join("\n  "));
}

#[test]
fn the_scanner_sees_every_form_of_a_crate_path() {
    let text = "use crate::vehicle::CarState;\n\
                use crate::{error::Result, scoring::{self, WheelScorer}};\n\
                fn f(_: &crate::node::TireNode) { crate::outln!(\"//crate::x\"); }\n\
                use super::super::cosim; // crate::comment\n\
                use super::sibling;\n\
                /// [`crate::doc`]\n";
    let modules = crate_modules();
    let names = crate_names(text, 2, &modules);
    let want = ["cosim", "error", "node", "outln", "scoring", "vehicle"];
    assert_eq!(names.into_iter().collect::<Vec<_>>(), want, "one file two modules below the root");
    assert_eq!(module_of("outln"), "error");
    assert_eq!(module_of("TireState"), "types");
}
