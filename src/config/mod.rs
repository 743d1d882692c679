//! Run configuration of the `epimech` program: one TOML file with a section per concern.
//!
//! Every section carries `#[serde(default)]`, so a partial file only states what differs
//! from [`Config::default`] (paper Table 1 plus our numerical choices), and
//! `deny_unknown_fields`, so a misspelt key is an error rather than a silently ignored
//! setting. Loading always validates; nothing is ever clamped into range.
//!
//! Optional paths are TOML strings in which `""` means "none": TOML has no null, and an
//! absent key means "default", which for `output.data_file` is a path.
//!
//! One rule for relative paths: they are relative to the file that names them. A
//! configuration file's `tissue.centres_file` and `output.data_file` are relative to that
//! file ([`Config::from_file`]), a sweep's `base_file`, `[base]` paths and swept path
//! values to the sweep file, and `--set` values to the working directory (the command
//! line names them). Loading makes them absolute, so the `config.toml` a run writes
//! into its folder reads back the same files from anywhere. The default data file
//! ([`DEFAULT_DATA_FILE`], `"embedded"`) is not a path: it names the measured series
//! compiled into the program, so it is never resolved.

mod error;
mod moved;
mod size;
mod sweep;
mod template;
mod validate;

pub use error::ConfigError;
pub use moved::{current_key, move_old_keys, MOVED_KEYS};
pub use size::{SizeEstimate, BYTES_PER_NODE, DEFAULT_MAX_CELLS, HARD_MAX_NODES};
pub use sweep::{describe_assignments, SweepParam, SweepRun, SweepSpec};
pub use template::default_toml;
pub use validate::TissueExtent;

use serde::{Deserialize, Serialize};
use std::path::Path;

/// The default `output.data_file`: the measured series compiled into the program
/// ([`crate::data::EMBEDDED`]), so that neither a run nor its identity depends on where
/// the program was built.
pub const DEFAULT_DATA_FILE: &str = crate::data::EMBEDDED;

/// The keys whose values are paths, resolved by [`Config::resolve_paths`].
pub const PATH_KEYS: [&str; 2] = ["tissue.centres_file", "output.data_file"];

/// Everything a run needs besides the measured data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub tissue: TissueConfig,
    pub material: MaterialConfig,
    pub wound: WoundConfig,
    pub boundary: BoundaryConfig,
    pub remodel: RemodelConfig,
    pub purse_string: PurseStringConfig,
    pub protocol: ProtocolConfig,
    pub solver: SolverConfig,
    pub output: OutputConfig,
    pub effects: EffectsConfig,
}

/// How the initial cell centres are laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum TissueShape {
    /// Hexagonal rings of cells around a centre cell at the origin.
    #[default]
    Disc,
    /// The cells of the same lattice within the circle of the disc's area: a round
    /// patch, whose outline is the far field's circular rim (docs/MODEL.md §2b).
    Round,
    /// `nx` cells per row (spacing `cell_size`), `ny` rows (spacing `cell_size·√3/2`),
    /// alternate rows offset by half a cell, centred on the origin.
    Rectangle,
}

/// Initial geometry. Lengths are in units of the length scale in which `cell_size` is
/// given (1.0 by default, i.e. lengths in cell sizes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TissueConfig {
    pub shape: TissueShape,
    /// Disc: rings of cells around the centre cell, 1 + 3r(r+1) cells.
    pub rings: usize,
    /// Rectangle: cells per row.
    pub nx: usize,
    /// Rectangle: rows.
    pub ny: usize,
    /// Centre-to-centre spacing of the initial lattice [length].
    pub cell_size: f64,
    /// Random displacement of each centre as a fraction of `cell_size`, 0 ≤ j < 0.5 so
    /// that the lattice cannot fold.
    pub jitter: f64,
    /// Seed of the jitter random-number generator.
    pub seed: u64,
    /// CSV of cell centres (x,y) [length]; when set it overrides `shape`.
    #[serde(with = "opt_path")]
    pub centres_file: Option<String>,
    /// Appendix A parameter α: secondary boundary vertices per unit arc length [1/length].
    pub boundary_arc_vertices: f64,
    /// Refuse a tissue with more cells (or boundary vertices) than this: a typo must not
    /// cost hours and gigabytes. Raise it to run a large tissue on purpose.
    pub max_cells: usize,
}

impl Default for TissueConfig {
    fn default() -> Self {
        Self {
            shape: TissueShape::Disc,
            rings: 10,
            nx: 20,
            ny: 18,
            cell_size: 1.0,
            jitter: 0.0,
            seed: 1,
            centres_file: None,
            boundary_arc_vertices: 1.0,
            max_cells: DEFAULT_MAX_CELLS,
        }
    }
}

/// Constitutive parameters, paper Table 1: the model's own type (one source for both).
pub type MaterialConfig = crate::model::MaterialParams;

/// The ablated region (a circle): the model's own type.
pub type WoundConfig = crate::model::protocol::WoundParams;

/// Condition on the outer edge of the tissue: the model's own type (docs/MODEL.md §2b).
pub use crate::model::{FarFieldLoad, FarFieldModuliFrom, FarFieldRim, OuterBoundary};

/// The `[boundary]` section: the model's own type.
pub type BoundaryConfig = crate::model::BoundaryParams;

/// Time stepping of the wound protocol (preconditioning, ablation, recoil, closure):
/// the model's own type.
pub type ProtocolConfig = crate::model::protocol::ProtocolParams;

/// Newton–Raphson controls: the model's own type (its defaults are the Newton driver's).
pub type SolverConfig = crate::model::protocol::SolverParams;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// Snapshot every this many steps (0 = none).
    pub snapshot_every: usize,
    /// Write `checkpoint.cbor` after the first step that ends this many seconds of wall
    /// time after the last one (0 = only on Ctrl-C), for `epimech run --resume`.
    pub checkpoint_every_s: f64,
    pub vtk: bool,
    pub pictures: bool,
    /// Measured A(t) overlaid on the A(t) plot; a missing file is a warning only, so that
    /// a run never fails for want of a figure.
    #[serde(with = "opt_path")]
    pub data_file: Option<String>,
    /// Write `closure.gif`, the run after ablation as an animation.
    pub movie: bool,
    /// Frames of `closure.gif` (fewer if the run has fewer steps).
    pub movie_frames: usize,
    /// Size of `closure.gif` [pixels].
    pub movie_width: u32,
    pub movie_height: u32,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            snapshot_every: 30,
            checkpoint_every_s: 300.0,
            vtk: true,
            pictures: true,
            data_file: Some(DEFAULT_DATA_FILE.to_owned()),
            movie: true,
            movie_frames: 40,
            movie_width: 480,
            movie_height: 480,
        }
    }
}

/// The topology changes (δ and the readings the paper leaves open): the model's own type.
pub type RemodelConfig = crate::model::RemodelParams;

/// The purse string (ε_w, its ramp and its relaxation): the model's own type.
pub type PurseStringConfig = crate::model::PurseStringParams;

/// Candidate extensions beyond the paper's model (all off by default): the model's own
/// type.
pub type EffectsConfig = crate::model::protocol::EffectsParams;

impl Config {
    /// Parses a (possibly partial) configuration and validates it; old spellings of
    /// moved keys are read as the new ones (config/moved.rs).
    pub fn from_toml_str(s: &str) -> Result<Config, ConfigError> {
        let parse = |source| ConfigError::Parse { source };
        let mut table: toml::Table = toml::from_str(s).map_err(parse)?;
        let config: Config = if move_old_keys(&mut table)? {
            table.try_into().map_err(parse)?
        } else {
            // From the text, so that a type error names its line.
            toml::from_str(s).map_err(parse)?
        };
        config.validate()?;
        Ok(config)
    }

    /// A configuration table as stored (a run's `summary.toml`), old spellings read as
    /// the new ones; not validated (it was when the run was made).
    pub fn from_table(mut table: toml::Table) -> Result<Config, ConfigError> {
        move_old_keys(&mut table)?;
        table
            .try_into()
            .map_err(|source| ConfigError::Parse { source })
    }

    /// Reads, parses and validates a configuration file; errors carry the path.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Config, ConfigError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_owned(),
            source,
        })?;
        let mut config = Config::from_toml_str(&text).map_err(|e| ConfigError::File {
            path: path.to_owned(),
            source: Box::new(e),
        })?;
        config.resolve_paths(path.parent().unwrap_or(Path::new("")));
        Ok(config)
    }

    /// Makes every relative path absolute, taking it relative to `base` (the directory
    /// of the file that named it, `""` for the working directory).
    pub fn resolve_paths(&mut self, base: &Path) {
        let data = self
            .output
            .data_file
            .as_mut()
            .filter(|p| p.as_str() != crate::data::EMBEDDED);
        for p in [self.tissue.centres_file.as_mut(), data]
            .into_iter()
            .flatten()
        {
            *p = resolve_path(base, p);
        }
    }

    /// The configuration as plain TOML (no comments); parses back to `self`.
    pub fn to_toml_string(&self) -> Result<String, ConfigError> {
        self.validate_representable()?;
        toml::to_string(self).map_err(|e| ConfigError::Serialise(e.to_string()))
    }

    /// Every settable dotted key, e.g. `material.k_v`, sorted.
    pub fn keys() -> Vec<String> {
        leaf_keys(&default_value())
    }

    /// A copy with one dotted key set to `value`, validated. Integers are accepted for
    /// floating-point keys; the reverse is a type error, not a rounding.
    pub fn with_value(&self, key: &str, value: toml::Value) -> Result<Config, ConfigError> {
        self.with_values(&[(key.to_owned(), value)])
    }

    /// A copy with several keys set, validated once all are set, so that only the final
    /// combination has to be admissible.
    pub fn with_values(
        &self,
        assignments: &[(String, toml::Value)],
    ) -> Result<Config, ConfigError> {
        self.validate_representable()?;
        moved::check_spelt_once(assignments.iter().map(|(k, _)| k.as_str()))?;
        let mut root =
            toml::Value::try_from(self).map_err(|e| ConfigError::Serialise(e.to_string()))?;
        for (key, value) in assignments {
            check_key(key)?;
            let (section, field) = current_key(key)
                .split_once('.')
                .expect("checked by check_key");
            root.get_mut(section)
                .and_then(toml::Value::as_table_mut)
                .expect("every section serialises as a table")
                .insert(field.to_owned(), value.clone());
            // Deserialising after each key pins a type error on the key that caused it.
            root.clone()
                .try_into::<Config>()
                .map_err(|e| ConfigError::Override {
                    key: key.clone(),
                    value: template::render_value(value),
                    message: e.message().trim().to_owned(),
                })?;
        }
        let config: Config = root
            .try_into()
            .expect("each override was deserialised above");
        config.validate()?;
        Ok(config)
    }

    /// Applies a command-line assignment `key=value`, the value written as in TOML
    /// (`material.k_v=4`, `boundary.outer="free"`). A value that is not valid TOML is
    /// taken as a bare string so that `boundary.outer=free` works from a shell.
    pub fn with_assignment(&self, assignment: &str) -> Result<Config, ConfigError> {
        let (key, value) = parse_assignment(assignment)?;
        self.with_value(&key, value)
    }
}

/// `path` made absolute relative to `base`; unchanged if already absolute, or if the
/// working directory is unknown (then it stays relative to it, which is what it meant).
pub fn resolve_path(base: &Path, path: &str) -> String {
    let joined = base.join(path);
    std::path::absolute(&joined)
        .unwrap_or(joined)
        .to_string_lossy()
        .into_owned()
}

/// Splits `key=value` into the key and its TOML value (see [`Config::with_assignment`]).
pub fn parse_assignment(assignment: &str) -> Result<(String, toml::Value), ConfigError> {
    let Some((key, raw)) = assignment.split_once('=') else {
        return Err(ConfigError::Override {
            key: assignment.trim().to_owned(),
            value: String::new(),
            message: "expected key=value".to_owned(),
        });
    };
    let (key, raw) = (key.trim(), raw.trim());
    let value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) if t.len() == 1 => t.remove("v").expect("one key parsed"),
        _ => toml::Value::String(raw.to_owned()),
    };
    Ok((key.to_owned(), value))
}

/// Errors unless `key` names a leaf of the configuration (or an old spelling of one),
/// with the valid alternatives.
pub(crate) fn check_key(key: &str) -> Result<(), ConfigError> {
    let key = current_key(key);
    let root = default_value();
    let sections: Vec<&str> = root
        .as_table()
        .expect("config serialises as a table")
        .keys()
        .map(String::as_str)
        .collect();
    let unknown = |hint: String| ConfigError::UnknownKey {
        key: key.to_owned(),
        hint,
    };
    let Some((section, field)) = key.split_once('.') else {
        return Err(unknown(format!(
            "keys have the form section.field, sections: {}",
            sections.join(", ")
        )));
    };
    let Some(table) = root.get(section).and_then(toml::Value::as_table) else {
        return Err(unknown(format!("sections: {}", sections.join(", "))));
    };
    if !table.contains_key(field) {
        let fields: Vec<&str> = table.keys().map(String::as_str).collect();
        let moved: Vec<String> = MOVED_KEYS
            .iter()
            .filter(|(old, _)| old.split_once('.').is_some_and(|(s, _)| s == section))
            .map(|(old, new)| format!("{} (now {new})", &old[section.len() + 1..]))
            .collect();
        let also = if moved.is_empty() {
            String::new()
        } else {
            format!("; also read: {}", moved.join(", "))
        };
        return Err(unknown(format!(
            "keys of [{section}]: {}{also}",
            fields.join(", ")
        )));
    }
    Ok(())
}

fn default_value() -> toml::Value {
    toml::Value::try_from(Config::default()).expect("the default configuration serialises")
}

/// Dotted paths of the non-table values, two levels deep as the sections are.
fn leaf_keys(root: &toml::Value) -> Vec<String> {
    let mut keys = Vec::new();
    for (section, table) in root.as_table().expect("config serialises as a table") {
        for field in table
            .as_table()
            .expect("sections serialise as tables")
            .keys()
        {
            keys.push(format!("{section}.{field}"));
        }
    }
    // toml's map order depends on its `preserve_order` feature; sort for determinism.
    keys.sort();
    keys
}

/// `Option<String>` as a TOML string where `""` is `None`, so that `None` survives a
/// round trip through TOML instead of falling back to the default.
mod opt_path {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &Option<String>, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(v.as_deref().unwrap_or(""))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<String>, D::Error> {
        let s = String::deserialize(d)?;
        Ok((!s.is_empty()).then_some(s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_section_dot_field() {
        let keys = Config::keys();
        assert!(keys.contains(&"material.k_v".to_owned()));
        assert!(keys.contains(&"tissue.centres_file".to_owned()));
        assert!(keys.iter().all(|k| k.matches('.').count() == 1));
    }

    #[test]
    fn embedded_data_is_not_resolved_but_a_file_is() {
        let mut c = Config::default();
        c.resolve_paths(Path::new("/elsewhere"));
        assert_eq!(c.output.data_file.as_deref(), Some(crate::data::EMBEDDED));
        c.output.data_file = Some("./embedded".into());
        c.resolve_paths(Path::new("/elsewhere"));
        assert_eq!(c.output.data_file.as_deref(), Some("/elsewhere/embedded"));
    }

    #[test]
    fn none_path_survives_an_override() {
        let mut c = Config::default();
        c.output.data_file = None;
        let d = c.with_value("material.k_v", 3.0.into()).unwrap();
        assert_eq!(d.output.data_file, None);
    }

    #[test]
    fn assignment_parses_bare_strings_and_numbers() {
        let (k, v) = parse_assignment("boundary.outer = free").unwrap();
        assert_eq!((k.as_str(), v.as_str()), ("boundary.outer", Some("free")));
        let (_, v) = parse_assignment("material.k_v=4").unwrap();
        assert_eq!(v.as_integer(), Some(4));
    }
}
