//! Embeds a stamp of the build (`EPIMECH_BUILD`, and `EPIMECH_GIT` when git knows the
//! revision), so that a checkpoint written by another build is refused: the digest of
//! every source file of the crates whose code decides a run's results (their `src/`, the
//! manifests and `Cargo.lock`), whatever git says (an uncommitted change is another build).

use std::path::{Path, PathBuf};

#[path = "src/digest.rs"]
#[allow(dead_code)]
mod digest;

/// The crates' sources and manifests, relative to this manifest.
const SOURCES: [&str; 12] = [
    "src",
    "materials/src",
    "elements/src",
    "core/src",
    "model/src",
    "Cargo.toml",
    "materials/Cargo.toml",
    "elements/Cargo.toml",
    "core/Cargo.toml",
    "model/Cargo.toml",
    "Cargo.lock",
    "build.rs",
];

fn main() {
    let root = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("set by cargo"));
    let mut files = Vec::new();
    for s in SOURCES {
        let p = root.join(s);
        println!("cargo:rerun-if-changed={}", p.display());
        collect(&p, &mut files);
    }
    files.sort();
    let mut h = digest::FNV_START;
    for f in &files {
        let name = f
            .strip_prefix(&root)
            .unwrap_or(f)
            .to_string_lossy()
            .into_owned();
        h = digest::extend(h, name.as_bytes());
        h = digest::extend(h, &std::fs::read(f).unwrap_or_default());
    }
    println!("cargo:rustc-env=EPIMECH_BUILD=src-{h:016x}");
    let git = std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .current_dir(&root)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned())
        .unwrap_or_default();
    println!("cargo:rustc-env=EPIMECH_GIT={git}");
}

/// The Rust sources under `p` (`p` itself if it is a file).
fn collect(p: &Path, out: &mut Vec<PathBuf>) {
    if p.is_file() {
        out.push(p.to_path_buf());
        return;
    }
    let Ok(entries) = std::fs::read_dir(p) else {
        return;
    };
    for e in entries.flatten() {
        let path = e.path();
        let name = e.file_name().to_string_lossy().into_owned();
        if path.is_dir() {
            collect(&path, out);
        } else if name.ends_with(".rs") {
            out.push(path);
        }
    }
}
