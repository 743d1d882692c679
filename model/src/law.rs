//! The bar law of the tissue's bars: Eq (7) as written, or its per-unit-length reading
//! (`material.bar_energy`, docs/MODEL.md §2).

use crate::materials::{
    Material, MaterialError, MaxwellBar, MaxwellLine, MaxwellState, Response, StepTension,
};

/// How a bar's energy depends on its length (docs/MODEL.md §2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BarEnergy {
    /// W = ½ k (L/ℓ₀) ε² ([`MaxwellLine`]): a bar's tension depends on its strain alone, so
    /// the answers do not depend on how many bars a cell side is cut into.
    #[default]
    PerLength,
    /// W = ½ k ε² per bar, Eq (7) as written ([`MaxwellBar`]): a shorter bar pulls harder
    /// at the same strain.
    PerBar,
}

/// What a step's equilibrium equation is made of (docs/MODEL.md §2c).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepForce {
    /// The bar's tension ∂W/∂l at the end-of-step rest length L_{n+1}(l), the paper's
    /// reading of Eq (5) ([`StepTension`]): the homeostatic state is steady at every Δt.
    #[default]
    Tension,
    /// The derivative of W(l, L_{n+1}(l)): adds ∂W/∂L · dL/dl, of order γΔt, to the
    /// tension (sessions 1–3).
    UpdatedEnergy,
}

/// What a free cell side is in Eqs (7) and (8): its bars' lengths and its cell's area
/// (docs/MODEL.md §2d, session 11).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FreeSide {
    /// Its bars are chords and its cell a polygon (the paper as written, sessions 1–10):
    /// the side is short of the arc it stands for by a second-order error in the bar
    /// length, so the answers move with α.
    Chords,
    /// The smooth curve through its vertices, parabolas through consecutive triples: each
    /// bar's length along it ([`crate::elements::CurveShape`]) and the cell's area to it
    /// ([`crate::elements::arc_segments`]), both of fourth order (the default since
    /// session 11: the answers converge in α).
    #[default]
    Curves,
}

/// One bar's law, under either reading of Eq (7) and of the step force.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BarLaw {
    PerBar(MaxwellBar),
    PerLength(MaxwellLine),
    PerBarTension(StepTension<MaxwellBar>),
    PerLengthTension(StepTension<MaxwellLine>),
}

impl BarLaw {
    /// The law under `energy` and `force`, with ℓ₀ = `reference_length` for the
    /// per-length reading.
    pub fn new(
        energy: BarEnergy,
        force: StepForce,
        maxwell: MaxwellBar,
        reference_length: f64,
    ) -> Self {
        let line = MaxwellLine {
            law: maxwell,
            reference_length,
        };
        match (energy, force) {
            (BarEnergy::PerBar, StepForce::UpdatedEnergy) => BarLaw::PerBar(maxwell),
            (BarEnergy::PerLength, StepForce::UpdatedEnergy) => BarLaw::PerLength(line),
            (BarEnergy::PerBar, StepForce::Tension) => BarLaw::PerBarTension(StepTension(maxwell)),
            (BarEnergy::PerLength, StepForce::Tension) => {
                BarLaw::PerLengthTension(StepTension(line))
            }
        }
    }

    /// Stiffness, rate and contractility (Eq 10).
    pub fn maxwell(&self) -> &MaxwellBar {
        match self {
            BarLaw::PerBar(m) | BarLaw::PerBarTension(StepTension(m)) => m,
            BarLaw::PerLength(m) | BarLaw::PerLengthTension(StepTension(m)) => &m.law,
        }
    }

    pub fn maxwell_mut(&mut self) -> &mut MaxwellBar {
        match self {
            BarLaw::PerBar(m) | BarLaw::PerBarTension(StepTension(m)) => m,
            BarLaw::PerLength(m) | BarLaw::PerLengthTension(StepTension(m)) => &mut m.law,
        }
    }
}

/// Calls the same method on whichever law the bar has.
macro_rules! on_law {
    ($law:expr, $m:ident => $call:expr) => {
        match $law {
            BarLaw::PerBar($m) => $call,
            BarLaw::PerLength($m) => $call,
            BarLaw::PerBarTension($m) => $call,
            BarLaw::PerLengthTension($m) => $call,
        }
    };
}

impl Material for BarLaw {
    type State = MaxwellState;

    fn validate(&self) -> Result<(), MaterialError> {
        on_law!(self, m => m.validate())
    }

    fn response(&self, s: &MaxwellState, l: f64, dt: f64) -> Result<Response<f64>, MaterialError> {
        on_law!(self, m => m.response(s, l, dt))
    }

    fn advance(&self, s: &MaxwellState, l: f64, dt: f64) -> Result<MaxwellState, MaterialError> {
        on_law!(self, m => m.advance(s, l, dt))
    }

    fn state_for_force(&self, l: f64, force: f64) -> Option<MaxwellState> {
        on_law!(self, m => m.state_for_force(l, force))
    }

    fn stress_free(&self, l: f64) -> MaxwellState {
        on_law!(self, m => m.stress_free(l))
    }

    fn homeostatic_force(&self, l: f64) -> Option<f64> {
        on_law!(self, m => m.homeostatic_force(l))
    }

    fn min_force(&self, l: f64) -> f64 {
        on_law!(self, m => m.min_force(l))
    }
}
