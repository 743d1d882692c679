//! The core crate is the layer others build on (issue 22, item 1): it depends on the element
//! and material crates and the numerical crates only, serde behind its feature, so that a
//! user of just the core does not compile the application's command line, pictures or
//! configuration crates. A guard on the manifest: a new dependency here is a decision to
//! take in docs/FRAMEWORK.md, not a line slipped in.

use std::collections::BTreeMap;

/// The `[dependencies]` table of the core's manifest: each crate's name and whether it is
/// optional. Written for this manifest's shape (one `name = …` or `name.workspace = …`
/// per line).
fn dependencies() -> BTreeMap<String, bool> {
    let manifest = include_str!("../Cargo.toml");
    let mut in_table = false;
    let mut out = BTreeMap::new();
    for line in manifest.lines().map(str::trim) {
        if line.starts_with('[') {
            in_table = line == "[dependencies]";
            continue;
        }
        if !in_table || line.is_empty() || line.starts_with('#') {
            continue;
        }
        let (name, spec) = line.split_once('=').expect("a `name = spec` line");
        let optional = spec.replace(' ', "").contains("optional=true");
        // `nalgebra.workspace = true` names the crate before the dot.
        let name = name.split('.').next().unwrap_or(name).trim();
        out.insert(name.to_string(), optional);
    }
    out
}

#[test]
fn the_core_depends_on_the_numerical_crates_only() {
    let deps = dependencies();
    // rayon (parallel assembly) is faer's own dependency, so it adds no crate to a build.
    let allowed = [
        "epimech-elements",
        "epimech-materials",
        "faer",
        "nalgebra",
        "rayon",
        "sprs",
        "thiserror",
    ];
    for (name, optional) in &deps {
        if name == "serde" {
            assert!(
                optional,
                "serde must stay behind the core's optional feature"
            );
        } else {
            assert!(
                allowed.contains(&name.as_str()),
                "core/Cargo.toml depends on `{name}`, outside the core's layer"
            );
        }
    }
    for name in ["epimech-elements", "epimech-materials", "faer", "nalgebra"] {
        assert!(
            deps.contains_key(name),
            "{name} missing: the manifest was not read"
        );
    }
}
