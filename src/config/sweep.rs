//! Parameter sweeps: a base configuration and one or two keys with lists of values,
//! expanded into the validated configurations of their cartesian product.

use super::template::render_value;
use super::{check_key, current_key, move_old_keys, resolve_path, Config, ConfigError, PATH_KEYS};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// One run of a sweep: the assignments that define it, and its configuration.
pub type SweepRun = (Vec<(String, toml::Value)>, Config);

/// A sweep file:
/// ```toml
/// name = "fig11"
/// base_file = "base.toml"   # or an inline [base] table, not both
/// [[parameter]]
/// key = "material.k_d"
/// values = [0.1, 0.2, 0.4]
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Names the sweep, e.g. its output directory; no path separators.
    pub name: String,
    /// Path of a base configuration file (TOML key `base_file`). `SweepSpec::from_file`
    /// makes a relative path relative to the sweep file.
    #[serde(rename = "base_file", default, skip_serializing_if = "Option::is_none")]
    pub base: Option<String>,
    /// Inline base configuration (TOML table `[base]`), over the defaults.
    #[serde(rename = "base", default, skip_serializing_if = "Option::is_none")]
    pub base_inline: Option<Config>,
    /// One or two swept keys (TOML `[[parameter]]`); the first varies slowest.
    #[serde(rename = "parameter", default)]
    pub parameters: Vec<SweepParam>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepParam {
    /// Dotted configuration key, e.g. `material.k_v`.
    pub key: String,
    /// Values in run order; any TOML type the key accepts.
    pub values: Vec<toml::Value>,
}

/// `material.k_d = 0.1, material.k_v = 2.0`, as used in messages.
pub fn describe_assignments(assignments: &[(String, toml::Value)]) -> String {
    let parts: Vec<String> = assignments
        .iter()
        .map(|(k, v)| format!("{k} = {}", render_value(v)))
        .collect();
    parts.join(", ")
}

/// Equal as configuration values: `1` and `1.0` set a float key to the same number.
fn same_value(a: &toml::Value, b: &toml::Value) -> bool {
    use toml::Value::{Float, Integer};
    match (a, b) {
        (Integer(i), Float(f)) | (Float(f), Integer(i)) => *i as f64 == *f,
        _ => a == b,
    }
}

impl SweepSpec {
    /// Parses a sweep and checks its structure (not yet the configurations of its runs);
    /// an inline `[base]` may use the old spellings of moved keys (config/moved.rs).
    pub fn from_toml_str(s: &str) -> Result<SweepSpec, ConfigError> {
        let parse = |source| ConfigError::Parse { source };
        let mut table: toml::Table = toml::from_str(s).map_err(parse)?;
        let moved = match table.get_mut("base").and_then(toml::Value::as_table_mut) {
            Some(base) => move_old_keys(base)?,
            None => false,
        };
        let spec: SweepSpec = if moved {
            table.try_into().map_err(parse)?
        } else {
            // From the text, so that a type error names its line.
            toml::from_str(s).map_err(parse)?
        };
        spec.check()?;
        Ok(spec)
    }

    /// Reads a sweep file; a relative `base_file` is taken relative to its directory.
    pub fn from_file(path: impl AsRef<Path>) -> Result<SweepSpec, ConfigError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_owned(),
            source,
        })?;
        let mut spec = SweepSpec::from_toml_str(&text).map_err(|e| ConfigError::File {
            path: path.to_owned(),
            source: Box::new(e),
        })?;
        // Paths are relative to the file that names them: here, the sweep file.
        let dir = path.parent().unwrap_or(Path::new(""));
        if let Some(base) = &spec.base {
            spec.base = Some(resolve_path(dir, base));
        }
        if let Some(inline) = spec.base_inline.as_mut() {
            inline.resolve_paths(dir);
        }
        for p in spec.parameters.iter_mut() {
            if PATH_KEYS.contains(&p.key.as_str()) {
                for v in p.values.iter_mut() {
                    if let toml::Value::String(s) = v {
                        if !s.is_empty() {
                            *s = resolve_path(dir, s);
                        }
                    }
                }
            }
        }
        Ok(spec)
    }

    /// Structural checks: a usable name, at most one base, one or two distinct known keys,
    /// each with a non-empty list of distinct values.
    pub fn check(&self) -> Result<(), ConfigError> {
        let err = |m: String| Err(ConfigError::Sweep(m));
        if self.name.trim().is_empty() || self.name.contains(['/', '\\']) {
            return err(format!(
                "name = {:?} must be non-empty without path separators",
                self.name
            ));
        }
        if self.base.is_some() && self.base_inline.is_some() {
            return err("give either base_file or a [base] table, not both".to_owned());
        }
        match self.parameters.len() {
            1 | 2 => {}
            0 => return err("no [[parameter]] given (one or two are needed)".to_owned()),
            n => return err(format!("{n} parameters given, at most 2 are supported")),
        }
        for (i, p) in self.parameters.iter().enumerate() {
            check_key(&p.key)?;
            let same_key = |q: &SweepParam| current_key(&q.key) == current_key(&p.key);
            if self.parameters[..i].iter().any(same_key) {
                return err(format!("parameter {} is given twice", p.key));
            }
            if p.values.is_empty() {
                return err(format!("parameter {} has an empty list of values", p.key));
            }
            for (j, v) in p.values.iter().enumerate() {
                if p.values[..j].iter().any(|w| same_value(v, w)) {
                    return err(format!(
                        "parameter {} repeats the value {}",
                        p.key,
                        render_value(v)
                    ));
                }
            }
        }
        Ok(())
    }

    /// The validated base configuration: the inline table, the base file, or the default.
    pub fn base_config(&self) -> Result<Config, ConfigError> {
        match (&self.base_inline, &self.base) {
            (Some(inline), _) => {
                inline.validate()?;
                Ok(inline.clone())
            }
            (None, Some(path)) => Config::from_file(path),
            (None, None) => Ok(Config::default()),
        }
    }

    /// Every run, the first parameter varying slowest; fails on the first invalid run,
    /// naming its assignments.
    pub fn runs(&self) -> Result<Vec<SweepRun>, ConfigError> {
        self.check()?;
        let base = self.base_config()?;
        let mut combos: Vec<Vec<(String, toml::Value)>> = vec![Vec::new()];
        for p in &self.parameters {
            combos = combos
                .into_iter()
                .flat_map(|prefix| {
                    p.values.iter().map(move |v| {
                        let mut c = prefix.clone();
                        c.push((p.key.clone(), v.clone()));
                        c
                    })
                })
                .collect();
        }
        combos
            .into_iter()
            .map(|assignments| {
                // All keys are set before validating, so a joint sweep (e.g. rings and
                // wound radius) is judged on its final combination only.
                let config = base
                    .with_values(&assignments)
                    .map_err(|e| ConfigError::SweepRun {
                        assignment: describe_assignments(&assignments),
                        source: Box::new(e),
                    })?;
                Ok((assignments, config))
            })
            .collect()
    }
}
