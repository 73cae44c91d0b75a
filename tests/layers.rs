//! The import graph of `src/`: no module imports one that imports it back, at any level, and
//! the top-level modules follow the layer order of `lib.rs`'s documentation.
//!
//! Every non-test file is read for `crate::…` and `super::…` paths (use trees expanded; comments,
//! strings and `#[cfg(test)]` items left out; files named `*tests.rs` skipped). A path is
//! resolved to the module it names, and each directory level gets its own graph: at the crate
//! level the nodes are the top-level modules (`grasp`, `motion`, `io`, …), inside a module they
//! are its files and sub-folders (`grasp::energy`, `io::cmu`, …). A module's root file (`lib.rs`,
//! `mod.rs`, or `x.rs` beside a folder `x/`) is the module's facade, not a node of its own level:
//! a child's `super::Name` is followed through the root's `use` re-exports to the child that
//! defines it (and dropped when the root defines it itself).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// One source file: its module path (`["grasp", "energy"]`; `[]` for `lib.rs`), whether it is
/// the root file of that module path's folder, its text, and its name for messages.
struct Source {
    module: Vec<String>,
    root: bool,
    text: String,
    name: String,
}

/// Where an edge was seen: file and line.
type Evidence = (String, usize);

/// The graphs of every directory level: level path → (from → to → first evidence).
type Graphs = BTreeMap<Vec<String>, BTreeMap<String, BTreeMap<String, Evidence>>>;

// ---------------------------------------------------------------------------------------------
// Reading the sources

/// The text with comments, string and char literals blanked (newlines kept, so line numbers stay).
fn strip_comments_and_strings(text: &str) -> String {
    let c: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let blank = |ch: char| if ch == '\n' { '\n' } else { ' ' };
    let mut i = 0;
    while i < c.len() {
        if c[i] == '/' && c.get(i + 1) == Some(&'/') {
            while i < c.len() && c[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c[i] == '/' && c.get(i + 1) == Some(&'*') {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(blank(c[i]));
                    i += 1;
                }
            }
        } else if c[i] == 'r'
            && (c.get(i + 1) == Some(&'"') || c.get(i + 1) == Some(&'#'))
            && (i == 0 || !is_ident(c[i - 1]))
        {
            // A raw string r"…" / r#"…"#.
            let mut j = i + 1;
            let mut hashes = 0;
            while c.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if c.get(j) != Some(&'"') {
                out.push(c[i]);
                i += 1;
                continue;
            }
            j += 1;
            loop {
                if j >= c.len() {
                    break;
                }
                if c[j] == '"' && (0..hashes).all(|h| c.get(j + 1 + h) == Some(&'#')) {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            for &ch in &c[i..j.min(c.len())] {
                out.push(blank(ch));
            }
            i = j;
        } else if c[i] == '"' {
            out.push(' ');
            i += 1;
            while i < c.len() && c[i] != '"' {
                if c[i] == '\\' {
                    out.push(' ');
                    i += 1;
                }
                if i < c.len() {
                    out.push(blank(c[i]));
                    i += 1;
                }
            }
            out.push(' ');
            i += 1;
        } else if c[i] == '\'' {
            // A char literal ('x', '\n', '\'', '\u{..}'), else a lifetime.
            let end = if c.get(i + 1) == Some(&'\\') {
                (i + 2..c.len().min(i + 12)).find(|&k| c[k] == '\'')
            } else if c.get(i + 2) == Some(&'\'') {
                Some(i + 2)
            } else {
                None
            };
            match end {
                Some(e) => {
                    for _ in i..=e {
                        out.push(' ');
                    }
                    i = e + 1;
                }
                None => {
                    out.push('\'');
                    i += 1;
                }
            }
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

fn is_ident(ch: char) -> bool {
    ch.is_alphanumeric() || ch == '_'
}

/// The (comment- and string-free) text with every `#[cfg(test)]` item blanked.
fn strip_test_items(text: &str) -> String {
    let mut c: Vec<char> = text.chars().collect();
    let pat: Vec<char> = "#[cfg(test)]".chars().collect();
    let mut i = 0;
    while i + pat.len() <= c.len() {
        if c[i..i + pat.len()] != pat[..] {
            i += 1;
            continue;
        }
        // The item ends at its first `;` when that comes before any `{`, else at the brace
        // matching its first `{`.
        let mut j = i + pat.len();
        let mut depth = 0usize;
        while j < c.len() {
            match c[j] {
                ';' if depth == 0 => break,
                '{' => depth += 1,
                '}' => {
                    depth = depth.saturating_sub(1);
                    if depth == 0 {
                        break;
                    }
                }
                _ => {}
            }
            j += 1;
        }
        let end = (j + 1).min(c.len());
        for ch in &mut c[i..end] {
            if *ch != '\n' {
                *ch = ' ';
            }
        }
        i = j + 1;
    }
    c.into_iter().collect()
}

/// Every `crate::`/`super::` path of the (stripped) text, use trees expanded, with its line:
/// the segments as written (`["super", "energy", "HandModel"]`).
fn paths(text: &str) -> Vec<(Vec<String>, usize)> {
    let c: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut line = 1;
    let mut i = 0;
    while i < c.len() {
        if c[i] == '\n' {
            line += 1;
        }
        let starts = |w: &str| {
            let w: Vec<char> = w.chars().collect();
            c.len() >= i + w.len() + 2
                && c[i..i + w.len()] == w[..]
                && c[i + w.len()] == ':'
                && c[i + w.len() + 1] == ':'
                && (i == 0 || !(is_ident(c[i - 1]) || c[i - 1] == ':'))
        };
        if starts("crate") || starts("super") {
            let mut j = i;
            let mut found = Vec::new();
            parse_tree(&c, &mut j, Vec::new(), &mut found);
            out.extend(found.into_iter().map(|p| (p, line)));
            line += c[i..j].iter().filter(|&&ch| ch == '\n').count();
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

/// `use` declarations of the (stripped) text, expanded, with the name each brings into scope:
/// `(segments as written, name)`; globs are left out.
fn use_items(text: &str) -> Vec<(Vec<String>, String)> {
    let c: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i + 4 <= c.len() {
        let at_use = c[i..i + 3] == ['u', 's', 'e']
            && c[i + 3].is_whitespace()
            && (i == 0 || !is_ident(c[i - 1]));
        if !at_use {
            i += 1;
            continue;
        }
        let mut j = i + 4;
        let mut found = Vec::new();
        parse_tree_named(&c, &mut j, Vec::new(), &mut found);
        for (p, alias) in found {
            if p.last().is_some_and(|s| s == "*") {
                continue;
            }
            let name = alias.unwrap_or_else(|| p.last().cloned().unwrap_or_default());
            let name = if name == "self" {
                p.iter().rev().nth(1).cloned().unwrap_or_default()
            } else {
                name
            };
            let p: Vec<String> = p.into_iter().filter(|s| s != "self").collect();
            out.push((p, name));
        }
        i = j.max(i + 1);
    }
    out
}

fn skip_ws(c: &[char], i: &mut usize) {
    while *i < c.len() && c[*i].is_whitespace() {
        *i += 1;
    }
}

fn ident(c: &[char], i: &mut usize) -> Option<String> {
    let start = *i;
    while *i < c.len() && is_ident(c[*i]) {
        *i += 1;
    }
    (*i > start).then(|| c[start..*i].iter().collect())
}

fn parse_tree(c: &[char], i: &mut usize, prefix: Vec<String>, out: &mut Vec<Vec<String>>) {
    let mut named = Vec::new();
    parse_tree_named(c, i, prefix, &mut named);
    out.extend(named.into_iter().map(|(p, _)| p));
}

/// One path or use tree from `i`: `a::b::{c, d::e as f, *}`; each leaf with its alias.
fn parse_tree_named(
    c: &[char],
    i: &mut usize,
    mut prefix: Vec<String>,
    out: &mut Vec<(Vec<String>, Option<String>)>,
) {
    loop {
        skip_ws(c, i);
        match c.get(*i) {
            Some('{') => {
                *i += 1;
                loop {
                    skip_ws(c, i);
                    match c.get(*i) {
                        None => return,
                        Some('}') => {
                            *i += 1;
                            return;
                        }
                        Some(',') => *i += 1,
                        _ => {
                            let before = *i;
                            parse_tree_named(c, i, prefix.clone(), out);
                            if *i == before {
                                *i += 1;
                            }
                        }
                    }
                }
            }
            Some('*') => {
                *i += 1;
                prefix.push("*".into());
                out.push((prefix, None));
                return;
            }
            _ => {}
        }
        let Some(seg) = ident(c, i) else {
            if !prefix.is_empty() {
                out.push((prefix, None));
            }
            return;
        };
        prefix.push(seg);
        let save = *i;
        skip_ws(c, i);
        if c.get(*i) == Some(&':') && c.get(*i + 1) == Some(&':') {
            *i += 2;
            continue;
        }
        let mut alias = None;
        let mut k = *i;
        if ident(c, &mut k).as_deref() == Some("as") {
            skip_ws(c, &mut k);
            alias = ident(c, &mut k);
            *i = k;
        } else {
            *i = save;
        }
        out.push((prefix, alias));
        return;
    }
}

/// A written path resolved against the module it is written in: the module path it names
/// (`crate` dropped, each `super` one level up). `None` for a path that leaves the crate.
fn resolve(module: &[String], written: &[String]) -> Option<Vec<String>> {
    let mut base: Vec<String>;
    let mut rest = written;
    match written.first().map(String::as_str) {
        Some("crate") => {
            base = Vec::new();
            rest = &written[1..];
        }
        Some("super") => {
            base = module.to_vec();
            while rest.first().map(String::as_str) == Some("super") {
                base.pop()?;
                rest = &rest[1..];
            }
        }
        _ => return None,
    }
    base.extend(rest.iter().filter(|s| *s != "self").cloned());
    Some(base)
}

// ---------------------------------------------------------------------------------------------
// The graphs

/// Every directory level's graph of `sources` (test files already left out).
fn graphs(sources: &[Source]) -> Graphs {
    // The children of each level, and each root file's `use` names (name → resolved path).
    let mut children: BTreeMap<Vec<String>, BTreeSet<String>> = BTreeMap::new();
    let mut reexports: BTreeMap<Vec<String>, BTreeMap<String, Vec<String>>> = BTreeMap::new();
    for s in sources {
        for k in 0..s.module.len() {
            children
                .entry(s.module[..k].to_vec())
                .or_default()
                .insert(s.module[k].clone());
        }
    }
    for s in sources.iter().filter(|s| s.root) {
        let kids = children.get(&s.module).cloned().unwrap_or_default();
        let stripped = strip_test_items(&strip_comments_and_strings(&s.text));
        let names = reexports.entry(s.module.clone()).or_default();
        for (written, name) in use_items(&stripped) {
            let target = match written.first().map(String::as_str) {
                Some("crate" | "super") => resolve(&s.module, &written),
                Some(first) if kids.contains(first) => {
                    let mut p = s.module.clone();
                    p.extend(written.iter().cloned());
                    Some(p)
                }
                _ => None,
            };
            if let Some(t) = target {
                names.insert(name, t);
            }
        }
    }
    // Follow a path through the root re-exports of `level` to the child it lands in.
    let child_of = |level: &[String], target: &[String]| -> Option<String> {
        let mut target = target.to_vec();
        for _ in 0..8 {
            if target.len() <= level.len() || target[..level.len()] != *level {
                return None;
            }
            let first = &target[level.len()];
            if children.get(level).is_some_and(|k| k.contains(first)) {
                return Some(first.clone());
            }
            let next = reexports.get(level)?.get(first)?;
            let mut t = next.clone();
            t.extend(target[level.len() + 1..].iter().cloned());
            target = t;
        }
        None
    };
    let mut out: Graphs = BTreeMap::new();
    for s in sources {
        let stripped = strip_test_items(&strip_comments_and_strings(&s.text));
        for (written, line) in paths(&stripped) {
            let Some(target) = resolve(&s.module, &written) else {
                continue;
            };
            for k in 0..s.module.len() {
                let level = &s.module[..k];
                let from = &s.module[k];
                let Some(to) = child_of(level, &target) else {
                    continue;
                };
                if &to != from {
                    out.entry(level.to_vec())
                        .or_default()
                        .entry(from.clone())
                        .or_default()
                        .entry(to)
                        .or_insert_with(|| (s.name.clone(), line));
                }
            }
        }
    }
    out
}

/// A cycle of `graph` as its node list (first node repeated at the end), if there is one.
fn find_cycle(graph: &BTreeMap<String, BTreeMap<String, Evidence>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        graph: &BTreeMap<String, BTreeMap<String, Evidence>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(n.to_string(), 1);
        stack.push(n.to_string());
        for m in graph.get(n).map(|e| e.keys()).into_iter().flatten() {
            match state.get(m.as_str()).copied().unwrap_or(0) {
                1 => {
                    let at = stack.iter().position(|s| s == m).unwrap_or(0);
                    let mut cycle = stack[at..].to_vec();
                    cycle.push(m.clone());
                    return Some(cycle);
                }
                0 => {
                    if let Some(c) = visit(m, graph, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(n.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in graph.keys() {
        if state.get(n).copied().unwrap_or(0) == 0 {
            let mut stack = Vec::new();
            if let Some(c) = visit(n, graph, &mut state, &mut stack) {
                return Some(c);
            }
        }
    }
    None
}

/// Every level's cycles, as messages naming the edges and where each was seen: after each cycle
/// found its closing edge is set aside and the search repeats, so every circle shows.
fn cycles(graphs: &Graphs) -> Vec<String> {
    let mut out = Vec::new();
    for (level, graph) in graphs {
        let prefix = if level.is_empty() {
            String::from("crate")
        } else {
            format!("crate::{}", level.join("::"))
        };
        let mut rest = graph.clone();
        while let Some(cycle) = find_cycle(&rest) {
            let steps: Vec<String> = cycle
                .windows(2)
                .map(|w| {
                    let (file, line) = &graph[&w[0]][&w[1]];
                    format!("{} → {} ({file}:{line})", w[0], w[1])
                })
                .collect();
            out.push(format!("import circle in {prefix}: {}", steps.join(", ")));
            let n = cycle.len();
            if let Some(edges) = rest.get_mut(&cycle[n - 2]) {
                edges.remove(&cycle[n - 1]);
            }
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// The tree

fn src_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            walk(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The non-test library sources under `src/` (`main.rs`, a separate crate, left out).
fn tree() -> Vec<Source> {
    let src = src_dir();
    let mut files = Vec::new();
    walk(&src, &mut files);
    let mut out = Vec::new();
    for f in files {
        let rel = f.strip_prefix(&src).unwrap();
        let stem = f.file_stem().unwrap().to_string_lossy().into_owned();
        if rel == Path::new("main.rs") || stem.ends_with("tests") {
            continue;
        }
        let mut module: Vec<String> = rel
            .parent()
            .map(|p| {
                p.components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect()
            })
            .unwrap_or_default();
        let root = if rel == Path::new("lib.rs") || stem == "mod" {
            true
        } else {
            let dir_beside = f.with_extension("");
            module.push(stem);
            dir_beside.is_dir()
        };
        out.push(Source {
            module,
            root,
            text: std::fs::read_to_string(&f).unwrap(),
            name: format!("src/{}", rel.display()),
        });
    }
    out
}

/// The layers of `lib.rs`'s documentation, top first: the ``[`module`]`` links of each `//! - `
/// line of its "Layers" list.
fn lib_layers() -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(src_dir().join("lib.rs")).unwrap();
    let mut layers = Vec::new();
    let mut in_list = false;
    for line in text.lines() {
        let Some(doc) = line.strip_prefix("//!") else {
            break;
        };
        if doc.trim_start().starts_with("Layers") {
            in_list = true;
            continue;
        }
        if !in_list {
            continue;
        }
        if let Some(item) = doc.strip_prefix(" - ") {
            let head = item.split(':').next().unwrap_or("");
            let names: Vec<String> = head
                .split("[`")
                .skip(1)
                .filter_map(|s| s.split("`]").next())
                .map(str::to_string)
                .collect();
            layers.push(names);
        } else if !doc.starts_with("   ") && in_list && !layers.is_empty() {
            in_list = false;
        }
    }
    layers
}

// ---------------------------------------------------------------------------------------------
// The checks on the real tree

#[test]
fn no_module_imports_one_that_imports_it_back() {
    let found = cycles(&graphs(&tree()));
    assert!(found.is_empty(), "{}", found.join("\n"));
}

#[test]
fn top_level_modules_follow_the_layer_order_of_lib_rs() {
    let layers = lib_layers();
    let rank: BTreeMap<&str, usize> = layers
        .iter()
        .enumerate()
        .flat_map(|(i, names)| names.iter().map(move |n| (n.as_str(), i)))
        .collect();
    let sources = tree();
    let modules: BTreeSet<&str> = sources
        .iter()
        .filter_map(|s| s.module.first().map(String::as_str))
        .collect();
    let unlisted: Vec<&&str> = modules.iter().filter(|m| !rank.contains_key(**m)).collect();
    assert!(
        unlisted.is_empty(),
        "modules missing from lib.rs's layer list: {unlisted:?}"
    );
    let stale: Vec<&&str> = rank.keys().filter(|m| !modules.contains(**m)).collect();
    assert!(
        stale.is_empty(),
        "lib.rs's layer list names no module {stale:?}"
    );
    let graphs = graphs(&sources);
    let mut upward = Vec::new();
    for (from, tos) in graphs.get(&Vec::new()).into_iter().flatten() {
        for (to, (file, line)) in tos {
            if rank[to.as_str()] < rank[from.as_str()] {
                upward.push(format!("{from} → {to} ({file}:{line}) points up"));
            }
        }
    }
    assert!(upward.is_empty(), "{}", upward.join("\n"));
}

#[test]
fn the_engine_imports_nothing_but_itself() {
    let engine = ["graph", "cache", "config"];
    let graphs = graphs(&tree());
    let top = graphs.get(&Vec::new()).cloned().unwrap_or_default();
    for from in engine {
        for (to, (file, line)) in top.get(from).into_iter().flatten() {
            assert!(
                engine.contains(&to.as_str()),
                "the engine's `{from}` imports `{to}` ({file}:{line})"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The checker on synthetic trees

fn source(module: &[&str], root: bool, text: &str) -> Source {
    Source {
        module: module.iter().map(|s| s.to_string()).collect(),
        root,
        text: text.to_string(),
        name: format!("{}.rs", module.join("/")),
    }
}

#[test]
fn a_synthetic_cycle_is_found_and_named() {
    let mut g: BTreeMap<String, BTreeMap<String, Evidence>> = BTreeMap::new();
    for (a, b) in [("a", "b"), ("b", "c"), ("c", "a"), ("c", "d")] {
        g.entry(a.into())
            .or_default()
            .insert(b.into(), ("x.rs".into(), 1));
    }
    let cycle = find_cycle(&g).expect("a cycle");
    assert_eq!(cycle.first(), cycle.last());
    assert_eq!(cycle.len(), 4, "{cycle:?}");
    g.get_mut("c").unwrap().remove("a");
    assert_eq!(find_cycle(&g), None);
}

#[test]
fn module_and_file_cycles_are_found_in_synthetic_sources() {
    let sources = [
        source(&[], true, "pub mod low;\npub mod high;\n"),
        source(&["low"], true, "mod a;\nmod b;\npub use a::Thing;\n"),
        source(
            &["low", "a"],
            false,
            "use super::b::helper;\npub struct Thing;\n",
        ),
        // `super::Thing` goes through the root's re-export to `a`: a file cycle a ↔ b.
        source(
            &["low", "b"],
            false,
            "pub fn helper() { let _ = super::Thing; }\n",
        ),
        source(&["high"], false, "use crate::low::Thing;\n"),
    ];
    let found = cycles(&graphs(&sources));
    assert_eq!(found.len(), 1, "{found:?}");
    assert!(found[0].contains("crate::low"), "{}", found[0]);
    assert!(found[0].contains("a → b") || found[0].contains("b → a"));

    // `low` reaching back up into `high` (inside a use group) closes a module cycle.
    let mut sources = sources;
    sources[2] = source(&["low", "a"], false, "pub struct Thing;\n");
    sources[3] = source(
        &["low", "b"],
        false,
        "use crate::{high::Up, low::a};\npub fn helper() {}\n",
    );
    let found = cycles(&graphs(&sources));
    assert_eq!(found.len(), 1, "{found:?}");
    assert!(
        found[0].starts_with("import circle in crate:")
            && found[0].contains("high → low")
            && found[0].contains("low → high"),
        "{}",
        found[0]
    );
}

#[test]
fn comments_strings_and_test_items_are_not_imports() {
    let sources = [
        source(&[], true, "pub mod a;\npub mod b;\n"),
        source(
            &["a"],
            false,
            "//! See [`crate::b::X`].\n\
             /* crate::b::Y */\n\
             const S: &str = \"crate::b::Z\";\n\
             const R: &str = r#\"crate::b::W\"#;\n\
             fn f<'a>(x: &'a str) -> char { 'c' }\n\
             #[cfg(test)]\nmod tests { use crate::b::T; }\n\
             #[cfg(test)]\nuse crate::b::U;\n",
        ),
        source(&["b"], false, "pub fn g() { crate::a::f(\"\"); }\n"),
    ];
    let g = graphs(&sources);
    let top = &g[&Vec::new()];
    assert!(!top.contains_key("a"), "{top:?}");
    assert_eq!(top["b"].keys().collect::<Vec<_>>(), ["a"]);
    assert!(cycles(&g).is_empty());
}

#[test]
fn super_paths_resolve_from_files_and_from_mod_rs() {
    assert_eq!(
        resolve(
            &["io".into(), "bvh".into()],
            &["super".into(), "bvh_map".into()]
        ),
        Some(vec!["io".into(), "bvh_map".into()])
    );
    assert_eq!(
        resolve(&["io".into()], &["super".into(), "geom".into()]),
        Some(vec!["geom".into()])
    );
    assert_eq!(resolve(&[], &["super".into(), "x".into()]), None);
    let text = "use crate::{a::{b, c::D as E}, f::*};";
    let p: Vec<Vec<String>> = paths(text).into_iter().map(|(p, _)| p).collect();
    let want: Vec<Vec<String>> = [
        vec!["crate", "a", "b"],
        vec!["crate", "a", "c", "D"],
        vec!["crate", "f", "*"],
    ]
    .iter()
    .map(|v| v.iter().map(|s| s.to_string()).collect())
    .collect();
    assert_eq!(p, want);
}
