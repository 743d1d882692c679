use crate::{Material, MaterialError, MaxwellBar, MaxwellLine, MaxwellState, Response};
use num_traits::Float;

/// A rest-length Maxwell law whose step force is the bar's tension at the end-of-step rest
/// length, the paper's reading of Eq (5): the forces are the derivatives of W (Eq 7) at
/// fixed L, and the backward-Euler L_{n+1}(l) of Eq (10) is inserted into them afterwards.
///
/// The wrapped law's own `response` instead differentiates W(l, L_{n+1}(l)), which adds
/// ∂W/∂L · dL/dl to the force: a term of order γΔt that moves even the steady state away
/// from ε = ε_c (docs/MODEL.md §2c). Here the force is T(l) = ∂W/∂l at L = L_{n+1}(l), a
/// function of l alone, so it still has a potential, Φ(l) = ∫ T dl, in closed form below:
/// the step stays a minimisation with a symmetric tangent. At Δt = 0 both readings and
/// their energies coincide.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepTension<M>(pub M);

/// The end-of-step rest length is L(s) = c (L_n + g s) with g = γΔt, c = 1/(1 + g(1+ε_c)).
struct Update<T> {
    c: T,
    /// u = g l / L_n ≥ 0.
    u: T,
    rest_n: T,
}

impl<T: Float> Update<T> {
    fn new(law: &MaxwellBar<T>, state: &MaxwellState<T>, l: T, dt: T) -> Self {
        let g = dt * law.rate;
        let c = T::one() / (T::one() + g * (T::one() + law.contractility));
        Self {
            c,
            u: g * l / state.rest_length,
            rest_n: state.rest_length,
        }
    }
}

/// Σ_{n ≥ 0} (−u)^n · term(n), to round-off for 0 ≤ u < 0.1.
fn series<T: Float>(u: T, term: impl Fn(f64) -> f64) -> T {
    let mut sum = T::zero();
    let mut power = T::one();
    for n in 0..20 {
        sum = sum + power * T::from(term(f64::from(n))).unwrap_or_else(T::nan);
        power = power * (-u);
    }
    sum
}

/// Below this u the closed forms lose digits to cancellation; the series are used.
fn small<T: Float>(u: T) -> bool {
    u < T::from(0.1).unwrap_or_else(T::zero)
}

/// ψ(u) = (u − ln(1+u))/u², ψ(0) = 1/2.
fn psi<T: Float>(u: T) -> T {
    if small(u) {
        series(u, |n| 1.0 / (n + 2.0))
    } else {
        (u - u.ln_1p()) / (u * u)
    }
}

/// χ(u) = (ln(1+u) − u/(1+u))/u², χ(0) = 1/2.
fn chi<T: Float>(u: T) -> T {
    if small(u) {
        series(u, |n| (n + 1.0) / (n + 2.0))
    } else {
        (u.ln_1p() - u / (T::one() + u)) / (u * u)
    }
}

/// ln(1+u)/u, 1 at u = 0.
fn log_ratio<T: Float>(u: T) -> T {
    if small(u) {
        series(u, |n| 1.0 / (n + 1.0))
    } else {
        u.ln_1p() / u
    }
}

impl<T: Float + Send + Sync + std::fmt::Debug> Material<T> for StepTension<MaxwellBar<T>> {
    type State = MaxwellState<T>;

    fn validate(&self) -> Result<(), MaterialError> {
        self.0.validate()
    }

    /// T = k ε / L = k (l − L)/L², and Φ = k [∫₀ˡ s/L(s)² ds − ∫₀ˡ ds/L(s) + ½], whose
    /// constant makes Φ = ½ k ε² at Δt = 0.
    fn response(&self, state: &Self::State, l: T, dt: T) -> Result<Response<T>, MaterialError> {
        let law = &self.0;
        let s = law.strain_at(state, l, dt)?;
        let p = Update::new(law, state, l, dt);
        let k = law.stiffness;
        let (rest, a) = (s.rest, s.slope);
        let half = T::one() / (T::one() + T::one());
        let two = T::one() + T::one();
        let x = l / (p.c * p.rest_n);
        Ok(Response {
            energy: k * (x * x * chi(p.u) - x * log_ratio(p.u) + half),
            force: k * (l - rest) / (rest * rest),
            stiffness: k
                * ((T::one() - a) / (rest * rest) - two * a * (l - rest) / (rest * rest * rest)),
            strain: s.strain,
        })
    }

    fn advance(&self, state: &Self::State, l: T, dt: T) -> Result<Self::State, MaterialError> {
        self.0.advance(state, l, dt)
    }

    fn state_for_force(&self, l: T, force: T) -> Option<Self::State> {
        self.0.state_for_force(l, force)
    }

    fn stress_free(&self, l: T) -> Self::State {
        self.0.stress_free(l)
    }

    fn homeostatic_force(&self, l: T) -> Option<T> {
        self.0.homeostatic_force(l)
    }

    fn min_force(&self, l: T) -> T {
        self.0.min_force(l)
    }
}

impl<T: Float + Send + Sync + std::fmt::Debug> Material<T> for StepTension<MaxwellLine<T>> {
    type State = MaxwellState<T>;

    fn validate(&self) -> Result<(), MaterialError> {
        self.0.validate()
    }

    /// T = (k/ℓ₀) ε, and Φ = (k/ℓ₀) [∫₀ˡ s/L(s) ds − l + L_n/2], whose constant makes
    /// Φ = ½ (k/ℓ₀) L ε² at Δt = 0.
    fn response(&self, state: &Self::State, l: T, dt: T) -> Result<Response<T>, MaterialError> {
        let law = &self.0.law;
        let s = law.strain_at(state, l, dt)?;
        let p = Update::new(law, state, l, dt);
        let line = law.stiffness / self.0.reference_length;
        let half = T::one() / (T::one() + T::one());
        Ok(Response {
            energy: line * (l * l / (p.c * p.rest_n) * psi(p.u) - l + half * p.rest_n),
            force: line * s.strain,
            stiffness: line * s.d_strain,
            strain: s.strain,
        })
    }

    fn advance(&self, state: &Self::State, l: T, dt: T) -> Result<Self::State, MaterialError> {
        self.0.advance(state, l, dt)
    }

    fn state_for_force(&self, l: T, force: T) -> Option<Self::State> {
        self.0.state_for_force(l, force)
    }

    fn stress_free(&self, l: T) -> Self::State {
        self.0.stress_free(l)
    }

    fn homeostatic_force(&self, l: T) -> Option<T> {
        self.0.homeostatic_force(l)
    }

    fn min_force(&self, l: T) -> T {
        self.0.min_force(l)
    }
}
