//! Errors of loading, overriding and sweeping configurations.

use std::path::PathBuf;

/// Why a configuration could not be loaded or is not acceptable.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    #[error("cannot read {}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Malformed TOML, an unknown key or a wrong type; toml's message gives line and key.
    #[error("{source}")]
    Parse {
        #[source]
        source: toml::de::Error,
    },
    /// A value outside its admissible range.
    #[error("{key} = {value} {reason}")]
    Invalid {
        key: String,
        value: String,
        reason: String,
    },
    /// A key given under its old spelling and its new one (config/moved.rs).
    #[error("{old} and {new} are both given: {old} is the old spelling of {new}; give one")]
    MovedTwice {
        old: &'static str,
        new: &'static str,
    },
    #[error("unknown key `{key}`; {hint}")]
    UnknownKey { key: String, hint: String },
    /// An override whose value has the wrong type for its key.
    #[error("cannot set {key} = {value}: {message}")]
    Override {
        key: String,
        value: String,
        message: String,
    },
    /// Only reachable for values TOML cannot hold, which validation reports first.
    #[error("cannot serialise the configuration: {0}")]
    Serialise(String),
    #[error("sweep: {0}")]
    Sweep(String),
    #[error("sweep run {assignment}: {source}")]
    SweepRun {
        assignment: String,
        #[source]
        source: Box<ConfigError>,
    },
    #[error("{}: {source}", path.display())]
    File {
        path: PathBuf,
        #[source]
        source: Box<ConfigError>,
    },
}

impl ConfigError {
    /// The innermost error, past the file and sweep-run context wrappers.
    pub fn root(&self) -> &ConfigError {
        match self {
            ConfigError::File { source, .. } | ConfigError::SweepRun { source, .. } => {
                source.root()
            }
            other => other,
        }
    }

    /// A wound the actual tissue cannot take, with the model's reason.
    /// The wound does not fit the `tissue` ("initial" or "preconditioned") it was tried on.
    pub fn invalid_wound(w: &crate::config::WoundConfig, tissue: &str, reason: String) -> Self {
        use crate::config::template::render_float;
        ConfigError::Invalid {
            key: "wound".to_owned(),
            value: format!(
                "{{ centre = [{}, {}], radius = {} }}",
                render_float(w.centre[0]),
                render_float(w.centre[1]),
                render_float(w.radius)
            ),
            reason: format!("does not fit the {tissue} tissue: {reason}"),
        }
    }

    pub(crate) fn invalid(key: &str, value: impl Into<String>, reason: impl Into<String>) -> Self {
        ConfigError::Invalid {
            key: key.to_owned(),
            value: value.into(),
            reason: reason.into(),
        }
    }
}
