//! The repository stands on its own and stays readable: no comment or document cites a file
//! outside it, no function of `src/` grows past about 80 lines unless a comment in it says
//! why it reads better whole (docs/ENGINE.md, "Where the code is"), and no large
//! `.safetensors` file joins the shipped set unannounced (docs/ASSETS.md, "What is committed").

use std::path::{Path, PathBuf};

const MAX_FN_LINES: usize = 80;
/// A function may say this (in a comment inside it) to be allowed to be longer.
const WHOLE: &str = "reads better whole";

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn files(dir: &Path, exts: &[&str], out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let p = e.path();
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if p.is_dir() {
            if !matches!(name, "target" | ".venv" | "fixtures" | "data" | ".git") {
                files(&p, exts, out);
            }
        } else if exts.iter().any(|x| name.ends_with(x)) {
            out.push(p);
        }
    }
}

/// `(first line, line count, name)` of every `fn` with a body in `text`, found by brace matching
/// on lines with string literals and `//` comments removed.
fn functions(text: &str) -> Vec<(usize, usize, String, bool)> {
    let lines: Vec<&str> = text.lines().collect();
    let code = |l: &str| -> String {
        let mut out = String::new();
        let mut in_str = false;
        let mut prev = ' ';
        let cs: Vec<char> = l.chars().collect();
        for (i, &c) in cs.iter().enumerate() {
            if !in_str && c == '/' && cs.get(i + 1) == Some(&'/') {
                break;
            }
            if c == '"' && prev != '\\' && !(prev == '\'' && cs.get(i + 1) == Some(&'\'')) {
                in_str = !in_str;
            } else if !in_str {
                out.push(c);
            }
            prev = if prev == '\\' && c == '\\' { ' ' } else { c };
        }
        out
    };
    let mut found = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        let t = code(l);
        let Some(at) = t.find("fn ") else { continue };
        let before = &t[..at];
        let head_ok = before.split_whitespace().all(|w| {
            matches!(w, "pub" | "const" | "unsafe" | "async" | "extern") || w.starts_with("pub(")
        });
        if !head_ok || t.trim_end().ends_with(';') {
            continue;
        }
        let name: String =
            t[at + 3..].chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
        let (mut depth, mut started, mut end) = (0i64, false, None);
        for (j, l2) in lines.iter().enumerate().skip(i) {
            let c2 = code(l2);
            if !started && c2.contains(';') && !c2.contains('{') {
                break; // a declaration without a body
            }
            for ch in c2.chars() {
                match ch {
                    '{' => {
                        depth += 1;
                        started = true;
                    }
                    '}' => depth -= 1,
                    _ => {}
                }
            }
            if started && depth == 0 {
                end = Some(j);
                break;
            }
        }
        if let Some(end) = end {
            let whole = lines[i..=end].iter().any(|l| l.contains(WHOLE));
            found.push((i + 1, end - i + 1, name, whole));
        }
    }
    found
}

#[test]
fn no_function_of_src_is_longer_than_80_lines_without_saying_why() {
    let mut paths = Vec::new();
    files(&root().join("src"), &[".rs"], &mut paths);
    assert!(paths.len() > 20, "src/ not found");
    let mut long = Vec::new();
    for p in &paths {
        let text = std::fs::read_to_string(p).unwrap();
        for (line, n, name, whole) in functions(&text) {
            if n > MAX_FN_LINES && !whole {
                long.push(format!("{}:{line} {name} ({n} lines)", p.display()));
            }
        }
    }
    assert!(long.is_empty(), "functions over {MAX_FN_LINES} lines:\n{}", long.join("\n"));
}

#[test]
fn the_measure_sees_long_functions() {
    let body: String = (0..90).map(|i| format!("    let x{i} = {i};\n")).collect();
    let text = format!("pub fn long() {{\n{body}}}\nfn short() {{ }}\n");
    let found = functions(&text);
    assert_eq!(found.len(), 2);
    assert_eq!((found[0].1, found[0].2.as_str()), (92, "long"));
    assert_eq!((found[1].1, found[1].2.as_str()), (1, "short"));
}

#[test]
fn nothing_cites_a_file_outside_the_repository() {
    let mut paths = Vec::new();
    for dir in ["src", "kernels", "tests", "benches", "examples", "docs", "tools"] {
        files(&root().join(dir), &[".rs", ".md", ".py", ".sh", ".toml"], &mut paths);
    }
    paths.push(root().join("README.md"));
    let this = root().join("tests/repository.rs");
    // spelled in pieces so that this file does not match itself
    let banned = [["SPEC", " §"].concat(), ["../", "shared"].concat(), ["WEIGHTS", ".md"].concat()];
    let mut bad = Vec::new();
    for p in paths.iter().filter(|p| **p != this) {
        let Ok(text) = std::fs::read_to_string(p) else { continue };
        for (i, l) in text.lines().enumerate() {
            if banned.iter().any(|b| l.contains(b.as_str())) {
                bad.push(format!("{}:{}: {}", p.display(), i + 1, l.trim()));
            }
        }
    }
    assert!(bad.is_empty(), "citations of files outside the repository:\n{}", bad.join("\n"));
}

/// Bytes above which a `.safetensors` file must be one of [`SHIPPED`].
const LARGE_BYTES: u64 = 1 << 20;

/// The shipped set (docs/ASSETS.md, "What is committed"): every `.safetensors` file above
/// [`LARGE_BYTES`] the repository may hold. A new shipped model replaces its file in place;
/// training pieces go to `tools/runs/` (ignored).
const SHIPPED: &[&str] = &[
    "weights/partdex-compact-wide.safetensors",
    "weights/partdex-compact-synth.safetensors",
    "weights/descriptions-minilm.safetensors",
    "weights/hand-standin-right.safetensors",
    "weights/dataset-wide-grasps.safetensors",
    "weights/eval-partial-wide/ground-truth.safetensors",
    "tests/fixtures/tiny-f32.safetensors",
    "tests/fixtures/hand-test.safetensors",
    "tests/fixtures/paper-request.safetensors",
    // legacy: the pieces of the default model's training, committed before the rule
    "weights/runs/wide-b0.01.safetensors",
    "weights/runs/wide-b0.2.safetensors",
    "weights/runs/wide-piece7.safetensors",
    "weights/runs/wide-piece8.safetensors",
    "weights/runs/wide-piece9.safetensors",
];

/// The repository's `.safetensors` files (relative paths): git's list when git can give it,
/// else every such file in the tree.
fn safetensors_files() -> Vec<String> {
    let git = std::process::Command::new("git")
        .args(["ls-files", "-z", "--", "*.safetensors"])
        .current_dir(root())
        .output();
    if let Some(out) = git.ok().filter(|o| o.status.success() && !o.stdout.is_empty()) {
        return out
            .stdout
            .split(|&b| b == 0)
            .filter(|p| !p.is_empty())
            .map(|p| String::from_utf8_lossy(p).into_owned())
            .collect();
    }
    let mut paths = Vec::new();
    files(root(), &[".safetensors"], &mut paths);
    paths
        .iter()
        .filter_map(|p| p.strip_prefix(root()).ok())
        .map(|p| p.display().to_string())
        .collect()
}

#[test]
fn no_new_large_safetensors_outside_the_shipped_set() {
    let all = safetensors_files();
    assert!(all.iter().any(|p| p == SHIPPED[0]), "the default model is not listed: {all:?}");
    let mut unlisted = Vec::new();
    for p in &all {
        let Ok(meta) = std::fs::metadata(root().join(p)) else { continue };
        if meta.len() > LARGE_BYTES && !SHIPPED.contains(&p.as_str()) {
            unlisted.push(format!("{p} ({} bytes)", meta.len()));
        }
    }
    assert!(
        unlisted.is_empty(),
        "large .safetensors files outside the shipped set (docs/ASSETS.md, \"What is \
         committed\"): {unlisted:?}"
    );
}
