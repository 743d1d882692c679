//! A `Session` as bytes, for pickle: the session's state itself, not the calls that made
//! it.
//!
//! The payload is CBOR (as `checkpoint.cbor`: every float exact) of the tissue's keyed
//! state (`Tissue::keyed_state`, with every bar's rate, the state `epimech run --resume`
//! rebuilds a run from), the protocol's summary, the session's time, A(t_ab),
//! preconditioned flag and cell ids, and the configuration it was built from with ε_w as
//! it now is; then the FNV-1a 64 digest of those bytes. Unpickling rebuilds the tissue
//! from the keyed state, so the session steps on as the original does, to the bit. A
//! payload whose digest does not match, that does not decode, that another version wrote,
//! or whose tissue does not rebuild is refused with a `ValueError` saying which.

use crate::session::Session;
use epimech::config::Config;
use epimech::digest::fnv1a64;
use epimech::model::{KeyedState, Tissue};
use epimech::protocol::{self, Protocol, Summary};
use serde::{Deserialize, Serialize};

/// The layout of [`SessionState`]; a payload of another layout is refused.
const STATE_FORMAT: u32 = 2;

/// Read first, so that a payload of another format or version is refused by name rather
/// than by a decoding error.
#[derive(Serialize, Deserialize)]
struct Header {
    format: u32,
    version: String,
}

/// Everything a [`Session`] holds, as data.
#[derive(Serialize, Deserialize)]
struct SessionState {
    format: u32,
    version: String,
    /// The configuration the session was built from (`Config::to_toml_string`).
    config_toml: String,
    /// ε_w as the session now runs it (settable, so it may differ from the
    /// configuration's).
    eps_w: f64,
    tissue: KeyedState,
    summary: Summary,
    time: f64,
    wound_area_at_ablation: Option<f64>,
    preconditioned: bool,
    cell_ids: Vec<usize>,
}

/// Why a payload is refused, as the message of the `ValueError`.
fn damaged(what: impl std::fmt::Display) -> String {
    format!("cannot unpickle this Session: {what}")
}

impl Session {
    /// The session as bytes: its state, then the digest of it.
    pub(crate) fn to_state_bytes(&self) -> Result<Vec<u8>, String> {
        let state = SessionState {
            format: STATE_FORMAT,
            version: env!("CARGO_PKG_VERSION").to_owned(),
            config_toml: self.config.to_toml_string().map_err(|e| e.to_string())?,
            eps_w: self.protocol.tissue.params.purse_string.eps_w,
            tissue: self.protocol.tissue.keyed_state(),
            summary: self.protocol.summary.clone(),
            time: self.time,
            wound_area_at_ablation: self.wound_area_at_ablation,
            preconditioned: self.preconditioned,
            cell_ids: self.cell_ids.clone(),
        };
        let mut bytes = Vec::new();
        ciborium::into_writer(&state, &mut bytes).map_err(|e| e.to_string())?;
        let digest = fnv1a64(&bytes);
        bytes.extend_from_slice(&digest.to_le_bytes());
        Ok(bytes)
    }

    /// The session [`Session::to_state_bytes`] wrote `payload` of, or why not.
    pub(crate) fn from_state_bytes(payload: &[u8]) -> Result<Session, String> {
        let state = decode(payload)?;
        let config = Config::from_toml_str(&state.config_toml)
            .map_err(|e| damaged(format_args!("its configuration is not valid ({e})")))?;
        crate::session::check_eps_w(&config.purse_string, state.eps_w).map_err(damaged)?;
        if !state.time.is_finite() {
            return Err(damaged(format_args!(
                "its time {:?} s is not finite",
                state.time
            )));
        }
        let mut params = protocol::params(&config);
        params.purse_string.eps_w = state.eps_w;
        let tissue = Tissue::from_keyed_state(params, state.tissue)
            .map_err(|e| damaged(format_args!("its tissue does not rebuild ({e})")))?;
        let cells = tissue.system.n_cells;
        if state.cell_ids.len() != cells {
            return Err(damaged(format_args!(
                "it has {} cell ids for {cells} cells",
                state.cell_ids.len()
            )));
        }
        let mut protocol = Protocol::new(protocol::setup(&config), tissue);
        protocol.summary = state.summary;
        Ok(Session {
            config,
            protocol,
            time: state.time,
            wound_area_at_ablation: state.wound_area_at_ablation,
            preconditioned: state.preconditioned,
            cell_ids: state.cell_ids,
        })
    }
}

/// The state in `payload`, its digest checked and its format and version this program's.
fn decode(payload: &[u8]) -> Result<SessionState, String> {
    let Some(split) = payload.len().checked_sub(8) else {
        return Err(damaged(format_args!(
            "its payload is {} bytes, too short to be one",
            payload.len()
        )));
    };
    let (body, digest) = payload.split_at(split);
    let mut stored = [0; 8];
    stored.copy_from_slice(digest);
    let stored = u64::from_le_bytes(stored);
    if fnv1a64(body) != stored {
        return Err(damaged(
            "its payload is damaged (its digest does not match its contents)",
        ));
    }
    let header: Header = ciborium::from_reader(body)
        .map_err(|e| damaged(format_args!("its payload does not decode ({e})")))?;
    let version = env!("CARGO_PKG_VERSION");
    if header.format != STATE_FORMAT || header.version != version {
        return Err(damaged(format_args!(
            "it was written by epimech {} (state format {}), this is epimech {version} \
             (format {STATE_FORMAT}); unpickle it with the version that wrote it",
            header.version, header.format
        )));
    }
    ciborium::from_reader(body)
        .map_err(|e| damaged(format_args!("its payload does not decode ({e})")))
}
