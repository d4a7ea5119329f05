//! The workspace's layout (ARCHITECTURE.md): no source file of a crate is over 1,000 lines,
//! and the files of a crate do not import each other in a circle.
//!
//! Both are read from the sources as text, with comments and literals stripped. A file's
//! length leaves out its `#[cfg(test)] mod name { ... }` blocks, and a file declared
//! `#[cfg(test)] mod name;` is test code and not measured at all. The import graph has an edge
//! from file A to file B where A's code names an item of B by a `crate::`, `super::`, `self::`
//! or child-module path, in a `use` or inline; a name that a module root (`lib.rs`, `mod.rs`)
//! re-exports is followed to the file that defines it, and the re-exports of a module root are
//! its public face, not imports of its own. Test code adds no edge. A circle is a strongly
//! connected component of more than one file.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Most lines a non-test source file may have.
const MAX_LINES: usize = 1000;

#[test]
fn no_source_file_of_a_crate_is_over_1000_lines() {
    let mut long = Vec::new();
    for src in crate_sources() {
        for (file, lines) in Crate::read(&src).lengths() {
            if lines > MAX_LINES {
                long.push(format!("{} has {lines} lines", file.display()));
            }
        }
    }
    assert!(
        long.is_empty(),
        "files over {MAX_LINES} lines (test modules apart): split them by concern:\n{}",
        long.join("\n")
    );
}

#[test]
fn no_circle_of_imports_between_the_files_of_a_crate() {
    let mut circles = Vec::new();
    for src in crate_sources() {
        circles.extend(Crate::read(&src).circles());
    }
    assert!(circles.is_empty(), "files that import each other in a circle:\n{}", circles.join("\n"));
}

/// `crates/*/src` of the workspace.
fn crate_sources() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("crates");
    let mut out: Vec<PathBuf> = std::fs::read_dir(&root)
        .expect("crates/ is readable")
        .filter_map(|e| e.ok().map(|e| e.path().join("src")))
        .filter(|p| p.join("lib.rs").is_file() || p.join("main.rs").is_file())
        .collect();
    out.sort();
    assert!(out.len() > 5, "found the crates under {}", root.display());
    out
}

// ---- Tokens ----

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Ident(String),
    /// `::`
    PathSep,
    Punct(char),
    /// A literal (string, character, number): content that names nothing.
    Literal,
}

#[derive(Debug, Clone)]
struct Token {
    tok: Tok,
    line: usize,
}

/// Splits Rust source into identifiers, `::`, punctuation and literals, dropping comments,
/// whitespace and lifetimes; each token keeps its 1-based line.
fn lex(text: &str) -> Vec<Token> {
    let c: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let (mut i, mut line) = (0usize, 1usize);
    let at = |k: usize| c.get(k).copied().unwrap_or('\0');
    // Skips a quoted literal whose opening quote is at `i`, escapes honoured; returns the index after it.
    let skip_quoted = |mut i: usize, quote: char, line: &mut usize| {
        i += 1;
        while i < c.len() && c[i] != quote {
            if c[i] == '\\' {
                i += 1;
            }
            if c.get(i) == Some(&'\n') {
                *line += 1;
            }
            i += 1;
        }
        i + 1
    };
    while i < c.len() {
        let ch = c[i];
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
                    depth += 1;
                    i += 2;
                } else if c[i] == '*' && at(i + 1) == '/' {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    if c[i] == '\n' {
                        line += 1;
                    }
                    i += 1;
                }
            }
        } else if ch == '"' {
            let start = line;
            i = skip_quoted(i, '"', &mut line);
            out.push(Token {
                tok: Tok::Literal,
                line: start,
            });
        } else if ch == '\'' {
            // A character literal ('a', '\n', '\u{..}') or a lifetime ('a, 'static).
            if at(i + 1) == '\\' || at(i + 2) == '\'' {
                i = skip_quoted(i, '\'', &mut line);
                out.push(Token { tok: Tok::Literal, line });
            } else {
                i += 1;
                while at(i).is_alphanumeric() || at(i) == '_' {
                    i += 1;
                }
            }
        } else if ch.is_ascii_digit() {
            while at(i).is_alphanumeric() || at(i) == '_' || (at(i) == '.' && at(i + 1).is_ascii_digit()) {
                i += 1;
            }
            out.push(Token { tok: Tok::Literal, line });
        } else if ch.is_alphabetic() || ch == '_' {
            let start = i;
            while at(i).is_alphanumeric() || at(i) == '_' {
                i += 1;
            }
            let word: String = c[start..i].iter().collect();
            let raw_string = matches!(word.as_str(), "r" | "br" | "cr") && (at(i) == '"' || (at(i) == '#' && (at(i + 1) == '"' || at(i + 1) == '#')));
            if raw_string {
                let hashes = (i..).take_while(|&k| at(k) == '#').count();
                i += hashes + 1;
                let start_line = line;
                while i < c.len() && !(c[i] == '"' && (1..=hashes).all(|h| at(i + h) == '#')) {
                    if c[i] == '\n' {
                        line += 1;
                    }
                    i += 1;
                }
                i += 1 + hashes;
                out.push(Token {
                    tok: Tok::Literal,
                    line: start_line,
                });
            } else if matches!(word.as_str(), "b" | "c") && (at(i) == '"' || at(i) == '\'') {
                let start_line = line;
                i = skip_quoted(i, at(i), &mut line);
                out.push(Token {
                    tok: Tok::Literal,
                    line: start_line,
                });
            } else if word == "r" && at(i) == '#' {
                // A raw identifier, `r#type`.
                i += 1;
                let s = i;
                while at(i).is_alphanumeric() || at(i) == '_' {
                    i += 1;
                }
                out.push(Token {
                    tok: Tok::Ident(c[s..i].iter().collect()),
                    line,
                });
            } else {
                out.push(Token { tok: Tok::Ident(word), line });
            }
        } else if ch == ':' && at(i + 1) == ':' {
            out.push(Token { tok: Tok::PathSep, line });
            i += 2;
        } else {
            out.push(Token { tok: Tok::Punct(ch), line });
            i += 1;
        }
    }
    out
}

// ---- What one file says ----

/// A module path inside its crate: `[]` is the crate root, `["h5", "group"]` is `h5::group`.
type ModPath = Vec<String>;

/// A path one file names, resolved against its module, before its target is known.
#[derive(Debug, Clone)]
struct Named {
    /// The absolute module path and item (`["h5", "H5Group"]`).
    path: Vec<String>,
    line: usize,
    /// For a re-export (`pub use`) rather than a use by the file's own code: the name it
    /// gives, and the module it gives it in.
    reexport: Option<(String, ModPath)>,
}

#[derive(Debug, Default)]
struct FileScan {
    /// Inline modules (`mod name { ... }`) as absolute paths.
    inline: Vec<ModPath>,
    /// Children declared `#[cfg(test)] mod name;`: test files.
    test_children: Vec<String>,
    /// Lines inside `#[cfg(test)] mod name { ... }` blocks.
    test_lines: usize,
    /// Every path named outside test code.
    named: Vec<Named>,
}

fn ident(t: Option<&Token>) -> Option<&str> {
    match t.map(|t| &t.tok) {
        Some(Tok::Ident(s)) => Some(s.as_str()),
        _ => None,
    }
}

fn punct(t: Option<&Token>, p: char) -> bool {
    t.is_some_and(|t| t.tok == Tok::Punct(p))
}

/// One entry of a `use` tree: its segments as written and its alias.
fn use_tree(toks: &[Token], i: &mut usize, prefix: Vec<String>, out: &mut Vec<(Vec<String>, Option<String>, usize)>) {
    let mut path = prefix;
    loop {
        let Some(t) = toks.get(*i) else { return };
        match &t.tok {
            Tok::PathSep => *i += 1,
            Tok::Punct('{') => {
                *i += 1;
                loop {
                    use_tree(toks, i, path.clone(), out);
                    match toks.get(*i).map(|t| &t.tok) {
                        Some(Tok::Punct(',')) => *i += 1,
                        Some(Tok::Punct('}')) => {
                            *i += 1;
                            break;
                        }
                        _ => return,
                    }
                    if punct(toks.get(*i), '}') {
                        *i += 1;
                        break;
                    }
                }
                return;
            }
            Tok::Punct('*') => {
                *i += 1;
                path.push("*".into());
                out.push((path, None, t.line));
                return;
            }
            Tok::Ident(name) => {
                let line = t.line;
                *i += 1;
                if name == "self" && !path.is_empty() {
                    // `a::{self, b}`: the module itself.
                } else {
                    path.push(name.clone());
                }
                if toks.get(*i).is_some_and(|t| t.tok == Tok::PathSep) {
                    continue;
                }
                let alias = if ident(toks.get(*i)) == Some("as") {
                    *i += 2;
                    ident(toks.get(*i - 1)).map(str::to_owned)
                } else {
                    None
                };
                out.push((path, alias, line));
                return;
            }
            _ => return,
        }
    }
}

/// Resolves the first segments (`crate`, `super`, `self`, a child module) of a path named in
/// module `scope`; `None` for another crate's path.
fn absolute(written: &[String], scope: &[String], children: &BTreeSet<ModPath>) -> Option<Vec<String>> {
    let first = written.first()?;
    let (mut base, rest): (Vec<String>, &[String]) = match first.as_str() {
        "crate" | "$crate" => (Vec::new(), &written[1..]),
        "self" => (scope.to_vec(), &written[1..]),
        "super" => {
            let ups = written.iter().take_while(|s| *s == "super").count();
            (scope[..scope.len().checked_sub(ups)?].to_vec(), &written[ups..])
        }
        _ => {
            let mut child = scope.to_vec();
            child.push(first.clone());
            if !children.contains(&child) {
                return None;
            }
            (scope.to_vec(), written)
        }
    };
    base.extend(rest.iter().cloned());
    Some(base)
}

/// Reads one file of module `module`. `modules` holds every module path of the crate that
/// has its own file; inline modules are found here.
fn scan(text: &str, module: &[String], modules: &BTreeSet<ModPath>) -> FileScan {
    let toks = lex(text);
    let mut out = FileScan::default();
    // Open scopes: (module path, brace depth inside it, whether test code).
    let mut scopes: Vec<(ModPath, usize, bool)> = vec![(module.to_vec(), 0, false)];
    let mut depth = 0usize;
    // The line of a `#[cfg(test)]` that applies to the next item.
    let mut cfg_test: Option<usize> = None;
    let mut test_block: Option<(usize, usize)> = None;
    let mut all_modules = modules.clone();
    let mut i = 0;
    while i < toks.len() {
        let t = &toks[i];
        let (scope, _, in_test) = scopes.last().cloned().expect("the file's scope");
        match &t.tok {
            Tok::Punct('#') => {
                // An attribute: `#[...]` or `#![...]`.
                let mut j = i + 1;
                if punct(toks.get(j), '!') {
                    j += 1;
                }
                if punct(toks.get(j), '[') {
                    let start = j;
                    let mut nest = 0;
                    while j < toks.len() {
                        match toks[j].tok {
                            Tok::Punct('[') => nest += 1,
                            Tok::Punct(']') => {
                                nest -= 1;
                                if nest == 0 {
                                    break;
                                }
                            }
                            _ => {}
                        }
                        j += 1;
                    }
                    let inner: Vec<&Tok> = toks[start + 1..j].iter().map(|t| &t.tok).collect();
                    let is_cfg_test = matches!(inner.as_slice(), [Tok::Ident(c), Tok::Punct('('), Tok::Ident(t), Tok::Punct(')')] if c == "cfg" && t == "test");
                    if is_cfg_test {
                        cfg_test = Some(t.line);
                    }
                    i = j + 1;
                    continue;
                }
                i += 1;
            }
            Tok::Punct('{') => {
                // An item's body: a `#[cfg(test)]` before it applied to it.
                depth += 1;
                cfg_test = None;
                i += 1;
            }
            Tok::Punct('}') => {
                if scopes.len() > 1 && scopes.last().is_some_and(|s| s.1 == depth) {
                    scopes.pop();
                    if let Some((from, d)) = test_block
                        && d == depth
                    {
                        test_block = None;
                        out.test_lines += t.line + 1 - from;
                    }
                }
                depth = depth.saturating_sub(1);
                cfg_test = None;
                i += 1;
            }
            Tok::Ident(w) if w == "mod" => {
                let test = cfg_test.take();
                let Some(name) = ident(toks.get(i + 1)).map(str::to_owned) else {
                    i += 1;
                    continue;
                };
                let mut path = scope.clone();
                path.push(name.clone());
                if punct(toks.get(i + 2), ';') {
                    if test.is_some() && scopes.len() == 1 {
                        out.test_children.push(name);
                    }
                    i += 3;
                } else if punct(toks.get(i + 2), '{') {
                    depth += 1;
                    let is_test = in_test || test.is_some();
                    if let Some(from) = test
                        && !in_test
                    {
                        test_block = Some((from, depth));
                    }
                    out.inline.push(path.clone());
                    all_modules.insert(path.clone());
                    scopes.push((path, depth, is_test));
                    i += 3;
                } else {
                    i += 2;
                }
            }
            Tok::Ident(w) if w == "use" => {
                let test = cfg_test.take().is_some() || in_test;
                // `pub use` and `pub(...) use` re-export.
                let public = ident(toks.get(i.wrapping_sub(1))) == Some("pub")
                    || (punct(toks.get(i.wrapping_sub(1)), ')') && (2..6).any(|k| ident(toks.get(i.wrapping_sub(k))) == Some("pub")));
                i += 1;
                let mut entries = Vec::new();
                use_tree(&toks, &mut i, Vec::new(), &mut entries);
                while i < toks.len() && !punct(toks.get(i), ';') {
                    i += 1;
                }
                if test {
                    continue;
                }
                for (written, alias, line) in entries {
                    let Some(path) = absolute(&written, &scope, &all_modules) else {
                        continue;
                    };
                    let reexport = public.then(|| (alias.clone().unwrap_or_else(|| path.last().cloned().unwrap_or_default()), scope.clone()));
                    out.named.push(Named { path, line, reexport });
                }
            }
            Tok::Ident(w)
                if !in_test
                    && toks.get(i + 1).is_some_and(|n| n.tok == Tok::PathSep)
                    && !toks.get(i.wrapping_sub(1)).is_some_and(|p| p.tok == Tok::PathSep) =>
            {
                // An inline path: `crate::a::b(...)`, `super::X`, `child::f()`.
                let mut written = vec![w.clone()];
                let mut j = i + 1;
                while toks.get(j).is_some_and(|t| t.tok == Tok::PathSep)
                    && let Some(next) = ident(toks.get(j + 1))
                {
                    written.push(next.to_owned());
                    j += 2;
                }
                if let Some(path) = absolute(&written, &scope, &all_modules) {
                    out.named.push(Named {
                        path,
                        line: t.line,
                        reexport: None,
                    });
                }
                cfg_test = None;
                i = j;
            }
            Tok::Punct('$') if ident(toks.get(i + 1)) == Some("crate") => i += 1,
            _ => {
                if matches!(t.tok, Tok::Punct(';')) {
                    cfg_test = None;
                }
                i += 1;
            }
        }
    }
    out
}

// ---- A crate ----

struct SourceFile {
    path: PathBuf,
    module: ModPath,
    lines: usize,
    /// A module root: `lib.rs`, `main.rs` or `mod.rs`, whose re-exports are its public face.
    root: bool,
    scan: FileScan,
}

struct Crate {
    files: Vec<SourceFile>,
    /// Which file holds each module (its own file, or the file it is inline in).
    holder: BTreeMap<ModPath, usize>,
    /// The names each module re-exports, with their absolute paths.
    reexports: BTreeMap<ModPath, BTreeMap<String, Vec<String>>>,
}

impl Crate {
    /// Reads every `.rs` file under `src`.
    fn read(src: &Path) -> Crate {
        let mut found = Vec::new();
        let mut stack = vec![src.to_owned()];
        while let Some(dir) = stack.pop() {
            for e in std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
                let p = e.expect("a directory entry").path();
                if p.is_dir() {
                    stack.push(p);
                } else if p.extension().is_some_and(|x| x == "rs") {
                    found.push(p);
                }
            }
        }
        found.sort();
        let module_of = |p: &Path| -> ModPath {
            let rel = p.strip_prefix(src).expect("under src");
            let mut parts: Vec<String> = rel.iter().map(|s| s.to_string_lossy().into_owned()).collect();
            let last = parts.pop().expect("a file name");
            let stem = last.trim_end_matches(".rs");
            if !(parts.is_empty() && matches!(stem, "lib" | "main")) && stem != "mod" {
                parts.push(stem.to_owned());
            }
            parts
        };
        let modules: BTreeSet<ModPath> = found.iter().map(|p| module_of(p)).collect();
        let mut files: Vec<SourceFile> = found
            .iter()
            .map(|p| {
                let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                let module = module_of(p);
                let scan = scan(&text, &module, &modules);
                let name = p.file_name().expect("a file").to_string_lossy();
                SourceFile {
                    path: p.clone(),
                    root: matches!(name.as_ref(), "lib.rs" | "main.rs" | "mod.rs"),
                    lines: text.lines().count(),
                    module,
                    scan,
                }
            })
            .collect();
        // Test files, and the files of modules under them, are not the crate's code.
        let mut test_modules: Vec<ModPath> = Vec::new();
        for f in &files {
            for c in &f.scan.test_children {
                let mut m = f.module.clone();
                m.push(c.clone());
                test_modules.push(m);
            }
        }
        files.retain(|f| !test_modules.iter().any(|t| f.module.starts_with(t)));
        let mut holder = BTreeMap::new();
        let mut reexports: BTreeMap<ModPath, BTreeMap<String, Vec<String>>> = BTreeMap::new();
        for (k, f) in files.iter().enumerate() {
            holder.insert(f.module.clone(), k);
            for m in &f.scan.inline {
                holder.insert(m.clone(), k);
            }
            for n in &f.scan.named {
                if let Some((name, scope)) = &n.reexport
                    && name != "*"
                {
                    reexports.entry(scope.clone()).or_default().insert(name.clone(), n.path.clone());
                }
            }
        }
        Crate { files, holder, reexports }
    }

    /// Lines of each file, test modules apart.
    fn lengths(&self) -> Vec<(PathBuf, usize)> {
        self.files.iter().map(|f| (f.path.clone(), f.lines - f.scan.test_lines)).collect()
    }

    /// The file that defines what the absolute path `path` names, re-exports followed.
    fn target(&self, path: &[String], hops: usize) -> Option<usize> {
        let mut k = path.len();
        while k > 0 && !self.holder.contains_key(&path[..k]) {
            k -= 1;
        }
        let module = &path[..k];
        if k < path.len()
            && hops < 8
            && let Some(source) = self.reexports.get(module).and_then(|r| r.get(&path[k]))
            && source.as_slice() != path
        {
            let mut full = source.clone();
            full.extend(path[k + 1..].iter().cloned());
            return self.target(&full, hops + 1);
        }
        self.holder.get(module).copied()
    }

    /// File-level import edges, with the line of each (self-edges left out).
    fn edges(&self) -> BTreeMap<(usize, usize), usize> {
        let mut out = BTreeMap::new();
        for (k, f) in self.files.iter().enumerate() {
            for n in &f.scan.named {
                if n.reexport.is_some() && f.root {
                    continue;
                }
                if let Some(to) = self.target(&n.path, 0)
                    && to != k
                {
                    out.entry((k, to)).or_insert(n.line);
                }
            }
        }
        out
    }

    /// Each circle (a strongly connected component of more than one file), with its edges.
    fn circles(&self) -> Vec<String> {
        let edges = self.edges();
        let n = self.files.len();
        let mut next: Vec<Vec<usize>> = vec![Vec::new(); n];
        for &(a, b) in edges.keys() {
            next[a].push(b);
        }
        let components = strongly_connected(&next);
        let rel = |k: usize| self.files[k].path.display().to_string();
        components
            .into_iter()
            .filter(|c| c.len() > 1)
            .map(|c| {
                let inside: Vec<String> = edges
                    .iter()
                    .filter(|((a, b), _)| c.contains(a) && c.contains(b))
                    .map(|((a, b), line)| format!("  {}:{line} imports {}", rel(*a), rel(*b)))
                    .collect();
                format!("{} files:\n{}", c.len(), inside.join("\n"))
            })
            .collect()
    }
}

/// Tarjan's strongly connected components of the graph `next` (adjacency lists).
fn strongly_connected(next: &[Vec<usize>]) -> Vec<Vec<usize>> {
    struct Walk<'a> {
        next: &'a [Vec<usize>],
        index: Vec<Option<usize>>,
        low: Vec<usize>,
        on_stack: Vec<bool>,
        stack: Vec<usize>,
        counter: usize,
        out: Vec<Vec<usize>>,
    }
    fn visit(w: &mut Walk<'_>, v: usize) {
        w.index[v] = Some(w.counter);
        w.low[v] = w.counter;
        w.counter += 1;
        w.stack.push(v);
        w.on_stack[v] = true;
        for &u in &w.next[v] {
            match w.index[u] {
                None => {
                    visit(w, u);
                    w.low[v] = w.low[v].min(w.low[u]);
                }
                Some(iu) if w.on_stack[u] => w.low[v] = w.low[v].min(iu),
                Some(_) => {}
            }
        }
        if Some(w.low[v]) == w.index[v] {
            let mut c = Vec::new();
            while let Some(u) = w.stack.pop() {
                w.on_stack[u] = false;
                c.push(u);
                if u == v {
                    break;
                }
            }
            c.sort();
            w.out.push(c);
        }
    }
    let n = next.len();
    let mut w = Walk {
        next,
        index: vec![None; n],
        low: vec![0; n],
        on_stack: vec![false; n],
        stack: Vec::new(),
        counter: 0,
        out: Vec::new(),
    };
    for v in 0..n {
        if w.index[v].is_none() {
            visit(&mut w, v);
        }
    }
    w.out
}

// ---- The guard's own checks, on small made-up crates ----

/// A crate of `files` (path under `src`, text) in a scratch directory.
fn made_up(files: &[(&str, &str)]) -> (tempfile::TempDir, Crate) {
    let dir = tempfile::tempdir().expect("a scratch directory");
    for (path, text) in files {
        let p = dir.path().join(path);
        std::fs::create_dir_all(p.parent().expect("a parent")).expect("mkdir");
        std::fs::write(&p, text).expect("write");
    }
    let c = Crate::read(dir.path());
    (dir, c)
}

#[test]
fn a_circle_through_crate_and_super_paths_is_found() {
    let (_d, c) = made_up(&[
        ("lib.rs", "mod a;\nmod b;\n"),
        ("a.rs", "use crate::b::{X, Y as Z};\npub struct A;\n"),
        ("b.rs", "pub struct X;\npub struct Y;\nfn f() -> super::a::A { super::a::A }\n"),
    ]);
    let circles = c.circles();
    assert_eq!(circles.len(), 1, "{circles:?}");
    assert!(circles[0].contains("a.rs:1 imports") && circles[0].contains("b.rs:3 imports"), "{circles:?}");
}

#[test]
fn a_one_way_chain_is_no_circle() {
    let (_d, c) = made_up(&[
        ("lib.rs", "pub mod a;\npub mod b;\npub mod c;\n"),
        ("a.rs", "use crate::b::X;\n"),
        ("b.rs", "pub struct X;\nuse crate::c::*;\n"),
        ("c.rs", "pub fn f() {}\n"),
    ]);
    assert!(c.circles().is_empty(), "{:?}", c.circles());
    assert_eq!(c.edges().len(), 2);
}

/// A module root re-exporting its children while they use what it defines (an error type
/// in `lib.rs`) is the usual facade, not a circle; a name re-exported by a root is followed
/// to its file, so a circle through a re-export is still found.
#[test]
fn re_exports_are_followed_and_are_no_imports_of_their_root() {
    let (_d, c) = made_up(&[
        ("lib.rs", "mod a;\nmod b;\npub use a::A;\npub use b::B;\npub enum Error {}\n"),
        ("a.rs", "use crate::Error;\npub struct A;\n"),
        ("b.rs", "pub struct B;\n"),
    ]);
    assert!(c.circles().is_empty(), "{:?}", c.circles());
    let (_d, c) = made_up(&[
        ("lib.rs", "mod a;\nmod b;\npub use a::A;\npub use b::B;\n"),
        ("a.rs", "use crate::B;\npub struct A;\n"),
        ("b.rs", "pub struct B(crate::A);\n"),
    ]);
    assert_eq!(c.circles().len(), 1, "through the root's re-exports");
    let (_d, c) = made_up(&[
        ("lib.rs", "pub mod m;\n"),
        ("m/mod.rs", "mod x;\nmod y;\npub use x::X;\n"),
        ("m/x.rs", "use super::y::Y;\npub struct X;\n"),
        ("m/y.rs", "pub struct Y(super::X);\n"),
    ]);
    assert_eq!(c.circles().len(), 1, "super:: through a mod.rs re-export: {:?}", c.edges());
}

#[test]
fn comments_strings_and_test_code_import_nothing() {
    let (_d, c) = made_up(&[
        ("lib.rs", "mod a;\nmod b;\n#[cfg(test)]\nmod tests;\n"),
        (
            "a.rs",
            "// use crate::b::X;\n/* crate::b::X /* nested */ crate::b::X */\nconst S: &str = \"crate::b::X\";\nconst R: &str = r#\"super::b::X\"#;\nfn f<'a>(c: char) -> bool { c == '\"' }\npub struct A;\n#[cfg(test)]\nmod tests {\n    use crate::b::X;\n}\n",
        ),
        ("b.rs", "use crate::a::A;\npub struct X;\n"),
        ("tests.rs", "use crate::a::A;\nuse crate::b::X;\n"),
    ]);
    assert!(c.circles().is_empty(), "{:?}", c.edges());
    assert_eq!(c.edges().len(), 1, "b -> a only: {:?}", c.edges());
}

#[test]
fn test_modules_are_left_out_of_a_files_length() {
    let body = "fn f() {}\n".repeat(900);
    let tests = format!("#[cfg(test)]\nmod tests {{\n{}}}\n", "    #[test]\n    fn t() {}\n".repeat(100));
    let (_d, c) = made_up(&[
        ("lib.rs", "mod a;\n#[cfg(test)]\nmod tests;\n"),
        ("a.rs", &format!("{body}{tests}")),
        ("tests.rs", &"fn g() {}\n".repeat(2000)),
    ]);
    let lengths: BTreeMap<String, usize> = c
        .lengths()
        .into_iter()
        .map(|(p, n)| (p.file_name().expect("a file").to_string_lossy().into_owned(), n))
        .collect();
    assert_eq!(lengths.get("a.rs"), Some(&900), "{lengths:?}");
    assert!(!lengths.contains_key("tests.rs"), "a test file is not measured: {lengths:?}");
}
