//! A run's folder as its files, to compare two runs byte for byte.

use std::collections::BTreeMap;
use std::path::Path;

/// Every file under `dir` by relative path, `summary.toml` without its wall time.
pub fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = files_with_summary(dir);
    if let Some(bytes) = out.get_mut("summary.toml") {
        let text = String::from_utf8(std::mem::take(bytes)).unwrap();
        let kept: Vec<&str> = text
            .lines()
            .filter(|l| !l.starts_with("wall_time_s"))
            .collect();
        *bytes = kept.join("\n").into_bytes();
    }
    out
}

/// Every file under `dir` by relative path.
fn files_with_summary(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                todo.push(p);
                continue;
            }
            let name = p.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
            out.insert(name, std::fs::read(&p).unwrap());
        }
    }
    out
}

/// Asserts that the two folders hold the same files, byte for byte.
pub fn assert_same_files(got: &Path, want: &Path, what: &str) {
    let (g, w) = (files(got), files(want));
    assert_eq!(
        g.keys().collect::<Vec<_>>(),
        w.keys().collect::<Vec<_>>(),
        "{what}: the file names differ"
    );
    for (name, bytes) in &w {
        assert!(g[name] == *bytes, "{what}: {name} differs");
    }
}
