//! No two files of one crate import each other, directly or round a loop.
//!
//! The graph is read from the sources as text, one node per file:
//! - an edge A → B when file A names an item of file B, in a `use` or in a
//!   path in code (`crate::b::X`, `super::X`, `child::X`);
//! - `pub use` in a crate root or a `mod.rs` is a facade, not an edge: a name
//!   reached through such a re-export is an edge to the file that defines it;
//! - `mod x;` declarations are the module tree, not edges;
//! - `#[cfg(test)] mod … { }` blocks are left out (tests may reach anywhere).
//!
//! Every crate root (`lib.rs`, `main.rs`, `bin/*.rs`) is a graph of its own,
//! with the files its `mod` declarations reach.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// Module path from the crate root, e.g. `["node", "clock"]`.
type ModPath = Vec<String>;

struct File {
    path: PathBuf,
    /// The text with comments, strings and test modules removed.
    code: String,
    /// Whether its `pub use`s are a facade (crate root or `mod.rs`).
    facade: bool,
    /// Child modules declared here.
    children: BTreeSet<String>,
}

struct Crate {
    files: BTreeMap<ModPath, File>,
}

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ lives in the workspace")
        .to_path_buf()
}

/// Comments, string and char literals blanked, so that nothing in them
/// reads as a path.
fn strip_comments_and_strings(src: &str) -> String {
    let b = src.as_bytes();
    let mut out = String::with_capacity(src.len());
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        if c == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if c == b'/' && b.get(i + 1) == Some(&b'*') {
            let mut depth = 0;
            while i < b.len() {
                if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
                    depth += 1;
                    i += 2;
                } else if b[i] == b'*' && b.get(i + 1) == Some(&b'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
        } else if c == b'r'
            && (b.get(i + 1) == Some(&b'"') || b.get(i + 1) == Some(&b'#'))
            && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_'))
        {
            // Raw string r"…" or r#"…"#.
            let mut j = i + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&b'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&b'"') {
                out.push(c as char);
                i += 1;
                continue;
            }
            j += 1;
            loop {
                if j >= b.len() {
                    break;
                }
                if b[j] == b'"' && (0..hashes).all(|h| b.get(j + 1 + h) == Some(&b'#')) {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            out.push_str("\"\"");
            i = j;
        } else if c == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                if b[i] == b'\\' {
                    i += 1;
                }
                i += 1;
            }
            i += 1;
            out.push_str("\"\"");
        } else if c == b'\'' && b.get(i + 2) == Some(&b'\'') && b.get(i + 1) != Some(&b'\\') {
            out.push_str("' '");
            i += 3;
        } else if c == b'\'' && b.get(i + 1) == Some(&b'\\') {
            // '\n', '\'', '\u{..}'
            let mut j = i + 2;
            while j < b.len() && b[j] != b'\'' {
                j += 1;
            }
            out.push_str("' '");
            i = j + 1;
        } else {
            // Multi-byte UTF-8 is copied whole.
            let ch = src[i..].chars().next().expect("in bounds");
            out.push(ch);
            i += ch.len_utf8();
        }
    }
    out
}

/// The index one past the `}` matching the `{` at `open`.
fn block_end(s: &str, open: usize) -> usize {
    let mut depth = 0i32;
    for (k, ch) in s[open..].char_indices() {
        match ch {
            '{' => depth += 1,
            '}' => {
                depth -= 1;
                if depth == 0 {
                    return open + k + 1;
                }
            }
            _ => {}
        }
    }
    s.len()
}

fn is_ident(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// Positions of the word `w` (not inside a longer identifier).
fn word_positions<'a>(s: &'a str, w: &'a str) -> impl Iterator<Item = usize> + 'a {
    s.match_indices(w).filter_map(move |(i, _)| {
        let before = s[..i].chars().next_back();
        let after = s[i + w.len()..].chars().next();
        let ok = !before.is_some_and(is_ident) && !after.is_some_and(is_ident);
        ok.then_some(i)
    })
}

/// Removes `#[cfg(test)]` items (test modules); inside the other inline
/// modules `super::` means this file's own module, so it becomes `self::`.
fn strip_test_modules(mut s: String) -> String {
    while let Some(at) = s.find("#[cfg(test)]") {
        let rest = &s[at..];
        let Some(brace) = rest.find('{') else { break };
        let semi = rest.find(';').unwrap_or(usize::MAX);
        let end = if brace < semi {
            block_end(&s, at + brace)
        } else {
            at + semi + 1
        };
        s.replace_range(at..end, "");
    }
    while let Some((open, end)) = inline_module_with_super(&s) {
        let inner = s[open..end].replace("super::", "self::");
        s.replace_range(open..end, &inner);
    }
    s
}

/// The block of the first inline `mod x { … }` that says `super::`.
fn inline_module_with_super(s: &str) -> Option<(usize, usize)> {
    word_positions(s, "mod").find_map(|at| {
        let rest = &s[at + 3..];
        let trimmed = rest.trim_start();
        let name_len = trimmed.chars().take_while(|c| is_ident(*c)).count();
        let after = trimmed[name_len..].trim_start();
        if name_len == 0 || !after.starts_with('{') {
            return None;
        }
        let open = at + 3 + (rest.len() - after.len());
        let end = block_end(s, open);
        s[open..end].contains("super::").then_some((open, end))
    })
}

/// `mod x;` declarations (not inline modules).
fn declared_children(code: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for at in word_positions(code, "mod") {
        let rest = code[at + 3..].trim_start();
        let name: String = rest.chars().take_while(|c| is_ident(*c)).collect();
        if !name.is_empty() && rest[name.len()..].trim_start().starts_with(';') {
            out.insert(name);
        }
    }
    out
}

fn load_crate(root: &Path) -> Crate {
    let mut files = BTreeMap::new();
    let mut todo = vec![(root.to_path_buf(), ModPath::new())];
    while let Some((path, mp)) = todo.pop() {
        let src = fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let code = strip_test_modules(strip_comments_and_strings(&src));
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        let owns_dir = mp.is_empty() || name == "mod.rs";
        let children = declared_children(&code);
        let dir = if owns_dir {
            path.parent().expect("a file has a folder").to_path_buf()
        } else {
            path.with_extension("")
        };
        for c in &children {
            let flat = dir.join(format!("{c}.rs"));
            let nested = dir.join(c).join("mod.rs");
            let child = if flat.exists() { flat } else { nested };
            assert!(child.exists(), "{}: mod {c} has no file", path.display());
            let mut cp = mp.clone();
            cp.push(c.clone());
            todo.push((child, cp));
        }
        files.insert(
            mp,
            File {
                path,
                code,
                facade: owns_dir,
                children,
            },
        );
    }
    Crate { files }
}

/// One `use` tree expanded into its leaf paths; `pub` says whether it
/// re-exports. `self` leaves (`use a::{self, B}`) name the prefix itself.
fn use_leaves(tree: &str) -> Vec<Vec<String>> {
    fn expand(prefix: &[String], t: &str, out: &mut Vec<Vec<String>>) {
        let t = t.trim();
        if t.is_empty() {
            return;
        }
        if let Some(open) = t.find('{') {
            let head = t[..open].trim().trim_end_matches("::");
            let mut p = prefix.to_vec();
            p.extend(
                head.split("::")
                    .map(str::trim)
                    .filter(|x| !x.is_empty())
                    .map(String::from),
            );
            let close = block_end(t, open);
            let inner = &t[open + 1..close - 1];
            let mut depth = 0;
            let mut start = 0;
            for (k, ch) in inner.char_indices() {
                match ch {
                    '{' => depth += 1,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        expand(&p, &inner[start..k], out);
                        start = k + 1;
                    }
                    _ => {}
                }
            }
            expand(&p, &inner[start..], out);
            return;
        }
        let t = t.split(" as ").next().unwrap_or(t).trim();
        let mut p = prefix.to_vec();
        for seg in t.split("::").map(str::trim).filter(|x| !x.is_empty()) {
            if seg != "self" || p.is_empty() {
                p.push(seg.to_string());
            }
        }
        out.push(p);
    }
    let mut out = Vec::new();
    expand(&[], tree, &mut out);
    out
}

/// `use` declarations: (is it `pub`, its leaf paths), and the text with
/// them removed (so that the path scan does not see them twice).
fn uses(code: &str) -> (Vec<(bool, Vec<String>)>, String) {
    let mut found = Vec::new();
    let mut rest = code.to_string();
    let positions: Vec<usize> = word_positions(code, "use").collect();
    for &at in positions.iter().rev() {
        let before = code[..at].trim_end();
        let is_pub = before.ends_with("pub")
            || before.ends_with(')') && {
                let b = before.trim_end_matches(|c: char| c != '(');
                b.trim_end_matches('(').trim_end().ends_with("pub")
            };
        let Some(semi) = code[at..].find(';') else {
            continue;
        };
        let tree = &code[at + 3..at + semi];
        if tree.contains('(') || tree.contains('=') {
            continue; // not a use declaration (e.g. a `use` in a string would be blank)
        }
        for leaf in use_leaves(tree) {
            found.push((is_pub, leaf));
        }
        rest.replace_range(at..at + semi + 1, &" ".repeat(semi + 1));
    }
    (found, rest)
}

/// Paths in code that start with `crate`, `super` or `self`, or with a
/// child module of this file: their segments.
fn code_paths(code: &str, children: &BTreeSet<String>) -> Vec<Vec<String>> {
    let chars: Vec<(usize, char)> = code.char_indices().collect();
    let mut out = Vec::new();
    let mut k = 0;
    while k < chars.len() {
        let (i, c) = chars[k];
        let starts_word =
            is_ident(c) && (k == 0 || !is_ident(chars[k - 1].1) && chars[k - 1].1 != ':');
        if !starts_word {
            k += 1;
            continue;
        }
        // Read a::b::c.
        let mut segs = Vec::new();
        let mut j = i;
        loop {
            let len = code[j..]
                .chars()
                .take_while(|c| is_ident(*c))
                .map(char::len_utf8)
                .sum::<usize>();
            if len == 0 {
                break;
            }
            segs.push(code[j..j + len].to_string());
            j += len;
            if code[j..].starts_with("::") {
                j += 2;
            } else {
                break;
            }
        }
        let first = segs[0].as_str();
        if segs.len() > 1
            && (matches!(first, "crate" | "super" | "self") || children.contains(first))
        {
            out.push(segs);
        }
        while k < chars.len() && chars[k].0 < j {
            k += 1;
        }
    }
    out
}

impl Crate {
    /// The absolute form of `segs` as written in file `here`.
    fn absolute(&self, here: &ModPath, segs: &[String]) -> Option<ModPath> {
        let mut base: ModPath = here.clone();
        let mut rest = segs;
        match rest.first().map(String::as_str) {
            Some("crate") => {
                base.clear();
                rest = &rest[1..];
            }
            Some("self") => rest = &rest[1..],
            Some("super") => {
                while rest.first().map(String::as_str) == Some("super") {
                    base.pop()?;
                    rest = &rest[1..];
                }
            }
            Some(first) if self.files[here].children.contains(first) => {}
            _ => return None, // an external crate, a prelude or a local name
        }
        base.extend(rest.iter().cloned());
        Some(base)
    }

    /// Whether file `m` defines item `name` itself.
    fn defines(&self, m: &ModPath, name: &str) -> bool {
        let code = &self.files[m].code;
        [
            "fn",
            "struct",
            "enum",
            "const",
            "static",
            "type",
            "trait",
            "union",
            "macro_rules!",
        ]
        .iter()
        .any(|kw| {
            word_positions(code, kw.trim_end_matches('!')).any(|at| {
                let after = code[at + kw.len()..].trim_start();
                after.starts_with(name) && !after[name.len()..].starts_with(is_ident)
            })
        })
    }

    /// The file that `path` (absolute) names, through facades.
    fn resolve(&self, path: &ModPath, depth: u32) -> Option<ModPath> {
        if depth > 16 {
            return None;
        }
        let k = (0..=path.len())
            .rev()
            .find(|&k| self.files.contains_key(&path[..k]))?;
        let file: ModPath = path[..k].to_vec();
        let Some(item) = path.get(k) else {
            return Some(file);
        };
        let f = &self.files[&file];
        if f.facade && !self.defines(&file, item) {
            let (leaves, _) = uses(&f.code);
            for (is_pub, leaf) in leaves {
                if !is_pub {
                    continue;
                }
                let last = leaf.last().map(String::as_str);
                let glob = last == Some("*");
                if last == Some(item.as_str()) || glob {
                    let target = if glob {
                        &leaf[..leaf.len() - 1]
                    } else {
                        &leaf[..]
                    };
                    if let Some(abs) = self.absolute(&file, target) {
                        let mut full = abs;
                        if glob {
                            full.push(item.clone());
                        }
                        if let Some(r) = self.resolve(&full, depth + 1) {
                            if !glob || self.defines(&r, item) {
                                return Some(r);
                            }
                        }
                    }
                }
            }
        }
        Some(file)
    }

    fn edges(&self) -> BTreeMap<ModPath, BTreeSet<ModPath>> {
        let mut edges = BTreeMap::new();
        for (m, f) in &self.files {
            let (leaves, rest) = uses(&f.code);
            let mut to = BTreeSet::new();
            let wanted = leaves
                .into_iter()
                .filter(|(is_pub, _)| !(*is_pub && f.facade))
                .map(|(_, l)| l)
                .chain(code_paths(&rest, &f.children));
            for segs in wanted {
                if let Some(abs) = self.absolute(m, &segs) {
                    let abs: ModPath = abs.into_iter().filter(|s| s != "*").collect();
                    if let Some(target) = self.resolve(&abs, 0) {
                        if &target != m {
                            to.insert(target);
                        }
                    }
                }
            }
            edges.insert(m.clone(), to);
        }
        edges
    }
}

/// Strongly connected components with more than one file.
fn cycles(edges: &BTreeMap<ModPath, BTreeSet<ModPath>>) -> Vec<Vec<ModPath>> {
    struct Tarjan<'a> {
        edges: &'a BTreeMap<ModPath, BTreeSet<ModPath>>,
        index: BTreeMap<&'a ModPath, usize>,
        low: BTreeMap<&'a ModPath, usize>,
        stack: Vec<&'a ModPath>,
        on: BTreeSet<&'a ModPath>,
        out: Vec<Vec<ModPath>>,
    }
    impl<'a> Tarjan<'a> {
        fn visit(&mut self, v: &'a ModPath) {
            let i = self.index.len();
            self.index.insert(v, i);
            self.low.insert(v, i);
            self.stack.push(v);
            self.on.insert(v);
            for w in &self.edges[v] {
                if !self.index.contains_key(w) {
                    self.visit(w);
                    let lw = self.low[w];
                    let lv = self.low.get_mut(v).expect("visited");
                    *lv = (*lv).min(lw);
                } else if self.on.contains(w) {
                    let iw = self.index[w];
                    let lv = self.low.get_mut(v).expect("visited");
                    *lv = (*lv).min(iw);
                }
            }
            if self.low[v] == self.index[v] {
                let mut comp = Vec::new();
                loop {
                    let w = self.stack.pop().expect("on the stack");
                    self.on.remove(w);
                    comp.push(w.clone());
                    if w == v {
                        break;
                    }
                }
                if comp.len() > 1 {
                    comp.sort();
                    self.out.push(comp);
                }
            }
        }
    }
    let mut t = Tarjan {
        edges,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on: BTreeSet::new(),
        out: Vec::new(),
    };
    for v in edges.keys() {
        if !t.index.contains_key(v) {
            t.visit(v);
        }
    }
    t.out
}

fn roots() -> Vec<PathBuf> {
    let ws = workspace();
    let mut out = Vec::new();
    for krate in ["protocol", "onboard", "ground", "sitl", "firmware", "tests"] {
        let src = ws.join(krate).join("src");
        for root in ["lib.rs", "main.rs"] {
            if src.join(root).exists() {
                out.push(src.join(root));
            }
        }
        if let Ok(bins) = fs::read_dir(src.join("bin")) {
            for b in bins.flatten() {
                if b.path().extension().is_some_and(|e| e == "rs") {
                    out.push(b.path());
                }
            }
        }
    }
    out
}

fn describe(c: &Crate, comp: &[ModPath], edges: &BTreeMap<ModPath, BTreeSet<ModPath>>) -> String {
    let name = |m: &ModPath| c.files[m].path.display().to_string();
    let mut s = String::new();
    for v in comp {
        for w in &edges[v] {
            if comp.contains(w) {
                s.push_str(&format!("\n    {} -> {}", name(v), name(w)));
            }
        }
    }
    s
}

#[test]
fn no_two_files_of_a_crate_import_each_other() {
    let mut found = Vec::new();
    let mut files = 0;
    for root in roots() {
        let c = load_crate(&root);
        files += c.files.len();
        let edges = c.edges();
        for comp in cycles(&edges) {
            found.push(describe(&c, &comp, &edges));
        }
    }
    assert!(
        files > 100,
        "read only {files} files: is the workspace where the test thinks?"
    );
    assert!(found.is_empty(), "import cycles:{}", found.join("\n  ---"));
}

/// The checker finds what it is meant to find, on sources written here.
#[test]
fn the_checker_sees_use_paths_facades_and_test_modules() {
    let dir = std::env::temp_dir().join(format!("import-cycles-{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(dir.join("m")).expect("temp dir");
    let write = |p: &str, s: &str| fs::write(dir.join(p), s).expect("write");
    write("lib.rs", "mod a;\nmod b;\nmod m;\npub use a::A;\n");
    // a -> b through a facade re-export and a plain path; b -> a in code.
    write(
        "a.rs",
        "use crate::m::Deep;\npub struct A;\nfn f() { crate::b::g(); }\n",
    );
    write(
        "b.rs",
        "pub fn g() { let _ = crate::A; }\n#[cfg(test)]\nmod tests { use crate::m::*; }\n",
    );
    write("m/mod.rs", "mod deep;\npub use deep::Deep;\n");
    write(
        "m/deep.rs",
        "pub struct Deep;\n// crate::a::A in a comment\nconst S: &str = \"crate::b\";\n",
    );
    let c = load_crate(&dir.join("lib.rs"));
    let edges = c.edges();
    let p = |s: &str| -> ModPath {
        s.split('/')
            .filter(|x| !x.is_empty())
            .map(String::from)
            .collect()
    };
    assert_eq!(edges[&p("a")], BTreeSet::from([p("b"), p("m/deep")]));
    assert_eq!(
        edges[&p("b")],
        BTreeSet::from([p("a")]),
        "through the facade to a.rs"
    );
    assert!(
        edges[&p("m/deep")].is_empty(),
        "comments and strings are not paths"
    );
    assert!(
        edges[&p("")].is_empty(),
        "a facade's pub use is not an edge"
    );
    assert_eq!(cycles(&edges), vec![vec![p("a"), p("b")]]);
    let _ = fs::remove_dir_all(&dir);
}
