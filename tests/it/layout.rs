//! Layout check: no import cycles between sibling modules, in any workspace crate.
//!
//! For every module P of a crate, the children of P form a graph: an edge A → B when code in A
//! (or in any module under A) names B (or anything under B) through a `crate::…`, `super::…` or
//! `self::…` path, in a `use` or in code. A cycle in that graph means the siblings cannot be read
//! (or moved) one at a time; the fix is to move the shared names to the module both need.
//! Not edges: a parent naming its children (`mod x; use x::…`), and a child naming an item that
//! the parent itself defines (`super::Error`). A name the parent only re-exports (`pub use
//! a::Foo`, `pub use a::*`) is followed to where it lives, so a re-export cannot hide a cycle.
//!
//! How: a small tokenizer (comments, strings, chars and lifetimes are skipped, so doc links and
//! messages never count), one pass per file that records module-level items, `use` trees and
//! `crate`/`super`/`self` paths, then path resolution over the whole crate. Module paths come from
//! file paths (`src/a/b.rs` and `src/a/b/mod.rs` are `a::b`; `lib.rs` and `main.rs` are the root)
//! plus inline `mod x { … }`; `#[path]` and `macro_rules!` hygiene are not modelled. Everything is
//! kept in ordered maps, so the output is deterministic. This file owns only the check; the
//! workspace layout itself is in `Cargo.toml` and `DESIGN.md`.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Sibling graphs whose cycles are reported but not enforced, as `crate::parent` (`crate` alone is
/// the crate root). An entry without cycles fails the test, so that it is removed.
const ALLOWED_CYCLES: &[&str] = &[];

/// A module path from the crate root (`["config", "mission"]`); empty is the root.
type ModPath = Vec<String>;

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Ident(String),
    /// `::`
    PathSep,
    Punct(char),
    /// A literal or a lifetime: ends any path.
    Lit,
}

/// Splits Rust source into tokens with their 1-based line; comments and whitespace vanish.
fn tokenize(src: &str) -> Vec<(Tok, usize)> {
    let c: Vec<char> = src.chars().collect();
    let at = |i: usize| c.get(i).copied().unwrap_or('\0');
    let ident_char = |ch: char| ch.is_alphanumeric() || ch == '_';
    let (mut out, mut i, mut line) = (Vec::new(), 0, 1);
    // Skips to just after the closing quote of a (byte) string or char opened at `i`.
    let skip_quoted = |mut i: usize, quote: char, line: &mut usize| {
        i += 1;
        while i < c.len() && c[i] != quote {
            if c[i] == '\\' {
                i += 1;
            }
            if at(i) == '\n' {
                *line += 1;
            }
            i += 1;
        }
        i + 1
    };
    while i < c.len() {
        let ch = c[i];
        let start_line = line;
        if ch == '\n' {
            line += 1;
            i += 1;
        } else if ch.is_whitespace() {
            i += 1;
        } else if ch == '/' && at(i + 1) == '/' {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if ch == '/' && at(i + 1) == '*' {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && at(i + 1) == '*' {
                    (depth, i) = (depth + 1, i + 2);
                } else if c[i] == '*' && at(i + 1) == '/' {
                    (depth, i) = (depth - 1, i + 2);
                    if depth == 0 {
                        break;
                    }
                } else {
                    line += usize::from(c[i] == '\n');
                    i += 1;
                }
            }
        } else if ch == '"' {
            i = skip_quoted(i, '"', &mut line);
            out.push((Tok::Lit, start_line));
        } else if ch == '\'' {
            // A char literal ('x', '\n', '\u{1F600}') or a lifetime / label ('a, 'static).
            if at(i + 1) == '\\' || at(i + 2) == '\'' {
                i = skip_quoted(i, '\'', &mut line);
            } else {
                i += 1;
                while ident_char(at(i)) {
                    i += 1;
                }
            }
            out.push((Tok::Lit, start_line));
        } else if ident_char(ch) {
            let mut j = i;
            while ident_char(at(j)) {
                j += 1;
            }
            let word: String = c[i..j].iter().collect();
            let prefix = matches!(word.as_str(), "r" | "b" | "br" | "c" | "cr");
            if prefix && (at(j) == '#' || at(j) == '"') && word.contains('r') {
                // Raw string r#"…"# (or a raw identifier r#name).
                let hashes = c[j..].iter().take_while(|&&h| h == '#').count();
                if at(j + hashes) != '"' {
                    i = j + hashes;
                    continue; // r#ident: the identifier is read on the next round.
                }
                let close: String = std::iter::once('"')
                    .chain("#".repeat(hashes).chars())
                    .collect();
                let body_start = j + hashes + 1;
                let rest: String = c[body_start..].iter().collect();
                let len = rest.find(&close).map_or(rest.len(), |p| p + close.len());
                line += rest[..len].matches('\n').count();
                i = body_start + rest[..len].chars().count();
                out.push((Tok::Lit, start_line));
            } else if prefix && (at(j) == '"' || at(j) == '\'') {
                i = skip_quoted(j, at(j), &mut line);
                out.push((Tok::Lit, start_line));
            } else if ch.is_ascii_digit() {
                i = j;
                out.push((Tok::Lit, start_line));
            } else {
                i = j;
                out.push((Tok::Ident(word), start_line));
            }
        } else if ch == ':' && at(i + 1) == ':' {
            i += 2;
            out.push((Tok::PathSep, start_line));
        } else {
            i += 1;
            out.push((Tok::Punct(ch), start_line));
        }
    }
    out
}

/// A path as written, before resolution: where it was written and its segments
/// (`crate`, `super`, `self` kept; `$crate` is `crate`; a leading `::` is an empty segment).
#[derive(Debug, Clone)]
struct RawPath {
    module: ModPath,
    segs: Vec<String>,
    line: usize,
}

/// What one file (or a set of files) says about modules, items, imports and paths.
#[derive(Debug, Default)]
struct Facts {
    modules: BTreeSet<ModPath>,
    /// Names defined at module level (`struct`, `fn`, `const`, …), per module.
    defs: BTreeSet<(ModPath, String)>,
    /// `use a::b as c` at module level: (module, c) → path.
    aliases: BTreeMap<(ModPath, String), RawPath>,
    /// `use a::b::*` at module level: module → paths.
    globs: BTreeMap<ModPath, Vec<RawPath>>,
    /// Every `use` leaf and every `crate`/`super`/`self` path, with its file.
    refs: Vec<(RawPath, String)>,
}

const ITEM_KEYWORDS: &[&str] = &[
    "struct", "enum", "union", "trait", "type", "fn", "static", "const",
];

/// Records what `src` (the file of module `file_mod`, shown as `file`) defines and refers to.
fn scan_file(facts: &mut Facts, file: &str, file_mod: &ModPath, src: &str) {
    let toks = tokenize(src);
    let ident = |i: usize| match toks.get(i) {
        Some((Tok::Ident(s), _)) => Some(s.as_str()),
        _ => None,
    };
    let is = |i: usize, t: &Tok| toks.get(i).map(|(k, _)| k) == Some(t);
    // Inline modules: (module path, brace depth of its body).
    let mut stack: Vec<(ModPath, usize)> = vec![(file_mod.clone(), 0)];
    facts.modules.insert(file_mod.clone());
    let (mut depth, mut i) = (0usize, 0usize);
    while i < toks.len() {
        let (module, body) = stack.last().cloned().unwrap();
        let top_level = depth == body;
        let line = toks[i].1;
        match &toks[i].0 {
            Tok::Punct('{') => depth += 1,
            Tok::Punct('}') => {
                depth = depth.saturating_sub(1);
                if stack.len() > 1 && depth < body {
                    stack.pop();
                }
            }
            Tok::Ident(kw) if kw == "mod" && ident(i + 1).is_some() => {
                let mut child = module.clone();
                child.push(ident(i + 1).unwrap().to_string());
                facts.modules.insert(child.clone());
                if is(i + 2, &Tok::Punct('{')) {
                    depth += 1;
                    stack.push((child, depth));
                    i += 3;
                    continue;
                }
            }
            Tok::Ident(kw) if kw == "use" => {
                let mut leaves = Vec::new();
                i = parse_use_tree(&toks, i + 1, Vec::new(), &mut leaves);
                for (segs, name) in leaves {
                    let path = RawPath {
                        module: module.clone(),
                        segs,
                        line,
                    };
                    if top_level {
                        match name {
                            Some(n) => {
                                facts.aliases.insert((module.clone(), n), path.clone());
                            }
                            None => facts
                                .globs
                                .entry(module.clone())
                                .or_default()
                                .push(path.clone()),
                        }
                    }
                    facts.refs.push((path, file.to_string()));
                }
                continue;
            }
            Tok::Ident(kw) if top_level && ITEM_KEYWORDS.contains(&kw.as_str()) => {
                // `static mut X`; `const fn f` / `const unsafe fn f` are found at their `fn`.
                let j = if kw == "static" && ident(i + 1) == Some("mut") {
                    i + 2
                } else {
                    i + 1
                };
                let fn_follows =
                    ["fn", "unsafe", "async", "extern"].contains(&ident(j).unwrap_or(""));
                if let Some(name) = ident(j).filter(|_| !(kw == "const" && fn_follows)) {
                    facts.defs.insert((module.clone(), name.to_string()));
                }
            }
            Tok::Ident(kw) if kw == "macro_rules" && is(i + 1, &Tok::Punct('!')) => {
                if let Some(name) = ident(i + 2) {
                    facts.defs.insert((module.clone(), name.to_string()));
                }
            }
            Tok::Ident(first)
                if matches!(first.as_str(), "crate" | "super" | "self")
                    && is(i + 1, &Tok::PathSep)
                    && !is(i.wrapping_sub(1), &Tok::PathSep) =>
            {
                let mut segs = vec![first.clone()];
                let mut j = i + 1;
                while is(j, &Tok::PathSep) && ident(j + 1).is_some() {
                    segs.push(ident(j + 1).unwrap().to_string());
                    j += 2;
                }
                facts
                    .refs
                    .push((RawPath { module, segs, line }, file.to_string()));
                i = j;
                continue;
            }
            _ => {}
        }
        i += 1;
    }
}

/// Parses a `use` tree from `i` (after `use`, or inside braces) with the segments so far in
/// `prefix`; pushes each leaf as (segments, Some(bound name) | None for a glob). Returns the index
/// after the tree (after the `;` at the outermost level).
fn parse_use_tree(
    toks: &[(Tok, usize)],
    mut i: usize,
    mut prefix: Vec<String>,
    leaves: &mut Vec<(Vec<String>, Option<String>)>,
) -> usize {
    let tok = |i: usize| toks.get(i).map(|(t, _)| t.clone());
    if tok(i) == Some(Tok::PathSep) {
        prefix.push(String::new()); // `use ::extern_crate::…`
        i += 1;
    }
    loop {
        match tok(i) {
            Some(Tok::Ident(s)) if s != "as" => {
                prefix.push(s);
                i += 1;
                if tok(i) == Some(Tok::PathSep) {
                    i += 1;
                    continue;
                }
                let mut name = prefix.last().cloned();
                if name.as_deref() == Some("self") {
                    prefix.pop(); // `use a::{self}` binds `a`
                    name = prefix.last().cloned();
                }
                if tok(i) == Some(Tok::Ident("as".into())) {
                    if let Some(Tok::Ident(alias)) = tok(i + 1) {
                        name = Some(alias);
                    }
                    i += 2;
                }
                leaves.push((prefix, name.filter(|n| n != "_")));
                break;
            }
            Some(Tok::Punct('*')) => {
                leaves.push((prefix, None));
                i += 1;
                break;
            }
            Some(Tok::Punct('{')) => {
                i += 1;
                while !matches!(tok(i), Some(Tok::Punct('}')) | None) {
                    i = parse_use_tree(toks, i, prefix.clone(), leaves);
                    if tok(i) == Some(Tok::Punct(',')) {
                        i += 1;
                    }
                }
                i += 1;
                break;
            }
            _ => break,
        }
    }
    if tok(i) == Some(Tok::Punct(';')) {
        i += 1;
    }
    i
}

/// The crate-wide view: resolves paths to the module they point into.
struct Resolver<'a> {
    facts: &'a Facts,
}

/// How deep aliases and glob imports are followed (re-export chains are short).
const MAX_HOPS: u32 = 8;

impl Resolver<'_> {
    /// The absolute form of a written path, or `None` for another crate's path.
    fn absolute(&self, p: &RawPath) -> Option<Vec<String>> {
        let mut segs = p.segs.iter().peekable();
        let mut out = match segs.peek().map(|s| s.as_str()) {
            Some("crate") => {
                segs.next();
                Vec::new()
            }
            Some("self") => {
                segs.next();
                p.module.clone()
            }
            Some("super") => {
                let mut m = p.module.clone();
                while segs.peek().map(|s| s.as_str()) == Some("super") {
                    segs.next();
                    m.pop()?;
                }
                m
            }
            Some(first) => {
                let mut child = p.module.clone();
                child.push(first.to_string());
                if !self.facts.modules.contains(&child) {
                    return None; // another crate (or a local item, which is no edge)
                }
                p.module.clone()
            }
            None => return None,
        };
        out.extend(segs.cloned());
        Some(out)
    }

    /// Where `name`, seen from module `m`, lives: a child module or an item of `m`, or the target
    /// of an alias or glob import in `m`. `None` when it is not found (another crate, a prelude).
    fn lookup(&self, m: &ModPath, name: &str, hops: u32) -> Option<Vec<String>> {
        let mut here = m.clone();
        here.push(name.to_string());
        if self.facts.modules.contains(&here) || self.facts.defs.contains(&(m.clone(), name.into()))
        {
            return Some(here);
        }
        if hops >= MAX_HOPS {
            return None;
        }
        if let Some(alias) = self.facts.aliases.get(&(m.clone(), name.to_string())) {
            return self.absolute(alias);
        }
        let globs = self.facts.globs.get(m).into_iter().flatten();
        globs.filter_map(|g| self.absolute(g)).find_map(|g| {
            let (gm, whole) = self.resolve(&g, hops + 1);
            whole.then(|| self.lookup(&gm, name, hops + 1)).flatten()
        })
    }

    /// The module an absolute path points into, and whether the whole path names a module.
    fn resolve(&self, path: &[String], hops: u32) -> (ModPath, bool) {
        let mut m = ModPath::new();
        for (k, seg) in path.iter().enumerate() {
            let mut child = m.clone();
            child.push(seg.clone());
            if self.facts.modules.contains(&child) {
                m = child;
                continue;
            }
            return match self.lookup(&m, seg, hops) {
                Some(found) if found != child && hops < MAX_HOPS => {
                    let rest = path.get(k + 1..).unwrap_or_default();
                    self.resolve(&[found, rest.to_vec()].concat(), hops + 1)
                }
                _ => (m, false),
            };
        }
        (m, true)
    }
}

/// Sibling edges: parent module → (from child → (to child → first place it happens)).
type Edges = BTreeMap<ModPath, BTreeMap<String, BTreeMap<String, String>>>;

fn sibling_edges(facts: &Facts) -> Edges {
    let resolver = Resolver { facts };
    let mut edges = Edges::new();
    for (raw, file) in &facts.refs {
        let Some(abs) = resolver.absolute(raw) else {
            continue;
        };
        let (target, _) = resolver.resolve(&abs, 0);
        let from = &raw.module;
        let common = from.iter().zip(&target).take_while(|(a, b)| a == b).count();
        if let (Some(a), Some(b)) = (from.get(common), target.get(common)) {
            let parent = from[..common].to_vec();
            let place = format!("{file}:{} ({})", raw.line, raw.segs.join("::"));
            let to = edges
                .entry(parent)
                .or_default()
                .entry(a.clone())
                .or_default();
            to.entry(b.clone()).or_insert(place);
        }
    }
    edges
}

/// Every elementary cycle of one sibling graph, each starting at its smallest name.
fn cycles_of(graph: &BTreeMap<String, BTreeMap<String, String>>) -> Vec<Vec<String>> {
    fn walk(
        g: &BTreeMap<String, BTreeMap<String, String>>,
        start: &str,
        path: &mut Vec<String>,
        out: &mut Vec<Vec<String>>,
    ) {
        let last = path.last().cloned().unwrap_or_default();
        for next in g.get(&last).into_iter().flat_map(|m| m.keys()) {
            if next == start {
                out.push(path.clone());
            } else if next.as_str() > start && !path.contains(next) {
                path.push(next.clone());
                walk(g, start, path, out);
                path.pop();
            }
        }
    }
    let mut out = Vec::new();
    for start in graph.keys() {
        walk(graph, start, &mut vec![start.clone()], &mut out);
    }
    out
}

/// One crate's cycles: (`crate::parent`, report lines).
fn crate_cycles(crate_name: &str, facts: &Facts) -> Vec<(String, String)> {
    let edges = sibling_edges(facts);
    let mut out = Vec::new();
    for (parent, graph) in &edges {
        let key = std::iter::once(crate_name.to_string()).chain(parent.iter().cloned());
        let key = key.collect::<Vec<_>>().join("::");
        let name = |child: &String| [parent.clone(), vec![child.clone()]].concat().join("::");
        for cycle in cycles_of(graph) {
            let ring: Vec<&String> = cycle.iter().chain(cycle.first()).collect();
            let names: Vec<String> = ring.iter().map(|c| name(c)).collect();
            let mut text = format!("{crate_name}: {}", names.join(" -> "));
            for w in ring.windows(2) {
                let place = &graph[w[0]][w[1]];
                write!(text, "\n    {} -> {}: {place}", name(w[0]), name(w[1])).unwrap();
            }
            out.push((key.clone(), text));
        }
    }
    out
}

/// The module path of a file under `src/`, from its path relative to `src/`.
fn module_of(rel: &Path) -> ModPath {
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    let file = parts.pop().unwrap_or_default();
    let stem = file.trim_end_matches(".rs");
    let is_root = parts.is_empty() && (stem == "lib" || stem == "main");
    if stem != "mod" && !is_root {
        parts.push(stem.to_string());
    }
    parts
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("read {}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The value of `key = "…"` in a TOML section (enough for our own `Cargo.toml`s).
fn toml_value(toml: &str, section: &str, key: &str) -> Option<String> {
    let body = toml.split("\n[").find(|s| s.starts_with(section))?;
    let line = body
        .lines()
        .find(|l| l.split('=').next().map(str::trim) == Some(key))?;
    Some(line.split('"').nth(1)?.to_string())
}

/// Workspace members (directories) and their crate names, from the root `Cargo.toml`.
fn workspace_crates(root: &Path) -> Vec<(PathBuf, String)> {
    let toml = std::fs::read_to_string(root.join("Cargo.toml")).unwrap();
    let members = toml
        .split("members = [")
        .nth(1)
        .and_then(|s| s.split(']').next())
        .unwrap();
    let dirs = members.split(',').filter_map(|m| m.split('"').nth(1));
    let mut crates: Vec<(PathBuf, String)> = dirs
        .map(|d| {
            let dir = root.join(d);
            let own = std::fs::read_to_string(dir.join("Cargo.toml")).unwrap();
            let own = format!("\n{own}");
            let name = toml_value(&own, "lib]", "name")
                .or_else(|| toml_value(&own, "package]", "name"))
                .unwrap()
                .replace('-', "_");
            (dir, name)
        })
        .collect();
    crates.sort();
    crates
}

#[test]
fn no_import_cycles_between_sibling_modules() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let crates = workspace_crates(root);
    assert!(crates.len() >= 7, "workspace members not found: {crates:?}");
    let (mut failures, mut allowed_seen) = (Vec::new(), BTreeSet::new());
    for (dir, name) in &crates {
        let src = dir.join("src");
        let mut files = Vec::new();
        rust_files(&src, &mut files);
        let mut facts = Facts::default();
        for file in &files {
            let text = std::fs::read_to_string(file).unwrap();
            let shown = file
                .strip_prefix(root)
                .unwrap_or(file)
                .display()
                .to_string();
            scan_file(
                &mut facts,
                &shown,
                &module_of(file.strip_prefix(&src).unwrap()),
                &text,
            );
        }
        for (key, text) in crate_cycles(name, &facts) {
            let allowed = ALLOWED_CYCLES
                .iter()
                .find(|a| key == **a || key.starts_with(&format!("{a}::")));
            match allowed {
                Some(a) => {
                    allowed_seen.insert(*a);
                    eprintln!("allowed (ALLOWED_CYCLES {a}): {text}");
                }
                None => failures.push(text),
            }
        }
    }
    let stale: Vec<&&str> = ALLOWED_CYCLES
        .iter()
        .filter(|a| !allowed_seen.contains(**a))
        .collect();
    if !stale.is_empty() {
        failures.push(format!(
            "ALLOWED_CYCLES entries without cycles, remove them from tests/layout.rs: {stale:?}"
        ));
    }
    assert!(
        failures.is_empty(),
        "import cycles between sibling modules; move the shared names to a module both can \
         import:\n{}",
        failures.join("\n")
    );
}

/// Cycles in a crate given as (path under `src/`, source) pairs.
fn cycles_in(files: &[(&str, &str)]) -> Vec<String> {
    let mut facts = Facts::default();
    for (path, src) in files {
        scan_file(&mut facts, path, &module_of(Path::new(path)), src);
    }
    crate_cycles("demo", &facts)
        .into_iter()
        .map(|(_, t)| t.lines().next().unwrap().to_string())
        .collect()
}

#[test]
fn finds_a_cycle_through_use_trees_and_code_paths() {
    let found = cycles_in(&[
        ("lib.rs", "mod a; mod b; mod c;"),
        ("a.rs", "use crate::{b::{self, X as Y}, c::*};"),
        ("b.rs", "fn f() { super::a::g(); }"),
        ("c.rs", ""),
    ]);
    assert_eq!(found, ["demo: a -> b -> a"]);
}

#[test]
fn parent_items_and_children_are_not_edges() {
    let found = cycles_in(&[
        (
            "lib.rs",
            "pub struct Error; mod a; mod b; use a::A; fn f() { b::g() }",
        ),
        ("a/mod.rs", "use super::Error; mod inner; pub struct A;"),
        ("a/inner.rs", "use super::A; use crate::b::B;"),
        (
            "b.rs",
            "use crate::Error; pub struct B; mod tests { use super::*; use crate::a::A; }",
        ),
    ]);
    assert_eq!(
        found,
        ["demo: a -> b -> a"],
        "a::inner -> b and b::tests -> a"
    );
}

#[test]
fn re_exports_in_the_parent_are_followed() {
    let found = cycles_in(&[
        (
            "lib.rs",
            "mod a; mod b; pub use a::*; pub use b::Thing as Renamed;",
        ),
        (
            "a.rs",
            "pub fn helper() {} fn f() -> super::Renamed { todo!() }",
        ),
        ("b.rs", "pub struct Thing; fn g() { crate::helper() }"),
    ]);
    assert_eq!(found, ["demo: a -> b -> a"]);
}

#[test]
fn comments_strings_chars_and_lifetimes_are_not_code() {
    let src = r####"
        //! See [`super::b`].
        /* super::b::X /* nested */ super::b */
        const S: &str = "super::b::X"; const R: &str = r#"super::b"#;
        const C: char = '"'; fn f<'a>(x: &'a str) -> &'static str { "" }
    "####;
    let found = cycles_in(&[
        ("lib.rs", "mod a; mod b;"),
        ("a.rs", src),
        ("b.rs", "use super::a::f;"),
    ]);
    assert!(found.is_empty(), "{found:?}");
    let toks = tokenize(src);
    let statics = toks
        .iter()
        .filter(|(t, _)| *t == Tok::Ident("static".into()))
        .count();
    assert_eq!(statics, 0, "'static is a lifetime, not an item");
    assert_eq!(toks.last().map(|(_, line)| *line), Some(5));
}
