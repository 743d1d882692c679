//! Keys that moved to the section of their concept, and the old spellings still read.
//!
//! δ is a remodelling parameter and ε_w, its ramp and its relaxation are the purse
//! string's, but they used to sit under `[material]` and `[effects]`. Configuration files,
//! sweeps, `--set` assignments and the `config` table of a stored `summary.toml` written
//! with the old keys are read as if they used the new ones, silently: the configuration
//! is the same, so is the run's identity (a sweep reads its finished runs back whichever
//! spelling either side used), and a stored run has no one to warn. Writing always uses
//! the new keys. Giving a key under both spellings is an error naming both.

use super::ConfigError;

/// `(old key, key now)`.
pub const MOVED_KEYS: [(&str, &str); 4] = [
    ("material.delta", "remodel.delta"),
    ("material.eps_w", "purse_string.eps_w"),
    ("effects.purse_ramp_time", "purse_string.ramp_time"),
    ("effects.purse_relax_rate", "purse_string.relax_rate"),
];

/// The key as it is spelt now: `key` itself unless it is an old spelling.
pub fn current_key(key: &str) -> &str {
    MOVED_KEYS
        .iter()
        .find(|(old, _)| *old == key)
        .map_or(key, |(_, new)| new)
}

/// Moves every old key of a configuration table to its place now; true when one moved.
/// A section that is not a table is left for deserialisation to report.
pub fn move_old_keys(root: &mut toml::Table) -> Result<bool, ConfigError> {
    let mut moved = false;
    for (old, new) in MOVED_KEYS {
        let (old_section, old_field) = old.split_once('.').expect("dotted");
        let (new_section, new_field) = new.split_once('.').expect("dotted");
        let Some(value) = root
            .get_mut(old_section)
            .and_then(toml::Value::as_table_mut)
            .and_then(|t| t.remove(old_field))
        else {
            continue;
        };
        let section = root
            .entry(new_section)
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let Some(section) = section.as_table_mut() else {
            // Put it back: deserialisation names the section that is not a table.
            root[old_section]
                .as_table_mut()
                .expect("read above")
                .insert(old_field.to_owned(), value);
            continue;
        };
        if section.contains_key(new_field) {
            return Err(ConfigError::MovedTwice { old, new });
        }
        section.insert(new_field.to_owned(), value);
        moved = true;
    }
    Ok(moved)
}

/// Errors when a list of assignments sets a moved key under both spellings (which one
/// won would depend on their order).
pub fn check_spelt_once<'a>(
    keys: impl Iterator<Item = &'a str> + Clone,
) -> Result<(), ConfigError> {
    for (old, new) in MOVED_KEYS {
        if keys.clone().any(|k| k == old) && keys.clone().any(|k| k == new) {
            return Err(ConfigError::MovedTwice { old, new });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn old_keys_move_and_both_spellings_are_refused() {
        let mut t: toml::Table = toml::from_str(
            "[material]\nk_v = 3.0\ndelta = 0.2\n[effects]\ndrag = 1.0\npurse_relax_rate = 0.1\n",
        )
        .unwrap();
        assert!(move_old_keys(&mut t).unwrap());
        assert_eq!(t["remodel"]["delta"].as_float(), Some(0.2));
        assert_eq!(t["purse_string"]["relax_rate"].as_float(), Some(0.1));
        assert!(t["material"].get("delta").is_none());
        assert_eq!(t["material"]["k_v"].as_float(), Some(3.0));
        assert!(!move_old_keys(&mut t).unwrap(), "nothing left to move");

        let mut both: toml::Table =
            toml::from_str("[material]\neps_w = 3.0\n[purse_string]\neps_w = 2.0\n").unwrap();
        let e = move_old_keys(&mut both).unwrap_err().to_string();
        assert!(
            e.contains("material.eps_w") && e.contains("purse_string.eps_w"),
            "{e}"
        );
    }

    #[test]
    fn current_key_maps_only_old_spellings() {
        assert_eq!(current_key("material.delta"), "remodel.delta");
        assert_eq!(current_key("material.k_v"), "material.k_v");
        assert_eq!(current_key("remodel.delta"), "remodel.delta");
    }
}
