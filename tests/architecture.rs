//! The layout holds: every import in the library points down the pipeline (ARCHITECTURE.md),
//! and no two files import each other, directly or around a circle.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The library's top-level modules, lowest first: a module may use only those before it.
const LAYERS: [&str; 11] = [
    "error", "output", "hash", "model", "sim", "steady", "gpu", "plot", "identify", "explore",
    "api",
];

/// Module path (`model::aero`) -> the library source of that file, tests left out.
fn library_files() -> BTreeMap<String, String> {
    fn walk(dir: &Path, out: &mut BTreeMap<String, String>) {
        for entry in std::fs::read_dir(dir).expect("src/ readable") {
            let path = entry.expect("entry").path();
            if path.is_dir() {
                walk(&path, out);
                continue;
            }
            if path.extension().is_none_or(|e| e != "rs") {
                continue;
            }
            let rel = path.strip_prefix("src").expect("under src");
            let name = rel
                .with_extension("")
                .to_string_lossy()
                .replace(['/', '\\'], "::")
                .trim_end_matches("::mod")
                .to_owned();
            // The binary's command line sits above the library and may use all of it.
            if name == "main" || name == "lib" || name.starts_with("cli") {
                continue;
            }
            let text = std::fs::read_to_string(&path).expect("source readable");
            let text = match text.find("#[cfg(test)]") {
                Some(i) => text[..i].to_owned(),
                None => text,
            };
            out.insert(name, text);
        }
    }
    let mut out = BTreeMap::new();
    walk(Path::new("src"), &mut out);
    out
}

/// The modules (of `known`) that `text`, the source of module `me`, refers to: by
/// `crate::a::b::...` (also inside a `use crate::{...}` group) or by `super::...`, resolved
/// to the longest prefix that names a file.
fn uses(me: &str, text: &str, known: &BTreeSet<String>) -> BTreeSet<String> {
    let ident = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == ':';
    let mut paths: Vec<Vec<String>> = Vec::new();
    for (i, _) in text.match_indices("crate::") {
        let rest = &text[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let inner = &group[..group.find('}').unwrap_or(group.len())];
            for item in inner.split(',') {
                let path: String = item.trim().chars().take_while(|c| ident(*c)).collect();
                paths.push(path.split("::").map(str::to_owned).collect());
            }
        } else {
            let path: String = rest.chars().take_while(|c| ident(*c)).collect();
            paths.push(path.split("::").map(str::to_owned).collect());
        }
    }
    // `super::` from module a::b::c (file a/b/c.rs) is a::b; from a::b (a/b/mod.rs), a.
    let parent: Vec<String> = {
        let mut p: Vec<String> = me.split("::").map(str::to_owned).collect();
        p.pop();
        p
    };
    for (i, _) in text.match_indices("super::") {
        // Not the end of a longer word.
        if text[..i].ends_with(|c: char| c.is_ascii_alphanumeric() || c == '_') {
            continue;
        }
        let rest = &text[i + "super::".len()..];
        let path: String = rest.chars().take_while(|c| ident(*c)).collect();
        let mut full = parent.clone();
        full.extend(path.split("::").map(str::to_owned));
        paths.push(full);
    }
    let mut out = BTreeSet::new();
    for parts in paths {
        let parts: Vec<&String> = parts.iter().filter(|p| !p.is_empty()).collect();
        for n in (1..=parts.len()).rev() {
            let m = parts[..n]
                .iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join("::");
            if known.contains(&m) {
                out.insert(m);
                break;
            }
        }
    }
    out
}

fn layer(module: &str) -> usize {
    let top = module.split("::").next().unwrap_or(module);
    LAYERS.iter().position(|l| *l == top).unwrap_or_else(|| {
        panic!("module `{module}` is in no layer: add it to LAYERS and ARCHITECTURE.md")
    })
}

#[test]
fn every_import_points_down_the_pipeline() {
    let files = library_files();
    let known: BTreeSet<String> = files.keys().cloned().collect();
    let mut wrong = Vec::new();
    for (m, text) in &files {
        for d in uses(m, text, &known) {
            if layer(&d) > layer(m) {
                wrong.push(format!("{m} uses {d}"));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "imports pointing up the pipeline: {wrong:#?}"
    );
}

#[test]
fn no_import_circle_between_files() {
    let files = library_files();
    let known: BTreeSet<String> = files.keys().cloned().collect();
    let graph: BTreeMap<String, BTreeSet<String>> = files
        .iter()
        .map(|(m, t)| {
            let mut d = uses(m, t, &known);
            d.remove(m);
            // A folder's mod.rs naming its own files is not an import of them.
            d.retain(|x| !x.starts_with(&format!("{m}::")));
            (m.clone(), d)
        })
        .collect();
    // Depth-first search; a grey node met again closes a circle.
    fn visit(
        m: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(m.to_owned(), 1);
        path.push(m.to_owned());
        for d in &graph[m] {
            match state.get(d.as_str()) {
                Some(1) => {
                    let i = path.iter().position(|p| p == d).expect("on the path");
                    let mut circle = path[i..].to_vec();
                    circle.push(d.clone());
                    return Some(circle);
                }
                Some(_) => {}
                None => {
                    if let Some(c) = visit(d, graph, state, path) {
                        return Some(c);
                    }
                }
            }
        }
        path.pop();
        state.insert(m.to_owned(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for m in graph.keys() {
        if !state.contains_key(m.as_str())
            && let Some(circle) = visit(m, &graph, &mut state, &mut Vec::new())
        {
            panic!("import circle: {}", circle.join(" -> "));
        }
    }
}
